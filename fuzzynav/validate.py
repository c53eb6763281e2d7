"""Build frozen dataclasses from plain data (YAML, JSON), with errors that name the dotted field.

The project's one validator: a tuning config, and a controller file's robot, lidar, perception
and navigation sections (``fuzzynav.controller_file``), all load through :func:`from_data`.
The dataclass's type hints say what each field accepts, ``field(metadata=...)`` adds bounds
and choices (see :func:`spec`), and a field whose metadata names a *variant registry* takes a
mapping whose ``type:`` key picks the dataclass to build from the rest of the mapping. A
dataclass's own ``__post_init__`` checks run last; their ``ValueError`` is re-raised with the
dotted path in front.
"""
from __future__ import annotations

import dataclasses
import math
import reprlib
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal, Union

__all__ = ["Named", "ValidationError", "VariantRegistry", "from_data", "short_repr", "spec",
           "to_data"]


class ValidationError(ValueError):
    """A value is missing, unknown, of the wrong type, or out of range; the message starts
    with its dotted field."""


@dataclass(frozen=True)
class Named:
    """A variant whose name matters beyond its class (several names share one ``Params``)."""

    type: str  # the registered name, the YAML ``type:``
    params: Any  # an instance of the class registered under that name


class VariantRegistry:
    """Names -> dataclasses for a field that a ``type:`` key selects (samplers, generators).

    ``resolve`` is called for names not registered yet, and ``known`` lists names that
    ``resolve`` can find; they let a registry defer to another package's registry (the
    simulator's scenario generators) without importing it eagerly. With ``named`` the loaded
    value is a :class:`Named` (name and params) rather than the bare params.
    """

    def __init__(
        self,
        kind: str,
        resolve: Callable[[str], type | None] | None = None,
        known: Callable[[], list[str]] | None = None,
        named: bool = False,
    ) -> None:
        self.kind = kind
        self.named = named
        self._classes: dict[str, type] = {}
        self._resolve = resolve
        self._known = known

    def register(self, name: str, cls: type) -> None:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"{self.kind} {name!r}: {cls!r} is not a dataclass")
        self._classes[name] = cls

    def get(self, name: str) -> type | None:
        if name not in self._classes and self._resolve is not None:
            cls = self._resolve(name)
            if cls is not None:
                self._classes[name] = cls
        return self._classes.get(name)

    def name_of(self, obj: object) -> str:
        for name, cls in self._classes.items():
            if type(obj) is cls:
                return name
        raise KeyError(f"{type(obj).__name__} is not a registered {self.kind}")

    def names(self) -> list[str]:
        external = self._known() if self._known is not None else []
        return sorted(set(self._classes) | set(external))


def spec(
    default: Any = dataclasses.MISSING,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    variants: VariantRegistry | None = None,
    default_factory: Callable[[], Any] | None = None,
) -> Any:
    """A dataclass field with bounds (``ge``/``gt``/``le``/``lt``) or a variant registry."""
    metadata = {"ge": ge, "gt": gt, "le": le, "lt": lt, "variants": variants}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def from_data(cls: type, data: Any, path: str) -> Any:
    """Build ``cls`` (a dataclass) from ``data`` (a mapping from YAML), checking every field."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ValidationError(f"{path} must be a mapping, got {_show(data)}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = [k for k in data if k not in fields]
    if unknown:
        raise ValidationError(
            f"{_join(path, str(unknown[0]))} is not a known field; "
            f"allowed: {', '.join(fields)}"
        )
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        dotted = _join(path, name)
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ValidationError(f"{dotted} is required")
            continue
        kwargs[name] = _convert(data[name], hints.get(name, Any), f.metadata, dotted)
    try:
        return cls(**kwargs)
    except ValidationError:
        raise
    except (ValueError, TypeError) as err:
        raise ValidationError(_prefix_message(path, str(err), tuple(fields))) from err


def to_data(obj: Any) -> Any:
    """The plain-data (YAML-ready) form of a config object; the inverse of :func:`from_data`."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out: dict[str, Any] = {}
        for f in dataclasses.fields(obj):
            if not f.init:
                continue
            value = getattr(obj, f.name)
            registry = f.metadata.get("variants")
            if registry is not None and isinstance(value, tuple):
                out[f.name] = [_variant_data(registry, v) for v in value]
            elif registry is not None and value is not None:
                out[f.name] = _variant_data(registry, value)
            else:
                out[f.name] = to_data(value)
        return out
    if isinstance(obj, tuple | list):
        return [to_data(v) for v in obj]
    if isinstance(obj, Mapping):
        return {str(k): to_data(v) for k, v in obj.items()}
    return obj


def _variant_data(registry: VariantRegistry, value: Any) -> dict[str, Any]:
    if isinstance(value, Named):
        return {"type": value.type, **to_data(value.params)}
    return {"type": registry.name_of(value), **to_data(value)}


