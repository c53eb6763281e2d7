"""The map's walls as closed chains: the same cell edges as the plain list, oriented and
chained; the compiled lidar's culling on them held to the numpy reference bit for bit and to
the grid march (the DDA reference) on the shipped floor map."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fuzzynav.robot import LidarParams
from fuzzynav.sim.backend import numba_available
from fuzzynav.sim.boundary import boundary_loops, boundary_segments
from fuzzynav.sim.gridcast import cached_segments, grid_segments, march_rays_loop
from fuzzynav.sim.lidar import beam_angles, cast_rays, sense
from fuzzynav.sim.maps import MapOptions, load_map
from fuzzynav.sim.planning import OccupancyGrid, sample_free_points

needs_numba = pytest.mark.skipif(not numba_available(), reason="numba is not installed "
                                 "(the optional 'fast' extra)")


def _ragged_grid(seed: int = 0) -> OccupancyGrid:
    """A 4 x 3 m room at 5 cm with random specks, cells touching only at a corner, a wall with
    one-cell bumps, and a rotated origin."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((60, 80), bool)
    occ[:, :2] = occ[:, -2:] = occ[:2] = occ[-2:] = True
    occ[30, 10:60] = True
    occ[31, 10:60:3] = True  # bumps
    occ[10, 10] = occ[11, 11] = True  # a corner shared by two cells
    cells = rng.integers(0, occ.size, 60)
    occ.flat[cells] = True
    return OccupancyGrid(occ, 0.05, (1.0, -2.0), 0.3)


def _unit_edges(segs: np.ndarray, grid: OccupancyGrid) -> set[tuple]:
    """Each segment (grid-aligned) cut into its unit cell edges, as sets of end vertices."""
    uv = np.rint(grid.world_to_local(segs) / grid.resolution_m).astype(int)  # (S, 2, 2)
    out = set()
    for a, b in uv:
        n = int(np.abs(b - a).sum())
        step = (b - a) // max(n, 1)
        for k in range(n):
            p, q = a + k * step, a + (k + 1) * step
            out.add(frozenset([tuple(p), tuple(q)]))
    return out


def test_loops_hold_every_cell_edge_once_oriented_and_chained():
    grid = _ragged_grid()
    segs = boundary_segments(grid)
    plain = grid_segments(grid)
    assert _unit_edges(segs, grid) == _unit_edges(plain, grid)
    assert len(segs) <= len(plain) + len(boundary_loops(grid.occupied))
    # Occupied on the right of every side: the cell just right of its middle is occupied, the
    # one just left free (the outside of the grid counts as occupied).
    uv = grid.world_to_local(segs) / grid.resolution_m
    mid, d = uv.mean(axis=1), uv[:, 1] - uv[:, 0]
    d = d / np.hypot(*d.T)[:, None]
    normal = np.stack([d[:, 1], -d[:, 0]], -1)  # to the right
    h, w = grid.shape

    def occupied(p):
        j, i = np.floor(p).astype(int).T
        inside = (0 <= i) & (i < h) & (0 <= j) & (j < w)
        return ~inside | grid.occupied[np.clip(i, 0, h - 1), np.clip(j, 0, w - 1)]

    assert occupied(mid + 0.5 * normal).all() and not occupied(mid - 0.5 * normal).any()
    # Chained: within a loop each side starts where the one before ends; each loop closes.
    start = 0
    for loop in boundary_loops(grid.occupied):
        part = segs[start:start + len(loop)]
        assert np.array_equal(part[1:, 0], part[:-1, 1]) and np.array_equal(part[0, 0],
                                                                            part[-1, 1])
        start += len(loop)
    assert start == len(segs)


def test_a_block_is_one_loop_of_four_sides():
    occ = np.zeros((4, 5), bool)
    occ[1:3, 1:4] = True
    loops = boundary_loops(occ)
    assert sorted(len(lp) for lp in loops) == [4, 4]  # the block and the room inside the border
    block = next(lp for lp in loops if lp.min() > 0)
    assert {tuple(p) for p in block} == {(1, 1), (4, 1), (4, 3), (1, 3)}


