"""The controller file: round trip, and refusal of bad files with the field named."""

from __future__ import annotations

import copy
import dataclasses
import json

import numpy as np
import pytest

from fuzzynav.controller_file import (
    ControllerFile,
    ControllerFileError,
    from_document,
    load_controller,
    save_controller,
    to_document,
)
from fuzzynav.controllers import RecoveryParams, paper_baseline
from fuzzynav.fis import evaluate
from fuzzynav.params import ControllerLimits, ParamCodec


@pytest.fixture(scope="module")
def baseline_doc() -> dict:
    return to_document(ControllerFile.from_params(paper_baseline(), ControllerLimits()))


def test_round_trip_gives_the_same_controller(tmp_path):
    codec = ParamCodec()
    params = codec.decode(np.random.default_rng(3).random(codec.dim))
    ctrl = ControllerFile.from_params(params, codec.limits, provenance={"seed": 3})
    save_controller(tmp_path / "c.json", ctrl)
    back = load_controller(tmp_path / "c.json")
    rng = np.random.default_rng(0)
    x = np.stack([rng.uniform(-np.pi, np.pi, 500), rng.uniform(0, 7, 500)], axis=1)
    assert np.allclose(evaluate(back.tflc, x), evaluate(ctrl.tflc, x), atol=1e-12)
    y = np.stack([rng.uniform(0, 0.4, 500), rng.uniform(-4, 4, 500), rng.uniform(-4, 4, 500)], 1)
    assert np.allclose(evaluate(back.oaflc, y), evaluate(ctrl.oaflc, y), atol=1e-12)
    assert back.navigation == ctrl.navigation
    assert back.provenance["seed"] == 3
    u = np.array(back.provenance["parameters"]["unit_vector"])
    assert np.allclose(u, codec.encode(params), atol=1e-12)


def _broken(doc: dict, edit) -> dict:
    doc = copy.deepcopy(doc)
    edit(doc)
    return doc


def _rule(doc, system, if_):
    return next(r for r in doc[system]["rules"] if r["if"] == if_)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.update(version=4), "version"),
        (lambda d: d.update(version=1), "version"),
        (lambda d: d.update(version=2), "version"),
        (lambda d: d.update(colour="red"), "colour"),
        (lambda d: d["robot"].update(radius_m=-1.0), "robot.radius_m"),
        (lambda d: d["robot"].update(track_width="wide"), "robot.track_width"),
        (lambda d: d["navigation"].update(gamma_m="big"), "navigation.gamma_m"),
        (
            lambda d: d["tflc"]["inputs"][1]["labels"][4].update(points=[2.5, 2.0, 2.6, 3.0]),
            "tflc.inputs.distance.labels.NF.points",
        ),
        (
            lambda d: d["tflc"]["inputs"][0]["labels"].pop(2),
            "tflc.rules",  # the rules now name a label that does not exist
        ),
        (lambda d: d["oaflc"]["rules"].pop(17), "oaflc.rules"),
        (
            lambda d: d["oaflc"]["rules"].append(copy.deepcopy(d["oaflc"]["rules"][0])),
            "oaflc.rules[48].if",
        ),
        (
            lambda d: _rule(d, "tflc", {"error_angle": "Z", "distance": "F"})["then"].update(
                LV=0.9
            ),
            "tflc.rules",
        ),
        (
            lambda d: _rule(d, "tflc", {"error_angle": "Z", "distance": "Z"})["then"].update(
                LV=0.3, RV=0.3
            ),
            "tflc.rules",  # does not stop at zero distance
        ),
        (
            lambda d: _rule(
                d, "oaflc", {"obstacle_speed": "M", "relative_position": "L", "deflection": "90"}
            )["then"].update(LV=0.01),
            "oaflc",  # no longer mirror symmetric
        ),
        (lambda d: d["oaflc"]["inputs"].reverse(), "oaflc.inputs"),
        (
            lambda d: _rule(
                d, "oaflc", {"obstacle_speed": "S", "relative_position": "B", "deflection": "180"}
            )["then"].update(LV=-0.1),
            "oaflc.rules",  # below the OAFLC's universe [0, max]
        ),
        (lambda d: d["tflc"]["outputs"][0].update(universe=[-0.9, 0.6]),
         "tflc.outputs.LV.universe"),  # beyond the robot's wheel speed
        (
            lambda d: _rule(d, "tflc", {"error_angle": "Z", "distance": "F"})["then"].update(
                LV=-0.5, RV=-0.5
            ),
            "tflc.rules",  # backwards, and so slower than nearer
        ),
        (lambda d: d.update(recovery={"escape_distance_m": 0.0}), "recovery.escape_distance_m"),
        (lambda d: d.update(recovery={"stall_time_s": -1}), "recovery.stall_time_s"),
        (lambda d: d.update(recovery={"stall_s": 5}), "recovery.stall_s"),
        (lambda d: d.update(recovery=[6.0]), "recovery"),
    ],
)
def test_bad_file_is_refused_naming_the_field(baseline_doc, edit, field):
    with pytest.raises(ControllerFileError) as err:
        from_document(_broken(baseline_doc, edit))
    assert str(err.value).startswith(field), str(err.value)


