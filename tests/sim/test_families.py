"""The procedural families: ranges respected, feasible routes, the mover behaviours as stated, and
the fixed warehouse family unchanged."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest

from fuzzynav.sim.obstacles import obstacle_state
from fuzzynav.sim.scenarios import (
    BEHAVIOURS,
    NON_YIELDING,
    AislesParams,
    CorridorParams,
    MoverMix,
    episode,
    get_scenario,
)
from fuzzynav.sim.scenarios._movers import Lane, place_forklifts, place_people
from fuzzynav.sim.world import (
    KIND_CONSTANT_VELOCITY,
    KIND_PATROL,
    KIND_SOCIAL,
    KIND_STATIC,
    rectangles_to_segments,
)

FAMILIES = ("aisles", "hall", "corridor", "clutter")


def _digest(world) -> str:
    h = hashlib.sha256()
    for a in (world.walls, world.wall_valid, world.start_pose, world.waypoints,
              world.n_waypoints):
        h.update(np.ascontiguousarray(a).tobytes())
    for name in ("start_xy", "radius_m", "kind", "velocity_xy", "t_appear_s", "patrol_xy",
                 "n_patrol", "speed_mps", "valid"):
        h.update(np.ascontiguousarray(getattr(world.obstacles, name)).tobytes())
    return h.hexdigest()[:16]


def test_the_fixed_families_give_the_scenarios_they_gave_before():
    """Digests taken before the procedural families and the new mover fields existed."""
    assert _digest(get_scenario("warehouse")(6, rng=123)) == "c2c9a2aa0ec0d352"
    assert _digest(get_scenario("library")(6, rng=123)) == "b0ff49954fce5db4"
    w = get_scenario("warehouse")(6, rng=123).obstacles
    assert np.all(w.pause_s == 0) and np.all(w.group == -1)


def _wall_distances(world, b: int, xy: np.ndarray) -> np.ndarray:
    """(N, S) distances from the points ``xy`` (N, 2) to each wall segment of episode ``b``."""
    walls = world.walls[b][world.wall_valid[b]]
    a, e = walls[None, :, 0], walls[None, :, 1] - walls[None, :, 0]
    rel = xy[:, None] - a
    u = np.clip(np.sum(rel * e, -1) / np.sum(e * e, -1), 0, 1)
    return np.linalg.norm(rel - u[..., None] * e, axis=-1)


def _gap_to_walls(world, b: int, xy: np.ndarray) -> np.ndarray:
    return np.min(_wall_distances(world, b, xy), axis=1)


@pytest.mark.parametrize("name", FAMILIES)
def test_every_route_leg_runs_through_free_space(name):
    world = get_scenario(name)(12, rng=7)
    for b in range(world.batch):
        pts = np.vstack([world.start_pose[b, :2], world.waypoints[b, :world.n_waypoints[b]]])
        for p, q in zip(pts[:-1], pts[1:], strict=True):
            line = p + (q - p) * np.linspace(0, 1, 50)[:, None]
            assert np.all(_gap_to_walls(world, b, line) > 0.2 + 0.05), (name, b)


def test_aisles_layout_follows_its_ranges():
    p = AislesParams(n_rows=(3, 3), n_segments=(2, 2), n_pillars=(0, 0),
                     rack_length_m=(5.0, 5.0), rack_depth_m=(1.0, 1.0), aisle_width_m=(1.5, 1.5),
                     cross_aisle_width_m=(2.0, 2.0))
    w = get_scenario("aisles").generate(p, 3, 0)
    assert np.all(w.wall_valid.sum(axis=1) == 4 * (1 + 3 * 2))  # the room and 6 racks
    # Waypoints on the centre lines of aisles (y) and cross aisles (x).
    ys = 0.75 + np.arange(4) * 2.5
    xs = 1.0 + np.arange(3) * 7.0
    for b in range(3):
        turn, other, goal = w.waypoints[b, :3]
        assert np.isclose(turn[0], xs).any() and np.isclose(turn[1], ys).any()
        assert np.isclose(other[0], turn[0]) and np.isclose(other[1], ys).any()
        assert np.isclose(goal[1], other[1])
    many = get_scenario("aisles")(40, rng=3)
    n_racks = many.wall_valid.sum(axis=1) // 4 - 1
    assert n_racks.min() >= 2 and n_racks.max() <= 6 * 3 + 4


def test_counts_stay_within_their_ranges():
    for name in FAMILIES:
        w = get_scenario(name)(30, rng=1)
        p = get_scenario(name).params_type()
        upper = p.n_people[1] + 2 * p.n_forklifts[1] + p.n_boxes[1] \
            + getattr(p, "n_cylinders", (0, 0))[1]
        assert w.obstacles.valid.sum(axis=1).max() <= upper, name


def test_default_mixes_keep_non_yielding_movers():
    for name in FAMILIES:
        mix = get_scenario(name).params_type().movers
        assert sum(getattr(mix, b) for b in NON_YIELDING) > 0, name
        assert set(BEHAVIOURS) - set(NON_YIELDING) == {"social", "social_group"}


def _one_behaviour(behaviour: str, **extra) -> MoverMix:
    weights = {b: 0.0 for b in BEHAVIOURS}
    weights[behaviour] = 1.0
    return MoverMix(**weights, **extra)


def _room():
    return rectangles_to_segments(np.array([[0.0, 0.0, 20.0, 10.0]]))


def test_a_crossing_meets_the_robot_where_it_will_be():
    rng = np.random.default_rng(0)
    route = np.array([[1.0, 5.0], [19.0, 5.0]])
    for _ in range(10):
        (spec,) = place_people(rng, 1, _one_behaviour("crossing"), [], route, _room(), 0.3,
                               (0.2, 0.2), 0.4, lambda xy, r: True)
        assert spec.kind == KIND_PATROL
        a, b = np.array(spec.patrol_xy)
        # It walks across the route (x fixed), from a wall's edge to the other's.
        assert np.isclose(a[0], b[0]) and min(a[1], b[1]) < 5.0 < max(a[1], b[1])
        t_meet = spec.t_appear_s + abs(a[1] - 5.0) / 0.2
        world = episode(np.zeros((0, 4)), [spec], (1.0, 5.0, 0.0), [(19.0, 5.0)],
                        (0, 0, 20, 10))
        at = obstacle_state(world.obstacles, t_meet)
        assert abs(at.centre_xy[0, 0, 1] - 5.0) < 1e-9
        # ... when a robot at 0.4 m/s is there, give or take 20 % of its time.
        assert 0.8 - 1e-9 <= t_meet / (abs(at.centre_xy[0, 0, 0] - 1.0) / 0.4) <= 1.2 + 1e-9


def test_groups_walk_side_by_side_and_social_groups_share_an_id():
    rng = np.random.default_rng(1)
    lane = Lane((1.0, 5.0), (19.0, 5.0), 2.0)
    for behaviour, kind in (("group", KIND_PATROL), ("social_group", KIND_SOCIAL)):
        people = place_people(rng, 3, _one_behaviour(behaviour), [lane],
                              np.array([[1.0, 1.0], [19.0, 1.0]]), _room(), 0.3, (0.2, 0.2),
                              0.4, lambda xy, r: True)
        assert 2 <= len(people) <= 3 and all(p.kind == kind for p in people)
        starts = np.array([p.patrol_xy[0] for p in people])
        assert np.allclose(starts[:, 0], starts[0, 0])  # abreast
        assert np.all(np.diff(np.sort(starts[:, 1])) >= 0.6 - 1e-9)  # 2 r + 0.1 apart
        ids = {p.group for p in people}
        assert len(ids) == 1 and (ids == {-1}) == (behaviour == "group")


def test_stop_and_go_and_straight_walkers_are_what_they_say():
    rng = np.random.default_rng(2)
    lane = Lane((1.0, 5.0), (19.0, 5.0), 1.0)
    route = np.array([[1.0, 1.0], [19.0, 1.0]])
    (sg,) = place_people(rng, 1, _one_behaviour("stop_and_go", go_s=(3.0, 3.0),
                                                pause_s=(2.0, 2.0)), [lane], route, _room(),
                         0.3, (0.2, 0.2), 0.4, lambda xy, r: True)
    assert sg.kind == KIND_PATROL and (sg.go_s, sg.pause_s) == (3.0, 2.0)
    (st,) = place_people(rng, 1, _one_behaviour("straight"), [lane], route, _room(), 0.3,
                         (0.2, 0.2), 0.4, lambda xy, r: True)
    assert st.kind == KIND_CONSTANT_VELOCITY and np.isclose(np.hypot(*st.velocity_xy), 0.2)
    head_on = Lane((19.0, 5.0), (1.0, 5.0), 1.0, one_way=True)
    for _ in range(5):
        (st,) = place_people(rng, 1, _one_behaviour("straight"), [head_on], route, _room(), 0.3,
                             (0.2, 0.2), 0.4, lambda xy, r: True)
        assert st.velocity_xy[0] < 0  # towards the robot's start


def test_a_forklift_is_two_circles_that_keep_their_spacing():
    rng = np.random.default_rng(3)
    parts = place_forklifts(rng, 1, [Lane((1.0, 5.0), (19.0, 5.0), 0.5)], 1.0, 0.3,
                            lambda xy, r: True)
    world = episode(np.zeros((0, 4)), parts, (1.0, 1.0, 0.0), [(19.0, 1.0)], (0, 0, 20, 10))
    for t in np.linspace(0.0, 200.0, 41):
        at = obstacle_state(world.obstacles, t).centre_xy[0]
        assert np.isclose(np.hypot(*(at[1] - at[0])), 1.0)
        assert at[:, 0].min() >= 1.5 - 1e-9 and at[:, 0].max() <= 18.5 + 1e-9  # on the lane


def test_corridor_traffic_comes_head_on():
    p = CorridorParams(movers=_one_behaviour("straight"), corridor_width_m=(2.5, 2.5),
                       n_people=(3, 3), n_forklifts=(0, 0), n_boxes=(0, 0))
    w = get_scenario("corridor").generate(p, 5, 4)
    v = w.obstacles.velocity_xy[w.obstacles.valid]
    assert v.shape[0] == 15 and np.all(v[:, 0] < 0) and np.allclose(v[:, 1], 0)


def test_bad_ranges_name_the_field():
    with pytest.raises(ValueError, match="scenarios.aisles.aisle_width_m"):
        AislesParams(aisle_width_m=(3.0, 1.0))
    with pytest.raises(ValueError, match="scenarios.aisles.n_rows"):
        AislesParams(n_rows=(1, 3))
    with pytest.raises(ValueError, match="movers.social"):
        MoverMix(social=-1.0)
    with pytest.raises(ValueError, match="0.3 m/s"):
        dataclasses.replace(AislesParams(), person_speed_mps=(0.2, 0.5))


@pytest.mark.parametrize("name", ("aisles", "corridor", "hall"))
def test_a_box_leaves_the_robot_room_to_pass_on_every_side(name):
    """A box stands against a wall or at least the robot's diameter + 0.2 m from it, for each
    wall segment: one against a rack never narrows the aisle below that on its other side."""
    need = 2 * AislesParams().robot_radius_m + 0.2
    world = get_scenario(name)(40, rng=11)
    o = world.obstacles
    boxes = 0
    for b in range(world.batch):
        for k in np.flatnonzero(o.valid[b] & (o.kind[b] == KIND_STATIC)):
            gap = _wall_distances(world, b, o.start_xy[b, k][None])[0] - o.radius_m[b, k]
            assert np.all((gap > 0) & ((gap <= 0.05) | (gap >= need))), (name, b, k, gap.min())
            boxes += 1
    assert boxes > 20  # the families do place boxes
