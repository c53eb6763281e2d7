"""Rule-table invariants of the TFLC and the OAFLC, over the whole parameter box (issue 2, §5).

Every property is checked for random parameter vectors ``u`` in ``[0, 1]^D``, the box corners
``u = 0`` and ``u = 1`` and the paper baseline, on random inputs: the codec promises that every
vector in the box decodes to a controller with these properties, so none may fail anywhere.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fuzzynav.controllers import build_oaflc, build_tflc, paper_baseline
from fuzzynav.fis import FuzzySystem, evaluate, firing_strengths
from fuzzynav.params import (
    ANGLE_LABELS,
    DEFLECTION_LABELS,
    DISTANCE_LABELS,
    OBSTACLE_SPEED_LABELS,
    POSITION_LABELS,
    ControllerLimits,
    ParamCodec,
)

CODEC = ParamCodec()
LIMITS: ControllerLimits = CODEC.limits
V_MAX = LIMITS.max_wheel_speed_mps  # [m/s]
D_MAX = LIMITS.distance_max_m  # [m]
VO_MAX = LIMITS.obstacle_speed_max_mps  # [m/s]
TAU = 2.0 * np.pi
TOL = 1e-12

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# Parameter vectors: the corners, the paper baseline, and random points of the box.
BASELINE_U = CODEC.encode(paper_baseline())
param_vectors = st.one_of(
    st.sampled_from(["zeros", "ones", "baseline"]).map(
        lambda k: {
            "zeros": np.zeros(CODEC.dim),
            "ones": np.ones(CODEC.dim),
            "baseline": BASELINE_U,
        }[k]
    ),
    hnp.arrays(np.float64, CODEC.dim, elements=st.floats(0.0, 1.0)),
)


def _inputs(low: float, high: float, n: int = 24) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(np.float64, n, elements=st.floats(low, high))


angles = _inputs(-np.pi, np.pi)  # [rad]
distances = _inputs(0.0, D_MAX)  # [m]
obstacle_speeds = _inputs(0.0, VO_MAX)  # [m/s]


def _tflc(u: np.ndarray) -> FuzzySystem:
    return build_tflc(CODEC.decode(u), LIMITS)


def _oaflc(u: np.ndarray) -> FuzzySystem:
    return build_oaflc(CODEC.decode(u), LIMITS)


def _both(u: np.ndarray) -> tuple[FuzzySystem, FuzzySystem]:
    p = CODEC.decode(u)
    return build_tflc(p, LIMITS), build_oaflc(p, LIMITS)


def _swap(wheels: np.ndarray) -> np.ndarray:
    return wheels[:, ::-1]


def _finite_points(system: FuzzySystem) -> list[np.ndarray]:
    """Every finite breakpoint of every input variable, nudged either side: the critical inputs."""
    out = []
    for v in system.inputs:
        pts = np.asarray(v.mfs).ravel()
        pts = pts[np.isfinite(pts)]
        out.append(np.concatenate([pts, pts - 1e-9, pts + 1e-9]))
    return out


def _grid_inputs(system: FuzzySystem, u_rng: np.random.Generator, n: int = 4000) -> np.ndarray:
    """(n + k, n_inputs): random inputs plus each variable's breakpoints, across its universe."""
    crit = _finite_points(system)
    k = max(len(c) for c in crit)
    cols = []
    for v, c in zip(system.inputs, crit, strict=True):
        low, high = v.universe
        rand = u_rng.uniform(low, high, n)
        cols.append(np.concatenate([rand, np.resize(c, k), [low, high]]))
    return np.stack(cols, axis=1)


# -- coverage ------------------------------------------------------------------------------------


@SETTINGS
@given(u=param_vectors, seed=st.integers(0, 2**32 - 1))
def test_coverage_some_rule_fires_everywhere_in_both_universes(u: np.ndarray, seed: int) -> None:
    """Every input of every universe fires some rule with strength >= eps, in both systems.

    The partitions are strong (memberships sum to 1), so each variable has a label of degree
    >= 1/2 and under the product AND some rule fires with at least (1/2)^n_inputs.
    """
    rng = np.random.default_rng(seed)
    for system in _both(u):
        x = _grid_inputs(system, rng)
        mus = [v.membership(x[:, k]) for k, v in enumerate(system.inputs)]
        for v, mu in zip(system.inputs, mus, strict=True):
            np.testing.assert_allclose(mu.sum(axis=1), 1.0, atol=1e-9, err_msg=v.name)
            assert (mu.max(axis=1) >= 0.5 - TOL).all(), v.name
        eps = 0.5 ** len(system.inputs)
        assert (firing_strengths(mus, "product").max(axis=1) >= eps - TOL).all(), system.name
        assert (firing_strengths(mus, "min").max(axis=1) >= 0.5 - TOL).all(), system.name


