"""Warm starts on small cases whose answers are known in closed form."""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest

from fuzzynav.controller_file import ControllerFile, load_controller, save_controller
from fuzzynav.controllers import build_oaflc, build_tflc, paper_baseline
from fuzzynav.fis import evaluate
from fuzzynav.params import ControllerLimits, ControllerParams, ParamCodec
from tuning.warmstart import (
    _feasible_set,
    _project_field,
    fit_consequents,
    params_from_controller_file,
    project_params,
)

LIMITS = ControllerLimits()
CODEC = ParamCodec(LIMITS)
V = LIMITS.max_wheel_speed_mps
CONSEQUENTS = (
    "tflc_outer_speed",
    "tflc_turn_ratio",
    "oaflc_side_speed",
    "oaflc_behind_speed",
    "oaflc_behind_axis_speed",
)


def _random_params(seed: int) -> ControllerParams:
    return CODEC.decode(np.random.default_rng(seed).uniform(size=CODEC.dim))


def _assert_params_close(a: ControllerParams, b: ControllerParams, atol: float) -> None:
    for f in fields(a):
        np.testing.assert_allclose(
            getattr(a, f.name), getattr(b, f.name), atol=atol, rtol=0, err_msg=f.name
        )


def _pav_projection(x: np.ndarray, low: float, high: float, gap: float) -> np.ndarray:
    """Slow reference: pool adjacent violators on x - gap * i, then clip (one row)."""
    steps = gap * np.arange(len(x))
    blocks: list[list[float]] = []  # [sum, count]
    for y in x - steps:
        blocks.append([y, 1.0])
        while len(blocks) > 1 and blocks[-2][0] / blocks[-2][1] > blocks[-1][0] / blocks[-1][1]:
            s, c = blocks.pop()
            blocks[-1][0] += s
            blocks[-1][1] += c
    y = np.concatenate([np.full(int(c), s / c) for s, c in blocks])
    return np.clip(y, low, high - steps[-1]) + steps


# -- the feasible set is the codec's ------------------------------------------------------------


def test_feasible_set_matches_the_codec() -> None:
    bounds = _feasible_set(LIMITS)
    assert {b.field for b in bounds} == {f.name for f in fields(ControllerParams)}
    lowest, highest = CODEC.decode(np.zeros(CODEC.dim)), CODEC.decode(np.ones(CODEC.dim))
    for b in bounds:
        lo, hi = np.asarray(getattr(lowest, b.field)), np.asarray(getattr(highest, b.field))
        if b.gap is None:
            np.testing.assert_allclose(lo, b.low, err_msg=b.field)
            np.testing.assert_allclose(hi, b.high, err_msg=b.field)
        else:
            steps = np.broadcast_to(b.gap * np.arange(lo.shape[-1]), lo.shape)
            np.testing.assert_allclose(lo, b.low + steps, atol=1e-12, err_msg=b.field)
            np.testing.assert_allclose(hi, b.high - steps[..., ::-1], atol=1e-12, err_msg=b.field)
    # Ordered fields are ordered in every decoded vector; the boxes are not.
    samples = CODEC.decode(np.random.default_rng(0).uniform(size=(8, CODEC.dim)))
    for b in bounds:
        x = np.asarray(getattr(samples, b.field))
        if x.ndim > 1 and x.shape[-1] > 1:
            ordered = bool(np.all(np.diff(x, axis=-1) >= (b.gap or 0.0) - 1e-12))
            assert ordered == (b.gap is not None), b.field


# -- projection ----------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [None, 0, 1])
def test_projection_of_a_feasible_controller_is_the_identity(seed: int | None) -> None:
    params = paper_baseline() if seed is None else _random_params(seed)
    _assert_params_close(project_params(params, LIMITS), params, atol=1e-9)


