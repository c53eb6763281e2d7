"""The ``map`` generator on a small SLAM-like map the test writes: routes, movers, errors."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzynav.sim.gridcast import cached_segments, map_clearance
from fuzzynav.sim.maps import save_map
from fuzzynav.sim.obstacles import obstacle_state
from fuzzynav.sim.planning import line_of_sight
from fuzzynav.sim.scenarios import MapParams, get_scenario
from fuzzynav.sim.synthetic_floor import FloorLayout, scan_floor
from fuzzynav.sim.world import KIND_PATROL, KIND_STATIC
from tuning.config import ConfigError, config_from_data, load_config

LAYOUT = FloorLayout(width_m=16.0, depth_m=12.0, n_columns=1, margin_m=2.0)


@pytest.fixture(scope="module")
def floor(tmp_path_factory):
    """(map YAML path, stations in the map frame) of a small scanned warehouse."""
    folder = tmp_path_factory.mktemp("maps")
    values, origin, to_map = scan_floor(LAYOUT, seed=3)
    path = save_map(folder / "floor", values, LAYOUT.resolution_m, origin)
    stations = {k: [float(v) for v in to_map(np.array(xy))] for k, xy in
                LAYOUT.stations().items()}
    return path, stations


def _params(floor, **kw) -> MapParams:
    path, stations = floor
    base = dict(map=str(path), speck_max_cells=2, stations=stations,
                routes=(("dock_1", "aisle_1_east"), ("dock_3", "aisle_1_west", "cross_north")))
    base.update(kw)
    return MapParams(**base)


def test_station_routes_are_clear_and_end_at_the_stations(floor):
    p = _params(floor)
    world = get_scenario("map").generate(p, 6, 5)
    grid = world.grid
    # The walls are the map's cell edges (chained), the same for every episode.
    assert grid is not None and np.array_equal(world.walls[0], cached_segments(grid))
    assert np.array_equal(world.walls[-1], world.walls[0]) and world.wall_valid.all()
    starts = {tuple(np.round(p.stations[r[0]], 6)): r for r in p.routes}
    for b in range(world.batch):
        start = world.start_pose[b, :2]
        route = starts[tuple(np.round(start, 6))]
        n = world.n_waypoints[b]
        wps = world.waypoints[b, :n]
        assert np.allclose(wps[-1], p.stations[route[-1]])
        pts = np.concatenate([start[None], wps])
        assert line_of_sight(grid, pts[:-1], pts[1:], p.route_clearance_m).all()
        t = np.linspace(0.0, 1.0, 100)[:, None]
        legs = np.concatenate([a + t * (c - a) for a, c in zip(pts[:-1], pts[1:], strict=True)])
        # Exact distance to the map's cells along every leg, half a cell diagonal of slack.
        assert map_clearance(grid, legs, "numpy").min() >= p.route_clearance_m - 0.036
        heading = world.start_pose[b, 2]
        to_first = wps[0] - start
        assert np.isclose(np.arctan2(to_first[1], to_first[0]), heading)


def test_movers_and_pallets_stand_in_free_space(floor):
    p = _params(floor, n_people=2, n_forklifts=1, n_pallets=2)
    world = get_scenario("map").generate(p, 5, 11)
    o = world.obstacles
    for b in range(world.batch):
        kinds = o.kind[b][o.valid[b]]
        assert sorted(kinds.tolist()) == [KIND_STATIC] * 2 + [KIND_PATROL] * 3
        for k in np.flatnonzero(o.valid[b]):
            r = o.radius_m[b, k]
            if o.kind[b, k] == KIND_PATROL:
                loop = o.patrol_xy[b, k, :o.n_patrol[b, k]]
                closed = np.concatenate([loop, loop[:1]])
                assert line_of_sight(world.grid, closed[:-1], closed[1:], r).all()
            else:
                assert world.grid.clearance_at(o.start_xy[b, k]) >= r
        # The forklift (the largest disc) drives in the main aisles only.
        big = np.argmax(np.where(o.valid[b], o.radius_m[b], 0))
        loop = o.patrol_xy[b, big, :o.n_patrol[b, big]]
        assert world.grid.clearance_at(loop).min() >= p.forklift_radius_m
    # Nothing stands on the robot at the start.
    at0 = obstacle_state(o, 0.0)
    gap = np.hypot(*(at0.centre_xy - world.start_pose[:, None, :2]).transpose(2, 0, 1))
    assert np.all(np.where(at0.active, gap - at0.radius_m, np.inf) > p.robot_radius_m)


def test_random_routes_without_stations(floor):
    p = _params(floor, stations=None, routes=None, min_route_m=5.0, n_people=0,
                n_forklifts=0, n_pallets=0)
    world = get_scenario("map").generate(p, 3, 2)
    for b in range(world.batch):
        goal = world.goal_xy[b]
        assert np.hypot(*(goal - world.start_pose[b, :2])) >= 5.0
        assert world.grid.clearance_at(goal) >= p.route_clearance_m


def test_route_errors_name_the_stations(floor):
    _, stations = floor
    _, _, to_map = scan_floor(LAYOUT, seed=3)
    with pytest.raises(ValueError, match="unknown station 'nowhere'"):
        _params(floor, routes=(("dock_1", "nowhere"),))
    rack = LAYOUT.racks()[0]
    in_rack = [float(v) for v in to_map(np.array([rack[0] + 1.0, rack[1] + 0.5]))]
    with pytest.raises(ValueError, match=r"stations\.rack: .* clearance"):
        _params(floor, stations=dict(stations, rack=in_rack), routes=(("dock_1", "rack"),))
    # Unknown space counted as free: a station outside the walls is clear, but no route
    # reaches it through them.
    outside = [float(v) for v in to_map(np.array([-1.0, 6.0]))]
    with pytest.raises(ValueError, match=r"routes\[0\]: no route from station 'dock_1' to "
                                         r"station 'yard'"):
        _params(floor, stations=dict(stations, yard=outside), routes=(("dock_1", "yard"),),
                unknown_is_obstacle=False)


def test_config_map_path_is_relative_to_the_config_file(floor, tmp_path):
    path, stations = floor
    cfg = tmp_path / "cfg"
    (cfg / "maps").mkdir(parents=True)
    for f in path.parent.iterdir():
        (cfg / "maps" / f.name).write_bytes(f.read_bytes())
    (cfg / "floor.yaml").write_text(
        "name: f\nscenarios:\n  generators:\n    - type: map\n      map: maps/floor.yaml\n"
        "      n_people: 1\n")
    config = load_config(cfg / "floor.yaml")
    assert config.scenarios.generators[0].params.map == str(cfg / "maps" / "floor.yaml")
    with pytest.raises(ConfigError, match=r"scenarios\.generators\[0\].*map.*no such file"):
        config_from_data({"name": "f", "scenarios": {"generators": [
            {"type": "map", "map": "missing.yaml"}]}}, base_dir=tmp_path)


def test_shipped_floor_config_loads():
    config = load_config("configs/floor.yaml")
    params = config.scenarios.generators[0].params
    assert params.routes and len(params.stations) >= 2
