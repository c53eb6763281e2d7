"""The compiled kernels equal the numpy reference to 1e-12; backend selection."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from fuzzynav.robot import LidarParams
from fuzzynav.sim.backend import numba_available, resolve_backend
from fuzzynav.sim.bench import bench_world
from fuzzynav.sim.lidar import beam_angles, cast_rays, scan, sense
from fuzzynav.sim.metrics import clearance
from fuzzynav.sim.noise import ScenarioNoise
from fuzzynav.sim.obstacles import obstacle_state
from fuzzynav.sim.perception import PerceptionParams, TrackState, _associate, detect, perceive
from fuzzynav.sim.world import KIND_CONSTANT_VELOCITY, KIND_PATROL, rectangles_to_segments

needs_numba = pytest.mark.skipif(not numba_available(), reason="numba is not installed "
                                 "(the optional 'fast' extra)")


def _warehouse_scene(batch: int = 6, seed: int = 0):
    world = bench_world(batch, n_moving=5, seed=seed)
    obs = obstacle_state(world.obstacles, 4.0)
    rng = np.random.default_rng(seed)
    pose = np.column_stack([world.start_pose[:, :2] + rng.normal(0.0, 0.3, (batch, 2)),
                            rng.uniform(-4.0, 4.0, batch)])
    return pose, world.walls, world.wall_valid, obs.centre_xy, obs.radius_m, obs.active


@needs_numba
@pytest.mark.parametrize("n_beams", [16, 400])
def test_numba_cast_rays_equals_numpy(n_beams):
    angles = beam_angles(LidarParams(n_beams=n_beams))
    for seed in range(3):
        pose, *rest = _warehouse_scene(seed=seed)
        ref = cast_rays(pose, angles, *rest, backend="numpy")
        fast = cast_rays(pose, angles, *rest, backend="numba")
        assert np.array_equal(np.isinf(ref), np.isinf(fast))
        np.testing.assert_allclose(fast[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=0,
                                   atol=1e-12)




@needs_numba
def test_numba_cast_rays_headings_of_many_turns():
    """Beam windows of a heading far outside (-pi, pi] (the first beam's wrap)."""
    angles = beam_angles(LidarParams(n_beams=400))
    pose, *rest = _warehouse_scene(seed=4)
    pose[:, 2] += np.array([-40.0, -7.0, 9.0, 30.0, 1e4, -3e5])  # [rad]
    ref = cast_rays(pose, angles, *rest, backend="numpy")
    fast = cast_rays(pose, angles, *rest, backend="numba")
    assert np.array_equal(np.isinf(ref), np.isinf(fast))
    np.testing.assert_allclose(fast[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=0, atol=1e-12)


@needs_numba
def test_numba_cast_rays_culls_as_numpy():
    """Racks clockwise and counter-clockwise, seen from outside and from inside one."""
    rects = np.array([[-6.0, -5.0, 7.0, 6.0], [1.0, -1.0, 2.0, 1.0], [-3.0, 2.0, -1.0, 3.0]])
    segs = rectangles_to_segments(rects)
    segs[8:] = segs[8:][::-1, ::-1]  # clockwise
    pose = np.array([[0.0, 0.0, 0.3], [-2.0, 2.5, 2.0], [1.5, 0.2, -1.0], [-5.0, 0.0, 0.0]])
    walls = np.broadcast_to(segs, (4, 12, 2, 2))
    centre = np.array([[[0.0, 3.0]]] * 4)
    args = (pose, beam_angles(LidarParams(n_beams=400)), walls, np.ones((4, 12), bool), centre,
            np.full((4, 1), 0.4), np.ones((4, 1), bool))
    ref = cast_rays(*args, backend="numpy")
    fast = cast_rays(*args, backend="numba")
    assert np.array_equal(np.isinf(ref), np.isinf(fast))
    np.testing.assert_allclose(fast[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=0, atol=1e-12)

@needs_numba
def test_numba_scan_equals_numpy():
    """The same draw, the same noisy ranges: one generator, per-scenario noise, no noise."""
    lidar = LidarParams(n_beams=64, dropout_prob=0.1)
    exact = np.random.default_rng(0).uniform(0.0, 14.0, (6, 64))
    exact[0, :4] = [np.inf, 0.15, 0.1499999, 12.0]
    for make in (lambda: np.random.default_rng(1), lambda: ScenarioNoise([5, 6, 7], 2),
                 lambda: None):
        ref = scan(lidar, exact, make(), backend="numpy")
        fast = scan(lidar, exact, make(), backend="numba")
        np.testing.assert_array_equal(fast, ref)

@needs_numba
@pytest.mark.parametrize("n_beams", [16, 400])
def test_numba_sense_equals_numpy(n_beams):
    """Ray casting and scan in one kernel: the same draw and the same scan as numpy's two calls,
    for one generator, per-scenario noise and no noise."""
    lidar = LidarParams(n_beams=n_beams, dropout_prob=0.05)
    angles = beam_angles(lidar)
    pose, *rest = _warehouse_scene(seed=2)
    for make in (lambda: np.random.default_rng(1), lambda: ScenarioNoise([5, 6, 7], 2),
                 lambda: None):
        ref = scan(lidar, cast_rays(pose, angles, *rest, backend="numpy"), make(),
                   backend="numpy")
        fast = sense(lidar, pose, angles, *rest, make(), backend="numba")
        assert np.array_equal(np.isinf(ref), np.isinf(fast))
        assert np.array_equal(np.sign(ref), np.sign(fast))
        np.testing.assert_allclose(fast[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=0,
                                   atol=1e-12)
        assert np.array_equal(sense(lidar, pose, angles, *rest, make(), backend="numpy"), ref)


@needs_numba
@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_sense_and_clearance_of_live_rows_only(backend):
    """A rollout's ended episodes: their rows read +inf (no return, no contact); the live rows
    and the noise draw are those of the full call, bit for bit."""
    lidar = LidarParams(n_beams=400, dropout_prob=0.05)
    angles = beam_angles(lidar)
    pose, *rest = _warehouse_scene(seed=2)
    live = np.arange(pose.shape[0]) % 3 != 1
    assert live.any() and not live.all()
    full = sense(lidar, pose, angles, *rest, ScenarioNoise([5, 6, 7], 2), backend=backend)
    part = sense(lidar, pose, angles, *rest, ScenarioNoise([5, 6, 7], 2), backend=backend,
                 live=live)
    assert np.array_equal(part[live], full[live])
    assert np.all(part[~live] == np.inf)
    world = bench_world(pose.shape[0], n_moving=4, seed=3)
    obs = obstacle_state(world.obstacles, 2.0, backend="numpy")
    xy = world.start_pose[:, :2] + 0.3
    gap = clearance(world, obs, xy, 0.2, backend=backend)
    gap_live = clearance(world, obs, xy, 0.2, backend=backend, live=live)
    assert np.array_equal(gap_live[live], gap[live])
    assert np.all(gap_live[~live] == np.inf)


@needs_numba
def test_numba_cast_rays_uneven_beams_and_inside_disc():
    pose = np.array([[0.0, 0.0, 0.4], [1.0, 1.0, -2.0]])
    angles = np.array([0.0, 0.3, 2.0, 3.5])  # not an even full turn: no culling
    walls = np.array([[[[-5.0, -2.0], [5.0, -2.0]], [[-3.0, 3.0], [4.0, 3.0]]]] * 2)
    centre = np.array([[[0.1, 0.0], [2.0, 1.0]], [[1.0, 1.2], [-1.0, 0.0]]])
    radius = np.array([[0.5, 0.3], [0.4, 0.2]])  # the first disc contains the sensor
    args = (pose, angles, walls, np.ones((2, 2), bool), centre, radius, np.ones((2, 2), bool))
    np.testing.assert_allclose(cast_rays(*args, backend="numba"),
                               cast_rays(*args, backend="numpy"), rtol=0, atol=1e-12)


def test_backend_selection(monkeypatch):
    monkeypatch.setenv("FUZZYNAV_NUMBA", "0")
    assert resolve_backend() == "numpy"
    assert resolve_backend("numpy") == "numpy"
    monkeypatch.delenv("FUZZYNAV_NUMBA")
    assert resolve_backend() == ("numba" if numba_available() else "numpy")
    with pytest.raises(ValueError, match="backend must be one of"):
        resolve_backend("cuda")
    monkeypatch.setenv("FUZZYNAV_NUMBA", "yes")
    with pytest.raises(ValueError, match="FUZZYNAV_NUMBA"):
        resolve_backend()


def test_importing_the_simulator_does_not_import_numba():
    code = ("import sys, fuzzynav.sim, fuzzynav.sim.perception, fuzzynav.sim.lidar\n"
            "print('numba' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _assert_same_detections(fast, ref) -> None:
    """numba's Detections equal numpy's: flags exactly, geometry to 1e-12."""
    for name in ("valid", "structure"):
        assert np.array_equal(getattr(fast, name), getattr(ref, name)), name
    for name in ("centre_xy", "radius_m", "range_m"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0, atol=1e-12,
                                   err_msg=name)


@needs_numba
@pytest.mark.parametrize("n_beams,gap", [(64, 2), (400, 2), (120, 0)])
def test_numba_detect_equals_numpy(n_beams, gap):
    lidar = LidarParams(n_beams=n_beams, dropout_prob=0.05)
    angles = beam_angles(lidar)
    params = PerceptionParams(n_slots=8, max_gap_beams=gap)
    rng = np.random.default_rng(n_beams)
    for seed in range(3):
        pose, *rest = _warehouse_scene(seed=seed)
        ranges = scan(lidar, cast_rays(pose, angles, *rest, backend="numpy"), rng)
        ranges[0, :5] = np.nan
        ranges[1, :] = np.inf  # an empty scan
        est = pose + rng.normal(0.0, 0.02, pose.shape)
        ref = detect(params, ranges, angles, est, backend="numpy")
        fast = detect(params, ranges, angles, est, backend="numba")
        _assert_same_detections(fast, ref)



@needs_numba
def test_numba_detect_wrapped_angles_equals_numpy():
    """Per-episode beam angles that wrap past 2 pi inside the scan (the link test's modulo)."""
    lidar = LidarParams(n_beams=400, dropout_prob=0.05)
    params = PerceptionParams(n_slots=8)
    rng = np.random.default_rng(1)
    pose, *rest = _warehouse_scene(seed=1)
    angles = beam_angles(lidar)
    ranges = scan(lidar, cast_rays(pose, angles, *rest, backend="numpy"), rng)
    shift = np.linspace(1.0, 5.0, pose.shape[0])[:, None]  # (B, 1) [rad]
    ranges = np.stack([np.roll(r, -int(round(s / (2 * np.pi) * 400))) for r, s in
                       zip(ranges, shift[:, 0], strict=True)])
    wrapped = (angles[None, :] + shift) % (2 * np.pi)  # (B, R), a jump of -2 pi in each row
    est = pose + rng.normal(0.0, 0.02, pose.shape)
    ref = detect(params, ranges, wrapped, est, backend="numpy")
    fast = detect(params, ranges, wrapped, est, backend="numba")
    assert ref.valid.any()
    _assert_same_detections(fast, ref)


@needs_numba
def test_numba_detect_ring_without_a_start_equals_numpy():
    """Every return linked to its predecessor all the way round (a circle about the sensor):
    one cluster from return 0, with and without a gap to bridge."""
    lidar = LidarParams(n_beams=64)
    angles = beam_angles(lidar)
    ranges = np.full((3, 64), 2.0)
    ranges[1, 5] = np.inf  # a bridged dropout
    ranges[2, 0] = np.inf  # ... at beam 0
    pose = np.array([[0.0, 0.0, 0.0], [1.0, -1.0, 0.5], [0.0, 2.0, -2.0]])
    params = PerceptionParams(n_slots=4)
    ref = detect(params, ranges, angles, pose, backend="numpy")
    fast = detect(params, ranges, angles, pose, backend="numba")
    assert ref.valid.all() and ref.structure.all()
    _assert_same_detections(fast, ref)


@needs_numba
def test_numba_detect_breaks_ties_in_scan_order():
    """A noiseless symmetric room: pieces at exactly equal ranges keep the reference's order."""
    lidar = LidarParams(n_beams=400)
    angles = beam_angles(lidar)
    rects = np.array([[-3.0, -3.0, 3.0, 3.0], [1.0, -0.5, 2.0, 0.5], [-2.0, -0.5, -1.0, 0.5]])
    walls = np.broadcast_to(rectangles_to_segments(rects), (2, 12, 2, 2))
    pose = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, np.pi / 2]])
    none = np.zeros((2, 0), bool)
    exact = cast_rays(pose, angles, walls, np.ones((2, 12), bool), np.zeros((2, 0, 2)),
                      np.zeros((2, 0)), none)
    ranges = scan(lidar, exact, None)
    params = PerceptionParams(n_slots=10)
    ref = detect(params, ranges, angles, pose, backend="numpy")
    fast = detect(params, ranges, angles, pose, backend="numba")
    assert len(np.unique(ref.range_m[0])) < 10  # there are ties to break
    assert np.array_equal(fast.range_m, ref.range_m)
    np.testing.assert_allclose(fast.centre_xy, ref.centre_xy, rtol=0, atol=1e-12)

def _assert_tracks_equal(fast, ref):
    for name in ("valid", "structure", "n_updates"):
        assert np.array_equal(getattr(fast, name), getattr(ref, name)), name
    for name in ("centre_xy", "radius_m", "velocity_xy", "cov", "t_last_s"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0, atol=1e-12,
                                   err_msg=name)


def _moving_room(t: float, batch: int = 6):
    """A room with a pillar and three discs walking across it; (pose, walls, ..., active)."""
    room = rectangles_to_segments(np.array([[-4.0, -3.0, 5.0, 4.0], [2.0, 2.0, 2.6, 2.6]]))
    walls = np.broadcast_to(room, (batch, 8, 2, 2))
    offs = np.linspace(0.0, 0.5, batch)[:, None, None]
    centre = (np.array([[1.5, 0.0], [-1.5, 1.0], [0.0, -1.8]]) + offs
              + np.array([[0.0, 0.3], [0.25, 0.0], [-0.2, 0.1]]) * t)
    radius = np.broadcast_to(np.array([0.25, 0.3, 0.2]), (batch, 3))
    pose = np.column_stack([0.1 * t + np.linspace(0, 0.3, batch), np.zeros(batch),
                            0.2 * t + np.linspace(-1, 1, batch)])
    return pose, walls, np.ones((batch, 8), bool), centre, radius, np.ones((batch, 3), bool)


@needs_numba
@pytest.mark.parametrize("n_slots", [3, 10])
def test_numba_associate_equals_numpy(n_slots):
    """Scan after scan of moving discs: each step both kernels update the same tracks."""
    lidar = LidarParams(n_beams=200, dropout_prob=0.05)
    angles = beam_angles(lidar)
    params = PerceptionParams(n_slots=n_slots)
    rng = np.random.default_rng(2)
    ref = TrackState.empty(6, n_slots)
    matched = 0
    for k, t in enumerate(np.cumsum(rng.uniform(0.05, 0.15, 8))):
        pose, *rest = _moving_room(t)
        ranges = scan(lidar, cast_rays(pose, angles, *rest), rng)
        est = pose + rng.normal(0.0, 0.01, pose.shape)
        det = detect(params, ranges, angles, est, backend="numpy")
        times = np.full(6, t)
        times[0] += 0.05 * k  # irregular intervals for one episode
        new = _associate(params, ref, det, times, backend="numpy")
        _assert_tracks_equal(_associate(params, ref, det, times, backend="numba"), new)
        matched += int(((new.n_updates > 1) & ~new.structure).sum())
        ref = new
    assert matched >= 10, matched  # the Kalman branch ran, not only new tracks


@needs_numba
def test_numba_perceive_chain_equals_numpy():
    """Detection and association together, each backend carrying its own tracks."""
    lidar = LidarParams(n_beams=400)
    angles = beam_angles(lidar)
    params = PerceptionParams(n_slots=10)
    rng = np.random.default_rng(4)
    states = {b: TrackState.empty(6, 10) for b in ("numpy", "numba")}
    for k in range(6):
        pose, *rest = _warehouse_scene(seed=k % 2)
        ranges = scan(lidar, cast_rays(pose, angles, *rest), rng)
        for b in states:
            states[b], _ = perceive(params, states[b], ranges, angles, pose, 0.1 * k, backend=b)
        _assert_tracks_equal(states["numba"], states["numpy"])


@needs_numba
def test_numba_obstacle_state_and_clearance_equal_numpy():
    world = bench_world(8, n_moving=6, seed=3)
    obs = world.obstacles  # every other obstacle walks straight on instead of patrolling
    cv = (np.arange(obs.kind.shape[1]) % 2 == 0)[None, :] & obs.valid
    kind = np.where(cv, KIND_CONSTANT_VELOCITY, obs.kind).astype(obs.kind.dtype)
    velocity = np.where(cv[..., None], [0.3, -0.2], obs.velocity_xy)
    t_appear = np.where(cv, 1.5, obs.t_appear_s)  # ... and appears late
    stop_go = (np.arange(obs.kind.shape[1]) % 3 == 0)[None, :]  # ... and some stop and go
    world = replace(world, obstacles=replace(obs, kind=kind, velocity_xy=velocity,
                                             t_appear_s=t_appear,
                                             go_s=np.where(stop_go, 2.5, 0.0) + 0 * obs.go_s,
                                             pause_s=np.where(stop_go, 1.5, 0.0) + 0 * obs.go_s))
    kinds = set(np.unique(world.obstacles.kind[world.obstacles.valid]).tolist())
    assert {KIND_CONSTANT_VELOCITY, KIND_PATROL} <= kinds
    rng = np.random.default_rng(0)
    for t in (0.0, 0.7, 3.0, 17.3, 250.0):
        ref = obstacle_state(world.obstacles, t, backend="numpy")
        fast = obstacle_state(world.obstacles, t, backend="numba")
        assert np.array_equal(fast.active, ref.active)
        for name in ("centre_xy", "velocity_xy"):
            np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0,
                                       atol=1e-12, err_msg=name)
        xy = world.start_pose[:, :2] + rng.normal(0.0, 2.0, (8, 2))
        np.testing.assert_allclose(clearance(world, ref, xy, 0.2, backend="numba"),
                                   clearance(world, ref, xy, 0.2, backend="numpy"), rtol=0,
                                   atol=1e-12)


@needs_numba
def test_numba_detect_large_objects_equals_numpy():
    """Discs of 0.3-0.9 m among walls: short clusters wider than a wall piece are one circle in
    both (the compiled pass merges the pieces it cut), long ones are chains."""
    lidar = LidarParams(n_beams=400, dropout_prob=0.02)
    angles = beam_angles(lidar)
    params = PerceptionParams(n_slots=40)  # the discs too, not only the nearest rack pieces
    rng = np.random.default_rng(7)
    for seed in range(3):
        pose, walls, wall_valid, centre, radius, active = _warehouse_scene(seed=seed)
        radius = rng.uniform(0.3, 0.9, radius.shape)
        ranges = scan(lidar, cast_rays(pose, angles, walls, wall_valid, centre, radius, active,
                                       backend="numpy"), rng)
        ref = detect(params, ranges, angles, pose, backend="numpy")
        fast = detect(params, ranges, angles, pose, backend="numba")
        assert (ref.valid & ~ref.structure & (ref.radius_m > params.max_radius_m)).any()
        _assert_same_detections(fast, ref)
