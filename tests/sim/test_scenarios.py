"""Scenario registry, generators' determinism and refusals, and the paper's zone facts."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fuzzynav.controllers.zones import hull_contains, zone_radii
from fuzzynav.sim.metrics import clearance
from fuzzynav.sim.obstacles import obstacle_state
from fuzzynav.sim.scenarios import (
    SCENARIOS,
    LibraryParams,
    ObstacleSpec,
    PaperParams,
    WarehouseParams,
    episode,
    get_scenario,
    register_scenario,
    validate_episode,
)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_is_deterministic_and_drivable(name):
    scenario = get_scenario(name)
    a, b = scenario(4, rng=11), scenario(4, rng=11)
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if dataclasses.is_dataclass(x):
            for g in dataclasses.fields(x):
                assert np.array_equal(getattr(x, g.name), getattr(y, g.name)), g.name
        else:
            assert np.array_equal(x, y), f.name
    assert a.batch == 4
    # Episode 1 does not depend on the batch size.
    two = scenario(2, rng=11)
    assert np.array_equal(two.start_pose[1], a.start_pose[1])
    # The start and every route point are in free space at t = 0.
    at0 = obstacle_state(a.obstacles, 0.0)
    assert np.all(clearance(a, at0, a.start_pose[:, :2], 0.2) > 0.1)
    for w in range(a.waypoints.shape[1]):
        assert np.all(clearance(a, at0, a.waypoints[:, w], 0.2) > 0.1)
    speeds = np.hypot(*np.moveaxis(a.obstacles.velocity_xy, -1, 0))
    assert np.all(speeds <= 0.3) and np.all(a.obstacles.speed_mps <= 0.3)


def test_random_generators_vary_with_the_seed():
    for name in ("warehouse", "library"):
        x, y = get_scenario(name)(3, rng=1), get_scenario(name)(3, rng=2)
        assert not np.array_equal(x.obstacles.start_xy, y.obstacles.start_xy)


def test_registry_refuses_duplicates_and_unknown_names():
    with pytest.raises(ValueError, match="already registered"):
        register_scenario("warehouse", WarehouseParams, lambda p, n, r: None)
    with pytest.raises(KeyError, match="unknown scenario"):
        get_scenario("moon_base")


@pytest.mark.parametrize("make, field", [
    (lambda: WarehouseParams(n_people=-1), "scenarios.warehouse.n_people"),
    (lambda: WarehouseParams(aisle_width_m=1.5), "scenarios.warehouse.aisle_width_m"),
    (lambda: WarehouseParams(forklift_speed_mps=0.5), "scenarios.warehouse.forklift_speed_mps"),
    (lambda: WarehouseParams(n_aisles=1), "scenarios.warehouse.n_aisles"),
    (lambda: LibraryParams(gap_width_m=1.0), "scenarios.library.gap_width_m"),
    (lambda: LibraryParams(person_speed_min_mps=0.3, person_speed_max_mps=0.2),
     "scenarios.library.person_speed_min_mps"),
    (lambda: PaperParams(other_robot_speed_mps=0.5), "scenarios.paper.other_robot_speed_mps"),
])
def test_params_validation_names_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_impossible_requests_are_refused():
    room = (0.0, 0.0, 10.0, 10.0)
    with pytest.raises(ValueError, match="on the start"):
        validate_episode(episode(np.zeros((0, 4)), [ObstacleSpec((1.2, 1.0), 0.3)],
                                 (1.0, 1.0, 0.0), [(5.0, 5.0)], room), 0.2)
    with pytest.raises(ValueError, match="on the goal"):
        validate_episode(episode(np.zeros((0, 4)), [ObstacleSpec((5.0, 5.1), 0.3)],
                                 (1.0, 1.0, 0.0), [(5.0, 5.0)], room), 0.2)
    with pytest.raises(ValueError, match="goal .* outside the walls"):
        validate_episode(episode(np.zeros((0, 4)), [], (1.0, 1.0, 0.0), [(12.0, 5.0)], room), 0.2)
    with pytest.raises(ValueError, match="waypoint 0 .* inside a rack"):
        validate_episode(episode(np.array([[4.0, 4.0, 6.0, 6.0]]), [], (1.0, 1.0, 0.0),
                                 [(5.0, 5.0), (8.0, 8.0)], room), 0.2)
    with pytest.raises(ValueError, match="goal .* from a wall"):
        validate_episode(episode(np.array([[4.0, 4.0, 6.0, 6.0]]), [], (1.0, 1.0, 0.0),
                                 [(5.0, 3.9)], room), 0.2)
    with pytest.raises(ValueError, match="could not place a pallet"):
        get_scenario("warehouse")(1, rng=0, params=WarehouseParams(n_pallets=500))


def _straight_route(world, step_m=0.05):
    """Poses along the straight segments of episode 0's route, heading along each segment."""
    pts = np.vstack([world.start_pose[0, :2], world.waypoints[0, : world.n_waypoints[0]]])
    poses = []
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        n = int(np.ceil(np.hypot(*(b - a)) / step_m))
        heading = np.arctan2(*(b - a)[::-1])
        poses += [(*(a + (b - a) * s), heading) for s in np.linspace(0, 1, n + 1)]
    return np.array(poses)


