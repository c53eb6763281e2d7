"""The map's walls as segments, the grid ray march and the map clearance, held to each other
and to plain loops on a noisy, slightly rotated map."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fuzzynav.sim.backend import numba_available
from fuzzynav.sim.gridcast import (
    grid_segments,
    map_clearance,
    march_rays,
    march_rays_loop,
)
from fuzzynav.sim.lidar import cast_rays
from fuzzynav.sim.planning import OccupancyGrid, sample_free_points

BACKENDS = ["numpy", "numba"] if numba_available() else ["numpy"]


def _noisy_map(seed: int = 0) -> OccupancyGrid:
    """A 6 x 5 m room a degree off the grid's axes with a rack, rack legs, specks and a
    rotated origin: what a SLAM map looks like, small."""
    rng = np.random.default_rng(seed)
    tilt = math.radians(1.0)
    c, s = math.cos(tilt), math.sin(tilt)

    def turn(p):
        p = np.asarray(p, float)
        return np.stack([c * p[..., 0] - s * p[..., 1], s * p[..., 0] + c * p[..., 1]], -1)

    room = turn([[0.3, 0.3], [5.7, 0.3], [5.7, 4.7], [0.3, 4.7]])
    walls = np.stack([room, np.roll(room, -1, axis=0)], 1)  # (4, 2, 2)
    legs = turn(np.array([[1.5 + 0.6 * k, 2.5] for k in range(6)]))
    rack = turn(np.array([[1.5, 3.2], [4.5, 3.2]]))[None]
    base = OccupancyGrid.rasterise([0.0, 0.0, 6.0, 5.0], 0.05,
                                   segments=np.concatenate([walls, rack]))
    occ = base.occupied.copy()
    for x, y in legs:
        occ[int(y / 0.05), int(x / 0.05)] = True
    free = np.argwhere(~occ)
    specks = free[rng.choice(len(free), 40, replace=False)]
    occ[specks[:, 0], specks[:, 1]] = True
    return OccupancyGrid(occ, 0.05, (1.0, -2.0), 0.3)


def _poses(grid, n, seed=1):
    rng = np.random.default_rng(seed)
    xy = sample_free_points(grid, n, 0.05, rng)
    return np.concatenate([xy, rng.uniform(-np.pi, np.pi, (n, 1))], axis=1)


def test_segments_are_the_cell_edges_and_merged():
    occ = np.zeros((4, 5), bool)
    occ[1:3, 1:4] = True  # a 2 x 3 block in a 4 x 5 grid
    segs = grid_segments(OccupancyGrid(occ, 1.0))
    # The grid's border (4 runs) and the block's four sides, each one merged segment.
    lengths = sorted(np.hypot(*(segs[:, 1] - segs[:, 0]).T).tolist())
    assert lengths == [2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 5.0, 5.0]


@pytest.mark.parametrize("backend", BACKENDS)
def test_march_equals_the_segment_caster_and_the_loop(backend):
    grid = _noisy_map()
    pose = _poses(grid, 6)
    angles = np.arange(64) * (2 * np.pi / 64) + 0.0123  # off the corners' exact diagonals
    marched = march_rays(grid, pose, angles, 4.0, backend=backend)  # (B, R)
    segs = grid_segments(grid)
    b = pose.shape[0]
    exact = cast_rays(pose, angles, np.broadcast_to(segs[None], (b, *segs.shape)),
                      np.ones((b, len(segs)), bool), np.zeros((b, 0, 2)), np.zeros((b, 0)),
                      np.zeros((b, 0), bool), backend="numpy")
    exact = np.where(exact <= 4.0, exact, np.inf)
    assert np.isfinite(marched).mean() > 0.5
    finite = np.isfinite(exact)
    assert np.array_equal(np.isfinite(marched), finite)
    assert np.max(np.abs(marched[finite] - exact[finite])) < 1e-9
    loop = np.array([[march_rays_loop(grid, x, y, th + a, 4.0) for a in angles]
                     for x, y, th in pose])
    assert np.array_equal(np.isfinite(loop), finite)
    assert np.max(np.abs(loop[finite] - marched[finite])) < 1e-9


def _clearance_loop(grid: OccupancyGrid, xy: np.ndarray) -> float:
    """Distance from a point to every occupied cell's square and the border, one by one."""
    u, v = grid.world_to_local(xy) / grid.resolution_m
    h, w = grid.shape
    best = min(u, v, w - u, h - v)  # the outside
    for i, j in np.argwhere(grid.occupied):
        gx = max(j - u, 0.0, u - (j + 1))
        gy = max(i - v, 0.0, v - (i + 1))
        best = min(best, math.hypot(gx, gy))
    return best * grid.resolution_m


@pytest.mark.parametrize("backend", BACKENDS)
def test_map_clearance_equals_the_loop(backend):
    grid = _noisy_map(seed=2)
    xy = _poses(grid, 12, seed=3)[:, :2]
    got = map_clearance(grid, xy, backend=backend)
    want = np.array([_clearance_loop(grid, p) for p in xy])
    assert np.max(np.abs(got - want)) < 1e-9
    # Inside an occupied cell: zero.
    cell = np.argwhere(grid.occupied)[0]
    assert map_clearance(grid, grid.cell_to_world(cell)[None], backend=backend)[0] == 0.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_march_equals_the_segments_on_the_shipped_floor_map(backend):
    from fuzzynav.sim.maps import MapOptions, load_map

    grid = load_map("configs/maps/floor.yaml", MapOptions(speck_max_cells=2))
    pose = _poses(grid, 4, seed=7)
    angles = np.arange(90) * (2 * np.pi / 90) + 0.0071
    marched = march_rays(grid, pose, angles, 12.0, backend=backend)
    segs = grid_segments(grid)
    exact = cast_rays(pose, angles, np.broadcast_to(segs[None], (4, *segs.shape)),
                      np.ones((4, len(segs)), bool), np.zeros((4, 0, 2)), np.zeros((4, 0)),
                      np.zeros((4, 0), bool), backend="numpy")
    exact = np.where(exact <= 12.0, exact, np.inf)
    finite = np.isfinite(exact)
    assert np.array_equal(np.isfinite(marched), finite) and finite.mean() > 0.9
    assert np.max(np.abs(marched[finite] - exact[finite])) < 1e-9
    x, y, th = pose[0]
    loop = np.array([march_rays_loop(grid, x, y, th + a, 12.0) for a in angles])
    assert np.max(np.abs(loop[finite[0]] - marched[0][finite[0]])) < 1e-9
