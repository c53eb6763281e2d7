"""The one flat parameter vector: every breakpoint, every consequent and the zone parameters.

A :class:`ParamCodec` maps a vector ``u`` in the unit box ``[0, 1]^D`` to a
:class:`ControllerParams` and back. Every vector in the box decodes to a valid controller, by
construction:

- ordered points (membership-function breakpoints) come from an order-statistics transform of
  the box, so they are sorted, at least ``min_gap`` apart and inside their range;
- speeds that must not decrease with distance are ordered points too;
- mirror symmetry is built in: only one side of each symmetric variable and rule table is
  stored, the other side is its reflection;
- every bounded scalar is an affine image of ``[0, 1]``.

Consequents are continuous wheel speeds (zero-order singletons) rather than label indices: the
weighted-average defuzzifier of the paper is exactly the mean of singletons, and a continuous
consequent gives the optimiser a search space without plateaus. The nearest output label of each
consequent is reported for reading (``fuzzynav.controllers.labels``).

A batch of vectors ``(P, D)`` decodes to a :class:`ControllerParams` whose arrays carry a
leading ``P`` axis: one candidate controller per row.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields, make_dataclass, replace
from typing import Any

import numpy as np

from fuzzynav.robot import RobotParams

__all__ = [
    "NAVIGATOR_PARAMS",
    "BlockBounds",
    "ControllerLimits",
    "ControllerParams",
    "NavigatorScalars",
    "ParamCodec",
    "SearchRanges",
    "TunedParam",
    "decode_ordered",
    "encode_ordered",
    "navigator_table",
]


# -- the tuned navigator parameters: one declaration each ---------------------------------------


@dataclass(frozen=True)
class TunedParam:
    """One tuned scalar of the navigator, declared once (a field of :class:`NavigatorScalars`).

    Everything else derives from it: its field in ``ControllerParams``, ``FuzzyNavigator`` and
    the controller file's navigation section, its codec block ``zone.<name>`` and bounds, its
    search range (settable in a tuning config's ``controller.ranges``), the controller file's
    check, its column in the compiled navigator's packing, the paper baseline's value and the
    table in ``docs/controller-format.md``.
    """

    name: str  # the field's name everywhere
    unit: str  # "m", "s", "rad", "m/s" or "-"
    meaning: str  # one line, for the docs and the comments
    search: tuple[float, float]  # the default search range (low, high) [unit]
    paper: float  # the paper baseline's value [unit]
    may_be_zero: bool  # 0 is a valid value (it switches a departure from the paper off)
    high_max: float | None = None  # the search range's high end may not exceed this [unit]
    high_open: bool = False  # ... and must stay below it


def _tuned(meaning: str, unit: str, search: tuple[float, float], paper: float,
           may_be_zero: bool = False, high_max: float | None = None,
           high_open: bool = False) -> Any:
    """A field of :class:`NavigatorScalars`: its declaration, and the paper's value as default."""
    spec = TunedParam("", unit, meaning, search, paper, may_be_zero, high_max, high_open)
    bound = {"ge": 0.0} if may_be_zero else {"gt": 0.0}  # for fuzzynav.validate.from_data
    return field(default=paper, kw_only=True, metadata={"tuned": spec, **bound})


@dataclass(frozen=True)
class NavigatorScalars:
    """The tuned scalars of the navigator (zones, passing side, brake), declared once.

    ``ControllerParams`` ((P?,) arrays), ``FuzzyNavigator`` ((B?,) arrays) and the controller
    file's ``NavigationParams`` (floats) inherit these fields; the default is the paper
    baseline's value. The order here is the codec's and the compiled navigator's packing order.
    Annotated ``float`` (a controller file's value); arrays in the other two.
    """

    gamma_m: float = _tuned("safety factor gamma, Eq. (10)", "m", (0.05, 0.2), 0.2)
    horizon_s: float = _tuned("collision prediction time dt, Eqs. (11)-(14)", "s", (0.5, 4.0), 2.0)
    pass_bias_m: float = _tuned("the closest-approach offset is read this far left (keep right)",
                              "m", (0.0, 0.3), 0.05, may_be_zero=True)
    pass_bearing_rad: float = _tuned("an obstacle ahead is fed to the OAFLC at least this far "
                                   "aside", "rad", (0.0, 1.2), float(np.radians(20.0)),
                                   may_be_zero=True, high_max=np.pi / 2, high_open=True)
    obstacle_radius_m: float = _tuned("R_o, Eq. (10): the zones assume obstacles at least this "
                                    "big", "m", (0.1, 1.0), 0.8)
    swept_fraction: float = _tuned("kappa: the zones' second disc is R2 + kappa R1 (0: the "
                                 "paper's)", "-", (0.0, 1.0), 0.0, may_be_zero=True,
                                 high_max=1.0)
    brake_time_s: float = _tuned("forward speed <= free travel ahead / this (0: no cap)", "s",
                               (0.0, 3.0), 0.0, may_be_zero=True)
    brake_margin_m: float = _tuned("the brake's free travel stops this short of contact", "m",
                                 (0.0, 0.2), 0.0, may_be_zero=True)
    evade_time_s: float = _tuned("evade when a mover would reach the robot standing still "
                               "within this (0: never)", "s", (0.0, 3.0), 0.0, may_be_zero=True)
    evade_speed_mps: float = _tuned("evading speed, forward or back: the outer wheel's", "m/s",
                                  (0.0, RobotParams.max_wheel_speed_mps), 0.0,
                                  may_be_zero=True, high_max=RobotParams.max_wheel_speed_mps)
    evade_turn: float = _tuned("the evading arcs' inner wheel runs (1 - this) x the outer's "
                               "(0: straight only)", "-", (0.0, 1.0), 0.0, may_be_zero=True,
                               high_max=1.0)
    evade_spread: float = _tuned("evasive motions are ranked as if each obstacle's reach grew "
                                 "by this x its speed x t (it may turn; 0: it keeps its "
                                 "velocity)", "-", (0.0, 1.0), 0.0, may_be_zero=True)


NAVIGATOR_PARAMS: tuple[TunedParam, ...] = tuple(
    replace(f.metadata["tuned"], name=f.name) for f in fields(NavigatorScalars)
)


def navigator_table() -> str:
    """The declaration as a Markdown table (``docs/controller-format.md`` holds it; a test
    checks the two agree)."""
    lines = ["| field | unit | meaning | search range | paper | may be 0 |",
             "|---|---|---|---|---|---|"]
    for p in NAVIGATOR_PARAMS:
        lines.append(f"| `{p.name}` | {p.unit} | {p.meaning} | [{p.search[0]:g}, "
                     f"{p.search[1]:g}] | {p.paper:.4g} | {'yes' if p.may_be_zero else 'no'} |")
    return "\n".join(lines)


def _check_ranges(self: Any) -> None:
    for p in NAVIGATOR_PARAMS:
        lo, hi = getattr(self, p.name)
        where = f"ranges.{p.name}"
        if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
            raise ValueError(f"{where} must be [low, high] with low <= high, got {[lo, hi]}")
        if lo < 0 or (lo == 0 and not p.may_be_zero):
            raise ValueError(f"{where} must have low {'>=' if p.may_be_zero else '>'} 0, "
                             f"got {lo}")
        if p.high_max is not None and (hi > p.high_max or (p.high_open and hi == p.high_max)):
            raise ValueError(f"{where} must have high {'<' if p.high_open else '<='} "
                             f"{p.high_max:g}, got {hi}")


# The search range (low, high) of each tuned parameter, one field each (defaults: the
# declaration's); validated on construction, errors name ``ranges.<field>``.
SearchRanges = make_dataclass(
    "SearchRanges",
    [(p.name, tuple[float, float], field(default=p.search)) for p in NAVIGATOR_PARAMS],
    frozen=True,
    namespace={"__post_init__": _check_ranges,
               "__doc__": "The search range [low, high] of each tuned navigator parameter."},
)
SearchRanges.__module__ = __name__


@dataclass(frozen=True)
class ControllerLimits:
    """Universes, ranges and spacings that define the feasible set of controllers."""

    # consequents lie in [-this, this], forward ones in [0, this]: the robot's limit [m/s]
    max_wheel_speed_mps: float = RobotParams.max_wheel_speed_mps
    distance_max_m: float = 6.0  # TFLC distance universe is [0, this]; farther reads as this [m]
    obstacle_speed_max_mps: float = 0.3  # V_omax: the OAFLC speed universe is [0, this] [m/s]
    angle_gap_rad: float = 0.02  # minimum spacing of angle breakpoints [rad]
    distance_gap_m: float = 0.02  # minimum spacing of distance breakpoints [m]
    speed_gap_mps: float = 0.005  # minimum spacing of obstacle-speed breakpoints [m/s]
    min_turn_ratio: float = -1.0  # inner/outer wheel speed ratio, lower bound: below 0 the inner
    # wheel turns backwards, at -1 the robot turns on the spot [-]
    max_turn_ratio: float = 0.95  # inner/outer ratio off the Z label, upper bound (< 1 turns) [-]
    ranges: SearchRanges = field(default_factory=SearchRanges)  # of the tuned scalars

    def __post_init__(self) -> None:
        for name in (
            "max_wheel_speed_mps",
            "distance_max_m",
            "obstacle_speed_max_mps",
            "angle_gap_rad",
            "distance_gap_m",
            "speed_gap_mps",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"limits.{name} must be > 0, got {getattr(self, name)}")
        if not -1.0 <= self.min_turn_ratio < self.max_turn_ratio < 1.0:
            raise ValueError("limits need -1 <= min_turn_ratio < max_turn_ratio < 1")
        if not isinstance(self.ranges, SearchRanges):
            raise ValueError("limits.ranges must be a SearchRanges")


@dataclass(frozen=True)
class ControllerParams(NavigatorScalars):
    """A complete TFLC + OAFLC controller in its free coordinates (arrays, optional P axis).

    Symmetric quantities are stored for one side only; ``fuzzynav.controllers`` builds the full
    membership functions and rule tables from them. The tuned scalars (``NavigatorScalars``:
    gamma_m, horizon_s, ..., brake_margin_m) are (P?,) arrays here.
    """

    # TFLC (Section IV.A)
    tflc_angle_pts: np.ndarray  # (P?, 6) upper-half breakpoints of the error angle, (0, pi) [rad]
    tflc_distance_pts: np.ndarray  # (P?, 12) breakpoints of the distance, [0, d_max] [m]
    tflc_outer_speed: np.ndarray  # (P?, 4, 6) outer-wheel speed, angle Z..P x distance NZ..VF [m/s]
    tflc_turn_ratio: np.ndarray  # (P?, 3) inner/outer wheel speed for angle NPZ, SP, P [-]
    # OAFLC (Section IV.B)
    oaflc_speed_pts: np.ndarray  # (P?, 2) breakpoints of V_o, [0, V_omax] [m/s]
    oaflc_position_pts: np.ndarray  # (P?, 3) upper-half breakpoints of the bearing P_o [rad]
    oaflc_deflection_pts: np.ndarray  # (P?, 8) upper-half breakpoints of theta_o [rad]
    oaflc_side_speed: np.ndarray  # (P?, 2, 8, 2) V_o x theta_o x (LV, RV) for P_o = L [m/s]
    oaflc_behind_speed: np.ndarray  # (P?, 2, 3, 2) V_o x theta_o 45..135 x (LV, RV), P_o = B [m/s]
    oaflc_behind_axis_speed: (
        np.ndarray
    )  # (P?, 2, 2) V_o x theta_o {180, 360}, P_o = B, LV = RV [m/s]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return np.shape(self.gamma_m)

    def row(self, i: int) -> ControllerParams:
        """Candidate ``i`` of a batch, without the batch axis."""
        return self.take(i)

    def take(self, index: int | np.ndarray) -> ControllerParams:
        """The candidates ``index`` of a batch (an int drops the batch axis)."""
        return replace(
            self, **{f.name: np.asarray(getattr(self, f.name))[index] for f in fields(self)}
        )

    def stack(self, n: int) -> ControllerParams:
        """The same controller repeated as a batch of ``n``."""
        return replace(
            self,
            **{
                f.name: np.repeat(np.asarray(getattr(self, f.name))[None], n, axis=0)
                for f in fields(self)
            },
        )


# -- ordered points ----------------------------------------------------------------------------


def decode_ordered(u: np.ndarray, low: float, high: float, gap: float) -> np.ndarray:
    """Map ``(..., K)`` box coordinates to ``K`` sorted points in ``[low, high]``, ``gap`` apart.

    Sorted uniform order statistics: ``z_K = u_K^(1/K)``, ``z_k = z_(k+1) u_k^(1/k)``; the
    uniform box maps onto the uniform distribution over ordered tuples, and the map is a
    bijection on the open box, so ``u = 0.5`` is a central, well-spread design.
    """
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    k = u.shape[-1]
    slack = (high - low) - (k - 1) * gap
    if slack < 0:
        raise ValueError(f"{k} points {gap} apart do not fit in [{low}, {high}]")
    z = np.empty_like(u)
    z[..., k - 1] = u[..., k - 1] ** (1.0 / k)
    for j in range(k - 2, -1, -1):
        z[..., j] = z[..., j + 1] * u[..., j] ** (1.0 / (j + 1))
    return low + slack * z + gap * np.arange(k)


def encode_ordered(points: np.ndarray, low: float, high: float, gap: float) -> np.ndarray:
    """Inverse of :func:`decode_ordered` (points must satisfy its constraints)."""
    points = np.asarray(points, dtype=float)
    k = points.shape[-1]
    slack = (high - low) - (k - 1) * gap
    z = np.clip((points - low - gap * np.arange(k)) / slack if slack > 0 else 0 * points, 0, 1)
    if np.any(np.diff(z, axis=-1) < -1e-9):
        raise ValueError("points are not ordered with the minimum gap")
    z = np.maximum.accumulate(z, axis=-1)
    u = np.empty_like(z)
    u[..., k - 1] = z[..., k - 1] ** k
    upper = z[..., 1:]
    ratio = np.divide(z[..., :-1], upper, out=np.zeros_like(upper), where=upper > 0)
    u[..., :-1] = ratio ** np.arange(1, k)
    return u


@dataclass(frozen=True)
class BlockBounds:
    """What one field of ControllerParams may hold: the codec's feasible set, in its units."""

    field: str
    low: float
    high: float
    gap: float | None  # ordered along the last axis, at least this far apart; None: a plain box


@dataclass(frozen=True)
class _Block:
    """One field of ControllerParams and its slice of the flat vector."""

    field: str
    shape: tuple[int, ...]
    names: tuple[str, ...]
    decode: Callable[[np.ndarray], np.ndarray]  # (P, size) box -> (P, *shape)
    encode: Callable[[np.ndarray], np.ndarray]  # (P, *shape) -> (P, size) box
    bounds: BlockBounds

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=int))


