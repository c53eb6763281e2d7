"""Occupancy grids and route planning: frames, rasterising, clearance, routes and refusals."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzynav.sim.planning import (
    NoRouteError,
    OccupancyGrid,
    line_of_sight,
    plan_route,
    sample_free_points,
)
from fuzzynav.sim.world import rectangles_to_segments

RACKS = np.array([[2.0, 2.0, 8.0, 3.0], [2.0, 5.0, 8.0, 6.0]])  # [m]
ROOM = rectangles_to_segments(np.array([[0.0, 0.0, 10.0, 8.0]]))


def _room(resolution_m=0.05) -> OccupancyGrid:
    return OccupancyGrid.rasterise([0.0, 0.0, 10.0, 8.0], resolution_m, segments=ROOM,
                                   rectangles=RACKS)


def _distance_to_racks_and_walls(xy: np.ndarray) -> np.ndarray:
    """Exact distance from points (N, 2) to the racks' solids and the room's walls [m]."""
    d = []
    for x0, y0, x1, y1 in RACKS:
        dx = np.maximum(np.maximum(x0 - xy[:, 0], xy[:, 0] - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - xy[:, 1], xy[:, 1] - y1), 0.0)
        d.append(np.hypot(dx, dy))
    d.append(np.minimum.reduce([xy[:, 0], 10.0 - xy[:, 0], xy[:, 1], 8.0 - xy[:, 1]]))
    return np.min(d, axis=0)


def test_cell_world_round_trip_with_a_rotated_origin():
    grid = OccupancyGrid(np.zeros((4, 6), bool), 0.5, (1.0, -2.0), np.pi / 2)
    # Cell (row 0, col 0) is the first cell along the grid's axes from the origin; with a 90
    # degree yaw the grid's x axis is the world's +y, its y axis the world's -x.
    assert np.allclose(grid.cell_to_world([0, 0]), [1.0 - 0.25, -2.0 + 0.25])
    assert np.allclose(grid.cell_to_world([1, 2]), [1.0 - 0.75, -2.0 + 1.25])
    rc = np.array([[r, c] for r in range(4) for c in range(6)])
    back, inside = grid.world_to_cell(grid.cell_to_world(rc))
    assert inside.all() and np.array_equal(back, rc)
    _, inside = grid.world_to_cell(np.array([[1.25, -1.0]]))  # behind the origin: outside
    assert not inside.any()


def test_rasterise_fills_rectangles_and_closes_walls():
    grid = _room()
    assert grid.is_free(np.array([5.0, 4.0]))
    assert not grid.is_free(np.array([5.0, 2.5]))  # inside a rack
    assert not grid.is_free(np.array([2.01, 2.5]))  # on its edge
    # The boundary walls leave no gap a 4-connected step could pass through.
    left, bottom = grid.occupied[:, 0], grid.occupied[0, :]
    assert left.all() and bottom.all()


def test_clearance_is_a_lower_bound_of_the_true_distance():
    grid = _room()
    rng = np.random.default_rng(3)
    xy = sample_free_points(grid, 400, 0.0, rng)
    true = _distance_to_racks_and_walls(xy)
    est = grid.clearance_at(xy)
    assert np.all(est <= true + 1e-9)
    assert np.all(est >= true - 2 * grid.resolution_m)  # and not a loose one


def test_sampled_points_have_the_clearance():
    grid = _room()
    xy = sample_free_points(grid, 300, 0.45, np.random.default_rng(0))
    assert np.all(_distance_to_racks_and_walls(xy) >= 0.45)


@pytest.mark.parametrize("seed", range(6))
def test_planned_routes_are_feasible_and_clear(seed):
    grid = _room()
    rng = np.random.default_rng(seed)
    start, goal = sample_free_points(grid, 2, 0.5, rng)
    wps = plan_route(grid, start, goal, clearance_m=0.45)
    assert wps.ndim == 2 and wps.shape[1] == 2
    assert np.array_equal(wps[-1], goal)
    pts = np.concatenate([start[None], wps])
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        t = np.linspace(0.0, 1.0, 200)[:, None]
        leg = a + t * (b - a)
        assert _distance_to_racks_and_walls(leg).min() >= 0.45 - 1e-9
    # Not a wild detour: within 1.6 x the straight line plus the way round a rack.
    length = np.sum(np.hypot(*np.diff(pts, axis=0).T))
    assert length <= 1.6 * np.hypot(*(goal - start)) + 8.0


def test_route_round_the_racks():
    grid = _room()
    start, goal = np.array([5.0, 1.0]), np.array([5.0, 4.0])  # the racks' gap between them
    wps = plan_route(grid, start, goal, clearance_m=0.4)
    assert len(wps) >= 2  # it has to turn round a rack end
    assert not line_of_sight(grid, start, goal, 0.4)
    assert line_of_sight(grid, start, wps[0], 0.4)


def test_no_route_is_an_error():
    walls = np.concatenate([ROOM, [[[5.0, 0.0], [5.0, 8.0]]]])  # splits the room in two
    grid = OccupancyGrid.rasterise([0.0, 0.0, 10.0, 8.0], 0.05, segments=walls)
    with pytest.raises(NoRouteError, match="no route"):
        plan_route(grid, [2.0, 4.0], [8.0, 4.0], clearance_m=0.3)
    with pytest.raises(NoRouteError, match="the goal .* clearance"):
        plan_route(_room(), [1.0, 1.0], [5.0, 2.5], clearance_m=0.3)  # goal inside a rack
    with pytest.raises(ValueError, match="grid bounds"):
        OccupancyGrid.rasterise([0.0, 0.0, -1.0, 1.0], 0.05)
