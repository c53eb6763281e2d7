"""Warm starts for the search, by convex optimisation (cvxpy).

Three ways to turn something a person has into a point of the parameter box:

- :func:`project_params`: the Euclidean projection of a hand-written or imported controller,
  which may break the codec's constraints (unordered or crowded breakpoints, values out of
  range, speeds that fall with distance), onto the feasible set that ``ParamCodec`` decodes to,
  so that ``codec.encode`` of the result is exact;
- :func:`params_from_controller_file`: the free coordinates read back from a controller file's
  fuzzy systems, then projected (how ``controller.start: path.json`` becomes the search's x0);
- :func:`fit_consequents`: rule consequents fitted by constrained least squares to imitate a
  demonstration (recorded inputs and wheel speeds), the membership functions held fixed.

Shape letters: E TFLC demonstration points, F OAFLC demonstration points, N rules, K stored
consequents of one fit, M labels of a variable.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import fields, replace

import cvxpy as cp
import numpy as np

from fuzzynav.controller_file import ControllerFile
from fuzzynav.controllers.oaflc import build_oaflc, oaflc_rule_table
from fuzzynav.controllers.tflc import build_tflc, tflc_rule_table
from fuzzynav.fis import FuzzySystem, firing_strengths
from fuzzynav.params import (
    ANGLE_LABELS,
    DEFLECTION_LABELS,
    DISTANCE_LABELS,
    OBSTACLE_SPEED_LABELS,
    POSITION_LABELS,
    BlockBounds,
    ControllerLimits,
    ControllerParams,
    ParamCodec,
)

__all__ = ["fit_consequents", "params_from_controller_file", "project_params"]

# Clarabel (bundled with cvxpy), run to tight tolerances: the answers are compared at 1e-6.
_SOLVER = cp.CLARABEL
_SOLVER_OPTIONS = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11}
_ACTIVE_TOL = 1e-5  # a constraint this close to holding with equality is taken as active
_DUAL_TOL = 1e-10  # a multiplier below minus this releases its constraint
_PRIMAL_TOL = 1e-12  # slack allowed to a polished point's constraints
_FEASIBLE_TOL = 1e-12  # slack, relative to a block's range, of "already feasible"
_UNFIRED_TOL = 1e-12  # a consequent fired below this share of the strongest is unfired

_OAFLC_FIELDS = ("oaflc_side_speed", "oaflc_behind_speed", "oaflc_behind_axis_speed")


# -- the feasible set --------------------------------------------------------------------------


def _feasible_set(limits: ControllerLimits) -> tuple[BlockBounds, ...]:
    """What ``ParamCodec(limits)`` decodes to, field by field: the codec's own bounds."""
    return ParamCodec(limits).bounds


def _scalar_fields() -> tuple[str, ...]:
    """The zone and navigation scalars of ControllerParams (no P axis: shape ())."""
    shapes = _field_shapes(ControllerLimits())
    return tuple(name for name, shape in shapes.items() if shape == ())


def _field_shapes(limits: ControllerLimits) -> dict[str, tuple[int, ...]]:
    codec = ParamCodec(limits)
    centre = codec.decode(np.full(codec.dim, 0.5))
    return {f.name: np.shape(getattr(centre, f.name)) for f in fields(centre)}


# -- 1. projection -----------------------------------------------------------------------------


