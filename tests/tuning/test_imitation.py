"""The demonstration-fitted warm start (``controller.imitate``)."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzynav.params import ParamCodec
from tuning.config import ConfigError, config_from_data
from tuning.imitation import demonstration
from tuning.objective import controller_limits, start_vector


def _config(tmp_path, imitate):
    return config_from_data(
        {
            "name": "imitate",
            "results_dir": str(tmp_path),
            "scenarios": {
                "generators": [{"type": "paper_c"}, {"type": "paper_b"}],
                "train": {"count": 2, "seed": 0},
                "validation": {"count": 2, "seed": 1},
                "test": {"count": 2, "seed": 2},
            },
            "lidar": {"n_beams": 120},
            "simulation": {"max_time_s": 25.0},
            "controller": {"imitate": imitate, "imitate_scenarios": 2},
        }
    )


def test_imitating_the_start_controller_gives_it_back(tmp_path):
    """The paper baseline fitted to its own driving keeps its consequents."""
    config = _config(tmp_path, "paper")
    fitted = ParamCodec(controller_limits(config)).decode(start_vector(config))
    plain = ParamCodec(controller_limits(config)).decode(start_vector(_config(tmp_path, None)))
    np.testing.assert_allclose(fitted.oaflc_side_speed, plain.oaflc_side_speed, atol=1e-4)
    np.testing.assert_allclose(fitted.tflc_outer_speed, plain.tflc_outer_speed, atol=1e-4)


def test_the_demonstration_is_read_through_the_start_controllers_zones(tmp_path):
    config = _config(tmp_path, "straight")
    codec = ParamCodec(controller_limits(config))
    demo = demonstration(config, codec.decode(start_vector(_config(tmp_path, None))), codec.limits)
    assert len(demo["tflc"]) > 100 and len(demo["oaflc"]) > 0  # both controllers are taught
    assert demo["tflc"].shape[1] == 2 and demo["oaflc"].shape[1] == 3
    assert len(demo["tflc"]) == len(demo["tflc_w"]) and len(demo["oaflc"]) == len(demo["oaflc_w"])


def test_imitating_straight_to_goal_changes_the_warm_start(tmp_path):
    x = start_vector(_config(tmp_path, "straight"))
    x0 = start_vector(_config(tmp_path, None))
    assert np.all((x >= 0) & (x <= 1)) and not np.allclose(x, x0)


def test_unknown_baseline_names_the_field(tmp_path):
    with pytest.raises(ConfigError, match="controller.imitate"):
        start_vector(_config(tmp_path, "teleport"))
