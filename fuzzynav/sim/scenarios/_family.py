"""What every procedural family shares: counts and sizes drawn per scenario, and the step that
puts people, forklifts and boxes on a finished layout.

Ranges are ``[min, max]`` lists in YAML, drawn uniformly once per scenario (integers inclusive);
``[x, x]`` fixes a value. Counts are upper bounds: a mover that finds no room on a layout (a
forklift in a layout without a wide lane, a box in an aisle too narrow to pass it) is left out,
so the world's obstacle count is what was placed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fuzzynav.robot import RobotParams
from fuzzynav.sim.scenarios._build import ObstacleSpec, episode, validate_episode
from fuzzynav.sim.scenarios._movers import (
    Lane,
    MoverMix,
    check_range,
    draw,
    draw_int,
    place_boxes,
    place_forklifts,
    place_people,
)
from fuzzynav.sim.world import World, rectangles_to_segments

__all__ = ["FamilyParams", "populate"]


@dataclass(frozen=True)
class FamilyParams:
    """Movers and boxes of a procedural family (each family adds its layout's fields)."""

    n_people: tuple[int, int] = (0, 8)  # people per scenario
    person_radius_m: tuple[float, float] = (0.25, 0.35)  # [m], one draw per scenario
    person_speed_mps: tuple[float, float] = (0.1, 0.3)  # walking speed, one draw per person [m/s]
    movers: MoverMix = field(default_factory=MoverMix)  # the mix of behaviours
    n_forklifts: tuple[int, int] = (0, 2)  # forklifts per scenario
    forklift_width_m: float = 1.0  # a forklift is this wide and twice as long [m]
    forklift_speed_mps: tuple[float, float] = (0.2, 0.3)  # [m/s]
    n_boxes: tuple[int, int] = (0, 6)  # static pallets and boxes near the route
    box_radius_m: tuple[float, float] = (0.2, 0.5)  # [m]
    box_appear_max_s: float = 30.0  # boxes appear uniformly in [0, this] [s]
    robot_speed_mps: tuple[float, float] = (0.3, 0.45)  # crossings are timed for this [m/s]
    keep_clear_m: float = 1.0  # movers start at least this far from the route's points [m]
    robot_radius_m: float = RobotParams.radius_m  # R_p: the robot's, laid out for [m]

    def _check_common(self, prefix: str) -> None:
        for name in ("n_people", "n_forklifts", "n_boxes"):
            check_range(getattr(self, name), f"{prefix}.{name}", integer=True)
        for name in ("person_radius_m", "person_speed_mps", "forklift_speed_mps",
                     "box_radius_m", "robot_speed_mps"):
            check_range(getattr(self, name), f"{prefix}.{name}", lo=1e-3)
        for name in ("forklift_width_m", "box_appear_max_s", "keep_clear_m", "robot_radius_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{prefix}.{name} must be a finite number > 0")
        if max(self.person_speed_mps[1], self.forklift_speed_mps[1]) > 0.3 + 1e-12:
            raise ValueError(f"{prefix}: no mover may walk faster than 0.3 m/s, the V_omax of "
                             "the controller's obstacle-speed universe")


def populate(rng: np.random.Generator, p: FamilyParams, rects: np.ndarray,
             boundary: Sequence[float], start_pose: Sequence[float], route: np.ndarray,
             lanes: Sequence[Lane], forklift_lanes: Sequence[Lane], box_side_m: float,
             statics: Sequence[ObstacleSpec] = ()) -> World:
    """The episode of a finished layout with its movers and boxes, validated.

    ``route`` (W, 2) is the waypoints after the start; ``statics`` are the layout's own static
    circles (cylinders of a clutter field), placed before the movers.
    """
    rects = np.asarray(rects, float).reshape(-1, 4)
    walls = rectangles_to_segments(np.vstack([np.asarray(boundary, float).reshape(1, 4), rects]))
    path = np.vstack([np.asarray(start_pose[:2], float)[None], np.asarray(route, float)])
    radius = draw(rng, p.person_radius_m)

    def clear(xy, r) -> bool:
        return all(np.hypot(*(xy - q)) >= r + p.keep_clear_m for q in path)

    obstacles = list(statics)
    obstacles += place_people(rng, draw_int(rng, p.n_people), p.movers, lanes, path, walls,
                              radius, p.person_speed_mps, draw(rng, p.robot_speed_mps), clear)
    n_fork = draw_int(rng, p.n_forklifts)
    obstacles += place_forklifts(rng, n_fork, forklift_lanes, p.forklift_width_m,
                                 draw(rng, p.forklift_speed_mps), clear)
    obstacles += place_boxes(rng, draw_int(rng, p.n_boxes), path, p.box_radius_m, box_side_m,
                             p.box_appear_max_s, p.robot_radius_m, walls, obstacles, clear)
    world = episode(rects, obstacles, start_pose, route, boundary)
    validate_episode(world, p.robot_radius_m)
    return world
