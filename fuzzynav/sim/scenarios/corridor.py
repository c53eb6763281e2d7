"""A corridor with doors and head-on traffic.

Layout: a corridor of ``corridor_length_m`` x ``corridor_width_m`` along x, with ``n_doors``
doorways of ``door_width_m`` in its side walls, each opening into a niche of ``niche_depth_m``
(the room behind the door, as far as the robot can see). The robot drives the corridor from one
end to the other along its centre line. Traffic: people and forklifts come head-on along the
corridor, in a lane on one side of it where the corridor is wide enough to pass them; people step
out of the doorways and cross the corridor, timed to meet the robot (the ``crossing`` behaviour
finds the doorways: there the free space across the route is deepest).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fuzzynav.sim.scenarios._build import episode_rngs
from fuzzynav.sim.scenarios._family import FamilyParams, populate
from fuzzynav.sim.scenarios._movers import Lane, MoverMix, check_range, draw, draw_int
from fuzzynav.sim.world import World, stack_worlds

__all__ = ["CorridorParams", "generate_corridor"]


def _corridor_mix() -> MoverMix:
    # Head-on and crossing traffic first: that is what a corridor is for.
    return MoverMix(straight=2.0, patrol=1.0, stop_and_go=0.5, crossing=2.0, group=0.5,
                    social=1.0, social_group=0.5)


@dataclass(frozen=True)
class CorridorParams(FamilyParams):
    """A corridor (module docstring); ranges are drawn per scenario."""

    movers: MoverMix = field(default_factory=_corridor_mix)  # more head-on and crossing
    corridor_length_m: tuple[float, float] = (12.0, 25.0)  # [m]
    corridor_width_m: tuple[float, float] = (1.4, 3.0)  # [m]
    n_doors: tuple[int, int] = (0, 4)  # doorways in the side walls
    door_width_m: tuple[float, float] = (0.9, 1.4)  # [m]
    niche_depth_m: float = 1.5  # depth of the space behind a door [m]
    n_people: tuple[int, int] = (1, 6)  # people per scenario
    n_forklifts: tuple[int, int] = (0, 1)  # forklifts (head-on, where there is room)

    def __post_init__(self) -> None:
        prefix = "scenarios.corridor"
        self._check_common(prefix)
        check_range(self.corridor_length_m, f"{prefix}.corridor_length_m", lo=6.0)
        check_range(self.corridor_width_m, f"{prefix}.corridor_width_m",
                    lo=2 * self.robot_radius_m + 0.4)
        check_range(self.n_doors, f"{prefix}.n_doors", integer=True)
        check_range(self.door_width_m, f"{prefix}.door_width_m", lo=0.5)
        if not (np.isfinite(self.niche_depth_m) and self.niche_depth_m > 0):
            raise ValueError(f"{prefix}.niche_depth_m must be a finite number > 0")


def generate_corridor(params: CorridorParams, n_episodes: int,
                      rng: np.random.Generator | int | None = None) -> World:
    """``n_episodes`` corridors; a seed gives the same batch bit for bit."""
    return stack_worlds([_one(params, g) for g in episode_rngs(n_episodes, rng)])


def _one(p: CorridorParams, rng: np.random.Generator) -> World:
    length, width = draw(rng, p.corridor_length_m), draw(rng, p.corridor_width_m)
    depth = p.niche_depth_m
    room = (0.0, -depth, length, width + depth)
    # Doorways: drawn along the inner 80 % of the corridor, on either side, not overlapping.
    doors: list[tuple[float, float, int]] = []
    for _ in range(draw_int(rng, p.n_doors)):
        w = draw(rng, p.door_width_m)
        x = rng.uniform(0.1 * length, 0.9 * length - w)
        side = int(rng.integers(2))
        if all(side != s or x + w + 0.5 < x0 or x0 + w0 + 0.5 < x for x0, w0, s in doors):
            doors.append((x, w, side))
    solids = []
    for side, (y0, y1) in enumerate(((-depth, 0.0), (width, width + depth))):
        xs = sorted((x, x + w) for x, w, s in doors if s == side)
        cursor = 0.0
        for a, b in xs:
            solids.append([cursor, y0, a, y1])
            cursor = b
        solids.append([cursor, y0, length, y1])
    y_mid = width / 2
    start = (0.6, y_mid, 0.0)
    route = np.array([(length - 0.6, y_mid)])
    r_person, r_robot = p.person_radius_m[1], p.robot_radius_m
    lanes, fork = [], []
    # Head-on: a lane along one side, from the far end, where the robot can pass.
    for r, out in ((r_person, lanes), (p.forklift_width_m / 2, fork)):
        if width >= 2 * r + 2 * r_robot + 0.3:
            side = rng.choice([-1.0, 1.0])
            y = y_mid + side * (width / 2 - r - 0.1)
            out.append(Lane((length - 0.3, y), (0.3, y), r, one_way=True))
    return populate(rng, p, np.array(solids), room, start, route, lanes, fork,
                    box_side_m=max(width / 2 - 0.2, 0.0))