def _convert(value: Any, hint: Any, metadata: Mapping[str, Any], path: str) -> Any:
    registry = metadata.get("variants")
    if registry is not None and typing.get_origin(hint) is tuple:
        if not isinstance(value, list | tuple) or not value:
            raise ValidationError(f"{path} must be a non-empty list, got {_show(value)}")
        return tuple(_convert_variant(v, registry, f"{path}[{i}]") for i, v in enumerate(value))
    if registry is not None:
        return _convert_variant(value, registry, path)
    value = _convert_type(value, hint, path)
    _check_bounds(value, metadata, path)
    return value


def _convert_variant(value: Any, registry: VariantRegistry, path: str) -> Any:
    if isinstance(value, str):  # shorthand: ``sampler: tpe`` means ``sampler: {type: tpe}``
        value = {"type": value}
    if not isinstance(value, Mapping) or "type" not in value:
        raise ValidationError(
            f"{path} must be a mapping with a 'type' key; allowed types: "
            f"{', '.join(registry.names())}"
        )
    name = value["type"]
    cls = registry.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ValidationError(
            f"{path}.type must be one of {', '.join(registry.names())}, got {_show(name)}"
        )
    params = from_data(cls, {k: v for k, v in value.items() if k != "type"}, path)
    return Named(type=name, params=params) if registry.named else params


def _convert_type(value: Any, hint: Any, path: str) -> Any:
    origin = typing.get_origin(hint)
    if hint is Any:
        return value
    if origin in (Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert_type(value, arg, path)
            except ValidationError as err:
                errors.append(str(err))
        raise ValidationError(errors[0] if len(errors) == 1 else
                          f"{path} has the wrong type, got {_show(value)}")
    if origin is Literal:
        allowed = typing.get_args(hint)
        if value not in allowed:
            raise ValidationError(
                f"{path} must be one of {', '.join(map(repr, allowed))}, got {_show(value)}"
            )
        return value
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list | tuple):
            raise ValidationError(f"{path} must be a list, got {_show(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert_type(v, args[0], f"{path}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ValidationError(f"{path} must be a list of {len(args)} items, got {len(value)}")
        return tuple(_convert_type(v, a, f"{path}[{i}]") for i, (v, a) in enumerate(
            zip(value, args, strict=True)))
    if dataclasses.is_dataclass(hint):
        return from_data(hint, value, path)
    if hint is bool:
        if not isinstance(value, bool):
            raise ValidationError(f"{path} must be true or false, got {_show(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValidationError(f"{path} must be an integer, got {_show(value)}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValidationError(f"{path} must be a number, got {_show(value)}")
        if not math.isfinite(value):
            raise ValidationError(f"{path} must be finite, got {short_repr(value)}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ValidationError(f"{path} must be a string, got {_show(value)}")
        return value
    if isinstance(hint, type) and isinstance(value, hint):
        return value
    raise ValidationError(f"{path} must be of type {getattr(hint, '__name__', hint)}, "
                      f"got {_show(value)}")


def check_bounds(obj: Any, path: str) -> None:
    """Check every field of the dataclass ``obj`` against its ``spec`` bounds, for a
    ``__post_init__``: the same check and message as a config or file field gets
    (``path.field must be > 0.0, got 0.0``)."""
    for f in dataclasses.fields(obj):
        _check_bounds(getattr(obj, f.name), f.metadata, _join(path, f.name))


def _check_bounds(value: Any, metadata: Mapping[str, Any], path: str) -> None:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return
    checks = (("ge", ">=", lambda a, b: a >= b), ("gt", ">", lambda a, b: a > b),
              ("le", "<=", lambda a, b: a <= b), ("lt", "<", lambda a, b: a < b))
    for key, symbol, ok in checks:
        bound = metadata.get(key)
        if bound is not None and not ok(value, bound):
            raise ValidationError(f"{path} must be {symbol} {bound}, got {short_repr(value)}")


def _prefix_message(path: str, message: str, field_names: tuple[str, ...]) -> str:
    """Put the dotted path in front of a dataclass's own error message, once.

    A message that starts with its own dotted name for one of the fields (``robot.radius_m
    must be ...``, ``scenarios.warehouse.n_aisles must be ...``) gets that name replaced by
    the field's path in this config.
    """
    head, _, rest = message.partition(" ")
    if "." in head and head.rsplit(".", 1)[-1] in field_names and rest:
        return f"{_join(path, head.rsplit('.', 1)[-1])} {rest}"
    return f"{path}: {message}" if path else message


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


_REPR = reprlib.Repr()  # keyword arguments need Python 3.12
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict, _REPR.maxset = 3, 6, 6, 6, 6
_REPR.maxstring, _REPR.maxlong, _REPR.maxother = 80, 40, 80


def short_repr(value: Any) -> str:
    """``repr(value)`` cut to about 100 characters, however large or deep the value: what an
    error message may echo of an input."""
    text = _REPR.repr(value)
    return text if len(text) <= 100 else text[:96] + " ..."


def _show(value: Any) -> str:
    return f"{short_repr(value)} ({type(value).__name__})" if value is not None else "null"