def test_recovery_round_trips_and_defaults_when_missing(tmp_path, baseline_doc):
    doc = copy.deepcopy(baseline_doc)
    doc["recovery"] = {"stall_time_s": 0.0, "escape_distance_m": 1.4}
    ctrl = from_document(doc)
    assert ctrl.recovery == RecoveryParams(stall_time_s=0.0, escape_distance_m=1.4)
    assert ctrl.rollout_config().recovery == ctrl.recovery  # the simulator detours as the file
    save_controller(tmp_path / "c.json", ctrl)
    assert load_controller(tmp_path / "c.json").recovery == ctrl.recovery
    del doc["recovery"]
    assert from_document(doc).recovery == RecoveryParams()  # older files: the defaults


def test_an_inner_wheel_turning_backwards_loads_and_reads_as_a_minus_label(tmp_path):
    """A TFLC whose inner wheel turns backwards at a large error angle (ratio -1: on the spot)
    is a valid file; its rules' reading labels carry the minus sign."""
    base = paper_baseline()
    params = dataclasses.replace(base, tflc_turn_ratio=np.array([0.7, 0.35, -1.0]))
    save_controller(tmp_path / "c.json", ControllerFile.from_params(params, ControllerLimits()))
    back = load_controller(tmp_path / "c.json")
    assert back.tflc.outputs[0].universe == (-0.6, 0.6)
    doc = json.loads((tmp_path / "c.json").read_text())
    rule = _rule(doc, "tflc", {"error_angle": "P", "distance": "VF"})
    assert rule["then"]["LV"] == pytest.approx(-rule["then"]["RV"])
    assert rule["labels"]["LV"] == "-" + rule["labels"]["RV"]


def test_nan_and_infinity_are_refused(tmp_path, baseline_doc):
    text = json.dumps(baseline_doc).replace('"gamma_m": 0.2', '"gamma_m": NaN', 1)
    (tmp_path / "c.json").write_text(text)
    with pytest.raises(ControllerFileError, match="NaN"):
        load_controller(tmp_path / "c.json")


def test_not_json_and_missing_file_are_clear_errors(tmp_path):
    (tmp_path / "c.json").write_text("{not json")
    with pytest.raises(ControllerFileError, match="not valid JSON"):
        load_controller(tmp_path / "c.json")
    with pytest.raises(ControllerFileError, match="cannot read"):
        load_controller(tmp_path / "missing.json")


def test_asymmetric_file_loads_when_it_does_not_claim_symmetry(baseline_doc):
    def edit(d):
        d["symmetric"] = False
        _rule(d, "oaflc", {"obstacle_speed": "M", "relative_position": "L", "deflection": "90"})[
            "then"
        ].update(LV=0.01)

    ctrl = from_document(_broken(baseline_doc, edit))
    assert not ctrl.symmetric


