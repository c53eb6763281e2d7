"""People, forklifts and boxes placed on a layout: the mover behaviours shared by the families.

A family describes its floor by *lanes* (segments of free space along which people may walk, at
least a person's radius from every wall) and the robot's route; this module turns counts and a
:class:`MoverMix` into :class:`ObstacleSpec` lists. Behaviours (``MoverMix`` weights, one drawn
per person or group):

- ``straight``: walks one lane at a constant velocity and never gives way, timed to be on the
  lane while the robot drives the route (it walks on past the lane's end, out of the room);
- ``patrol``: walks a lane back and forth, never giving way;
- ``stop_and_go``: a patrol that stands for ``pause_s`` after every ``go_s`` of walking;
- ``crossing``: walks across the route, timed to reach it where the robot will be at a nominal
  speed (``robot_speed_mps``), never giving way: it steps out from the edge of free space;
- ``group``: 2-3 people side by side on one lane, walking back and forth, never giving way;
- ``social``: a reactive pedestrian of the Social Force Model (``fuzzynav.sim.social``) that
  walks a lane back and forth and gives way to the robot, walls and other movers;
- ``social_group``: 2-3 reactive pedestrians walking a lane together (the group forces).

Forklifts are 1 x 2 m vehicles: two circles of half their width, one behind the other along
their lane, driving it back and forth together. Boxes are static circles that appear at random
times, off the route's points and with room for the robot to pass between them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from fuzzynav.sim.scenarios._build import ObstacleSpec, segment_distances
from fuzzynav.sim.scenarios.warehouse import _position_at_zero
from fuzzynav.sim.world import KIND_CONSTANT_VELOCITY, KIND_PATROL, KIND_SOCIAL, KIND_STATIC

__all__ = ["BEHAVIOURS", "NON_YIELDING", "Lane", "MoverMix", "check_range", "draw",
           "draw_int", "place_boxes", "place_forklifts", "place_people"]

Clear = Callable[[np.ndarray, float], bool]  # (xy [m], radius [m]) -> may an obstacle be there
BEHAVIOURS = ("straight", "patrol", "stop_and_go", "crossing", "group", "social", "social_group")
NON_YIELDING = ("straight", "patrol", "stop_and_go", "crossing", "group")


def check_range(value, prefix: str, lo: float = 0.0, integer: bool = False) -> None:
    """A ``[min, max]`` range field: two numbers, ``lo <= min <= max``."""
    if not (isinstance(value, tuple) and len(value) == 2):
        raise ValueError(f"{prefix} must be a list [min, max]")
    a, b = value
    if integer and (int(a) != a or int(b) != b):
        raise ValueError(f"{prefix} must hold integers")
    if not (np.isfinite(a) and np.isfinite(b) and lo <= a <= b):
        raise ValueError(f"{prefix} must be [min, max] with {lo:g} <= min <= max, got {value}")


def draw(rng: np.random.Generator, value: tuple[float, float]) -> float:
    """A uniform draw from ``[min, max]`` (the value itself when min == max: no draw)."""
    a, b = value
    return float(a) if a == b else float(rng.uniform(a, b))


def draw_int(rng: np.random.Generator, value: tuple[int, int]) -> int:
    a, b = int(value[0]), int(value[1])
    return a if a == b else int(rng.integers(a, b + 1))


@dataclass(frozen=True)
class MoverMix:
    """Relative weights of the behaviours (module docstring); one is drawn per person."""

    straight: float = 1.0  # non-yielding, constant velocity along a lane
    patrol: float = 1.0  # non-yielding, back and forth along a lane
    stop_and_go: float = 1.0  # non-yielding patrol with pauses
    crossing: float = 1.0  # non-yielding, across the route, timed to meet the robot
    group: float = 0.5  # 2-3 non-yielding walkers side by side
    social: float = 1.0  # a reactive (Social Force Model) pedestrian
    social_group: float = 0.5  # 2-3 reactive pedestrians walking together
    go_s: tuple[float, float] = (2.0, 6.0)  # stop and go: walking time between pauses [s]
    pause_s: tuple[float, float] = (1.0, 4.0)  # stop and go: standing time [s]

    def __post_init__(self) -> None:
        for name in BEHAVIOURS:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
                raise ValueError(f"movers.{name} must be a number >= 0")
        if sum(getattr(self, n) for n in BEHAVIOURS) <= 0:
            raise ValueError("movers: at least one behaviour needs a weight > 0")
        check_range(self.go_s, "movers.go_s", lo=0.1)
        check_range(self.pause_s, "movers.pause_s", lo=0.1)

    def weights(self) -> np.ndarray:
        w = np.array([getattr(self, n) for n in BEHAVIOURS], float)
        return w / w.sum()


@dataclass(frozen=True)
class Lane:
    """A segment of free space people may walk along [m]; ``half_width_m`` is how far to each
    side of it the floor is free (for side-by-side groups and offsets); a ``one_way`` lane is
    walked from ``a`` towards ``b`` only (head-on traffic)."""

    a: tuple[float, float]
    b: tuple[float, float]
    half_width_m: float
    one_way: bool = False

    @property
    def length_m(self) -> float:
        return float(np.hypot(self.b[0] - self.a[0], self.b[1] - self.a[1]))


def _walk_phase(rng, length_m: float, speed_mps: float) -> float:
    return float(rng.uniform(0.0, 2 * length_m / speed_mps))


def _route_points(route: np.ndarray, step_m: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Points along the route polyline every ``step_m`` and their arc length from the start."""
    pts, arc = [route[0]], [0.0]
    for p, q in zip(route[:-1], route[1:], strict=True):
        seg = float(np.hypot(*(q - p)))
        n = max(int(seg / step_m), 1)
        for i in range(1, n + 1):
            pts.append(p + (q - p) * i / n)
            arc.append(arc[-1] + seg / n)
    return np.array(pts), np.array(arc)


