"""The real objective: the simulator behind the codec, its warm start and its exporter."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzynav.controller_file import ControllerFile, save_controller
from fuzzynav.controllers import paper_baseline
from fuzzynav.params import ParamCodec
from fuzzynav.runtime import Controller
from tuning.config import config_from_data
from tuning.objective import build_objective, controller_limits


def _config(tmp_path, **extra):
    data = {
        "name": "tiny",
        "results_dir": str(tmp_path / "results"),
        "scenarios": {
            "generators": [{"type": "paper_a"}, {"type": "paper_c"}],
            "train": {"count": 2, "seed": 0},
            "validation": {"count": 2, "seed": 1},
            "test": {"count": 2, "seed": 2},
        },
        "lidar": {"n_beams": 90},
        "simulation": {"max_time_s": 6.0},
        "search": {"population": 4, "generations": 1},
        **extra,
    }
    return config_from_data(data)


def test_evaluation_of_a_population(tmp_path):
    objective = build_objective(_config(tmp_path))
    codec = ParamCodec(controller_limits(objective.config))
    assert objective.names == codec.names
    np.testing.assert_allclose(objective.x0, codec.encode(paper_baseline()), atol=1e-12)
    X = np.vstack([objective.x0, np.random.default_rng(0).random(codec.dim)])
    ev = objective.evaluate(X, seed=5)
    assert ev.values.shape == (2,) and np.all(np.isfinite(ev.values))
    for name in ("path_ratio", "collision", "timeout", "clearance_m", "arrived"):
        assert ev.metrics[name].shape == (2, 2)
    # 6 s is too short for either route: every episode times out, none collides at the start.
    assert ev.metrics["timeout"].all()
    assert np.all(ev.metrics["path_ratio"] > 0.5)  # charged for the distance left


def test_one_and_two_processes_give_the_same_metrics(tmp_path):
    one = build_objective(_config(tmp_path))
    two = build_objective(_config(tmp_path, n_jobs=2))
    X = np.vstack([one.x0, np.clip(one.x0 + 0.1, 0, 1), np.clip(one.x0 - 0.1, 0, 1)])
    a, b = one.evaluate(X, seed=3), two.evaluate(X, seed=3)
    for name in a.metrics:
        np.testing.assert_array_equal(a.metrics[name], b.metrics[name])


def test_randomised_one_and_two_processes_give_the_same_metrics(tmp_path):
    """Each scenario draws its robot from its own seed: the split over processes changes
    nothing, and the draws do change the episodes."""
    randomize = {"range_noise_std_m": [0.0, 0.03], "dropout_prob": [0.0, 0.05],
                 "mount_offset_deg": [-2.0, 2.0], "wheel_slip_std": [0.0, 0.05],
                 "encoder_jitter_ticks": [0.0, 1.0], "wheel_accel_factor": [0.5, 1.0],
                 "command_latency_s": [0.0, 0.1], "n_beams": [60, 120]}
    sim = {"max_time_s": 6.0, "randomize": randomize}
    one = build_objective(_config(tmp_path, simulation=sim))
    two = build_objective(_config(tmp_path, simulation=sim, n_jobs=2))
    nominal = build_objective(_config(tmp_path))
    X = np.vstack([one.x0, np.clip(one.x0 + 0.1, 0, 1), np.clip(one.x0 - 0.1, 0, 1)])
    a, b, c = one.evaluate(X, seed=3), two.evaluate(X, seed=3), nominal.evaluate(X, seed=3)
    for name in a.metrics:
        np.testing.assert_array_equal(a.metrics[name], b.metrics[name])
    assert not np.array_equal(a.metrics["path_ratio"], c.metrics["path_ratio"])


def test_candidates_share_the_scenarios_and_their_noise(tmp_path):
    objective = build_objective(_config(tmp_path))
    X = np.vstack([objective.x0] * 3)
    ev = objective.evaluate(X, seed=7)
    for name, values in ev.metrics.items():
        np.testing.assert_array_equal(values[0], values[1], err_msg=name)
        np.testing.assert_array_equal(values[0], values[2], err_msg=name)


def test_export_writes_a_controller_the_runtime_loads(tmp_path):
    objective = build_objective(_config(tmp_path))
    path = tmp_path / "controller.json"
    objective.export(objective.x0, path)
    ctrl = Controller.load(path)
    assert ctrl.file.provenance["config"]["name"] == "tiny"
    assert ctrl.lidar.n_beams == 90
    np.testing.assert_allclose(ctrl.file.provenance["parameters"]["unit_vector"], objective.x0)


def test_start_from_a_controller_file(tmp_path):
    codec = ParamCodec()
    params = codec.decode(np.random.default_rng(1).random(codec.dim))
    path = tmp_path / "start.json"
    save_controller(path, ControllerFile.from_params(params, codec.limits))
    objective = build_objective(_config(tmp_path, controller={"start": str(path)}))
    np.testing.assert_allclose(
        codec.decode(objective.x0).tflc_outer_speed, params.tflc_outer_speed, atol=1e-6
    )


def test_unknown_simulation_key_names_the_field(tmp_path):
    with pytest.raises(ValueError, match="simulation.max_time"):
        _config(tmp_path, simulation={"max_time": 5})


def test_pictures_of_the_chosen_controller(tmp_path):
    objective = build_objective(_config(tmp_path))
    paths = objective.draw(np.clip(objective.x0 + 0.05, 0, 1), tmp_path, test_seed=2)
    names = sorted(p.name for p in paths)
    assert "membership.png" in names and "rules.png" in names
    assert {"test_0_tuned.png", "test_0_start.png"} <= set(names)
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_a_held_out_family_stays_out_of_training_and_is_reported_by_family(tmp_path):
    import json

    from tuning.run import run_tuning

    config = _config(tmp_path, search={"population": 4, "generations": 1, "n_validate": 1})
    config = config_from_data({**_data(config), "scenarios": {
        **_data(config)["scenarios"], "held_out": ["paper_c"],
        "test": {"count": 4, "seed": 2}}})
    objective = build_objective(config)
    ev = objective.evaluate(np.vstack([objective.x0] * 2), seed=5)
    assert set(ev.kinds.tolist()) == {0}  # training draws paper_a only
    result = run_tuning(config, objective, progress=False)
    metrics = json.loads((result.run_dir / "metrics.json").read_text())
    fam = metrics["test"]["by_family"]
    assert fam["paper_c"]["held_out"] and not fam["paper_a"]["held_out"]
    assert fam["paper_a"]["n_scenarios"] == fam["paper_c"]["n_scenarios"] == 2
    for who in ("tuned", "baseline"):
        whole = metrics["test"][who]["success"]
        assert np.mean([fam[f][who]["success"] for f in fam]) == pytest.approx(whole)
    assert "| paper_c (held out of tuning) | tuned | 2 |" in (
        result.run_dir / "report.md").read_text()


def _data(config):
    from tuning.config import to_data

    return to_data(config)
