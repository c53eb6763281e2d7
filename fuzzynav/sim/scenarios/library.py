"""Randomised library: rows of bookshelves split by a central gap, readers, book carts and
chairs pushed into the aisles.

Layout (x along the rows): ``n_rows`` rows of shelves, each row cut in two by a gap of
``gap_width_m`` in the middle, aisles of ``aisle_width_m`` between rows and outside the outer
ones, and an end aisle of the same width at each end. The robot starts at the left end of one
aisle, drives to the central gap, crosses through the gaps to another aisle and ends at its right
end. Readers walk slowly back and forth along aisles or through the central gap, carts are
pushed along an aisle, chairs appear (static) in the robot's aisles, off the centre line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fuzzynav.params import ControllerLimits
from fuzzynav.robot import RobotParams
from fuzzynav.sim.scenarios._build import ObstacleSpec, episode, episode_rngs, validate_episode
from fuzzynav.sim.scenarios.warehouse import _check, _position_at_zero
from fuzzynav.sim.world import KIND_PATROL, World, stack_worlds

__all__ = ["LibraryParams", "generate_library"]


@dataclass(frozen=True)
class LibraryParams:
    """One library generator configuration (the tuning config maps YAML onto it)."""

    n_rows: int = 4  # rows of shelves (>= 2)
    aisle_width_m: float = 2.2  # free width between rows of shelves [m] (>= 2)
    shelf_length_m: float = 5.0  # length of each half row along x [m]
    shelf_depth_m: float = 0.6  # [m]
    gap_width_m: float = 2.0  # central gap through every row [m] (>= 2)
    n_people: int = 3  # readers walking back and forth
    person_radius_m: float = 0.3  # [m]
    person_speed_min_mps: float = 0.1  # [m/s]
    person_speed_max_mps: float = 0.25  # [m/s]
    n_carts: int = 1  # book carts pushed along an aisle
    cart_radius_m: float = 0.4  # [m]
    cart_speed_mps: float = 0.2  # [m/s]
    n_chairs: int = 2  # chairs that appear in the robot's aisles
    chair_radius_m: float = 0.3  # [m]
    chair_appear_max_s: float = 25.0  # chairs appear uniformly in [0, this] [s]
    # V_omax: no obstacle moves faster than the navigator's speed universe [m/s]
    obstacle_speed_max_mps: float = ControllerLimits.obstacle_speed_max_mps
    keep_clear_m: float = 0.8  # obstacles start at least this far from the route's points [m]
    robot_radius_m: float = RobotParams.radius_m  # R_p: the robot's, laid out for [m]

    def __post_init__(self) -> None:
        _check(self, "scenarios.library")
        if self.n_rows < 2:
            raise ValueError("scenarios.library.n_rows must be >= 2")
        for name in ("aisle_width_m", "gap_width_m"):
            if getattr(self, name) < 2.0:
                raise ValueError(f"scenarios.library.{name} must be >= 2")
        if self.shelf_length_m < 3.0:
            raise ValueError("scenarios.library.shelf_length_m must be >= 3")


def generate_library(params: LibraryParams, n_episodes: int,
                     rng: np.random.Generator | int | None = None) -> World:
    """``n_episodes`` library episodes; a seed gives the same batch bit for bit."""
    return stack_worlds([_one(params, g) for g in episode_rngs(n_episodes, rng)])


def _one(p: LibraryParams, rng: np.random.Generator) -> World:
    a, d, g, s = p.aisle_width_m, p.shelf_depth_m, p.gap_width_m, p.shelf_length_m
    x0 = a  # end aisle
    x_gap = x0 + s + g / 2  # centre of the gap
    length = 2 * a + 2 * s + g
    rows = [(a + r * (d + a), a + r * (d + a) + d) for r in range(p.n_rows)]
    rects = np.array([[x0, y0, x0 + s, y1] for y0, y1 in rows]
                     + [[x0 + s + g, y0, x0 + 2 * s + g, y1] for y0, y1 in rows])
    top = rows[-1][1] + a
    boundary = (0.0, 0.0, length, top)
    aisle_y = np.array([a / 2] + [y1 + a / 2 for _, y1 in rows])  # n_rows + 1 aisles
    i, j = rng.choice(len(aisle_y), size=2, replace=False)
    start = (a / 2 + 0.3, aisle_y[i], 0.0)
    route = [(x_gap, aisle_y[i]), (x_gap, aisle_y[j]), (length - a / 2, aisle_y[j])]
    keep = [np.array(start[:2])] + [np.array(w) for w in route]

    def clear_of_route(xy, r) -> bool:
        return all(np.hypot(*(xy - q)) >= r + p.keep_clear_m for q in keep)

    obstacles: list[ObstacleSpec] = []

    def add_walker(radius, speed, lines, what) -> None:
        for _ in range(100):
            (xa, ya), (xb, yb) = lines[rng.integers(len(lines))]
            phase = rng.uniform(0.0, 2 * np.hypot(xb - xa, yb - ya) / speed)  # [s]
            spec = ObstacleSpec((xa, ya), radius, kind=KIND_PATROL, t_appear_s=-phase,
                                patrol_xy=((xa, ya), (xb, yb)), speed_mps=speed)
            if clear_of_route(_position_at_zero(spec), radius):
                obstacles.append(spec)
                return
        raise ValueError(f"scenarios.library: could not place a {what} clear of the route")

    for _ in range(int(p.n_people)):
        off = rng.uniform(-0.2, 0.2) * a
        lines = [((a / 2, y + off), (length - a / 2, y + off)) for y in aisle_y]
        lines.append(((x_gap + off * g / a, a / 2), (x_gap + off * g / a, top - a / 2)))
        add_walker(p.person_radius_m, rng.uniform(p.person_speed_min_mps,
                                                  p.person_speed_max_mps), lines, "reader")
    for _ in range(int(p.n_carts)):
        lines = [((a / 2, y), (length - a / 2, y)) for y in aisle_y]
        add_walker(p.cart_radius_m, p.cart_speed_mps, lines, "cart")
    for _ in range(int(p.n_chairs)):
        for _ in range(100):
            y = aisle_y[[i, j][rng.integers(2)]] + rng.choice([-1, 1]) * 0.22 * a
            xy = np.array([rng.uniform(a, length - a), y])
            apart = all(np.hypot(*(xy - np.array(o.xy))) >= o.radius_m + p.chair_radius_m
                        + 2 * p.robot_radius_m + 0.2 for o in obstacles
                        if o.kind != KIND_PATROL)  # the robot fits between
            if apart and clear_of_route(xy, p.chair_radius_m):
                obstacles.append(ObstacleSpec(tuple(xy), p.chair_radius_m,
                                              t_appear_s=rng.uniform(0, p.chair_appear_max_s)))
                break
        else:
            raise ValueError("scenarios.library: could not place a chair clear of the route")
    world = episode(rects, obstacles, start, route, boundary)
    validate_episode(world, p.robot_radius_m)
    return world