def project_params(raw: ControllerParams, limits: ControllerLimits) -> ControllerParams:
    """The nearest controller the codec can encode, field by field.

    Each field is projected onto its own feasible set in the Euclidean norm of its physical
    units, scaled by the field's range (so the solver sees numbers of order one; within a field
    the scaling does not move the answer, and the fields do not interact):

    - breakpoints and the outer speeds: ``low <= x_1``, ``x_(k+1) - x_k >= gap``,
      ``x_K <= high`` for each row, a QP solved with cvxpy (Clarabel); a row that breaks
      the order pools, e.g. two swapped points land at their midpoint +- gap/2 and a falling
      run of speeds at its mean;
    - bounded scalars and rule tables without an order: a box, whose QP separates into clips.

    A field that is already feasible is returned as it is (its own projection), so a feasible
    controller comes back unchanged. The result satisfies the constraints exactly (the solver's
    round-off is removed), so ``ParamCodec(limits).encode`` accepts it. A batch (leading P axis)
    is projected row by row.

    Raises:
        ValueError: a field has the wrong shape or a value that is not finite.
    """
    if raw.batch_shape != ():
        rows = [project_params(raw.row(i), limits) for i in range(raw.batch_shape[0])]
        return replace(
            raw,
            **{f.name: np.stack([getattr(r, f.name) for r in rows]) for f in fields(raw)},
        )
    shapes = _field_shapes(limits)
    bounds = _feasible_set(limits)
    uncovered = sorted(set(shapes) - {b.field for b in bounds})
    if uncovered:  # a field the codec gained: its feasible set belongs in _feasible_set
        raise NotImplementedError(f"no feasible set for {', '.join(uncovered)}")
    out = {}
    for b in bounds:
        x = np.asarray(getattr(raw, b.field), dtype=float)
        if x.shape != shapes[b.field]:
            raise ValueError(f"{b.field} must have shape {shapes[b.field]}, got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{b.field} has NaN or infinite values")
        out[b.field] = x if _is_feasible(x, b) else _project_field(x, b)
    return ControllerParams(**out)


def _is_feasible(x: np.ndarray, b: BlockBounds) -> bool:
    tol = _FEASIBLE_TOL * max(1.0, b.high - b.low)
    ok = bool(np.all(x >= b.low - tol) and np.all(x <= b.high + tol))
    if b.gap is not None and x.shape[-1] > 1:
        ok = ok and bool(np.all(np.diff(x, axis=-1) >= b.gap - tol))
    return ok


def _project_field(x: np.ndarray, b: BlockBounds) -> np.ndarray:
    """The projection of one field's values (any shape; ordered fields along the last axis)."""
    if b.gap is None or x.shape[-1] < 2:
        return np.clip(x, b.low, b.high)
    k = x.shape[-1]
    rows = x.reshape(-1, k)  # (R, K)
    n = rows.size
    scale = b.high - b.low  # unknowns t = (x - low) / scale, in [0, 1]
    target = ((rows - b.low) / scale).ravel()  # (R K,)
    eye = np.eye(n)
    steps = eye[1:] - eye[:-1]  # (n - 1, n): t_(i+1) - t_i, also across rows: drop those
    steps = steps[(np.arange(n - 1) % k) != k - 1]
    t = _solve_qp(
        p=eye,
        q=-target,
        g=np.vstack([-eye, eye, -steps]),  # t >= 0, t <= 1, t_(i+1) - t_i >= gap / scale
        h=np.concatenate([np.zeros(n), np.ones(n), np.full(len(steps), -b.gap / scale)]),
        what=b.field,
    )
    return _repair_ordered(b.low + scale * t.reshape(rows.shape), b.low, b.high, b.gap).reshape(
        x.shape
    )


def _repair_ordered(x: np.ndarray, low: float, high: float, gap: float) -> np.ndarray:
    """Remove the solver's round-off: exactly ordered, ``gap`` apart and inside the range."""
    steps = gap * np.arange(x.shape[-1])
    y = np.maximum.accumulate(x - steps, axis=-1)  # gap apart <=> x - steps non-decreasing
    return np.clip(y, low, high - steps[-1]) + steps