def test_the_qp_itself_leaves_a_feasible_row_in_place() -> None:
    params = _random_params(2)
    for b in _feasible_set(LIMITS):
        if b.gap is not None:
            x = np.asarray(getattr(params, b.field))
            np.testing.assert_allclose(_project_field(x, b), x, atol=1e-8, err_msg=b.field)


def test_two_swapped_points_meet_at_their_midpoint_a_gap_apart() -> None:
    base = paper_baseline()
    swapped = base.tflc_distance_pts.copy()
    swapped[[3, 4]] = swapped[[4, 3]]  # 0.7, 0.5
    crowded = base.tflc_distance_pts.copy()
    crowded[4] = 0.505  # 5 mm after 0.5, the gap is 2 cm
    gap = LIMITS.distance_gap_m
    for pts, mid in ((swapped, 0.6), (crowded, 0.5025)):
        out = project_params(replace(base, tflc_distance_pts=pts), LIMITS).tflc_distance_pts
        expect = base.tflc_distance_pts.copy()
        expect[[3, 4]] = mid - gap / 2, mid + gap / 2
        np.testing.assert_allclose(out, expect, atol=1e-8)


def test_values_out_of_range_go_to_the_nearest_bound() -> None:
    base = paper_baseline()
    outer = base.tflc_outer_speed.copy()
    outer[0, -1] = 0.8  # above the wheel limit, still non-decreasing
    side = base.oaflc_side_speed.copy()
    side[1, 2] = 0.9, -0.1
    angle = base.tflc_angle_pts.copy()
    angle[-1] = 3.5  # beyond pi
    raw = replace(
        base,
        tflc_outer_speed=outer,
        oaflc_side_speed=side,
        tflc_angle_pts=angle,
        tflc_turn_ratio=np.array([1.2, 0.35, -1.5]),
        gamma_m=np.array(0.5),
        horizon_s=np.array(0.1),
        pass_bias_m=np.array(-1.0),
        pass_bearing_rad=np.array(2.0),
    )
    out = project_params(raw, LIMITS)
    assert out.tflc_outer_speed[0, -1] == pytest.approx(V, abs=1e-9)
    np.testing.assert_allclose(out.tflc_outer_speed[1:], base.tflc_outer_speed[1:], atol=1e-9)
    np.testing.assert_allclose(out.oaflc_side_speed[1, 2], [V, 0.0])
    assert out.tflc_angle_pts[-1] == pytest.approx(np.pi - LIMITS.angle_gap_rad / 2, abs=1e-9)
    np.testing.assert_allclose(out.tflc_angle_pts[:-1], base.tflc_angle_pts[:-1], atol=1e-9)
    np.testing.assert_allclose(out.tflc_turn_ratio,
                               [LIMITS.max_turn_ratio, 0.35, LIMITS.min_turn_ratio])
    assert float(out.gamma_m) == LIMITS.ranges.gamma_m[1]
    assert float(out.horizon_s) == LIMITS.ranges.horizon_s[0]
    assert float(out.pass_bias_m) == LIMITS.ranges.pass_bias_m[0]
    assert float(out.pass_bearing_rad) == LIMITS.ranges.pass_bearing_rad[1]


def test_a_speed_run_that_falls_with_distance_pools_to_its_mean() -> None:
    base = paper_baseline()
    outer = base.tflc_outer_speed.copy()
    outer[0] = [0.15, 0.25, 0.45, 0.35, 0.50, 0.55]  # one violating pair
    outer[2] = [0.30, 0.20, 0.10, 0.40, 0.50, 0.60]  # a falling run of three
    out = project_params(replace(base, tflc_outer_speed=outer), LIMITS).tflc_outer_speed
    np.testing.assert_allclose(out[0], [0.15, 0.25, 0.40, 0.40, 0.50, 0.55], atol=1e-8)
    np.testing.assert_allclose(out[2], [0.20, 0.20, 0.20, 0.40, 0.50, 0.60], atol=1e-8)
    np.testing.assert_allclose(out[[1, 3]], base.tflc_outer_speed[[1, 3]], atol=1e-9)


