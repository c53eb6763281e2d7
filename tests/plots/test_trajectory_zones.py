"""The trajectory pictures draw the zones the navigator tests (``controllers/zones.py``),
swept fraction and max(perceived radius, R_o) included."""

from __future__ import annotations

import dataclasses

import numpy as np

from fuzzynav.controller_file import ControllerFile
from fuzzynav.controllers import paper_baseline
from fuzzynav.controllers.navigator import MODE_OAFLC
from fuzzynav.controllers.zones import along_lateral, navigator_zones
from fuzzynav.params import ControllerLimits
from fuzzynav.robot import LidarParams
from fuzzynav.sim.perception import PerceptionParams
from fuzzynav.sim.policies import navigator_policy
from fuzzynav.sim.rollout import RolloutConfig, rollout
from fuzzynav.sim.scenarios import get_scenario


def _outline_gap(outline: np.ndarray, pose: np.ndarray, r1: float, x: float, r2: float
                 ) -> np.ndarray:
    """Signed distance of outline points to the hull of disc(P, r1) and disc(P + x, r2) [m]:
    0 on its boundary."""
    along, lateral = along_lateral(outline, pose[:2], pose[2])
    lam = np.linspace(0.0, 1.0, 2001)[:, None]
    return (np.hypot(along[None] - lam * x, lateral[None]) - (r1 + lam * (r2 - r1))).min(axis=0)


def test_drawn_zones_are_the_navigators_with_a_swept_fraction(tmp_path) -> None:
    from fuzzynav.plots.trajectory import plot_episode

    params = dataclasses.replace(paper_baseline(), swept_fraction=np.array(0.306),
                                 obstacle_radius_m=np.array(0.3))
    file = ControllerFile.from_params(params, ControllerLimits(),
                                      lidar=LidarParams(n_beams=64),
                                      perception={"n_slots": 4})
    nav = file.navigator()
    config = file.rollout_config(RolloutConfig(max_time_s=20.0, record=True))
    assert config.perception == PerceptionParams(n_slots=4, range_min_m=0.15, range_max_m=12.0)
    world = get_scenario("paper_b")(1)
    result = rollout(world, navigator_policy(nav, "numpy"), config, rng=0)
    tr = result.trajectory
    modes = tr.mode[0]
    first = int(np.argmax(modes == MODE_OAFLC))
    assert modes[first] == MODE_OAFLC and first > 0
    fig = plot_episode(world, tr, 0, tmp_path / "zones.png", zones=nav)
    ax = fig.axes[0]
    safe = [ln for ln in ax.lines if ln.get_gid() == "safe-zone"]
    avoid = [ln for ln in ax.lines if ln.get_gid() == "avoiding-zone"]
    assert safe and avoid
    # The first zones drawn are those of the first switch to the OAFLC, for the obstacle it
    # avoided: recompute them from zones.py with what the navigator perceived.
    fed = nav.inputs(tr.est_pose[:, first], tr.est_speed_mps[:, first],
                     world.waypoints[:, 0], tr.perceived[first])
    k = int(fed.obstacle[0])
    seen = tr.perceived[first]
    radius, r1, x, r2_safe, r2_avoid = navigator_zones(
        seen.radius_m[0, k], np.hypot(*seen.velocity_xy[0, k]),
        max(tr.est_speed_mps[0, first], 0.0), nav.robot_radius_m, 0.2, 2.0, 0.3, 0.306,
        nav.obstacle_speed_max_mps)
    assert radius == max(seen.radius_m[0, k], 0.3)
    assert r2_safe > 0.3 * 2.0 and r2_safe == 0.3 * 2.0 + 0.306 * r1  # grown by kappa R1
    pose = tr.est_pose[0, first]
    for line, r2 in ((safe[0], r2_safe), (avoid[0], r2_avoid)):
        drawn = np.asarray(line.get_xydata())
        gap = _outline_gap(drawn, pose, float(r1), float(x), float(r2))
        assert np.abs(gap).max() < 2e-3, np.abs(gap).max()
        # and not the zone without the swept fraction
        assert np.abs(_outline_gap(drawn, pose, float(r1), float(x),
                                   float(r2 - 0.306 * r1))).max() > 0.05