def _circular_vars(system: FuzzySystem) -> list[int]:
    return [k for k, v in enumerate(system.inputs) if v.circular]


@SETTINGS
@given(u=param_vectors, po=angles, th=angles, vo=obstacle_speeds)
def test_coverage_theta_o_and_p_o_agree_one_turn_apart(
    u: np.ndarray, po: np.ndarray, th: np.ndarray, vo: np.ndarray
) -> None:
    """theta_o and P_o are circular: memberships and outputs at x and x +- 2 pi agree."""
    system = _oaflc(u)
    assert [system.inputs[k].name for k in _circular_vars(system)] == [
        "relative_position",
        "deflection",
    ]
    x = np.stack([vo, po, th], axis=1)
    out = evaluate(system, x)
    for k in _circular_vars(system):
        v = system.inputs[k]
        for turn in (-TAU, TAU, 2 * TAU):
            shifted = x.copy()
            shifted[:, k] += turn
            np.testing.assert_allclose(
                v.membership(shifted[:, k]), v.membership(x[:, k]), atol=1e-9, err_msg=v.name
            )
            np.testing.assert_allclose(evaluate(system, shifted), out, atol=1e-9, err_msg=v.name)


@SETTINGS
@given(u=param_vectors, vo=obstacle_speeds, other=angles, h=st.floats(0.0, 1e-3))
def test_coverage_theta_o_and_p_o_continuous_across_the_wrap(
    u: np.ndarray, vo: np.ndarray, other: np.ndarray, h: float
) -> None:
    """Approaching +-180 degrees from either side gives the same memberships and outputs.

    The bound is the steepest slope, 1 / angle_gap, times the distance 2h between the inputs
    (and at 0 degrees, the paper's 0/360 wrap, the same bound holds: it is an inner point).
    """
    system = _oaflc(u)
    slope = 1.0 / LIMITS.angle_gap_rad  # steepest membership slope [1/rad]
    for k in _circular_vars(system):
        v = system.inputs[k]
        for centre in (np.pi, 0.0):
            below = np.full(vo.size, centre - h)
            above = np.full(vo.size, centre + h)
            if centre == np.pi:
                above = above - TAU  # just past -180 degrees, the same side of the circle
            bound = 2 * h * slope + 1e-9
            assert np.abs(v.membership(below) - v.membership(above)).max() <= bound, v.name
            xb = np.stack([vo, other, other], axis=1)
            xa = xb.copy()
            xb[:, k], xa[:, k] = below, above
            # Weighted average of consequents in [0, V_MAX]: moves by at most V_MAX per unit of
            # total membership moved (three inputs, each at most bound).
            out_bound = 2 * 3 * bound * V_MAX + 1e-9
            assert np.abs(evaluate(system, xb) - evaluate(system, xa)).max() <= out_bound


# -- ordering ------------------------------------------------------------------------------------


def _min_gap(system_name: str, var_name: str) -> float:
    return {
        "error_angle": LIMITS.angle_gap_rad,
        "distance": LIMITS.distance_gap_m,
        "obstacle_speed": LIMITS.speed_gap_mps,
        "relative_position": LIMITS.angle_gap_rad,
        "deflection": LIMITS.angle_gap_rad,
    }[var_name]


