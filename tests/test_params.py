"""The flat parameter vector: round trips, validity by construction, names, refusals."""

from __future__ import annotations

import dataclasses
from dataclasses import fields

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fuzzynav.controllers import build_oaflc, build_tflc, paper_baseline
from fuzzynav.controllers.oaflc import oaflc_rule_table
from fuzzynav.controllers.tflc import tflc_rule_table
from fuzzynav.params import (
    NAVIGATOR_PARAMS,
    ControllerLimits,
    ControllerParams,
    ParamCodec,
    SearchRanges,
    decode_ordered,
    encode_ordered,
)

CODEC = ParamCodec()
LIMITS = CODEC.limits
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

box = hnp.arrays(np.float64, CODEC.dim, elements=st.floats(0.0, 1.0))
interior = hnp.arrays(np.float64, CODEC.dim, elements=st.floats(0.01, 0.99))


def _assert_params_close(a: ControllerParams, b: ControllerParams, atol: float = 1e-12) -> None:
    for f in fields(ControllerParams):
        np.testing.assert_allclose(
            np.asarray(getattr(a, f.name)),
            np.asarray(getattr(b, f.name)),
            atol=atol,
            rtol=0,
            err_msg=f.name,
        )


# -- round trips ---------------------------------------------------------------------------------


@SETTINGS
@given(u=box)
def test_decode_encode_decode_is_the_same_controller(u: np.ndarray) -> None:
    """For a random controller c = decode(u): decode(encode(c)) == c."""
    c = CODEC.decode(u)
    _assert_params_close(CODEC.decode(CODEC.encode(c)), c)


@SETTINGS
@given(u=interior)
def test_encode_inverts_decode_inside_the_box(u: np.ndarray) -> None:
    """Inside the open box the codec is a bijection: encode(decode(u)) == u."""
    np.testing.assert_allclose(CODEC.encode(CODEC.decode(u)), u, atol=1e-9)


def test_paper_baseline_round_trips() -> None:
    base = paper_baseline()
    u = CODEC.encode(base)
    assert u.shape == (CODEC.dim,)
    assert ((u >= 0.0) & (u <= 1.0)).all()
    _assert_params_close(CODEC.decode(u), base)


def test_batch_decode_is_row_by_row_decode() -> None:
    u = np.random.default_rng(0).uniform(size=(5, CODEC.dim))
    batch = CODEC.decode(u)
    assert batch.batch_shape == (5,)
    for i in range(5):
        _assert_params_close(batch.row(i), CODEC.decode(u[i]), atol=0.0)
    np.testing.assert_allclose(CODEC.encode(batch), u, atol=1e-9)


@pytest.mark.parametrize("k", [1, 2, 6, 12])
def test_ordered_points_round_trip_and_respect_the_gap(k: int) -> None:
    rng = np.random.default_rng(k)
    u = rng.uniform(size=(50, k))
    pts = decode_ordered(u, -1.0, 2.0, 0.05)
    assert (np.diff(pts, axis=-1) >= 0.05 - 1e-12).all()
    assert (pts >= -1.0 - 1e-12).all() and (pts <= 2.0 + 1e-12).all()
    np.testing.assert_allclose(
        decode_ordered(encode_ordered(pts, -1.0, 2.0, 0.05), -1, 2, 0.05), pts, atol=1e-12
    )
    if k > 1:  # k points gap apart need (k - 1) gap of room
        with pytest.raises(ValueError, match="do not fit"):
            decode_ordered(u, 0.0, 0.01 * k, 0.05)


# -- every vector in the box is a valid controller -----------------------------------------------


def _assert_valid(p: ControllerParams) -> None:
    """Builds both systems; breakpoints ordered with their minimum gaps and in range; every
    consequent, ratio and zone parameter within its limits."""
    tflc, oaflc = build_tflc(p, LIMITS), build_oaflc(p, LIMITS)  # validation runs here
    lead = p.batch_shape
    gaps = {
        "tflc_angle_pts": (LIMITS.angle_gap_rad, LIMITS.angle_gap_rad / 2, np.pi),
        "tflc_distance_pts": (LIMITS.distance_gap_m, 0.0, LIMITS.distance_max_m),
        "oaflc_speed_pts": (LIMITS.speed_gap_mps, 0.0, LIMITS.obstacle_speed_max_mps),
        "oaflc_position_pts": (LIMITS.angle_gap_rad, LIMITS.angle_gap_rad / 2, np.pi),
        "oaflc_deflection_pts": (LIMITS.angle_gap_rad, LIMITS.angle_gap_rad / 2, np.pi),
    }
    for name, (gap, low, high) in gaps.items():
        pts = np.asarray(getattr(p, name))
        assert (np.diff(pts, axis=-1) >= gap - 1e-9).all(), name
        assert (pts >= low - 1e-12).all() and (pts <= high - low + 1e-12).all(), name
    v = LIMITS.max_wheel_speed_mps
    low = LIMITS.min_turn_ratio * v  # a TFLC inner wheel may turn backwards
    for name, table, least in (("tflc", tflc_rule_table(p), low),
                               ("oaflc", oaflc_rule_table(p), 0.0)):
        assert np.isfinite(table).all() and (table >= least).all() and (table <= v).all(), name
    np.testing.assert_array_equal(np.asarray(tflc.consequents), tflc_rule_table(p))
    np.testing.assert_array_equal(np.asarray(oaflc.consequents), oaflc_rule_table(p))
    outer = np.asarray(p.tflc_outer_speed)
    assert (np.diff(outer, axis=-1) >= 0).all(), "outer speed must not fall with distance"
    ratio = np.asarray(p.tflc_turn_ratio)
    assert (ratio >= LIMITS.min_turn_ratio).all() and (ratio <= LIMITS.max_turn_ratio).all()
    for param in NAVIGATOR_PARAMS:
        lo, hi = getattr(LIMITS.ranges, param.name)
        val = np.asarray(getattr(p, param.name))
        assert val.shape == lead and (val >= lo).all() and (val <= hi).all(), param.name


