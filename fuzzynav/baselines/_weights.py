"""A tunable baseline's named weights: one frozen dataclass, its unit-box codec, its JSON file.

A baseline declares its weights once, as a :class:`WeightSet` subclass whose ``BOUNDS`` map each
field to the box the tuner searches; validation, per-episode weights, the flat vector
(:class:`BoxCodec`) and the weights file (:func:`save_weights`, :func:`load_weights`) all derive
from that one declaration. Shape letters: B episodes, P weight sets, D weights.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np

__all__ = ["BoxCodec", "Weight", "WeightSet", "load_weights", "save_weights"]

Weight = float | np.ndarray  # one value [unit of the field], or one per episode (B,)

W = TypeVar("W", bound="WeightSet")


class WeightSet:
    """Base of a baseline's weights, subclassed as ``@dataclass(frozen=True, eq=False)``.

    Every field is a number in its ``BOUNDS`` box, or an array (B,) of per-episode values (all
    fields then share B; a number stands for every episode). Errors name the dotted field,
    ``<PREFIX>.<field>``.
    """

    PREFIX: ClassVar[str]  # the baseline's name, the first part of every error's field
    BOUNDS: ClassVar[dict[str, tuple[float, float]]]  # field -> (low, high), the tuner's box

    def __post_init__(self) -> None:
        sizes = set()
        for name, (low, high) in self.BOUNDS.items():
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                if value.ndim != 1 or not np.issubdtype(value.dtype, np.number) or not np.all(
                        np.isfinite(value) & (value >= low) & (value <= high)):
                    raise ValueError(f"{self.PREFIX}.{name} must be numbers (B,) in "
                                     f"[{low}, {high}]")
                sizes.add(value.shape[0])
            elif isinstance(value, bool) or not (isinstance(value, int | float)
                                                 and math.isfinite(value)
                                                 and low <= value <= high):
                raise ValueError(f"{self.PREFIX}.{name} must be a number in [{low}, {high}], "
                                 f"got {value!r}")
        if len(sizes) > 1:
            raise ValueError(f"{self.PREFIX}: per-episode weights disagree on B: {sorted(sizes)}")

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(np.array_equal(getattr(self, n), getattr(other, n)) for n in self.BOUNDS)

    __hash__ = None  # type: ignore[assignment]  # arrays are not hashable

    @property
    def batch(self) -> int | None:
        """B of the per-episode weights, or None when every weight is one number."""
        for name in self.BOUNDS:
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                return int(value.shape[0])
        return None

    def take(self: W, index: np.ndarray) -> W:
        """The weights of episodes ``index`` (B',): ``np.repeat(np.arange(P), S)`` repeats
        each of P weight sets over its S scenarios, candidate index outer."""
        index = np.asarray(index, dtype=int)
        if self.batch is None:
            return type(self)(**{n: np.full(index.shape, float(getattr(self, n)))
                                 for n in self.BOUNDS})
        return type(self)(**{n: np.broadcast_to(getattr(self, n), (self.batch,))[index]
                             for n in self.BOUNDS})

    def column(self, name: str) -> np.ndarray:
        """Field ``name`` as a float array (B, 1), or (1, 1) for one number: it broadcasts over
        a batch's candidates."""
        return np.asarray(getattr(self, name), dtype=float).reshape(-1, 1)

    @classmethod
    def from_mapping(cls: type[W], weights: Mapping[str, Any] | None) -> W:
        """Named weights (missing names take their defaults); unknown names are errors."""
        if weights is None:
            return cls()
        known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(weights) - known)
        if unknown:
            raise ValueError(f"{cls.PREFIX}: unknown weight(s) {unknown}; known: {sorted(known)}")
        return cls(**dict(weights))


class BoxCodec:
    """The flat unit-box vector of a :class:`WeightSet`: names, bounds, encode/decode (linear).

    Subclass with ``class MyCodec(BoxCodec, params=MyParams)``.
    """

    params_type: ClassVar[type[WeightSet]]
    names: ClassVar[tuple[str, ...]]
    low: ClassVar[np.ndarray]
    high: ClassVar[np.ndarray]

    def __init_subclass__(cls, params: type[WeightSet], **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.params_type = params
        cls.names = tuple(params.BOUNDS)
        cls.low = np.array([b[0] for b in params.BOUNDS.values()])
        cls.high = np.array([b[1] for b in params.BOUNDS.values()])

    def encode(self, params: WeightSet) -> np.ndarray:
        """(D,) in [0, 1]."""
        x = np.array([getattr(params, n) for n in self.names], dtype=float)
        return (x - self.low) / (self.high - self.low)

    def decode(self, x: np.ndarray) -> Any:
        """The weights of a vector (D,), or of P vectors (P, D) as per-episode weights (P,);
        clipped to the unit box first."""
        u = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
        if u.ndim not in (1, 2) or u.shape[-1] != len(self.names):
            raise ValueError(f"a {self.params_type.PREFIX.upper()} vector has shape "
                             f"({len(self.names)},) or (P, {len(self.names)}), got {u.shape}")
        values = self.low + u * (self.high - self.low)  # (D,) or (P, D)
        if u.ndim == 1:
            return self.params_type(**{n: float(v) for n, v in zip(self.names, values,
                                                                   strict=True)})
        return self.params_type(**{n: values[:, i].copy() for i, n in enumerate(self.names)})


def save_weights(path: str | Path, params: WeightSet, format_id: str,
                 provenance: Mapping[str, Any] | None = None) -> None:
    """Write ``params`` (one weight set) as a small JSON file of format ``format_id``."""
    if params.batch is not None:
        raise ValueError(f"{params.PREFIX}: a weights file holds one weight set, not "
                         "per-episode weights")
    doc = {"format": format_id, "weights": asdict(params),  # type: ignore[call-overload]
           "provenance": dict(provenance or {})}
    Path(path).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def load_weights(path: str | Path, params_type: type[W], format_id: str) -> W:
    """Read and validate a weights file; every weight must be present and in bounds."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON ({exc})") from exc
    if not isinstance(doc, dict) or doc.get("format") != format_id:
        raise ValueError(f"{path}: format must be {format_id!r}")
    unknown = sorted(set(doc) - {"format", "weights", "provenance"})
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown}")
    weights = doc.get("weights")
    if not isinstance(weights, dict):
        raise ValueError(f"{path}: weights must be a mapping")
    missing = sorted(set(params_type.BOUNDS) - set(weights))
    if missing:
        raise ValueError(f"{path}: weights is missing {missing}")
    try:
        return params_type.from_mapping(weights)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from exc