def _free_extent(walls: np.ndarray, xy: np.ndarray, u: np.ndarray) -> float:
    """Distance from ``xy`` along unit ``u`` to the first wall segment (S, 2, 2) [m]."""
    a = walls[:, 0] - xy
    e = walls[:, 1] - walls[:, 0]
    den = u[0] * e[:, 1] - u[1] * e[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]) / den
        s = (a[:, 0] * u[1] - a[:, 1] * u[0]) / den
    hit = (den != 0) & (t > 0) & (s >= 0) & (s <= 1)
    return float(np.min(t[hit], initial=np.inf))


def place_people(rng: np.random.Generator, n_people: int, mix: MoverMix, lanes: Sequence[Lane],
                 route: np.ndarray, walls: np.ndarray, radius_m: float,
                 speed_mps: tuple[float, float], robot_speed_mps: float,
                 clear: Clear) -> list[ObstacleSpec]:
    """At most ``n_people`` people by the mix (fewer where the layout has no room).

    ``route`` (W + 1, 2) is start then waypoints, ``walls``
    (S, 2, 2) every wall segment, ``clear(xy, r)`` says whether an obstacle of radius ``r`` may
    be at ``xy`` at t = 0 (off the route's points). Groups count as their members."""
    people: list[ObstacleSpec] = []
    weights = mix.weights()
    route_pts, route_arc = _route_points(np.asarray(route, float))
    group_id, failures = 0, 0
    while len(people) < n_people and failures < 20:
        behaviour = BEHAVIOURS[int(rng.choice(len(BEHAVIOURS), p=weights))]
        speed = draw(rng, speed_mps)
        made = None
        for _ in range(50):
            made = _one(rng, behaviour, mix, lanes, route_pts, route_arc, walls, radius_m, speed,
                        robot_speed_mps, min(n_people - len(people), 3), group_id)
            if made and all(clear(_position_at_zero(s), radius_m) for s in made):
                break
            made = None
        if made is None:  # no room for this behaviour on this layout: draw another
            failures += 1
            continue
        people.extend(made)
        group_id += 1
    return people


def _one(rng, behaviour, mix, lanes, route_pts, route_arc, walls, r, speed, robot_speed,
         room, group_id) -> list[ObstacleSpec] | None:
    if behaviour == "crossing":
        return _crossing(rng, route_pts, route_arc, walls, r, speed, robot_speed)
    if not lanes:
        return None
    lane = lanes[int(rng.integers(len(lanes)))]
    a, b = np.array(lane.a), np.array(lane.b)
    if rng.random() < 0.5 and not lane.one_way:
        a, b = b, a
    d = (b - a) / max(lane.length_m, 1e-9)
    normal = np.array([-d[1], d[0]])
    off = rng.uniform(-1, 1) * max(lane.half_width_m - r, 0.0)
    if behaviour == "straight":
        # On the lane while the robot drives: it enters the lane at a time drawn over the first
        # lane-crossing's worth of the robot's drive.
        start = a + normal * off
        t_enter = rng.uniform(-lane.length_m / speed, route_arc[-1] / robot_speed * 0.5)
        return [ObstacleSpec(tuple(start - d * speed * min(t_enter, 0.0)), r,
                             kind=KIND_CONSTANT_VELOCITY, t_appear_s=max(t_enter, 0.0),
                             velocity_xy=tuple(d * speed))]
    size = 1
    if behaviour in ("group", "social_group"):
        size = min(int(rng.integers(2, 4)), room)
        if lane.half_width_m < r * (2 * size - 1) + 0.1 * (size - 1):
            return None  # no room side by side
    kind = KIND_SOCIAL if behaviour.startswith("social") else KIND_PATROL
    phase = _walk_phase(rng, lane.length_m, speed)
    go = draw(rng, mix.go_s) if behaviour == "stop_and_go" else 0.0
    pause = draw(rng, mix.pause_s) if behaviour == "stop_and_go" else 0.0
    spacing = 2 * r + 0.1  # [m] between the centres of neighbours in a group
    offsets = [off] if size == 1 else \
        list(np.clip(off, -(lane.half_width_m - r * size), lane.half_width_m - r * size)
             + spacing * (np.arange(size) - (size - 1) / 2))
    group = group_id if behaviour == "social_group" else -1
    out = []
    for o in offsets:
        pa, pb = tuple(a + normal * o), tuple(b + normal * o)
        out.append(ObstacleSpec(pa, r, kind=kind, t_appear_s=-phase, patrol_xy=(pa, pb),
                                speed_mps=speed, go_s=go, pause_s=pause, group=group))
    return out