def _solve_qp(
    p: np.ndarray,
    q: np.ndarray,
    g: np.ndarray,
    h: np.ndarray,
    what: str,
    a: np.ndarray | None = None,
    b: np.ndarray | None = None,
) -> np.ndarray:
    """argmin 0.5 z'Pz + q'z subject to G z <= h and A z = b (P positive definite).

    Solved with Clarabel through cvxpy, then polished on its active set (:func:`_polish`).
    """
    n = q.size
    a = np.zeros((0, n)) if a is None else a
    b = np.zeros(0) if b is None else b
    z = cp.Variable(n)
    constraints = [g @ z <= h]
    if a.shape[0]:
        constraints.append(a @ z == b)
    problem = cp.Problem(cp.Minimize(0.5 * cp.quad_form(z, cp.psd_wrap(p)) + q @ z), constraints)
    problem.solve(solver=_SOLVER, **_SOLVER_OPTIONS)
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or z.value is None:
        raise RuntimeError(f"{what}: the solver returned {problem.status}")
    return _polish(np.asarray(z.value, dtype=float), p, q, g, h, a, b)


def _polish(
    z: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    g: np.ndarray,
    h: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
) -> np.ndarray:
    """The exact minimiser on the active set of an interior-point answer ``z``, if it checks out.

    An interior-point method approaches a degenerate constraint (a value already on its bound, a
    tie with zero multiplier) only at about the square root of its tolerance, ~1e-6 here. The
    constraints that hold to within ``_ACTIVE_TOL`` are taken as equalities and the KKT system
    is solved exactly; one with a negative multiplier is released and the system solved again.
    The polished point is kept only if it is feasible and no worse than ``z``.
    """

    def cost(x: np.ndarray) -> float:
        return float(0.5 * x @ p @ x + q @ x)

    n, n_eq = q.size, a.shape[0]
    active = g @ z >= h - _ACTIVE_TOL
    for _ in range(len(h) + 1):
        c = np.vstack([a, g[active]])
        m = c.shape[0]
        kkt = np.block([[p, c.T], [c, np.zeros((m, m))]])
        rhs = np.concatenate([-q, b, h[active]])
        sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
        polished, multipliers = sol[:n], sol[n + n_eq :]
        if multipliers.size == 0 or multipliers.min() >= -_DUAL_TOL:
            break
        active[np.flatnonzero(active)[np.argmin(multipliers)]] = False
    feasible = bool(
        np.all(g @ polished <= h + _PRIMAL_TOL) and np.all(np.abs(a @ polished - b) <= _PRIMAL_TOL)
    )
    if feasible and cost(polished) <= cost(z) + 1e-9 * (1.0 + abs(cost(z))):
        return polished
    return z


# -- 2. reading a controller file --------------------------------------------------------------


def params_from_controller_file(ctrl: ControllerFile, limits: ControllerLimits) -> ControllerParams:
    """The free coordinates of a controller file's fuzzy systems, projected onto the feasible set.

    - Breakpoints: each transition between neighbouring labels is read from the falling edge
      of one label and the rising edge of the next (their mean, if a hand-written file does not
      make them meet: the nearest strong partition); circular variables are read modulo the
      period. Symmetric variables keep the mean of each point and the negative of its mirror.
    - TFLC: the outer (faster) wheel of each angle label is read from both sides of the table
      (the mean of a rule and its mirror, wheels swapped); the turn ratio of each angle label
      is the least-squares fit of ``inner = ratio * outer`` over its distance labels (exact for
      a table of the ratio form). The Z distance column is not read: the codec stops there.
    - OAFLC: the stored side, behind and axis speeds are the least-squares fit of the table,
      i.e. the mean of the rules that share each value under the mirror symmetry.
    - the zone scalars (gamma, the horizon, ...) come from the file's ``navigation``, by name.

    Labels are matched by name, so a file that lists them in another order reads the same.

    Raises:
        ValueError: a variable lacks one of the codec's labels, or ``navigation`` a scalar.
    """
    tflc = _in_label_order(ctrl.tflc, (ANGLE_LABELS, DISTANCE_LABELS))
    oaflc = _in_label_order(ctrl.oaflc, (OBSTACLE_SPEED_LABELS, POSITION_LABELS, DEFLECTION_LABELS))
    angle_mfs, distance_mfs = (np.asarray(v.mfs, dtype=float) for v in tflc.inputs)
    speed_mfs, position_mfs, deflection_mfs = (np.asarray(v.mfs, dtype=float) for v in oaflc.inputs)
    outer, ratio = _read_tflc_table(np.asarray(tflc.consequents, dtype=float), limits)
    stored = _read_oaflc_table(np.asarray(oaflc.consequents, dtype=float))
    raw = ControllerParams(
        tflc_angle_pts=_upper_half(_linear_transitions(angle_mfs)),
        tflc_distance_pts=_linear_transitions(distance_mfs),
        tflc_outer_speed=outer,
        tflc_turn_ratio=ratio,
        oaflc_speed_pts=_linear_transitions(speed_mfs),
        # The labels rising first, as build_oaflc generates them: R for P_o, 225 for theta_o.
        oaflc_position_pts=_upper_half(_circular_transitions(position_mfs, 2, 2 * np.pi)),
        oaflc_deflection_pts=_upper_half(_circular_transitions(deflection_mfs, 4, 2 * np.pi)),
        **stored,
        **_navigation_scalars(ctrl),
    )
    return project_params(raw, limits)


