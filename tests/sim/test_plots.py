"""The scenario picture and the GIF are written; the simulator never imports matplotlib."""

from __future__ import annotations

import subprocess
import sys

from fuzzynav.robot import LidarParams
from fuzzynav.sim.policies import go_to_target_policy
from fuzzynav.sim.rollout import RolloutConfig, rollout
from fuzzynav.sim.scenarios import get_scenario


def test_png_and_gif(tmp_path):
    from fuzzynav.plots.trajectory import animate_episode, plot_episode

    world = get_scenario("paper_b")(1)
    config = RolloutConfig(lidar=LidarParams(n_beams=32), record=True, max_time_s=15.0)
    out = rollout(world, go_to_target_policy(), config, rng=0)
    plot_episode(world, out.trajectory, 0, tmp_path / "b.png", title="paper_b")
    animate_episode(world, out.trajectory, tmp_path / "b.gif", stride=20)
    assert (tmp_path / "b.png").stat().st_size > 10_000
    assert (tmp_path / "b.gif").read_bytes()[:3] == b"GIF"


def test_simulator_and_perception_import_without_matplotlib():
    code = ("import sys, fuzzynav.sim, fuzzynav.sim.rollout, fuzzynav.sim.scenarios, "
            "fuzzynav.sim.perception; assert 'matplotlib' not in sys.modules; "
            "assert 'scipy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