def test_projection_agrees_with_pool_adjacent_violators_on_random_rows() -> None:
    rng = np.random.default_rng(3)
    params = _random_params(3)
    for b in _feasible_set(LIMITS):
        if b.gap is None:
            continue
        x = np.asarray(getattr(params, b.field))
        noisy = x + rng.normal(scale=0.3 * (b.high - b.low), size=x.shape)
        out = _project_field(noisy, b).reshape(-1, x.shape[-1])
        for row_in, row_out in zip(noisy.reshape(-1, x.shape[-1]), out, strict=True):
            np.testing.assert_allclose(
                row_out,
                _pav_projection(row_in, b.low, b.high, b.gap),
                atol=1e-7,
                err_msg=b.field,
            )


def test_a_projected_controller_encodes_and_decodes_to_itself() -> None:
    rng = np.random.default_rng(4)
    params = _random_params(4)
    noisy = replace(
        params,
        **{
            f.name: np.asarray(getattr(params, f.name))
            + rng.normal(scale=0.5, size=np.shape(getattr(params, f.name)))
            for f in fields(params)
        },
    )
    out = project_params(noisy, LIMITS)
    u = CODEC.encode(out)
    assert np.all((u >= 0) & (u <= 1))
    _assert_params_close(CODEC.decode(u), out, atol=1e-9)
    _assert_params_close(project_params(out, LIMITS), out, atol=1e-12)  # idempotent


def test_projection_of_a_batch_is_row_by_row() -> None:
    batch = CODEC.decode(np.random.default_rng(5).uniform(size=(2, CODEC.dim)))
    bad = replace(batch, gamma_m=np.array([1.0, 0.0]))
    out = project_params(bad, LIMITS)
    np.testing.assert_allclose(out.gamma_m, LIMITS.ranges.gamma_m[::-1])
    _assert_params_close(out.row(1), project_params(bad.row(1), LIMITS), atol=0)


def test_projection_refuses_bad_shapes_and_non_finite_values() -> None:
    base = paper_baseline()
    with pytest.raises(ValueError, match="tflc_angle_pts must have shape"):
        project_params(replace(base, tflc_angle_pts=np.zeros(5)), LIMITS)
    with pytest.raises(ValueError, match="tflc_turn_ratio has NaN"):
        project_params(replace(base, tflc_turn_ratio=np.array([np.nan, 0.3, 0.0])), LIMITS)


# -- reading a controller file -------------------------------------------------------------------


def test_the_paper_baselines_file_reads_back_as_the_baseline(tmp_path) -> None:
    base = paper_baseline()
    path = tmp_path / "baseline.json"
    save_controller(path, ControllerFile.from_params(base, LIMITS))
    _assert_params_close(params_from_controller_file(load_controller(path), LIMITS), base, 1e-9)


def test_a_random_controllers_file_reads_back_as_it() -> None:
    params = _random_params(6)
    ctrl = ControllerFile.from_params(params, LIMITS)
    _assert_params_close(params_from_controller_file(ctrl, LIMITS), params, atol=1e-9)


def test_labels_listed_in_another_order_read_the_same() -> None:
    base = paper_baseline()
    ctrl = ControllerFile.from_params(base, LIMITS)
    var = ctrl.oaflc.inputs[2]
    perm = np.random.default_rng(7).permutation(len(var.labels))
    shuffled = replace(var, labels=tuple(var.labels[i] for i in perm), mfs=var.mfs[perm])
    table = np.take(ctrl.oaflc.consequents, perm, axis=3)
    oaflc = replace(ctrl.oaflc, inputs=(*ctrl.oaflc.inputs[:2], shuffled), consequents=table)
    _assert_params_close(
        params_from_controller_file(replace(ctrl, oaflc=oaflc), LIMITS), base, atol=1e-9
    )