def _crossing(rng, route_pts, route_arc, walls, r, speed, robot_speed) -> list[ObstacleSpec] | None:
    """Back and forth across the route at a route point, at it when the robot is."""
    i = int(rng.integers(1, len(route_pts)))
    p = route_pts[i]
    d = route_pts[i] - route_pts[i - 1]
    d = d / max(float(np.hypot(*d)), 1e-9)
    u = np.array([-d[1], d[0]]) * rng.choice([-1.0, 1.0])
    near = min(_free_extent(walls, p, u), 8.0) - r - 0.05  # [m] free to one side ...
    far = min(_free_extent(walls, p, -u), 8.0) - r - 0.05  # ... and to the other
    if near < 0.5 or far < 0.5:
        return None
    a, b = p + u * near, p - u * far
    t_meet = route_arc[i] / robot_speed * rng.uniform(0.8, 1.2)  # [s]
    # It leaves a at t_appear and is at p after near / speed, walking towards b.
    return [ObstacleSpec(tuple(a), r, kind=KIND_PATROL, t_appear_s=t_meet - near / speed,
                         patrol_xy=(tuple(a), tuple(b)), speed_mps=speed)]


def place_forklifts(rng: np.random.Generator, n: int, lanes: Sequence[Lane], width_m: float,
                    speed_mps: float, clear: Clear) -> list[ObstacleSpec]:
    """At most ``n`` forklifts of ``width_m`` x 2 ``width_m``, back and forth along lanes."""
    r = width_m / 2
    fit = [lane for lane in lanes if lane.half_width_m >= r and lane.length_m > 4 * r]
    out: list[ObstacleSpec] = []
    for _ in range(n):
        for _ in range(50 if fit else 0):
            lane = fit[int(rng.integers(len(fit)))]
            a, b = np.array(lane.a), np.array(lane.b)
            d = (b - a) / lane.length_m
            phase = _walk_phase(rng, lane.length_m - 4 * r, speed_mps)
            # Two circles 2 r apart along the lane, each walking the lane shortened by the
            # other's place, so they keep their spacing and turn together: a 2 r x 4 r vehicle.
            parts = []
            for back, front in ((r, 3 * r), (3 * r, r)):
                pa, pb = tuple(a + d * back), tuple(b - d * front)
                parts.append(ObstacleSpec(pa, r, kind=KIND_PATROL, t_appear_s=-phase,
                                          patrol_xy=(pa, pb), speed_mps=speed_mps))
            if all(clear(_position_at_zero(s), r) for s in parts):
                out.extend(parts)
                break
    return out


def place_boxes(rng: np.random.Generator, n: int, route: np.ndarray, radius_m: tuple[float, float],
                side_m: float, appear_max_s: float, robot_radius_m: float, walls: np.ndarray,
                others: Sequence[ObstacleSpec], clear: Clear) -> list[ObstacleSpec]:
    """At most ``n`` static boxes near the route's legs (``side_m`` to a side of the leg at most),
    appearing uniformly in [0, appear_max_s], each leaving the robot room to pass: a gap of at
    least its diameter + 0.2 m to every other static obstacle and to every wall segment but
    those it stands against (within 0.05 m), so a box against one rack never narrows the aisle
    to less than that on its other side."""
    out: list[ObstacleSpec] = []
    route = np.asarray(route, float)
    need = 2 * robot_radius_m + 0.2
    for _ in range(n):
        for _ in range(50):
            leg = int(rng.integers(len(route) - 1))
            p, q = route[leg], route[leg + 1]
            d = q - p
            length = float(np.hypot(*d))
            if length < 2.0:
                continue
            d = d / length
            normal = np.array([-d[1], d[0]])
            r = draw(rng, radius_m)
            xy = p + d * rng.uniform(1.0, length - 1.0) + normal * rng.uniform(-side_m, side_m)
            wall_gap = segment_distances(walls, xy) - r  # (S,)
            statics = [o for o in (*others, *out) if o.kind == KIND_STATIC]
            apart = all(np.hypot(*(xy - np.array(o.xy))) - o.radius_m - r >= need
                        for o in statics)
            # each wall: either the robot passes between, or the box stands against that wall
            walls_ok = bool(np.all((wall_gap > 0) & ((wall_gap >= need) | (wall_gap <= 0.05))))
            if walls_ok and apart and clear(xy, r):
                out.append(ObstacleSpec(tuple(xy), r, t_appear_s=rng.uniform(0, appear_max_s)))
                break
    return out

