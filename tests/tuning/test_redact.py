"""No password survives into a record of a run."""

from __future__ import annotations

from tuning.config import config_record, dump_config
from tuning.redact import redact_argv, redact_text, redact_url, url_password


def test_urls_lose_their_password_and_keep_the_rest() -> None:
    assert redact_url("postgresql://u:p%40ss@h:5432/db") == "postgresql://u@h:5432/db"
    assert redact_url("postgresql+psycopg2://u:pw@h/db?sslmode=require") == (
        "postgresql+psycopg2://u@h/db?sslmode=require")
    assert redact_url("postgresql://u@h/db?password=pw&sslmode=off") == (
        "postgresql://u@h/db?sslmode=off")
    assert redact_url("postgresql://u@h/db") == "postgresql://u@h/db"
    assert redact_url("results/x/journal.log") == "results/x/journal.log"
    assert redact_url(None) is None
    assert url_password("postgresql://u:a:b@c@h/db") == "a:b@c"
    assert redact_url("postgresql://u:a:b@c@h/db") == "postgresql://u@h/db"


def test_command_lines_and_messages_are_redacted() -> None:
    argv = ["fuzzynav", "tune", "c.yaml", "--storage", "postgresql://u:pw1@h/db",
            "--storage=postgresql://u:pw2@h/db"]
    assert "pw" not in " ".join(redact_argv(argv))
    assert redact_argv(argv)[:3] == argv[:3]
    url = "postgresql://u:p%40ss@h/db"
    message = f"failed for {url}: p@ss rejected, p%40ss too"
    assert "p@ss" not in redact_text(message, url) and "p%40ss" not in redact_text(message, url)


def test_the_resolved_config_keeps_no_password(make_config) -> None:
    config = make_config(storage={"url": "postgresql://u:pw@h/db"})
    assert config_record(config)["storage"]["url"] == "postgresql://u@h/db"
    assert ":pw@" not in dump_config(config)
    assert config.storage.url == "postgresql://u:pw@h/db"  # the run itself still has it