def test_a_table_not_of_the_ratio_form_gets_the_least_squares_ratio() -> None:
    base = paper_baseline()
    ctrl = ControllerFile.from_params(base, LIMITS)
    table = np.array(ctrl.tflc.consequents)
    outer = base.tflc_outer_speed[2]  # angle SP
    inner = 0.35 * outer + np.array([0.02, -0.01, 0.0, 0.03, 0.0, -0.02])  # [m/s]
    table[0, 5, 1:] = inner  # SP, target on the left: the left wheel is the inner one
    table[1, 1, 1:] = inner  # its mirror, SN: the right wheel
    ctrl = replace(ctrl, tflc=replace(ctrl.tflc, consequents=table))
    out = params_from_controller_file(ctrl, LIMITS)
    assert out.tflc_turn_ratio[1] == pytest.approx(inner @ outer / (outer @ outer), abs=1e-12)
    _assert_params_close(replace(out, tflc_turn_ratio=base.tflc_turn_ratio), base, atol=1e-9)


def test_an_infeasible_file_is_projected() -> None:
    base = paper_baseline()
    ctrl = ControllerFile.from_params(base, LIMITS)
    nav = replace(ctrl.navigation, gamma_m=0.9)  # beyond the range of gamma
    out = params_from_controller_file(replace(ctrl, navigation=nav), LIMITS)
    assert float(out.gamma_m) == LIMITS.ranges.gamma_m[1]
    CODEC.encode(out)


# -- fitting consequents -------------------------------------------------------------------------


