"""Keep database passwords out of everything a run writes or prints.

A storage URL may carry a password (``postgresql://user:secret@host/db``, or
``?password=secret``). The study needs it to connect; nothing else does. Every record of a run
(``run.json``'s ``command`` and ``storage``, the resolved ``config.yaml``, the controller
file's provenance, messages on stderr) goes through :func:`redact_url` or
:func:`redact_argv`, which drop the password: the URL that remains, ``user@host/db``, still
connects where libpq finds the password itself (``PGPASSWORD`` or ``~/.pgpass``).
"""

from __future__ import annotations

from collections.abc import Sequence
from urllib.parse import parse_qsl, unquote, urlencode, urlsplit, urlunsplit

__all__ = ["redact_argv", "redact_text", "redact_url", "url_password"]

_PASSWORD_KEYS = frozenset({"password", "passwd", "pwd"})  # query keys that carry one


def url_password(url: str | None) -> str | None:
    """The password in ``url`` (userinfo or a ``password=`` query), or None."""
    if url is None or "://" not in url:
        return None
    parts = urlsplit(url)
    userinfo, at, _host = parts.netloc.rpartition("@")
    if at and ":" in userinfo:
        return userinfo.split(":", 1)[1]
    for key, value in parse_qsl(parts.query, keep_blank_values=True):
        if key.lower() in _PASSWORD_KEYS:
            return value
    return None


def redact_url(url: str | None) -> str | None:
    """``url`` without its password (paths and URLs without one are returned unchanged)."""
    if url is None or "://" not in url or url_password(url) is None:
        return url
    parts = urlsplit(url)
    userinfo, at, host = parts.netloc.rpartition("@")
    netloc = f"{userinfo.split(':', 1)[0]}@{host}" if at else parts.netloc
    query = urlencode([(k, v) for k, v in parse_qsl(parts.query, keep_blank_values=True)
                       if k.lower() not in _PASSWORD_KEYS])
    return urlunsplit((parts.scheme, netloc, parts.path, query, parts.fragment))


def redact_argv(argv: Sequence[str]) -> list[str]:
    """A command line with every URL argument (``URL`` or ``--opt=URL``) redacted."""
    out = []
    for arg in argv:
        head, eq, value = arg.partition("=")
        if eq and head.startswith("-") and "://" in value:
            out.append(f"{head}={redact_url(value)}")
        else:
            out.append(redact_url(arg) or arg)
    return out


def redact_text(text: str, url: str | None) -> str:
    """``text`` (an error message) with ``url`` and its password replaced by the redacted URL."""
    password = url_password(url)
    if password is None:
        return text
    assert url is not None
    text = text.replace(url, redact_url(url) or "")
    for secret in {password, unquote(password)} - {""}:
        text = text.replace(secret, "***")
    return text