def _navigation_scalars(ctrl: ControllerFile) -> dict[str, np.ndarray]:
    out = {}
    for name in _scalar_fields():
        if not hasattr(ctrl.navigation, name):
            raise ValueError(f"navigation.{name} is missing from the controller file")
        out[name] = np.asarray(float(getattr(ctrl.navigation, name)))
    return out


def _in_label_order(system: FuzzySystem, order: Sequence[Sequence[str]]) -> FuzzySystem:
    """The system with each input's labels (and the rule table's axes) in the codec's order."""
    table = np.asarray(system.consequents, dtype=float)
    inputs = []
    for k, (var, labels) in enumerate(zip(system.inputs, order, strict=True)):
        missing = sorted(set(labels) - set(var.labels))
        if missing or len(var.labels) != len(labels):
            raise ValueError(
                f"{system.name}.inputs.{var.name}: labels must be {list(labels)}, "
                f"got {list(var.labels)}"
            )
        perm = [var.labels.index(name) for name in labels]
        table = np.take(table, perm, axis=1 + k)
        inputs.append(replace(var, labels=tuple(labels), mfs=np.asarray(var.mfs)[perm]))
    return replace(system, inputs=tuple(inputs), consequents=table)


def _linear_transitions(mfs: np.ndarray) -> np.ndarray:
    """(M, 4) labels in order -> (2(M-1),) points: transition j is label j falling, j+1 rising."""
    falling = mfs[:-1, 2:4]  # (M-1, 2): c, d of labels 0 .. M-2
    rising = mfs[1:, 0:2]  # (M-1, 2): a, b of labels 1 .. M-1
    return _finite_mean(falling, rising).ravel()


def _circular_transitions(mfs: np.ndarray, first_label: int, period: float) -> np.ndarray:
    """(M, 4) labels in linguistic order -> (2M,) points of a circular partition in [-pi, pi).

    The inverse of ``circular_partition``: the label rising in transition j is label
    ``(first_label + j) % M``, and it falls in transition j + 1.
    """
    m = mfs.shape[0]
    generated = mfs[(first_label + np.arange(m)) % m]  # (M, 4) in the order they rise
    rising = generated[:, 0:2]  # (M, 2)
    falling = np.roll(generated[:, 2:4], 1, axis=0)  # (M, 2): label j-1 falls in transition j
    falling = rising + _wrap(falling - rising, period)  # the same transition, not a period off
    return _wrap(_finite_mean(falling, rising), period).ravel()


def _wrap(x: np.ndarray, period: float) -> np.ndarray:
    """Into [-period/2, period/2)."""
    return np.mod(x + period / 2, period) - period / 2