@SETTINGS
@given(u=param_vectors)
def test_ordering_breakpoints_ordered_with_min_gap_labels_in_linguistic_order(
    u: np.ndarray,
) -> None:
    """Within each variable: a <= b <= c <= d; the transition points sorted and at least the
    minimum gap apart; labels named and in linguistic order (circular variables: after
    unwrapping from the first label)."""
    tflc, oaflc = _both(u)
    expected = {
        "error_angle": ANGLE_LABELS,
        "distance": DISTANCE_LABELS,
        "obstacle_speed": OBSTACLE_SPEED_LABELS,
        "relative_position": POSITION_LABELS,
        "deflection": DEFLECTION_LABELS,
    }
    for system in (tflc, oaflc):
        for v in system.inputs:
            assert v.labels == expected[v.name]
            mfs = np.asarray(v.mfs)
            low, high = v.universe
            with np.errstate(invalid="ignore"):
                assert not (np.diff(mfs, axis=1) < 0).any(), v.name
            # A strong partition: label i falls exactly where label i+1 rises.
            if v.circular:
                assert high - low == pytest.approx(TAU)
                # Unwrap from label 0's first breakpoint: the labels' rising edges must come
                # in linguistic order within one turn.
                start = mfs[0, 0]
                rise = np.mod(mfs[:, :2] - start, TAU)  # (M, 2) rising edge, unwrapped
                fall = np.mod(mfs[:, 2:] - start, TAU)  # (M, 2) falling edge, unwrapped
                assert (np.diff(rise[:, 0]) > 0).all(), f"{v.name}: labels out of order"
                assert (mfs[:, 3] - mfs[:, 0] < TAU).all(), v.name
                # Label i falls where label i+1 rises; the last falls where label 0 rises.
                np.testing.assert_allclose(
                    np.mod(fall - np.roll(rise, -1, axis=0) + 1.0, TAU) - 1.0, 0.0, atol=1e-9
                )
                points = np.append(rise.ravel(), TAU)
            else:
                np.testing.assert_array_equal(mfs[:-1, 2:], mfs[1:, :2], err_msg=v.name)
                assert np.isneginf(mfs[0, :2]).all() and np.isposinf(mfs[-1, 2:]).all(), v.name
                points = mfs[1:, :2].ravel()
                assert low <= points.min() and points.max() <= high, v.name
                b = np.clip(mfs[:, 1], low, high)
                c = np.clip(mfs[:, 2], low, high)
                assert (np.diff(0.5 * (b + c)) > 0).all(), f"{v.name}: labels out of order"
            assert (np.diff(points) >= _min_gap(system.name, v.name) - 1e-9).all(), v.name


# -- mirror symmetry -----------------------------------------------------------------------------


@SETTINGS
@given(u=param_vectors, e=angles, d=_inputs(-1.0, D_MAX + 2.0))
def test_mirror_symmetry_tflc_negated_angle_swaps_wheels(
    u: np.ndarray, e: np.ndarray, d: np.ndarray
) -> None:
    """TFLC(-e, d) is TFLC(e, d) with the wheels swapped."""
    tflc = _tflc(u)
    right = evaluate(tflc, np.stack([e, d], axis=1))
    left = evaluate(tflc, np.stack([-e, d], axis=1))
    np.testing.assert_allclose(left, _swap(right), atol=TOL)


@SETTINGS
@given(u=param_vectors, vo=obstacle_speeds, po=angles, th=angles)
def test_mirror_symmetry_oaflc_mirrored_obstacle_swaps_wheels(
    u: np.ndarray, vo: np.ndarray, po: np.ndarray, th: np.ndarray
) -> None:
    """An obstacle mirrored left/right (P_o -> -P_o, theta_o -> -theta_o) swaps the wheels."""
    oaflc = _oaflc(u)
    out = evaluate(oaflc, np.stack([vo, po, th], axis=1))
    mirrored = evaluate(oaflc, np.stack([vo, -po, -th], axis=1))
    np.testing.assert_allclose(mirrored, _swap(out), atol=TOL)


# -- steering, stopping, monotone in distance ----------------------------------------------------


def _z_support_end(tflc: FuzzySystem) -> float:
    """Where the Z label of the error angle reaches 0 on the positive side [rad]."""
    angle = tflc.inputs[0]
    return float(np.asarray(angle.mfs)[angle.labels.index("Z"), 3])


@SETTINGS
@given(u=param_vectors, e=_inputs(0.0, np.pi), d=distances)
def test_steering_target_on_the_left_slows_the_left_wheel(
    u: np.ndarray, e: np.ndarray, d: np.ndarray
) -> None:
    """e > 0 (target on the left): LV <= RV; once e is past the Z label's support,
    RV - LV >= (1 - max_turn_ratio) RV, the left wheel strictly slower whenever RV > 0."""
    tflc = _tflc(u)
    z_end = _z_support_end(tflc)
    e = np.concatenate([e, [z_end, z_end + 1e-9, np.pi]])
    d = np.resize(d, e.size)
    lv, rv = evaluate(tflc, np.stack([e, d], axis=1)).T
    assert (lv <= rv + TOL).all()
    off_z = e >= z_end
    margin = (1.0 - LIMITS.max_turn_ratio) * rv[off_z]
    assert (rv[off_z] - lv[off_z] >= margin - TOL).all()
    moving = off_z & (rv > 0)
    assert (lv[moving] < rv[moving]).all()


