"""Randomised warehouse: parallel racks, people and forklifts crossing, pallets appearing.

Layout (x along the racks): a cross aisle of ``cross_aisle_width_m`` at each end, ``n_aisles``
aisles of ``aisle_width_m`` between ``n_aisles + 1`` racks, and a side aisle of the same width
beyond the outer racks. The robot starts at the left end of one aisle, drives it to the right
cross aisle, follows the cross aisle to another aisle and ends inside it. People walk back and
forth along an aisle or a cross aisle, anywhere across it; forklifts drive back and forth along a
cross aisle in its outer lane (``forklift_wall_gap_m`` from the building's wall), as vehicles
keep to a lane, so a robot leaving an aisle sees them coming; they do not give way. The route
turns in the middle of the inner lane they leave, as a route planner that knows the lanes would.
Pallets appear (static) at random times in the robot's two aisles, off their centre lines so the
aisle stays passable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fuzzynav.params import ControllerLimits
from fuzzynav.robot import RobotParams
from fuzzynav.sim.obstacles import obstacle_state
from fuzzynav.sim.scenarios._build import ObstacleSpec, episode, episode_rngs, validate_episode
from fuzzynav.sim.world import KIND_PATROL, World, stack_worlds

__all__ = ["WarehouseParams", "generate_warehouse"]


@dataclass(frozen=True)
class WarehouseParams:
    """One warehouse generator configuration (the tuning config maps YAML onto it)."""

    n_aisles: int = 3  # aisles between racks (>= 2: the route changes aisle)
    aisle_width_m: float = 3.0  # free width between racks [m] (>= 2)
    rack_length_m: float = 12.0  # length of each rack along x [m]
    rack_depth_m: float = 1.0  # depth of each rack along y [m]
    cross_aisle_width_m: float = 3.0  # free width of the aisle at each end of the racks [m]
    n_people: int = 2  # people walking back and forth
    person_radius_m: float = 0.3  # [m]
    person_speed_min_mps: float = 0.15  # [m/s]
    person_speed_max_mps: float = 0.3  # [m/s]
    n_forklifts: int = 1  # forklifts driving along a cross aisle
    forklift_radius_m: float = 0.6  # [m]
    forklift_speed_mps: float = 0.3  # [m/s]
    forklift_wall_gap_m: float = 0.15  # forklifts keep to the outer lane of their cross aisle,
    # this far from the building's wall, leaving the rest of the aisle to pass in [m]
    n_pallets: int = 2  # static pallets appearing in the robot's aisles
    pallet_radius_m: float = 0.4  # [m]
    pallet_appear_max_s: float = 30.0  # pallets appear uniformly in [0, this] [s]
    # V_omax: no obstacle moves faster than the navigator's speed universe [m/s]
    obstacle_speed_max_mps: float = ControllerLimits.obstacle_speed_max_mps
    keep_clear_m: float = 1.0  # obstacles start at least this far from the route's points [m]
    robot_radius_m: float = RobotParams.radius_m  # R_p: the robot's, laid out for [m]

    def __post_init__(self) -> None:
        _check(self, "scenarios.warehouse")
        if self.n_aisles < 2:
            raise ValueError("scenarios.warehouse.n_aisles must be >= 2")
        if self.aisle_width_m < 2.0:
            raise ValueError("scenarios.warehouse.aisle_width_m must be >= 2")
        if self.cross_aisle_width_m < 2.0:
            raise ValueError("scenarios.warehouse.cross_aisle_width_m must be >= 2")
        if self.rack_length_m < 6.0:
            raise ValueError("scenarios.warehouse.rack_length_m must be >= 6")
        if self.forklift_radius_m + self.forklift_wall_gap_m > self.cross_aisle_width_m / 2:
            raise ValueError("scenarios.warehouse.forklift_wall_gap_m puts the forklift's lane "
                             "past the middle of the cross aisle")
        if 2 * self.forklift_radius_m + 2 * self.robot_radius_m + 0.2 > self.cross_aisle_width_m:
            raise ValueError("scenarios.warehouse.forklift_radius_m leaves no room to pass the "
                             "forklift in the cross aisle")


def _check(p, prefix: str) -> None:
    """Shared field checks: counts >= 0, sizes > 0, speed ranges within V_omax."""
    for name, value in p.__dict__.items():
        if name.startswith("n_"):
            if int(value) != value or value < 0:
                raise ValueError(f"{prefix}.{name} must be an integer >= 0")
        elif not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
            raise ValueError(f"{prefix}.{name} must be a finite number > 0")
    for name, value in p.__dict__.items():
        if name.endswith("speed_mps") or name.endswith("speed_max_mps") or name.endswith(
                "speed_min_mps"):
            if name != "obstacle_speed_max_mps" and value > p.obstacle_speed_max_mps:
                raise ValueError(f"{prefix}.{name} must be <= obstacle_speed_max_mps")
    if p.person_speed_min_mps > p.person_speed_max_mps:
        raise ValueError(f"{prefix}.person_speed_min_mps must be <= person_speed_max_mps")


def generate_warehouse(params: WarehouseParams, n_episodes: int,
                       rng: np.random.Generator | int | None = None) -> World:
    """``n_episodes`` warehouse episodes; a seed gives the same batch bit for bit."""
    return stack_worlds([_one(params, g) for g in episode_rngs(n_episodes, rng)])


def _one(p: WarehouseParams, rng: np.random.Generator) -> World:
    a, d, c = p.aisle_width_m, p.rack_depth_m, p.cross_aisle_width_m
    length = 2 * c + p.rack_length_m
    racks = np.array([[c, j * (d + a), c + p.rack_length_m, j * (d + a) + d]
                      for j in range(p.n_aisles + 1)])
    top = racks[-1, 3]
    boundary = (0.0, -a, length, top + a)
    aisle_y = np.array([i * (d + a) + d + a / 2 for i in range(p.n_aisles)])
    i, j = rng.choice(p.n_aisles, size=2, replace=False)
    x_left, x_right = c / 2, length - c / 2
    # Forklifts use the outer lane of a cross aisle, along the building's wall, so that a robot
    # leaving an aisle sees one coming before it is in its way; the route's corners lie in the
    # middle of the inner lane that is left (between the rack ends and a forklift's side).
    lane = c / 2 - p.forklift_radius_m - p.forklift_wall_gap_m  # lane offset from the centre
    inner = 0.5 * (c / 2 + lane - p.forklift_radius_m) if p.n_forklifts else 0.0
    x_turn = x_right - inner
    x_goal = rng.uniform(c + 2.0, c + p.rack_length_m - 2.0)
    start = (x_left, aisle_y[i], 0.0)
    route = [(x_turn, aisle_y[i]), (x_turn, aisle_y[j]), (x_goal, aisle_y[j])]
    keep = [np.array(start[:2])] + [np.array(w) for w in route]
    ys_all = np.concatenate([aisle_y, [-a / 2, top + a / 2]])  # aisles and side aisles

    def clear_of_route(xy, r) -> bool:
        return all(np.hypot(*(xy - q)) >= r + p.keep_clear_m for q in keep)

    obstacles: list[ObstacleSpec] = []

    def add_walker(radius, speed, lines) -> None:
        for _ in range(100):
            (x0, y0), (x1, y1) = lines[rng.integers(len(lines))]
            phase = rng.uniform(0.0, 2 * np.hypot(x1 - x0, y1 - y0) / speed)  # [s]
            spec = ObstacleSpec((x0, y0), radius, kind=KIND_PATROL, t_appear_s=-phase,
                                patrol_xy=((x0, y0), (x1, y1)), speed_mps=speed)
            xy0 = _position_at_zero(spec)
            if clear_of_route(xy0, radius):
                obstacles.append(spec)
                return
        raise ValueError("scenarios.warehouse: could not place a walker clear of the route")

    cross_lines = [((x, -a / 2), (x, top + a / 2)) for x in (x_left, x_right)]
    for _ in range(int(p.n_people)):
        speed = rng.uniform(p.person_speed_min_mps, p.person_speed_max_mps)
        off = rng.uniform(-0.25, 0.25) * a
        aisle_lines = [((c, y + off), (c + p.rack_length_m, y + off)) for y in ys_all]
        lines = aisle_lines + [((x + rng.uniform(-0.25, 0.25) * c, y0), (x, y1))
                               for (x, y0), (_, y1) in cross_lines]
        add_walker(p.person_radius_m, speed, lines)
    lanes = [((x + side * lane, y0), (x + side * lane, y1))
             for ((x, y0), (_, y1)), side in zip(cross_lines, (-1.0, 1.0), strict=True)]
    for _ in range(int(p.n_forklifts)):
        add_walker(p.forklift_radius_m, p.forklift_speed_mps, lanes)
    for _ in range(int(p.n_pallets)):
        for _ in range(100):
            y = aisle_y[[i, j][rng.integers(2)]] + rng.choice([-1, 1]) * 0.25 * a
            xy = np.array([rng.uniform(c + 1.0, c + p.rack_length_m - 1.0), y])
            apart = all(np.hypot(*(xy - np.array(o.xy))) >= o.radius_m + p.pallet_radius_m
                        + 2 * p.robot_radius_m + 0.2 for o in obstacles
                        if o.kind != KIND_PATROL)  # the robot fits between
            if apart and clear_of_route(xy, p.pallet_radius_m):
                obstacles.append(ObstacleSpec(tuple(xy), p.pallet_radius_m,
                                              t_appear_s=rng.uniform(0, p.pallet_appear_max_s)))
                break
        else:
            raise ValueError("scenarios.warehouse: could not place a pallet clear of the route "
                             "(too many pallets or keep_clear_m too large)")
    world = episode(racks, obstacles, start, route, boundary)
    validate_episode(world, p.robot_radius_m)
    return world


def _position_at_zero(spec: ObstacleSpec) -> np.ndarray:
    one = episode(np.zeros((0, 4)), [spec], (0.0, 0.0, 0.0), [(1.0, 0.0)], (-1, -1, 2, 2))
    return obstacle_state(one.obstacles, 0.0).centre_xy[0, 0]