def _ordered_block(
    field: str, names: list[str], low: float, high: float, gap: float, rows: int = 1
) -> _Block:
    """``rows`` independent runs of ordered points, each of length ``len(names) // rows``."""
    k = len(names) // rows
    shape = (k,) if rows == 1 else (rows, k)

    def dec(u: np.ndarray) -> np.ndarray:
        return decode_ordered(u.reshape(u.shape[0], rows, k), low, high, gap).reshape(-1, *shape)

    def enc(x: np.ndarray) -> np.ndarray:
        return encode_ordered(x.reshape(x.shape[0], rows, k), low, high, gap).reshape(
            x.shape[0], -1
        )

    return _Block(field, shape, tuple(names), dec, enc, BlockBounds(field, low, high, gap))


def _box_block(
    field: str, names: list[str], shape: tuple[int, ...], low: float, high: float
) -> _Block:
    def dec(u: np.ndarray) -> np.ndarray:
        return (low + (high - low) * np.clip(u, 0, 1)).reshape(-1, *shape)

    def enc(x: np.ndarray) -> np.ndarray:
        return (
            np.clip((x.reshape(x.shape[0], -1) - low) / (high - low), 0, 1)
            if high > low
            else np.zeros((x.shape[0], int(np.prod(shape))))
        )

    return _Block(field, shape, tuple(names), dec, enc, BlockBounds(field, low, high, None))