def _tflc_inputs(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 2) error angles and distances, denser where the labels are narrow."""
    e = np.concatenate([rng.uniform(-0.3, 0.3, n // 2), rng.uniform(-np.pi, np.pi, n - n // 2)])
    d = np.concatenate([rng.uniform(0.0, 1.0, n // 2), rng.uniform(0.0, 6.0, n - n // 2)])
    return np.stack([e, rng.permutation(d)], axis=1)


def _oaflc_inputs(rng: np.random.Generator, n: int, bearing=(-np.pi, np.pi)) -> np.ndarray:
    return np.stack(
        [
            rng.uniform(0.0, LIMITS.obstacle_speed_max_mps, n),
            rng.uniform(*bearing, n),
            rng.uniform(-np.pi, np.pi, n),
        ],
        axis=1,
    )


def _with_consequents_of(params: ControllerParams, other: ControllerParams) -> ControllerParams:
    return replace(params, **{n: getattr(other, n) for n in CONSEQUENTS})


def test_a_fit_recovers_the_consequents_that_made_the_demonstration() -> None:
    rng = np.random.default_rng(8)
    start = paper_baseline()
    truth = _with_consequents_of(start, _random_params(8))
    truth = replace(truth, tflc_turn_ratio=start.tflc_turn_ratio)  # held by the speed fit
    xt, xo = _tflc_inputs(rng, 400), _oaflc_inputs(rng, 300)
    yt, yo = evaluate(build_tflc(truth, LIMITS), xt), evaluate(build_oaflc(truth, LIMITS), xo)
    fit = fit_consequents(start, LIMITS, xt, yt, xo, yo)
    _assert_params_close(fit, truth, atol=1e-6)


def test_alternating_with_the_ratio_fit_recovers_the_turn_ratios_too() -> None:
    rng = np.random.default_rng(9)
    start = paper_baseline()
    truth = replace(
        start,
        tflc_outer_speed=_random_params(9).tflc_outer_speed,
        tflc_turn_ratio=np.array([0.6, 0.3, 0.4]),
    )
    xt = _tflc_inputs(rng, 400)
    yt = evaluate(build_tflc(truth, LIMITS), xt)
    held = fit_consequents(start, LIMITS, xt, yt)
    fit = fit_consequents(start, LIMITS, xt, yt, ratio_rounds=12)
    _assert_params_close(fit, truth, atol=1e-6)
    err_held = np.abs(evaluate(build_tflc(held, LIMITS), xt) - yt).max()
    assert err_held > 1e-2  # the speeds alone cannot make up for the wrong ratios


@pytest.mark.parametrize(("asked", "expect"), [(2.0, V), (-0.5, 0.0)])
def test_a_fit_keeps_to_the_bounds_when_asked_for_impossible_speeds(
    asked: float, expect: float
) -> None:
    rng = np.random.default_rng(10)
    start = paper_baseline()
    xt, xo = _tflc_inputs(rng, 200), _oaflc_inputs(rng, 200)
    fit = fit_consequents(start, LIMITS, xt, np.full((200, 2), asked), xo, np.full((200, 2), asked))
    np.testing.assert_allclose(fit.tflc_outer_speed, expect, atol=1e-7)
    for name in CONSEQUENTS[2:]:
        np.testing.assert_allclose(getattr(fit, name), expect, atol=1e-7, err_msg=name)
    u = CODEC.encode(fit)
    assert np.all((u >= 0) & (u <= 1))


def test_rules_no_point_fires_keep_their_values() -> None:
    rng = np.random.default_rng(11)
    start = paper_baseline()
    truth = _with_consequents_of(start, _random_params(11))
    truth = replace(truth, tflc_turn_ratio=start.tflc_turn_ratio)
    # TFLC: aligned with the target (|e| < 3 deg fires only the Z angle label).
    xt = _tflc_inputs(rng, 300)
    xt[:, 0] = rng.uniform(-np.radians(2.5), np.radians(2.5), 300)
    # OAFLC: obstacles on the left only (P_o 20..110 deg fires only L): no B rule fires.
    xo = _oaflc_inputs(rng, 300, bearing=(np.radians(20.0), np.radians(110.0)))
    yt, yo = evaluate(build_tflc(truth, LIMITS), xt), evaluate(build_oaflc(truth, LIMITS), xo)
    fit = fit_consequents(start, LIMITS, xt, yt, xo, yo, ratio_rounds=1)
    np.testing.assert_allclose(fit.tflc_outer_speed[0], truth.tflc_outer_speed[0], atol=1e-6)
    np.testing.assert_array_equal(fit.tflc_outer_speed[1:], start.tflc_outer_speed[1:])
    np.testing.assert_array_equal(fit.tflc_turn_ratio, start.tflc_turn_ratio)
    np.testing.assert_allclose(fit.oaflc_side_speed, truth.oaflc_side_speed, atol=1e-6)
    np.testing.assert_array_equal(fit.oaflc_behind_speed, start.oaflc_behind_speed)
    np.testing.assert_array_equal(fit.oaflc_behind_axis_speed, start.oaflc_behind_axis_speed)


def test_a_system_without_a_demonstration_keeps_its_consequents() -> None:
    start = paper_baseline()
    rng = np.random.default_rng(12)
    xo = _oaflc_inputs(rng, 50)
    fit = fit_consequents(start, LIMITS, oaflc_inputs=xo, oaflc_wheels=np.full((50, 2), 0.2))
    np.testing.assert_array_equal(fit.tflc_outer_speed, start.tflc_outer_speed)
    np.testing.assert_array_equal(fit.tflc_turn_ratio, start.tflc_turn_ratio)


def test_a_fit_refuses_malformed_demonstrations() -> None:
    start = paper_baseline()
    with pytest.raises(ValueError, match="both its inputs and its wheel speeds"):
        fit_consequents(start, LIMITS, tflc_inputs=np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"tflc_inputs must have shape \(E, 2\)"):
        fit_consequents(start, LIMITS, np.zeros((3, 3)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"oaflc_wheels must have shape \(3, 2\)"):
        fit_consequents(start, LIMITS, oaflc_inputs=np.zeros((3, 3)), oaflc_wheels=np.zeros((4, 2)))
    with pytest.raises(ValueError, match="NaN or infinite"):
        fit_consequents(start, LIMITS, np.full((3, 2), np.nan), np.zeros((3, 2)))