def _scene(grid: OccupancyGrid, batch: int, seed: int):
    rng = np.random.default_rng(seed)
    xy = sample_free_points(grid, batch, 0.05, rng)
    pose = np.concatenate([xy, rng.uniform(-np.pi, np.pi, (batch, 1))], axis=1)
    pose[-1, 2] += 1e4  # a heading of many turns
    cell = np.argwhere(grid.occupied)[len(np.argwhere(grid.occupied)) // 2]
    pose[0, :2] = grid.cell_to_world(cell)  # inside an occupied cell
    segs = cached_segments(grid)
    walls = np.broadcast_to(segs[None], (batch, *segs.shape))
    centre = xy[::-1, None] + rng.normal(0.0, 0.5, (batch, 2, 2))
    return (pose, walls, np.ones((batch, len(segs)), bool), centre, np.full((batch, 2), 0.3),
            np.ones((batch, 2), bool))


@needs_numba
@pytest.mark.parametrize("n_beams", [16, 400, 1000])
def test_numba_casts_the_map_as_numpy_bit_for_bit(n_beams):
    """The compiled caster skips segments out of reach and tests the beams inside each
    segment's span alone; the ranges are the reference's exactly, noisy or not."""
    grid = _ragged_grid(seed=1)
    lidar = LidarParams(n_beams=n_beams, range_max_m=2.0, dropout_prob=0.05)
    angles = beam_angles(lidar)
    scene = _scene(grid, 6, seed=2)
    ref = cast_rays(scene[0], angles, *scene[1:], backend="numpy")
    assert np.isfinite(ref).all()
    assert np.array_equal(cast_rays(scene[0], angles, *scene[1:], backend="numba"), ref)
    for make in (lambda: np.random.default_rng(3), lambda: None):
        want = sense(lidar, scene[0], angles, *scene[1:], make(), backend="numpy")
        got = sense(lidar, scene[0], angles, *scene[1:], make(), backend="numba")
        assert np.array_equal(got, want)
        assert np.isinf(want).mean() > 0.1  # some of the room is beyond range_max_m


@needs_numba
def test_bearing_is_within_its_stated_error():
    """The compiled windows' bearing (the culling's margin is 50 times its error)."""
    from fuzzynav.sim._numba import _TIGHT_MARGIN_RAD, _bearing

    rng = np.random.default_rng(0)
    xy = rng.normal(0.0, 1.0, (20000, 2)) * np.exp(rng.uniform(-20, 5, (20000, 1)))
    xy = np.concatenate([xy, [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [1.0, 1.0],
                              [1.0, math.tan(math.pi / 8)], [-3.0, -3.0]]])
    got = np.array([_bearing.py_func(y, x) for x, y in xy])
    assert np.max(np.abs(got - np.arctan2(xy[:, 1], xy[:, 0]))) < 2e-7 < _TIGHT_MARGIN_RAD / 50


@pytest.mark.parametrize("backend", ["numpy", "numba"] if numba_available() else ["numpy"])
def test_the_chained_walls_match_the_grid_march_on_the_shipped_floor_map(backend):
    """The DDA march on the cells (the plain reference) and the lidar on the chained walls,
    each backend's, give the same ranges on a real-looking scanned floor."""
    grid = load_map("configs/maps/floor.yaml", MapOptions(speck_max_cells=2))
    rng = np.random.default_rng(7)
    xy = sample_free_points(grid, 4, 0.2, rng)
    pose = np.concatenate([xy, rng.uniform(-np.pi, np.pi, (4, 1))], axis=1)
    lidar = LidarParams(n_beams=400)
    angles = beam_angles(lidar)  # the even full turn: the culled path
    segs = cached_segments(grid)
    exact = cast_rays(pose, angles, np.broadcast_to(segs[None], (4, *segs.shape)),
                      np.ones((4, len(segs)), bool), np.zeros((4, 0, 2)), np.zeros((4, 0)),
                      np.zeros((4, 0), bool), backend=backend)
    exact = np.where(exact <= lidar.range_max_m, exact, np.inf)
    dda = np.array([[march_rays_loop(grid, x, y, th + a, lidar.range_max_m) for a in angles]
                    for x, y, th in pose])
    finite = np.isfinite(dda)
    # Away from exact cell corners (the beams here are generic), the same to rounding.
    assert finite.mean() > 0.8 and np.array_equal(np.isfinite(exact), finite)
    assert np.max(np.abs(exact[finite] - dda[finite])) < 1e-9
