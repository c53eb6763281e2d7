"""A malformed controller is refused when it is built, before anything runs, with an error that
names the variable or the rule at fault."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fuzzynav.controllers import build_oaflc, build_tflc, paper_baseline
from fuzzynav.fis import FuzzySystem, OutputVariable, Variable
from fuzzynav.params import ControllerLimits

LIMITS = ControllerLimits()
TFLC = build_tflc(paper_baseline(), LIMITS)
OAFLC = build_oaflc(paper_baseline(), LIMITS)
ANGLE, DISTANCE = TFLC.inputs


def _variable(v: Variable, **changes) -> Variable:
    fields = dict(name=v.name, universe=v.universe, labels=v.labels, mfs=v.mfs, circular=v.circular)
    fields.update(changes)
    return Variable(**fields)


def _system(s: FuzzySystem, **changes) -> FuzzySystem:
    fields = dict(
        name=s.name,
        inputs=s.inputs,
        outputs=s.outputs,
        consequents=s.consequents,
        and_operator=s.and_operator,
        defuzzifier=s.defuzzifier,
        fallback=s.fallback,
    )
    fields.update(changes)
    return FuzzySystem(**fields)


# -- breakpoints ---------------------------------------------------------------------------------


def test_unordered_breakpoints_name_the_variable_and_label() -> None:
    mfs = np.array(DISTANCE.mfs)
    mfs[3] = mfs[3, [0, 2, 1, 3]]  # b > c in label M
    with pytest.raises(ValueError, match=r"distance\.M: breakpoints must be ordered"):
        _variable(DISTANCE, mfs=mfs)


def test_unordered_breakpoints_in_one_candidate_of_a_batch_are_refused() -> None:
    mfs = np.repeat(np.array(ANGLE.mfs)[None], 5, axis=0)  # (B, M, 4)
    mfs[3, 4, 0] = mfs[3, 4, 1] + 0.1  # candidate 3, label NPZ: a > b
    with pytest.raises(ValueError, match=r"error_angle\.NPZ"):
        _variable(ANGLE, mfs=mfs)


def test_labels_out_of_linguistic_order_name_the_variable() -> None:
    mfs = np.array(DISTANCE.mfs)[[0, 1, 3, 2, 4, 5, 6]]  # N and M swapped
    with pytest.raises(ValueError, match=r"distance: labels must be in linguistic order"):
        _variable(DISTANCE, mfs=mfs)


def test_nan_breakpoint_names_the_variable() -> None:
    mfs = np.array(ANGLE.mfs)
    mfs[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"error_angle: membership breakpoints must not be NaN"):
        _variable(ANGLE, mfs=mfs)


@pytest.mark.parametrize("universe", [(1.0, 1.0), (2.0, 1.0), (0.0, np.inf), (np.nan, 1.0)])
def test_bad_universe_names_the_variable(universe: tuple[float, float]) -> None:
    with pytest.raises(ValueError, match=r"distance\.universe"):
        _variable(DISTANCE, universe=universe)


# -- labels --------------------------------------------------------------------------------------


def test_missing_label_names_the_variable() -> None:
    """Six names for seven membership functions: a label is missing."""
    with pytest.raises(ValueError, match=r"distance: 6 labels need membership functions"):
        _variable(DISTANCE, labels=DISTANCE.labels[:-1])


def test_missing_membership_function_names_the_variable() -> None:
    with pytest.raises(ValueError, match=r"error_angle: 7 labels need"):
        _variable(ANGLE, mfs=np.array(ANGLE.mfs)[:-1])


@pytest.mark.parametrize("labels", [(), ("Z", "NZ", "N", "M", "NF", "F", "F")])
def test_empty_or_repeated_labels_name_the_variable(labels: tuple[str, ...]) -> None:
    with pytest.raises(ValueError, match=r"distance\.labels must be non-empty and distinct"):
        _variable(DISTANCE, labels=labels, mfs=np.zeros((len(labels), 4)))


def test_output_variable_with_a_missing_label_names_it() -> None:
    mfs = np.tile([0.0, 0.1, 0.2, 0.3], (6, 1))
    with pytest.raises(ValueError, match=r"LV: 7 labels need"):
        OutputVariable("LV", (0.0, 0.6), TFLC.outputs[0].labels, mfs)


def test_centroid_mode_without_output_membership_functions_names_the_output() -> None:
    table = np.zeros((2, 7, 7), dtype=int)
    with pytest.raises(ValueError, match=r"tflc\.LV\.mfs must have shape \(7, 4\)"):
        _system(TFLC, consequents=table, defuzzifier="centroid")


# -- rule tables ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "shape", [(2, 7, 6), (2, 6, 7), (1, 7, 7), (3, 7, 7), (2, 49), (2, 7, 7, 1), (4, 3, 2, 7, 7)]
)
def test_rule_table_of_the_wrong_shape_is_refused(shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match=r"tflc\.consequents must have shape \(B\?, 2, 7, 7\)"):
        _system(TFLC, consequents=np.zeros(shape))


def test_oaflc_rule_table_of_the_wrong_shape_is_refused() -> None:
    with pytest.raises(ValueError, match=r"oaflc\.consequents must have shape \(B\?, 2, 2, 3, 8\)"):
        _system(OAFLC, consequents=np.zeros((2, 2, 3, 7)))


def test_non_finite_consequent_names_the_rule() -> None:
    table = np.array(TFLC.consequents)
    table[1, 2, 5] = np.nan  # RV of (error_angle NNZ, distance F)
    with pytest.raises(ValueError, match=r"rule RV: error_angle=NNZ & distance=F must be finite"):
        _system(TFLC, consequents=table)


def test_centroid_label_index_out_of_range_names_the_rule() -> None:
    out_mfs = np.tile([0.0, 0.1, 0.2, 0.3], (7, 1))
    outputs = tuple(OutputVariable(o.name, o.universe, o.labels, out_mfs) for o in OAFLC.outputs)
    table = np.zeros((2, 2, 3, 8))
    table[0, 1, 2, 6] = 7  # seven labels: 0..6
    with pytest.raises(
        ValueError,
        match=r"rule LV: obstacle_speed=M & relative_position=R & deflection=315 must be the index",
    ):
        _system(OAFLC, outputs=outputs, consequents=table, defuzzifier="centroid")
    table[0, 1, 2, 6] = 2.5
    with pytest.raises(ValueError, match=r"deflection=315 must be the index"):
        _system(OAFLC, outputs=outputs, consequents=table, defuzzifier="centroid")


def test_wrong_operator_defuzzifier_or_fallback_names_the_field() -> None:
    with pytest.raises(ValueError, match=r"tflc\.and_operator"):
        _system(TFLC, and_operator="max")
    with pytest.raises(ValueError, match=r"tflc\.defuzzifier"):
        _system(TFLC, defuzzifier="mean_of_maxima")
    with pytest.raises(ValueError, match=r"tflc\.fallback"):
        _system(TFLC, fallback=(0.0,))


def test_input_mfs_of_the_wrong_shape_name_the_variable() -> None:
    """A variable whose breakpoints lost their label axis is refused when the system is built."""
    bad = replace(ANGLE)  # a valid copy
    object.__setattr__(bad, "mfs", np.array(ANGLE.mfs)[:, :3])  # bypass Variable's own check
    with pytest.raises(ValueError, match=r"tflc\.error_angle\.mfs must have shape"):
        _system(TFLC, inputs=(bad, DISTANCE))


def test_controller_built_from_corrupt_parameters_is_refused_naming_the_variable() -> None:
    """Parameters that did not come from the codec (unsorted distance breakpoints) fail in
    build_tflc, naming the distance variable, not later in a rollout."""
    p = paper_baseline()
    pts = np.array(p.tflc_distance_pts)[::-1]
    with pytest.raises(ValueError, match=r"distance"):
        build_tflc(replace(p, tflc_distance_pts=pts), LIMITS)