def _finite_mean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Elementwise mean of the finite ones of ``a`` and ``b`` (shoulders carry infinities)."""
    fa, fb = np.isfinite(a), np.isfinite(b)
    total = np.where(fa, a, 0.0) + np.where(fb, b, 0.0)
    count = fa.astype(float) + fb
    if np.any(count == 0):
        raise ValueError("a transition between labels has no finite breakpoint")
    return total / count


def _upper_half(points: np.ndarray) -> np.ndarray:
    """(2K,) points symmetric about 0 -> (K,) upper half, each averaged with its mirror."""
    k = points.shape[-1] // 2
    return 0.5 * (points[k:] - points[:k][::-1])


def _read_tflc_table(table: np.ndarray, limits: ControllerLimits) -> tuple[np.ndarray, np.ndarray]:
    """(2, 7, 7) TFLC table -> (4, 6) outer speeds and (3,) turn ratios (before projection)."""
    right = table[:, 3:, 1:]  # (2, 4, 6): angle Z, NPZ, SP, P (target on the left)
    left = table[::-1, 3::-1, 1:]  # the mirror rows Z, NNZ, SN, N, wheels swapped
    both = np.stack([right, left])  # (2 sides, 2 wheels, 4, 6)
    inner, outer = both[:, 0], both[:, 1]  # (2, 4, 6) each
    outer_speed = outer.mean(axis=0)
    outer_speed[0] = both[:, :, 0].mean(axis=(0, 1))  # Z: no inner wheel, both wheels alike
    # Least squares of inner = ratio * outer over both sides and the distance labels.
    num = np.einsum("sad,sad->a", inner[:, 1:], outer[:, 1:])  # (3,)
    den = np.einsum("sad,sad->a", outer[:, 1:], outer[:, 1:])
    middle = 0.5 * (limits.min_turn_ratio + limits.max_turn_ratio)  # any ratio fits a 0 row
    ratio = np.where(den > 0, num / np.where(den > 0, den, 1.0), middle)
    return outer_speed, ratio


def _read_oaflc_table(table: np.ndarray) -> dict[str, np.ndarray]:
    """(2, 2, 3, 8) OAFLC table -> the stored speeds, by least squares through the mirror map."""
    template = _zero_params()
    offset, a = _affine_map(oaflc_rule_table, template, _OAFLC_FIELDS)
    stored = np.linalg.lstsq(a, table.ravel() - offset, rcond=None)[0]
    return _split(stored, template, _OAFLC_FIELDS)


def _zero_params() -> ControllerParams:
    """A ControllerParams of the codec's shapes, all zero (a template for the linear maps)."""
    shapes = _field_shapes(ControllerLimits())
    return ControllerParams(**{name: np.zeros(shape) for name, shape in shapes.items()})


# -- 3. fitting consequents to a demonstration -------------------------------------------------