@SETTINGS
@given(u=param_vectors, e=angles)
def test_stops_at_zero_distance_for_every_error_angle(u: np.ndarray, e: np.ndarray) -> None:
    """At d = 0 (and below, clipped) both wheels are exactly 0, whatever the error angle."""
    tflc = _tflc(u)
    for d0 in (0.0, -1.0):
        out = evaluate(tflc, np.stack([e, np.full(e.size, d0)], axis=1))
        assert (out == 0.0).all()


@SETTINGS
@given(u=param_vectors, e=angles, d=_inputs(-0.5, D_MAX + 1.0), step=_inputs(0.0, 2.0))
def test_never_slower_farther_away_with_the_product_and(
    u: np.ndarray, e: np.ndarray, d: np.ndarray, step: np.ndarray
) -> None:
    """d1 < d2 gives a forward speed (LV + RV) / 2 at d2 >= at d1, for every error angle,
    and it is never negative; with turn ratios >= 0 each wheel on its own does not slow either.

    This holds for the product AND (the engine's default and the one built here): the output
    factorises into sum_a mu_a(e) / sum(mu) * sum_d nu_d(d) c[a, d] with a strong partition nu
    of the distance whose mass moves to higher labels as d grows, and columns c[a, :] that do
    not decrease: the forward speed's columns (1 + ratio_a) / 2 * outer[a, :] with ratio >= -1.
    (An inner wheel turning backwards, ratio < 0, turns faster backwards farther away.) Under
    the min AND the weights do not factorise and it can fail.
    """
    tflc = _tflc(u)
    assert tflc.and_operator == "product"
    near = evaluate(tflc, np.stack([e, d], axis=1))
    far = evaluate(tflc, np.stack([e, d + step], axis=1))
    assert (far.mean(axis=1) >= near.mean(axis=1) - TOL).all()
    assert (near.mean(axis=1) >= -TOL).all()
    if (CODEC.decode(u).tflc_turn_ratio >= 0).all():
        assert (far >= near - TOL).all()


def test_a_turn_ratio_of_minus_one_turns_on_the_spot() -> None:
    """At the P angle label's core with its ratio at -1 the wheels are opposite: the robot
    turns toward the target (left, e > 0) without moving forward; at 0 it pivots on the inner
    wheel, as the paper baseline does."""
    base = paper_baseline()
    p_core = float(base.tflc_angle_pts[-1]) + 0.1  # past the last breakpoint: P alone fires
    x = np.array([[p_core, 1.0], [p_core, 4.0]])
    for ratio, inner in ((-1.0, lambda rv: -rv), (0.0, lambda rv: 0.0 * rv)):
        p = replace(base, tflc_turn_ratio=np.array([0.7, 0.35, ratio]))
        lv, rv = evaluate(build_tflc(p, LIMITS), x).T
        assert (rv > 0).all()
        np.testing.assert_allclose(lv, inner(rv), atol=1e-12)


def test_never_slower_farther_away_needs_the_product_and() -> None:
    """The same paper-baseline rule table under the min AND does slow down farther away
    somewhere: the property above is one of the product AND, which is why the controllers
    use it."""
    base = _tflc(BASELINE_U)
    with_min = FuzzySystem(
        base.name,
        base.inputs,
        base.outputs,
        base.consequents,
        and_operator="min",
        fallback=base.fallback,
    )
    e, d = np.meshgrid(np.linspace(-np.pi, np.pi, 181), np.linspace(0, D_MAX, 301), indexing="ij")
    x = np.stack([e.ravel(), d.ravel()], axis=1)
    steps_min = np.diff(evaluate(with_min, x).reshape(181, 301, 2), axis=1)
    steps_product = np.diff(evaluate(base, x).reshape(181, 301, 2), axis=1)
    assert steps_min.min() < -1e-3
    assert steps_product.min() >= -TOL


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1))
def test_invariants_hold_for_a_batched_population_in_one_call(seed: int) -> None:
    """A population (one candidate controller per input row, as the tuner evaluates it):
    mirror symmetry, the wheel limits and row-by-row equality."""
    rng = np.random.default_rng(seed)
    p = 16
    u = rng.uniform(size=(p, CODEC.dim))
    u[0], u[1], u[2] = 0.0, 1.0, BASELINE_U
    params = CODEC.decode(u)
    tflc, oaflc = build_tflc(params, LIMITS), build_oaflc(params, LIMITS)
    e, d = rng.uniform(-np.pi, np.pi, p), rng.uniform(-1, D_MAX + 1, p)
    out = evaluate(tflc, np.stack([e, d], axis=1))
    np.testing.assert_allclose(evaluate(tflc, np.stack([-e, d], axis=1)), _swap(out), atol=TOL)
    xo = np.stack([rng.uniform(0, VO_MAX, p), rng.uniform(-4, 4, p), rng.uniform(-4, 4, p)], 1)
    out_o = evaluate(oaflc, xo)
    mirrored = xo * np.array([1.0, -1.0, -1.0])
    np.testing.assert_allclose(evaluate(oaflc, mirrored), _swap(out_o), atol=TOL)
    for o, low in ((out, LIMITS.min_turn_ratio * V_MAX), (out_o, 0.0)):
        assert np.isfinite(o).all() and (o >= low).all() and (o <= V_MAX).all()
        assert (o.mean(axis=1) >= 0).all()
    for i in (0, 1, 2, 7):
        alone = build_tflc(params.row(i), LIMITS)
        np.testing.assert_allclose(
            evaluate(alone, np.stack([e, d], 1)[i : i + 1])[0], out[i], atol=TOL
        )


