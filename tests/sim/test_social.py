"""The vectorised Social Force Model against pysocialforce itself, episode by episode."""

from __future__ import annotations

import logging
import os

import numpy as np
import pytest

from fuzzynav.sim.social import SocialForceParams, social_forces, social_step
from fuzzynav.sim.world import rectangles_to_segments


@pytest.fixture(scope="module")
def psf(tmp_path_factory):
    """pysocialforce, imported where its import-time log file can go, its root-logger changes
    undone."""
    root = logging.getLogger()
    level, handlers = root.level, list(root.handlers)
    here = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("pysocialforce"))
    try:
        import pysocialforce
    finally:
        os.chdir(here)
        for h in root.handlers[:]:
            if h not in handlers:
                root.removeHandler(h)
                h.close()
        root.setLevel(level)
    return pysocialforce


def _random_episode(rng, k: int):
    """Agents in a 10 x 8 room with two racks: positions, velocities, goals, groups."""
    rects = np.array([[0.0, 0.0, 10.0, 8.0], [2.0, 3.0, 6.0, 4.0], [7.0, 1.0, 8.0, 6.0]])
    segs = rectangles_to_segments(rects)
    pos = rng.uniform([0.5, 0.5], [9.5, 7.5], (k + 1, 2))
    vel = rng.normal(0.0, 0.3, (k + 1, 2))
    goal = rng.uniform([0.5, 0.5], [9.5, 7.5], (k, 2))
    goal[0] = pos[0] + [0.1, 0.05]  # one within the goal threshold
    social = rng.random(k) < 0.7
    social[:3] = True
    group = np.full(k, -1)
    group[1:3] = 0  # a pair
    group[3:6] = np.where(social[3:6], 1, -1)  # and a three (where they are reactive)
    pos[2] = pos[1] + [0.3, 0.2]  # a pair member within the repulsion threshold
    desired = rng.uniform(0.1, 1.2, k)
    return segs, pos, vel, goal, social, group, desired


def _reference(psf, tmp_path, segs, pos, vel, goal, social, group, desired, radius, dt):
    """pysocialforce's forces and one step, every agent (the robot last, its goal ahead)."""
    k = len(goal)
    robot_goal = pos[k] + vel[k] + [1e-3, 0.0]
    state = np.hstack([pos, vel, np.vstack([goal, robot_goal])])
    groups = [list(np.flatnonzero(group == g)) for g in np.unique(group[group >= 0])]
    config = tmp_path / "sfm.toml"
    config.write_text(f"step_width = {dt}\nagent_radius = {radius}\n")
    lines = [(s[0, 0], s[1, 0], s[0, 1], s[1, 1]) for s in segs]
    sim = psf.Simulator(state.copy(), groups=groups, obstacles=lines, config_file=str(config))
    sim.peds.max_speeds = np.append(desired, 1.0)
    force = sim.compute_forces()
    sim.step_once()
    return force, sim.peds.state[:, :2].copy(), sim.peds.state[:, 2:4].copy()


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("seed", range(4))
def test_forces_and_step_equal_pysocialforce_on_random_states(psf, tmp_path, seed, backend):
    rng = np.random.default_rng(seed)
    params = SocialForceParams()
    batch, k, radius, dt = 3, 7, 0.3, 0.1
    episodes = [_random_episode(rng, k) for _ in range(batch)]
    segs = np.stack([e[0] for e in episodes])
    pos, vel, goal = (np.stack([e[i] for e in episodes]) for i in (1, 2, 3))
    social, group, desired = (np.stack([e[i] for e in episodes]) for i in (4, 5, 6))
    # The groups only bind the reactive ones (pysocialforce is given the same lists).
    group = np.where(social, group, -1)
    agent = np.ones((batch, k + 1), bool)
    force = social_forces(params, pos, vel, agent, social, goal, desired, np.full((batch, k),
                          radius), group, segs, np.ones(segs.shape[:2], bool), backend)
    new_pos, new_vel = social_step(params, pos[:, :k], vel[:, :k], force, goal, desired, dt)
    for b in range(batch):  # the loop reference: one pysocialforce scene per episode
        ref_f, ref_pos, ref_vel = _reference(psf, tmp_path, segs[b], pos[b], vel[b], goal[b],
                                             social[b], group[b], desired[b], radius, dt)
        rows = np.flatnonzero(social[b])
        np.testing.assert_allclose(force[b, rows], ref_f[rows], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(new_pos[b, rows], ref_pos[rows], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(new_vel[b, rows], ref_vel[rows], rtol=1e-9, atol=1e-9)
        assert np.all(force[b, ~social[b]] == 0)


def test_absent_agents_exert_no_force():
    params = SocialForceParams()
    pos = np.array([[[0.0, 0.0], [0.5, 0.0], [50.0, 50.0]]])
    vel = np.zeros((1, 3, 2))
    goal = np.array([[[5.0, 0.0], [5.0, 0.0]]])
    args = (np.array([[True, False]]), goal, np.full((1, 2), 0.5), np.full((1, 2), 0.3),
            np.full((1, 2), -1), np.zeros((1, 1, 2, 2)), np.zeros((1, 1), bool))
    with_b = social_forces(params, pos, vel, np.array([[True, True, True]]), *args)
    without = social_forces(params, pos, vel, np.array([[True, False, True]]), *args)
    alone = social_forces(params, pos[:, [0, 2, 2]], vel, np.array([[True, False, False]]), *args)
    np.testing.assert_allclose(without, alone, atol=1e-12)  # the far agent: e-88
    assert with_b[0, 0, 0] < without[0, 0, 0]  # b ahead pushes a back


def test_params_name_the_field():
    with pytest.raises(ValueError, match="social.gamma"):
        SocialForceParams(gamma=0.0)