def fit_consequents(
    params: ControllerParams,
    limits: ControllerLimits,
    tflc_inputs: np.ndarray | None = None,
    tflc_wheels: np.ndarray | None = None,
    oaflc_inputs: np.ndarray | None = None,
    oaflc_wheels: np.ndarray | None = None,
    *,
    ratio_rounds: int = 0,
    ridge: float = 1e-8,
) -> ControllerParams:
    """Rule consequents that imitate a demonstration, the membership functions held fixed.

    With the memberships fixed, the weighted-average output at an input is the normalised
    firing strengths times the rule table, and the table is linear in the stored consequents,
    so imitation is a constrained least-squares problem (solved with cvxpy):

    - TFLC, from ``tflc_inputs`` (E, 2) error angle [rad] and distance [m] and ``tflc_wheels``
      (E, 2) LV, RV [m/s]: the outer speeds with the turn ratios held, bounded by
      ``[0, max_wheel_speed_mps]`` and non-decreasing along the distance labels. With
      ``ratio_rounds = n > 0`` the fit then alternates n times between the turn ratios
      (bounded by the limits, the speeds held) and the speeds; each step can only lower the
      squared error.
    - OAFLC, from ``oaflc_inputs`` (F, 3) V_o [m/s], P_o, theta_o [rad] and ``oaflc_wheels``
      (F, 2) [m/s]: the stored side, behind and axis speeds, bounded by ``[0, max]``; each
      stored value drives every rule the mirror symmetry maps it to.

    Rules that no demonstration point fires are not determined by the data: a small ridge
    ``ridge * ||z - z_current||^2`` (relative to the mean firing energy) pulls every consequent
    toward its current value, so an unfired one keeps its value (taken exactly; it moves only if
    the ordering constraint with a fitted neighbour forces it) and a weakly fired one stays
    well-posed. A system without a demonstration keeps its consequents, and a point where no
    rule fires (the fallback output) is ignored. ``params`` is projected first, and the result
    is feasible, so ``ParamCodec(limits).encode`` accepts it.

    Raises:
        ValueError: a demonstration has the wrong shape, non-finite values, or lacks its
            inputs or wheels; ``params`` carries a batch axis.
    """
    if params.batch_shape != ():
        raise ValueError("fit_consequents takes one controller, not a batch")
    params = project_params(params, limits)
    v = limits.max_wheel_speed_mps
    if tflc_inputs is not None or tflc_wheels is not None:
        x, y = _demonstration("tflc", tflc_inputs, tflc_wheels, 2)
        wn, fired = _normalised_strengths(build_tflc(params, limits), x)
        y = y[fired]
        order = np.arange(24).reshape(4, 6)  # outer speeds: rows of distance labels
        params = _fit_fields(
            params, tflc_rule_table, ("tflc_outer_speed",), wn, y, 0.0, v, ridge, order
        )
        for _ in range(ratio_rounds):
            params = _fit_fields(
                params,
                tflc_rule_table,
                ("tflc_turn_ratio",),
                wn,
                y,
                limits.min_turn_ratio,
                limits.max_turn_ratio,
                ridge,
                None,
            )
            params = _fit_fields(
                params, tflc_rule_table, ("tflc_outer_speed",), wn, y, 0.0, v, ridge, order
            )
    if oaflc_inputs is not None or oaflc_wheels is not None:
        x, y = _demonstration("oaflc", oaflc_inputs, oaflc_wheels, 3)
        wn, fired = _normalised_strengths(build_oaflc(params, limits), x)
        params = _fit_fields(
            params, oaflc_rule_table, _OAFLC_FIELDS, wn, y[fired], 0.0, v, ridge, None
        )
    return params