def _write_text(tmp_path, text: str | bytes):
    path = tmp_path / "c.json"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("[" * 100_000 + "]" * 100_000, "nested deeper than 32 levels"),
        ('{"a": ' * 40 + "1" + "}" * 40, "nested deeper than 32 levels"),
        (b'{"format": "fuzzynav-controller", "\xff\xfe": 1}', "not UTF-8 text"),
        ("1" * 5000, "not valid JSON"),  # beyond Python's digit limit for int()
    ],
    ids=["100k-deep", "40-deep", "bad-utf8", "5000-digits"],
)
def test_hostile_files_are_one_line_errors(tmp_path, content, message):
    with pytest.raises(ControllerFileError, match=message) as err:
        load_controller(_write_text(tmp_path, content))
    assert "\n" not in str(err.value) and len(str(err.value)) < 300


def test_a_400_digit_integer_is_refused_naming_the_field(tmp_path, baseline_doc):
    text = json.dumps(baseline_doc).replace('"gamma_m": 0.2', '"gamma_m": ' + "9" * 400, 1)
    with pytest.raises(ControllerFileError, match=r"navigation.gamma_m: .*400 digits") as err:
        load_controller(_write_text(tmp_path, text))
    assert len(str(err.value)) < 200


def test_echoed_values_are_bounded(baseline_doc):
    doc = _broken(baseline_doc, lambda d: d["navigation"].update(gamma_m="x" * 10_000))
    with pytest.raises(ControllerFileError, match="navigation.gamma_m") as err:
        from_document(doc)
    assert len(str(err.value)) < 200


def test_an_asymmetric_file_still_gets_the_steering_sense_check(baseline_doc):
    """``"symmetric": false`` skips the mirror checks, not the steering sense: a TFLC that turns
    away from the target is refused either way."""

    def edit(d):
        d["symmetric"] = False
        for rule in d["tflc"]["rules"]:
            rule["then"]["LV"], rule["then"]["RV"] = rule["then"]["RV"], rule["then"]["LV"]

    with pytest.raises(ControllerFileError, match="steering sense"):
        from_document(_broken(baseline_doc, edit))


@pytest.mark.parametrize(
    ("perception", "field"),
    [
        ({"bogus_key": 1}, "perception.bogus_key"),
        ({"n_slots": 0}, "perception.n_slots"),
        ({"gate_m": "wide"}, "perception.gate_m"),
        ({"gate_m": 10**400}, "perception.gate_m"),
    ],
)
def test_saving_refuses_perception_the_runtime_refuses(tmp_path, perception, field):
    """One validator for both: what save_controller writes, the runtime loads."""
    ctrl = ControllerFile.from_params(paper_baseline(), ControllerLimits(), perception=perception)
    with pytest.raises(ControllerFileError, match=field):
        save_controller(tmp_path / "c.json", ctrl)
    assert not (tmp_path / "c.json").exists()


def test_saved_perception_loads_in_the_runtime(tmp_path):
    from fuzzynav.runtime import Controller

    ctrl = ControllerFile.from_params(paper_baseline(), ControllerLimits(),
                                      perception={"n_slots": 4, "gate_m": 0.7})
    save_controller(tmp_path / "c.json", ctrl)
    runtime = Controller.load(tmp_path / "c.json")
    assert runtime.perception.n_slots == 4 and runtime.perception.gate_m == 0.7


def test_each_tuned_navigation_field_is_checked_as_declared(baseline_doc):
    """0 is refused for exactly the fields whose declaration does not allow it; a negative
    value always; the error names the field (one validator, fuzzynav.validate)."""
    from fuzzynav.params import NAVIGATOR_PARAMS

    for param in NAVIGATOR_PARAMS:
        for value in (0.0, -0.1):
            doc = _broken(baseline_doc, lambda d, n=param.name, v=value: d["navigation"].update(
                {n: v}))
            if value == 0.0 and param.may_be_zero:
                assert getattr(from_document(doc).navigation, param.name) == 0.0
                continue
            with pytest.raises(ControllerFileError, match=rf"^navigation\.{param.name}:? must be"):
                from_document(doc)