@SETTINGS
@given(u=box)
def test_every_vector_in_the_box_decodes_to_a_valid_controller(u: np.ndarray) -> None:
    _assert_valid(CODEC.decode(u))


def test_corners_and_a_random_population_decode_to_valid_controllers() -> None:
    rng = np.random.default_rng(1)
    corners = np.stack([np.zeros(CODEC.dim), np.ones(CODEC.dim), np.full(CODEC.dim, 0.5)])
    flips = (rng.uniform(size=(8, CODEC.dim)) < 0.5).astype(float)  # random vertices
    population = np.concatenate([corners, flips, rng.uniform(size=(16, CODEC.dim))])
    _assert_valid(CODEC.decode(population))  # one batched controller per row
    for u in corners:
        _assert_valid(CODEC.decode(u))


# -- names and refusals --------------------------------------------------------------------------


def test_names_unique_one_per_coordinate() -> None:
    assert len(CODEC.names) == CODEC.dim
    assert len(set(CODEC.names)) == CODEC.dim
    assert all(n.startswith(("tflc.", "oaflc.", "zone.")) for n in CODEC.names)
    # Every field of the controller has coordinates, in the codec's order.
    assert CODEC.encode(paper_baseline()).size == CODEC.dim


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_vector_refused(bad: float) -> None:
    u = np.full(CODEC.dim, 0.5)
    u[7] = bad
    with pytest.raises(ValueError, match="NaN or infinite"):
        CODEC.decode(u)
    with pytest.raises(ValueError, match="NaN or infinite"):
        CODEC.decode(np.stack([np.full(CODEC.dim, 0.5), u]))


@pytest.mark.parametrize("length", [0, 1, CODEC.dim - 1, CODEC.dim + 1])
def test_wrong_length_refused(length: int) -> None:
    with pytest.raises(ValueError, match=f"must have {CODEC.dim} coordinates"):
        CODEC.decode(np.full(length, 0.5))


# -- the one declaration of the tuned navigator parameters -------------------------------------


def test_every_tuned_parameter_has_its_codec_block_range_and_paper_value() -> None:
    names = [p.name for p in NAVIGATOR_PARAMS]
    assert CODEC.names[-len(names):] == tuple(f"zone.{n}" for n in names)
    bounds = {b.field: b for b in CODEC.bounds}
    paper = paper_baseline()
    for param in NAVIGATOR_PARAMS:
        assert (bounds[param.name].low, bounds[param.name].high) == param.search
        assert bounds[param.name].gap is None
        assert float(getattr(paper, param.name)) == param.paper
        assert param.search[0] <= param.paper <= param.search[1], param.name


def test_search_ranges_are_validated_with_the_field_named() -> None:
    assert dataclasses.replace(SearchRanges(), brake_time_s=(0.5, 2.0)).brake_time_s == (0.5, 2.0)
    for name, bad, message in (("gamma_m", (0.0, 0.2), "ranges.gamma_m must have low > 0"),
                               ("brake_time_s", (2.0, 1.0), "ranges.brake_time_s must be"),
                               ("brake_margin_m", (-0.1, 0.1), "ranges.brake_margin_m"),
                               ("swept_fraction", (0.0, 1.5), "ranges.swept_fraction must have "
                                                              "high <= 1"),
                               ("pass_bearing_rad", (0.0, np.pi / 2),
                                "ranges.pass_bearing_rad must have high < 1.5708")):
        with pytest.raises(ValueError, match=message.replace("(", r"\(")):
            SearchRanges(**{name: bad})


def test_a_narrower_search_range_narrows_the_codec() -> None:
    limits = ControllerLimits(ranges=dataclasses.replace(SearchRanges(), brake_time_s=(0.5, 1.0)))
    codec = ParamCodec(limits)
    u = np.random.default_rng(3).uniform(size=(32, codec.dim))
    brake = codec.decode(u).brake_time_s
    assert brake.min() >= 0.5 and brake.max() <= 1.0
    np.testing.assert_allclose(codec.encode(codec.decode(u)), u, atol=1e-9)