def _demonstration(
    name: str, inputs: np.ndarray | None, wheels: np.ndarray | None, n_inputs: int
) -> tuple[np.ndarray, np.ndarray]:
    if inputs is None or wheels is None:
        raise ValueError(f"{name}: a demonstration needs both its inputs and its wheel speeds")
    x, y = np.asarray(inputs, dtype=float), np.asarray(wheels, dtype=float)
    if x.ndim != 2 or x.shape[1] != n_inputs:
        raise ValueError(f"{name}_inputs must have shape (E, {n_inputs}), got {x.shape}")
    if y.shape != (x.shape[0], 2):
        raise ValueError(f"{name}_wheels must have shape ({x.shape[0]}, 2), got {y.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError(f"{name}: the demonstration has NaN or infinite values")
    return x, y


def _normalised_strengths(system: FuzzySystem, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(E, n_inputs) -> (E', N) firing strengths over their sum, and the (E,) mask of E'."""
    memberships = [var.membership(x[:, k]) for k, var in enumerate(system.inputs)]
    w = firing_strengths(memberships, system.and_operator)  # (E, N)
    total = w.sum(axis=1)
    fired = total > system.eps
    return w[fired] / total[fired, None], fired


def _affine_map(
    table_fn: Callable[[ControllerParams], np.ndarray],
    params: ControllerParams,
    names: Sequence[str],
) -> tuple[np.ndarray, np.ndarray]:
    """The rule table as ``offset + A @ z`` in the fields ``names`` (flattened, concatenated).

    Built by evaluating ``table_fn`` at zero and at each unit vector, so any mirror structure of
    the table is carried over exactly. Returns the (T,) offset and the (T, K) matrix.
    """
    base = replace(params, **{n: np.zeros(np.shape(getattr(params, n))) for n in names})
    offset = np.asarray(table_fn(base), dtype=float).ravel()
    columns = []
    for n in names:
        shape = np.shape(getattr(params, n))
        for j in range(int(np.prod(shape, dtype=int))):
            unit = np.zeros(shape)
            unit.flat[j] = 1.0
            columns.append(np.asarray(table_fn(replace(base, **{n: unit}))).ravel() - offset)
    return offset, np.stack(columns, axis=1)


def _split(z: np.ndarray, params: ControllerParams, names: Sequence[str]) -> dict[str, np.ndarray]:
    """The flat vector ``z`` of :func:`_affine_map` back into named fields of ``params``' shapes."""
    out, start = {}, 0
    for n in names:
        shape = np.shape(getattr(params, n))
        size = int(np.prod(shape, dtype=int))
        out[n] = z[start : start + size].reshape(shape)
        start += size
    return out


def _fit_fields(
    params: ControllerParams,
    table_fn: Callable[[ControllerParams], np.ndarray],
    names: Sequence[str],
    wn: np.ndarray,
    wheels: np.ndarray,
    low: float,
    high: float,
    ridge: float,
    order: np.ndarray | None,
) -> ControllerParams:
    """Fit the fields ``names`` (the rest held) to ``wheels`` (E, O) given strengths ``wn``.

    ``order``: rows of indices into the flat fields along which values must not decrease.
    """
    if wn.shape[0] == 0:
        return params
    current = np.concatenate([np.ravel(getattr(params, n)) for n in names])  # (K,)
    offset, a = _affine_map(table_fn, params, names)  # (O * N,), (O * N, K)
    n_out = wheels.shape[1]
    a = a.reshape(n_out, -1, a.shape[1])  # (O, N, K)
    offset = offset.reshape(n_out, -1)  # (O, N)
    design = np.concatenate([wn @ a[o] for o in range(n_out)])  # (O E, K)
    target = np.concatenate([wheels[:, o] - wn @ offset[o] for o in range(n_out)])  # (O E,)
    z = _bounded_least_squares(design, target, current, low, high, ridge, order)
    return replace(params, **_split(z, params, names))


def _bounded_least_squares(
    design: np.ndarray,
    target: np.ndarray,
    current: np.ndarray,
    low: float,
    high: float,
    ridge: float,
    order: np.ndarray | None,
) -> np.ndarray:
    """argmin ||design z - target||^2 + ridge' ||z - current||^2, low <= z <= high, ordered rows.

    Columns with no energy (consequents no point fires) are held at ``current`` exactly: the
    ridge alone would decide them, and an interior-point solver does not resolve a direction of
    curvature ``ridge`` to the accuracy the others get. The data enter through their K x K Gram
    matrix, so the QP's size does not grow with the length of the demonstration.
    """
    energy = np.einsum("ek,ek->k", design, design)  # (K,)
    if energy.max() <= 0:
        return current.copy()
    free = energy > _UNFIRED_TOL * energy.max()
    scale = energy[free].mean()
    k = current.size
    eye = np.eye(k)
    # ||design z - target||^2 / scale + ridge ||z - current||^2 as 0.5 z'Pz + q'z + const.
    p = 2.0 * (design.T @ design / scale + ridge * eye)
    q = -2.0 * (design.T @ target / scale + ridge * current)
    rows = [-eye, eye]  # z >= low, z <= high
    bounds = [np.full(k, -low), np.full(k, high)]
    if order is not None:  # z[order[:, j]] <= z[order[:, j + 1]]
        lower, upper = order[:, :-1].ravel(), order[:, 1:].ravel()
        rows.append(eye[lower] - eye[upper])
        bounds.append(np.zeros(len(lower)))
    held = np.flatnonzero(~free)
    z = _solve_qp(
        p,
        q,
        np.vstack(rows),
        np.concatenate(bounds),
        "consequent fit",
        a=eye[held],
        b=current[held],
    )
    out = z.copy()
    out[~free] = current[~free]
    if order is not None:  # remove the solver's round-off from the ordering
        out[order] = np.maximum.accumulate(out[order], axis=-1)
    return np.clip(out, low, high)