def _in_zones(poses, obstacle_xy, obstacle_speed_mps, v_p=0.5):
    """Safe and avoiding zone membership with the paper's defaults (R_o = 0.8 m)."""
    r1, x, r2 = zone_radii(0.8, 0.2, 0.2, v_p, 2.0, 0.3)
    r2_avoid = obstacle_speed_mps * 2.0  # Eq. (14)
    point = np.broadcast_to(obstacle_xy, poses[:, :2].shape)
    safe = hull_contains(point, poses[:, :2], poses[:, 2], r1, x, r2)
    avoid = safe & hull_contains(point, poses[:, :2], poses[:, 2], r1, x, r2_avoid)
    return safe, avoid


def test_paper_b_first_obstacle_safe_zone_only_second_in_both():
    world = get_scenario("paper_b")(1)
    poses = _straight_route(world)
    first, second = world.obstacles.start_xy[0]
    safe, avoid = _in_zones(poses, first, 0.0)
    assert safe.any() and not avoid.any()
    safe, avoid = _in_zones(poses, second, 0.0)
    assert avoid.any()
    # It is on the route: a robot that does not avoid it collides.
    gap = np.hypot(*(poses[:, :2] - second).T) - world.obstacles.radius_m[0, 1] - 0.2
    assert gap.min() < 0
    assert np.all(world.obstacles.t_appear_s[0] > 0)  # both appear suddenly


def test_paper_c_other_robot_head_on():
    world = get_scenario("paper_c")(1)
    poses = _straight_route(world)
    leg1 = poses[poses[:, 1] == 0.0]
    times = leg1[:, 0] / 0.5  # a robot at the nominal 0.5 m/s [s]
    other = np.array([obstacle_state(world.obstacles, t).centre_xy[0, 0] for t in times])
    velocity = obstacle_state(world.obstacles, 1.0).velocity_xy[0, 0]
    np.testing.assert_allclose(velocity, [-0.15, 0.0])
    flags = [_in_zones(p[None], o, 0.15) for p, o in zip(leg1, other, strict=True)]
    assert any(a[0] for _, a in flags)  # it enters the avoiding zone on the first leg
    gaps = np.hypot(*(leg1[:, :2] - other).T) - 0.45
    assert gaps.min() < 0  # a robot that does not avoid it collides


def test_paper_a_has_no_obstacle_and_an_intermediate_target():
    world = get_scenario("paper_a")(2)
    assert world.obstacles.valid.sum() == 0 and world.n_waypoints.tolist() == [2, 2]
