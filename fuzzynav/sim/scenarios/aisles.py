"""Procedural warehouse: rows of racks, aisles and cross aisles, pillars, all drawn per scenario.

Layout (x along the racks): ``n_rows`` rows of racks, each cut into ``n_segments`` racks of
``rack_length_m`` by cross aisles of ``cross_aisle_width_m`` (one at each end of the rows and one
between neighbouring racks of a row); aisles of ``aisle_width_m`` between rows and beyond the
outer rows, up to the room's walls. Pillars (squares) stand against rack ends, in the cross
aisles, where a building's columns are. The room is as large as the layout.

Route: the robot starts in one aisle, drives it to a cross aisle, follows the cross aisle to
another aisle (at most ``max_aisle_hops`` away) and ends inside that one. Every waypoint is on
the centre line of an aisle or a cross aisle (where they meet), so no waypoint sits inside or
behind a rack, and every leg is a straight line along free space; pillars leave the middle of
the cross aisle free.

People walk the aisles wide enough to pass them and the cross aisles; forklifts drive the cross
aisles and the outer aisles in a lane on one side; boxes (pallets) stand in the robot's aisles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fuzzynav.sim.scenarios._build import episode_rngs
from fuzzynav.sim.scenarios._family import FamilyParams, populate
from fuzzynav.sim.scenarios._movers import Lane, check_range, draw, draw_int
from fuzzynav.sim.world import World, stack_worlds

__all__ = ["AislesParams", "generate_aisles"]


@dataclass(frozen=True)
class AislesParams(FamilyParams):
    """A procedural warehouse (module docstring); ranges are drawn per scenario."""

    n_rows: tuple[int, int] = (2, 6)  # rows of racks
    n_segments: tuple[int, int] = (1, 3)  # racks per row, cross aisles between them
    rack_length_m: tuple[float, float] = (2.0, 8.0)  # [m]
    rack_depth_m: tuple[float, float] = (0.8, 1.2)  # [m]
    aisle_width_m: tuple[float, float] = (1.0, 3.0)  # free width between rows [m]
    cross_aisle_width_m: tuple[float, float] = (1.8, 3.0)  # [m]
    n_pillars: tuple[int, int] = (0, 4)  # pillars against rack ends
    pillar_size_m: tuple[float, float] = (0.3, 0.5)  # side of a square pillar [m]
    max_aisle_hops: int = 3  # the route's two aisles are at most this many aisles apart

    def __post_init__(self) -> None:
        prefix = "scenarios.aisles"
        self._check_common(prefix)
        for name, lo in (("n_rows", 2), ("n_segments", 1), ("n_pillars", 0)):
            check_range(getattr(self, name), f"{prefix}.{name}", lo=lo, integer=True)
        check_range(self.rack_length_m, f"{prefix}.rack_length_m", lo=2.0)
        if int(self.max_aisle_hops) != self.max_aisle_hops or self.max_aisle_hops < 1:
            raise ValueError(f"{prefix}.max_aisle_hops must be an integer >= 1")
        check_range(self.rack_depth_m, f"{prefix}.rack_depth_m", lo=0.1)
        need = 2 * self.robot_radius_m + 0.2
        check_range(self.aisle_width_m, f"{prefix}.aisle_width_m", lo=need)
        check_range(self.pillar_size_m, f"{prefix}.pillar_size_m", lo=0.05)
        # The middle of a cross aisle stays free beside a pillar: half the width less a pillar.
        check_range(self.cross_aisle_width_m, f"{prefix}.cross_aisle_width_m",
                    lo=2 * (self.pillar_size_m[1] + self.robot_radius_m + 0.1))


def generate_aisles(params: AislesParams, n_episodes: int,
                    rng: np.random.Generator | int | None = None) -> World:
    """``n_episodes`` procedural warehouses; a seed gives the same batch bit for bit."""
    return stack_worlds([_one(params, g) for g in episode_rngs(n_episodes, rng)])


def _one(p: AislesParams, rng: np.random.Generator) -> World:
    rows, segs = draw_int(rng, p.n_rows), draw_int(rng, p.n_segments)
    length, depth = draw(rng, p.rack_length_m), draw(rng, p.rack_depth_m)
    aisle, cross = draw(rng, p.aisle_width_m), draw(rng, p.cross_aisle_width_m)
    pitch = length + cross  # [m] from one cross aisle to the next
    x_cross = np.array([cross / 2 + i * pitch for i in range(segs + 1)])  # centre lines
    y_aisle = np.array([aisle / 2 + j * (aisle + depth) for j in range(rows + 1)])
    room = (0.0, 0.0, x_cross[-1] + cross / 2, y_aisle[-1] + aisle / 2)
    racks = [[cross + i * pitch, aisle + j * (aisle + depth),
              cross + i * pitch + length, aisle + j * (aisle + depth) + depth]
             for i in range(segs) for j in range(rows)]
    # Pillars against rack ends, centred on the row: each a rack end drawn without repeats.
    ends = [(i, j, side) for i in range(segs) for j in range(rows) for side in (0, 1)]
    n_pillars = min(draw_int(rng, p.n_pillars), len(ends))
    for e in rng.choice(len(ends), size=n_pillars, replace=False):
        i, j, side = ends[int(e)]
        s = draw(rng, p.pillar_size_m)
        yc = aisle + j * (aisle + depth) + depth / 2
        x0 = cross + i * pitch - s if side == 0 else cross + i * pitch + length
        racks.append([x0, yc - s / 2, x0 + s, yc + s / 2])
    # Two aisles at most ``max_aisle_hops`` apart, so a route stays within an episode's time.
    a = int(rng.integers(rows + 1))
    others = [j for j in range(rows + 1) if j != a and abs(j - a) <= p.max_aisle_hops]
    b = others[int(rng.integers(len(others)))]
    c = int(rng.integers(segs + 1))
    # The start is in aisle a's part next to the chosen cross aisle, the goal in aisle b's.
    seg_start = min(max(c - 1 if c == segs or rng.random() < 0.5 else c, 0), segs - 1)
    seg_goal = min(max(c - 1 if c == segs or rng.random() < 0.5 else c, 0), segs - 1)
    x_start = cross + seg_start * pitch + rng.uniform(0.3, 0.7) * length
    x_goal = cross + seg_goal * pitch + rng.uniform(0.3, 0.7) * length
    heading = 0.0 if x_cross[c] > x_start else np.pi
    start = (x_start, y_aisle[a], heading)
    route = np.array([(x_cross[c], y_aisle[a]), (x_cross[c], y_aisle[b]), (x_goal, y_aisle[b])])
    # Lanes: every aisle and cross aisle end to end; people only where they can be passed.
    r_max, r_robot = p.person_radius_m[1], p.robot_radius_m
    passable = 2 * r_max + 2 * r_robot + 0.3
    x_lo, x_hi, y_lo, y_hi = room[0] + 0.4, room[2] - 0.4, room[1] + 0.4, room[3] - 0.4
    aisles = [Lane((x_lo, y), (x_hi, y), aisle / 2) for y in y_aisle]
    beside = p.pillar_size_m[1] if n_pillars else 0.0  # people keep clear of the pillars
    crosses = [Lane((x, y_lo), (x, y_hi), cross / 2 - beside) for x in x_cross]
    lanes = [lane for lane in aisles if 2 * lane.half_width_m >= passable] + crosses
    fork = []
    r_fork = p.forklift_width_m / 2
    for lane in crosses + [aisles[0], aisles[-1]]:
        free = 2 * lane.half_width_m
        if free >= 2 * r_fork + 2 * r_robot + 0.3:  # room to pass it
            shift = lane.half_width_m - r_fork - 0.1
            vertical = lane.a[0] == lane.b[0]
            dx, dy = (shift, 0.0) if vertical else (0.0, shift)
            fork.append(Lane((lane.a[0] + dx, lane.a[1] + dy), (lane.b[0] + dx, lane.b[1] + dy),
                             r_fork))
    return populate(rng, p, np.array(racks), room, start, route, lanes, fork,
                    box_side_m=max(aisle / 2 - 0.2, 0.0))