# -- completeness and consistency ----------------------------------------------------------------


def _plateau_point(mf: np.ndarray, low: float, high: float) -> float:
    """A point where a label's membership is 1, inside the universe."""
    b = max(float(mf[1]), low)
    c = min(float(mf[2]), high)
    return 0.5 * (b + c)


@SETTINGS
@given(u=param_vectors)
def test_completeness_and_consistency_one_consequent_per_label_combination(u: np.ndarray) -> None:
    """The rule table is a full grid, 7 x 7 = 49 and 2 x 3 x 8 = 48 rules, one finite consequent
    per wheel and combination; at a point where exactly one combination holds fully, the output
    is that combination's consequent and no other."""
    tflc, oaflc = _both(u)
    assert tflc.n_rules == 49 and oaflc.n_rules == 48
    assert np.shape(tflc.consequents) == (2, 7, 7)
    assert np.shape(oaflc.consequents) == (2, 2, 3, 8)
    for system in (tflc, oaflc):
        table = np.asarray(system.consequents)
        assert np.isfinite(table).all()
        grids = np.meshgrid(*(np.arange(len(v.labels)) for v in system.inputs), indexing="ij")
        combos = np.stack([g.ravel() for g in grids], axis=1)  # (N, n_inputs) label indices
        x = np.array(
            [
                [
                    _plateau_point(np.asarray(v.mfs)[i], *v.universe)
                    for v, i in zip(system.inputs, combo, strict=True)
                ]
                for combo in combos
            ]
        )
        mus = [v.membership(x[:, k]) for k, v in enumerate(system.inputs)]
        w = firing_strengths(mus, "product")  # (N, N): rule n alone fires at point n
        np.testing.assert_allclose(w, np.eye(len(combos)), atol=TOL)
        np.testing.assert_allclose(
            evaluate(system, x), table.reshape(2, -1).T, atol=TOL, err_msg=system.name
        )


# -- limits and bad input ------------------------------------------------------------------------

wide = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)


@SETTINGS
@given(u=param_vectors, cols=hnp.arrays(np.float64, (16, 3), elements=wide))
def test_limits_outputs_finite_and_within_wheel_limits_for_every_finite_input(
    u: np.ndarray, cols: np.ndarray
) -> None:
    """Any finite input, however far outside the universes, gives finite wheel speeds within
    [-max_wheel_speed, max_wheel_speed] with a forward speed >= 0 for the TFLC, and within
    [0, max_wheel_speed] for the OAFLC."""
    tflc, oaflc = _both(u)
    extra = np.array([[-1e300] * 3, [1e300] * 3, [0.0] * 3, [-np.pi] * 3, [np.pi] * 3])
    cols = np.concatenate([cols, extra])
    for system, x in ((tflc, cols[:, :2]), (oaflc, cols)):
        out = evaluate(system, x)
        assert np.isfinite(out).all(), system.name
        low = LIMITS.min_turn_ratio * V_MAX if system is tflc else 0.0
        assert (out >= low).all() and (out <= V_MAX).all(), system.name
        assert (out.mean(axis=1) >= 0.0).all(), system.name


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("which", ["tflc", "oaflc"])
def test_non_finite_inputs_rejected_naming_the_input(which: str, bad: float) -> None:
    """A NaN or infinite input raises ValueError naming that input, whichever column it is in."""
    system = _tflc(BASELINE_U) if which == "tflc" else _oaflc(BASELINE_U)
    for k, v in enumerate(system.inputs):
        x = np.full((4, len(system.inputs)), 0.1)
        x[2, k] = bad
        with pytest.raises(ValueError, match=v.name):
            evaluate(system, x)
