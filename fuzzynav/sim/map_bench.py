"""The floor map in the simulator, timed: the two ray casters, and the closed loop on a map.

1. :func:`bench_map_cast`: one 400-beam scan on a 30 x 30 m warehouse floor scanned at 5 cm
   (``fuzzynav.sim.synthetic_floor``), by the numba grid march and by the exact segment caster
   on the map's cell edges as the simulator chains them (``fuzzynav.sim.gridcast``,
   ``fuzzynav.sim.boundary``), the same poses for both;
2. :func:`bench_map_closed_loop`: closed-loop robot-steps/s of the same batch on that map
   (``type: map`` episodes) and on the built-in warehouse, and their ratio.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from fuzzynav.robot import LidarParams
from fuzzynav.sim.gridcast import cached_segments, march_rays
from fuzzynav.sim.lidar import beam_angles, cast_rays
from fuzzynav.sim.maps import MapOptions, load_map, save_map
from fuzzynav.sim.perception import PerceptionParams
from fuzzynav.sim.planning import OccupancyGrid, sample_free_points
from fuzzynav.sim.rollout import Policy, RolloutConfig, init_state, step
from fuzzynav.sim.scenarios.floor_map import MapParams, generate_map
from fuzzynav.sim.synthetic_floor import FloorLayout, scan_floor
from fuzzynav.sim.world import World

__all__ = ["BENCH_FLOOR", "bench_map_cast", "bench_map_closed_loop", "bench_map_world"]

# 28 x 28 m inside the walls, a metre of unknown around: a 30 x 30 m map at 5 cm.
BENCH_FLOOR = FloorLayout(width_m=28.0, depth_m=28.0, margin_m=1.0, n_columns=4)


def _layout(size_m: float) -> FloorLayout:
    """The bench floor, or a smaller one of ``size_m`` x ``size_m`` for tests."""
    if size_m == 30.0:
        return BENCH_FLOOR
    return replace(BENCH_FLOOR, width_m=size_m - 2.0, depth_m=size_m - 2.0, n_columns=1)


def _bench_map(folder: Path, size_m: float = 30.0) -> Path:
    layout = _layout(size_m)
    values, origin, _ = scan_floor(layout, seed=0)
    return save_map(folder / "bench_floor", values, layout.resolution_m, origin)


def _time(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up (and compilation)
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def bench_map_cast(batch: int = 64, n_beams: int = 400, repeats: int = 3,
                   size_m: float = 30.0) -> dict:
    """CPU microseconds per scan of the grid march and the segment caster (numba both; CPU
    time, not wall time, so that other processes on the machine count less)."""
    with tempfile.TemporaryDirectory() as folder:
        grid = load_map(_bench_map(Path(folder), size_m), MapOptions(speck_max_cells=0))
    return _cast_rows(grid, batch, n_beams, repeats)


def _cast_rows(grid: OccupancyGrid, batch: int, n_beams: int, repeats: int) -> dict:
    lidar = LidarParams(n_beams=n_beams)
    rng = np.random.default_rng(0)
    xy = sample_free_points(grid, batch, 0.3, rng)
    pose = np.concatenate([xy, rng.uniform(-np.pi, np.pi, (batch, 1))], axis=1)
    angles = beam_angles(lidar)
    segs = cached_segments(grid)  # the walls a map world casts against
    walls = np.ascontiguousarray(np.broadcast_to(segs[None], (batch, *segs.shape)))
    valid = np.ones(walls.shape[:2], bool)
    none = np.zeros((batch, 0))

    def march():
        return march_rays(grid, pose, angles, lidar.range_max_m, backend="numba")

    def segments():
        return cast_rays(pose, angles, walls, valid, np.zeros((batch, 0, 2)), none,
                         none.astype(bool), backend="numba")

    t_march, t_segs = _time(march, repeats), _time(segments, repeats)
    h, w = grid.shape
    return {"map_pixels": [w, h], "map_m": [w * grid.resolution_m, h * grid.resolution_m],
            "resolution_m": grid.resolution_m, "n_beams": n_beams,
            "batch": batch, "n_segments": int(len(segs)),
            "grid_march_us_per_scan": 1e6 * t_march / batch,
            "segments_us_per_scan": 1e6 * t_segs / batch}


def bench_map_world(n_episodes: int, folder: Path, seed: int = 0, size_m: float = 30.0
                    ) -> World:
    """``type: map`` episodes on the bench floor: random routes, 2 people, a forklift."""
    params = MapParams(map=str(_bench_map(folder, size_m)), speck_max_cells=2, n_pallets=0,
                       min_route_m=min(10.0, 0.4 * size_m), walk_pool=8,
                       n_forklifts=1 if size_m >= 20.0 else 0)
    return generate_map(params, n_episodes, seed)


def bench_map_closed_loop(policy_factory: Callable[[int, str], Policy], batch: int = 64,
                          n_steps: int = 10, n_beams: int = 400, size_m: float = 30.0) -> dict:
    """CPU robot-steps/s on the bench map and on the warehouse, the same batch and policy."""
    from fuzzynav.sim.bench import bench_world

    with tempfile.TemporaryDirectory() as folder:
        floor = bench_map_world(batch, Path(folder), size_m=size_m)
    warehouse = bench_world(batch, n_moving=3)
    config = RolloutConfig(lidar=LidarParams(n_beams=n_beams),
                           perception=PerceptionParams(n_slots=10), end_on_collision=False,
                           max_time_s=1e6, backend="numba")
    out = {"batch": batch, "steps": n_steps, "n_beams": n_beams}
    for name, world in (("map", floor), ("warehouse", warehouse)):
        policy = policy_factory(batch, "numba")
        state = init_state(config, world)
        rng = np.random.default_rng(0)
        state, _, _ = step(config, world, state, policy, rng)  # warm-up
        t0 = time.process_time()
        for _ in range(n_steps):
            state, _, _ = step(config, world, state, policy, rng)
        out[f"{name}_robot_steps_per_s"] = batch * n_steps / (time.process_time() - t0)
    out["map_over_warehouse"] = out["map_robot_steps_per_s"] / out["warehouse_robot_steps_per_s"]
    return out