# Label names in linguistic order (Section IV).
ANGLE_LABELS = ("N", "SN", "NNZ", "Z", "NPZ", "SP", "P")
DISTANCE_LABELS = ("Z", "NZ", "N", "M", "NF", "F", "VF")
SPEED_LABELS = ("Z", "S", "NM", "M", "NH", "H", "VH")
OBSTACLE_SPEED_LABELS = ("S", "M")
POSITION_LABELS = ("L", "B", "R")
DEFLECTION_LABELS = ("45", "90", "135", "180", "225", "270", "315", "360")


class ParamCodec:
    """Names, bounds and the encode/decode pair of the flat vector.

    Coordinate names read like ``tflc.distance.pt03`` or ``oaflc.rule.M.L.90.LV`` so that a
    trial in optuna-dashboard says which breakpoint or rule it moves.
    """

    def __init__(self, limits: ControllerLimits | None = None) -> None:
        self.limits = lim = limits or ControllerLimits()
        half = np.pi
        v = lim.max_wheel_speed_mps
        defl = DEFLECTION_LABELS
        blocks = [
            _ordered_block(
                "tflc_angle_pts",
                [f"tflc.angle.pt{i:02d}" for i in range(6)],
                lim.angle_gap_rad / 2,
                half - lim.angle_gap_rad / 2,
                lim.angle_gap_rad,
            ),
            _ordered_block(
                "tflc_distance_pts",
                [f"tflc.distance.pt{i:02d}" for i in range(12)],
                0.0,
                lim.distance_max_m,
                lim.distance_gap_m,
            ),
            _ordered_block(
                "tflc_outer_speed",
                [
                    f"tflc.outer_speed.{a}.{d}"
                    for a in ANGLE_LABELS[3:]
                    for d in DISTANCE_LABELS[1:]
                ],
                0.0,
                v,
                0.0,
                rows=4,
            ),
            _box_block(
                "tflc_turn_ratio",
                [f"tflc.turn_ratio.{a}" for a in ANGLE_LABELS[4:]],
                (3,),
                lim.min_turn_ratio,
                lim.max_turn_ratio,
            ),
            _ordered_block(
                "oaflc_speed_pts",
                ["oaflc.obstacle_speed.pt00", "oaflc.obstacle_speed.pt01"],
                0.0,
                lim.obstacle_speed_max_mps,
                lim.speed_gap_mps,
            ),
            _ordered_block(
                "oaflc_position_pts",
                [f"oaflc.position.pt{i:02d}" for i in range(3)],
                lim.angle_gap_rad / 2,
                half - lim.angle_gap_rad / 2,
                lim.angle_gap_rad,
            ),
            _ordered_block(
                "oaflc_deflection_pts",
                [f"oaflc.deflection.pt{i:02d}" for i in range(8)],
                lim.angle_gap_rad / 2,
                half - lim.angle_gap_rad / 2,
                lim.angle_gap_rad,
            ),
            _box_block(
                "oaflc_side_speed",
                [
                    f"oaflc.rule.{s}.L.{t}.{w}"
                    for s in OBSTACLE_SPEED_LABELS
                    for t in defl
                    for w in ("LV", "RV")
                ],
                (2, 8, 2),
                0.0,
                v,
            ),
            _box_block(
                "oaflc_behind_speed",
                [
                    f"oaflc.rule.{s}.B.{t}.{w}"
                    for s in OBSTACLE_SPEED_LABELS
                    for t in defl[:3]
                    for w in ("LV", "RV")
                ],
                (2, 3, 2),
                0.0,
                v,
            ),
            _box_block(
                "oaflc_behind_axis_speed",
                [
                    f"oaflc.rule.{s}.B.{t}.LV=RV"
                    for s in OBSTACLE_SPEED_LABELS
                    for t in ("180", "360")
                ],
                (2, 2),
                0.0,
                v,
            ),
        ] + [  # the tuned scalars, in their declaration's order
            _box_block(p.name, [f"zone.{p.name}"], (), *getattr(lim.ranges, p.name))
            for p in NAVIGATOR_PARAMS
        ]
        self._blocks = blocks
        self.names: tuple[str, ...] = tuple(n for b in blocks for n in b.names)
        self.dim = len(self.names)

    @property
    def bounds(self) -> tuple[BlockBounds, ...]:
        """The feasible set the codec decodes onto, field by field in the vector's order (as
        Optuna's ``_SearchSpaceTransform.bounds`` beside its transform)."""
        return tuple(b.bounds for b in self._blocks)

    def decode(self, u: np.ndarray) -> ControllerParams:
        """(D,) or (P, D) box vector(s) -> controller (with a P axis for a batch)."""
        u = np.asarray(u, dtype=float)
        single = u.ndim == 1
        u2 = u[None] if single else u
        if u2.shape[-1] != self.dim:
            raise ValueError(
                f"parameter vector must have {self.dim} coordinates, got {u2.shape[-1]}"
            )
        if not np.all(np.isfinite(u2)):
            raise ValueError("parameter vector has NaN or infinite coordinates")
        out, start = {}, 0
        for b in self._blocks:
            out[b.field] = b.decode(u2[:, start : start + b.size])
            start += b.size
        params = ControllerParams(**out)
        return params.row(0) if single else params

    def encode(self, params: ControllerParams) -> np.ndarray:
        """Controller -> (D,) box vector, or (P, D) for a batch."""
        single = params.batch_shape == ()
        p = params.stack(1) if single else params
        parts = [b.encode(np.asarray(getattr(p, b.field), dtype=float)) for b in self._blocks]
        u = np.concatenate([x.reshape(x.shape[0], -1) for x in parts], axis=1)
        return u[0] if single else u
