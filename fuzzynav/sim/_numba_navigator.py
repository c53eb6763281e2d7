"""``FuzzyNavigator.step`` compiled (numba, the optional ``fast`` extra), for the simulator.

The numpy navigator (``fuzzynav.controllers.navigator``) is the reference and the one the robot
runs; it evaluates the batch with a few dozen whole-array operations a step, whose fixed cost
(~1 ms a step, whatever the batch) is most of a tuning step's cost that does not shrink when the
batch is split over processes. Here the same step is one pass over the episodes: zones, the
OAFLC of every obstacle in both zones, TFLC, the blend, the brake and evasion, in cache and without
temporaries. ``tests/sim/test_numba_navigator.py`` asserts that the two agree to 1e-12 on random
scenes and over whole rollouts.

The fuzzy systems are packed once (:func:`pack`): every input's trapezoids with their slopes,
clip or wrap bounds, the rule table as (P, O, N) with its per-output range, and the zone
parameters as (P,) arrays; P is the batch (one controller per episode) or 1 (one shared).
Inference skips the labels an input does not touch: a product rule with a zero membership adds
nothing, so the weighted average sums the same terms as the reference (to rounding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from fuzzynav.controllers.navigator import (
    EVADE_MOVER_MPS,
    EVADE_SAMPLE_S,
    MODE_ARRIVED,
    MODE_EVADE,
    MODE_OAFLC,
    MODE_RECOVER,
    MODE_TFLC,
    NEAR_FLOOR_M,
    FuzzyNavigator,
)
from fuzzynav.controllers.oaflc import STATIC_SPEED_MPS
from fuzzynav.controllers.obstacles import ObstacleEstimates
from fuzzynav.fis import FuzzySystem
from fuzzynav.fis.membership import trapezoid_slopes
from fuzzynav.params import NAVIGATOR_PARAMS

__all__ = ["PackedNavigator", "pack", "step"]

_COLUMN = {p.name: i for i, p in enumerate(NAVIGATOR_PARAMS)}  # name -> its zone column


@dataclass(frozen=True)
class PackedSystem:
    """One weighted-average product FIS as flat arrays; P rows (1: shared by the batch)."""

    name: str
    input_names: tuple[str, ...]
    sizes: np.ndarray  # (I,) int64 labels per input
    offsets: np.ndarray  # (I,) int64 first label of each input in the label axis L = sum(sizes)
    low: np.ndarray  # (I,) universe low
    high: np.ndarray  # (I,) universe high
    circular: np.ndarray  # (I,) bool, the universe wraps
    mf: np.ndarray  # (P, L, 6) a, d, 1 / rise, 1 / fall, rise step, fall step
    table: np.ndarray  # (P, O, N) consequents, rules in C order of their label combination
    table_min: np.ndarray  # (P, O) least consequent of each output
    table_max: np.ndarray  # (P, O)
    fallback: np.ndarray  # (O,)
    eps: float

    def arrays(self) -> tuple:
        """What the compiled inference reads, in the order ``_infer`` unpacks it."""
        return (self.sizes, self.offsets, self.low, self.high, self.circular, self.mf,
                self.table, self.table_min, self.table_max, self.fallback, self.eps)


@dataclass(frozen=True)
class PackedNavigator:
    tflc: PackedSystem
    oaflc: PackedSystem
    zone: np.ndarray  # (P, Z) the tuned scalars in fuzzynav.params.NAVIGATOR_PARAMS' order
    obstacle_speed_max_mps: float
    robot_radius_m: float
    track_width_m: float  # the evading arcs' turn rate [m]
    any_brake: bool  # some row brakes: every row's wheels are then recomposed, as the reference
    any_evade: bool  # some row evades: evasion is then tested in every row


def _pack_system(system: FuzzySystem) -> PackedSystem:
    if system.and_operator != "product" or system.defuzzifier != "weighted_average":
        raise ValueError(f"{system.name}: the compiled navigator takes weighted-average product "
                         f"systems, got {system.and_operator} / {system.defuzzifier}")
    n_in = len(system.inputs)
    table = np.asarray(system.consequents, dtype=float)
    rows = table.shape[0] if table.ndim == n_in + 2 else 1
    for v in system.inputs:
        if np.ndim(v.mfs) == 3:
            rows = max(rows, np.shape(v.mfs)[0])
    parts = []
    for v in system.inputs:
        abcd = np.broadcast_to(np.asarray(v.mfs, dtype=float), (rows, len(v.labels), 4))
        a, b, c, d = np.moveaxis(abcd, -1, 0)
        parts.append(np.stack([a, d, *trapezoid_slopes(a, b, c, d)], axis=-1))
    sizes = np.array([len(v.labels) for v in system.inputs], dtype=np.int64)
    n_out = len(system.outputs)
    flat = np.broadcast_to(table.reshape(-1, n_out, int(np.prod(sizes))),
                           (rows, n_out, int(np.prod(sizes))))
    return PackedSystem(
        name=system.name,
        input_names=tuple(v.name for v in system.inputs),
        sizes=sizes,
        offsets=np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64),
        low=np.array([v.universe[0] for v in system.inputs], dtype=float),
        high=np.array([v.universe[1] for v in system.inputs], dtype=float),
        circular=np.array([v.circular for v in system.inputs], dtype=np.bool_),
        mf=np.ascontiguousarray(np.concatenate(parts, axis=1)),
        table=np.ascontiguousarray(flat),
        table_min=np.ascontiguousarray(flat.min(axis=-1)),
        table_max=np.ascontiguousarray(flat.max(axis=-1)),
        fallback=system.fallback_values().astype(float),
        eps=float(system.eps),
    )


def pack(navigator: FuzzyNavigator) -> PackedNavigator:
    """The navigator's systems and zone parameters as the compiled step reads them (once per
    navigator, not per step)."""
    values = [np.atleast_1d(np.asarray(getattr(navigator, p.name), dtype=float))
              for p in NAVIGATOR_PARAMS]
    rows = max(v.shape[0] for v in values)
    zone = np.stack([np.broadcast_to(v, (rows,)) for v in values], axis=1)  # (P, Z)
    return PackedNavigator(
        tflc=_pack_system(navigator.tflc),
        oaflc=_pack_system(navigator.oaflc),
        zone=np.ascontiguousarray(zone),
        obstacle_speed_max_mps=float(navigator.obstacle_speed_max_mps),
        robot_radius_m=float(navigator.robot_radius_m),
        track_width_m=float(navigator.track_width_m),
        any_brake=bool((zone[:, _COLUMN["brake_time_s"]] > 0).any()),
        any_evade=bool((zone[:, _COLUMN["evade_time_s"]] > 0).any()),
    )


def step(packed: PackedNavigator, pose: np.ndarray, speed_mps: np.ndarray,
         target_xy: np.ndarray, arrived: np.ndarray, obstacles: ObstacleEstimates,
         prev_mode: np.ndarray | None = None,
         recovering: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(B, 2) wheel speeds [m/s] and (B,) int8 modes of ``FuzzyNavigator.step`` (same
    arguments).

    Raises:
        ValueError: a fuzzy system's input is not finite (as ``fuzzynav.fis.evaluate``).
    """
    batch = pose.shape[0]
    wheels = np.empty((batch, 2))
    mode = np.empty(batch, np.int8)
    bad = np.full(2, -1, np.int64)  # first episode with an input not finite, and the input
    # (TFLC's, then OAFLC's)
    f64, c = np.float64, np.ascontiguousarray
    t, o = packed.tflc, packed.oaflc
    evading = np.zeros(batch, np.bool_) if prev_mode is None else c(prev_mode == MODE_EVADE)
    detour = np.zeros(batch, np.bool_) if recovering is None else c(recovering, np.bool_)
    _step(c(pose, f64), c(speed_mps, f64), c(target_xy, f64), c(arrived, np.bool_), evading,
          detour,
          c(obstacles.centre_xy, f64), c(obstacles.radius_m, f64), c(obstacles.velocity_xy, f64),
          c(obstacles.valid, np.bool_), packed.zone, packed.obstacle_speed_max_mps,
          packed.robot_radius_m, packed.track_width_m, float(STATIC_SPEED_MPS),
          packed.any_brake, packed.any_evade,
          t.arrays(), o.arrays(), MODE_TFLC, MODE_OAFLC, MODE_ARRIVED, MODE_EVADE, MODE_RECOVER,
          wheels, mode, bad)
    if bad[0] >= 0:
        system, k = (t, bad[1]) if bad[1] < len(t.input_names) else (o, bad[1] - len(t.input_names))
        raise ValueError(f"{system.name}: input {system.input_names[k]!r} is not finite "
                         f"(episode {bad[0]})")
    return wheels, mode


@numba.njit(cache=True, inline="always")
def _wrap(angle: float) -> float:
    """Angle into [-pi, pi), as ``np.mod(angle + pi, 2 pi) - pi``."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True, inline="always")
def _trapezoid(x: float, mf) -> float:
    """``fuzzynav.fis.membership.trapezoid_membership`` of one input in one label."""
    rise = (x - mf[0]) * mf[2] + mf[4]
    fall = (mf[1] - x) * mf[3] + mf[5]
    return min(max(min(rise, fall), 0.0), 1.0)


@numba.njit(cache=True, error_model="numpy")
def _scratch(system):
    """``_infer``'s work arrays for one system: memberships (L,), touched labels (L,), their
    count per input (I,)."""
    n_labels, n_in = system[5].shape[1], system[0].shape[0]
    return np.empty(n_labels), np.empty(n_labels, np.int64), np.empty(n_in, np.int64)


@numba.njit(cache=True, error_model="numpy")
def _infer(x, system, b, scratch, out):
    """Weighted-average product inference of one input vector ``x`` (I,) by episode ``b``'s
    row of ``system`` (``PackedSystem.arrays``) into ``out`` (O,). Returns -1, or the first
    input that is not finite (``out`` is then untouched)."""
    sizes, offsets, low, high, circular, mf_rows, tables, mins, maxs, fallback, eps = system
    row = b % mf_rows.shape[0]
    mf, table, table_min, table_max = mf_rows[row], tables[row], mins[row], maxs[row]
    mu, nonzero, count = scratch
    n_in = sizes.shape[0]
    total = 1.0
    for k in range(n_in):
        v = x[k]
        if not math.isfinite(v):
            return k
        lo, hi = low[k], high[k]
        if circular[k]:
            v = lo + (v - lo) % (hi - lo)
        else:
            v = min(max(v, lo), hi)
        period = hi - lo  # circular universes only
        s = 0.0
        n = 0
        for m in range(sizes[k]):
            j = offsets[k] + m
            value = _trapezoid(v, mf[j])
            if circular[k]:
                value = max(max(value, _trapezoid(v - period, mf[j])),
                            _trapezoid(v + period, mf[j]))
            mu[j] = value
            s += value
            if value != 0.0:
                nonzero[offsets[k] + n] = m
                n += 1
        count[k] = n
        total *= s
    n_out = table.shape[0]
    if not total > eps:
        for q in range(n_out):
            out[q] = fallback[q]
        return -1
    for q in range(n_out):
        out[q] = 0.0
    # An odometer over the touched labels of each input, the last input fastest (C order);
    # every input touches one at least, or the total would be 0.
    digit = np.zeros(n_in, np.int64)
    while True:
        w = 1.0
        rule = 0
        for k in range(n_in):
            m = nonzero[offsets[k] + digit[k]]
            w *= mu[offsets[k] + m]
            rule = rule * sizes[k] + m
        for q in range(n_out):
            out[q] += w * table[q, rule]
        k = n_in - 1
        while k >= 0:
            digit[k] += 1
            if digit[k] < count[k]:
                break
            digit[k] = 0
            k -= 1
        if k < 0:
            break
    for q in range(n_out):
        out[q] = min(max(out[q] / total, table_min[q]), table_max[q])
    return -1


@numba.njit(cache=True, inline="always", error_model="numpy")
def _hull_contains(along, lateral, r1, x, r2) -> bool:
    """``fuzzynav.controllers.zones.hull_contains_along`` of one point."""
    d = r2 - r1
    x_safe = x if x > 0 else 1.0
    kappa = min(max(d / x_safe, -1.0), 1.0)
    if x <= abs(d) or x <= 0:
        lam = 1.0 if d > 0 else 0.0
    else:
        lam = (along + kappa * lateral / math.sqrt(max(1.0 - kappa * kappa, 1e-300))) / x_safe
        lam = min(max(lam, 0.0), 1.0)
    da = along - lam * x
    return math.sqrt(da * da + lateral * lateral) - (r1 + lam * d) <= 0.0


@numba.njit(cache=True, inline="always", error_model="numpy")
def _contact_time(along, across, w_along, w_across, reach, grow) -> float:
    """``fuzzynav.controllers.navigator.contact_time`` of one pair."""
    q0 = along * along + across * across - reach * reach
    q1 = along * w_along + across * w_across - reach * grow
    q2 = w_along * w_along + w_across * w_across - grow * grow
    disc = q1 * q1 - q2 * q0
    if not ((q1 < 0.0 and disc >= 0.0) or (q2 < 0.0 and q0 > 0.0)):
        return math.inf
    return 0.0 if q0 <= 0.0 else q0 / (math.sqrt(max(disc, 0.0)) - q1)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _arc_contact_time(seen, n_seen, v, w, horizon, d_prev) -> float:
    """``fuzzynav.controllers.navigator.arc_contact_time`` of the arc (v, w), the least over
    the ``n_seen`` obstacles in ``seen`` (along, across, u_along, u_across, reach, growth of
    reach each): the robot's path is worked out once a grid time, and the first time any
    obstacle touches and closes is the least of their first times. ``d_prev`` (K,) scratch:
    each obstacle's distance less its growth at the grid's previous time."""
    for k in range(n_seen):
        d_prev[k] = math.sqrt(seen[k, 0] * seen[k, 0] + seen[k, 1] * seen[k, 1])
    for j in range(1, max(int(math.ceil(horizon / EVADE_SAMPLE_S - 1e-9)), 1) + 1):
        t = EVADE_SAMPLE_S * j
        if abs(w) < 1e-9:
            x, y = v * t, 0.0
        else:
            x, y = v * math.sin(w * t) / w, v * (1.0 - math.cos(w * t)) / w
        hit = False
        for k in range(n_seen):
            dx, dy = seen[k, 0] + seen[k, 2] * t - x, seen[k, 1] + seen[k, 3] * t - y
            d = math.sqrt(dx * dx + dy * dy) - seen[k, 5] * t
            hit |= d <= seen[k, 4] and d < d_prev[k]
            d_prev[k] = d
        if hit:
            return t
    return math.inf


@numba.njit(cache=True, inline="always")
def _going(v: float, speed: float) -> bool:
    """A motion at v keeps the direction of a robot moving at speed (at rest it has none)."""
    return (v > 0 and speed > 0) or (v < 0 and speed < 0)


@numba.njit(cache=True, inline="always")
def _prefer(t: float, v: float, speed: float, best: float, chosen: bool, going: bool) -> bool:
    """A motion at v touching at t replaces the best so far (touching at best; ``chosen``:
    not the command; ``going``: keeps the robot's direction), as ``FuzzyNavigator._evade``
    ranks them: later contact, then the command, then the robot's direction, then order."""
    return t > best or (t == best and chosen and not going and _going(v, speed))


@numba.njit(cache=True, error_model="numpy")
def _evade_wheels(b, px, py, cos_h, sin_h, forward, speed, t_e, s_e, turn, spread, track_width,
                  centre, radius_k, velocity, valid, robot_radius, held, evading, seen,
                  d_prev) -> bool:
    """``FuzzyNavigator._evade`` of episode b: False to keep the command, else True with the
    evading (left, right) wheel speeds in ``evading``; ``speed``: V_p; ``held``: it evaded the
    step before.
    ``seen`` (K, 6) and ``d_prev`` (K,) are scratch for the arcs."""
    k_slots = valid.shape[1]
    t_still = math.inf
    first_fwd = first_plus = first_minus = math.inf
    n_seen = 0
    for k in range(k_slots):
        if not valid[b, k]:
            continue
        rx, ry = centre[b, k, 0] - px, centre[b, k, 1] - py
        along, across = cos_h * rx + sin_h * ry, cos_h * ry - sin_h * rx
        ux, uy = velocity[b, k, 0], velocity[b, k, 1]
        u_along, u_across = cos_h * ux + sin_h * uy, cos_h * uy - sin_h * ux
        reach = radius_k[b, k] + robot_radius
        speed_k = math.sqrt(ux * ux + uy * uy)
        grow = spread * speed_k  # how fast the reach grows for ranking the motions [m/s]
        seen[n_seen, 0], seen[n_seen, 1], seen[n_seen, 2] = along, across, u_along
        seen[n_seen, 3], seen[n_seen, 4], seen[n_seen, 5] = u_across, reach, grow
        n_seen += 1
        if speed_k >= EVADE_MOVER_MPS:
            t_still = min(t_still, _contact_time(along, across, u_along, u_across, reach, 0.0))
        first_fwd = min(first_fwd, _contact_time(along, across, u_along - forward, u_across,
                                                 reach, grow))
        first_plus = min(first_plus, _contact_time(along, across, u_along - s_e, u_across,
                                                   reach, grow))
        first_minus = min(first_minus, _contact_time(along, across, u_along + s_e, u_across,
                                                     reach, grow))
    if not (t_still < t_e or held):
        return False
    best, chosen, going = min(first_fwd, t_e), False, False
    if _prefer(min(first_plus, t_e), s_e, speed, best, chosen, going):
        best, chosen, going = min(first_plus, t_e), True, _going(s_e, speed)
        evading[0] = evading[1] = s_e
    if _prefer(min(first_minus, t_e), -s_e, speed, best, chosen, going):
        best, chosen, going = min(first_minus, t_e), True, _going(-s_e, speed)
        evading[0] = evading[1] = -s_e
    if turn > 0:  # the arcs, in the reference's order: forward turning right, forward
        # turning left, back turning left, back turning right
        inner = s_e * (1.0 - turn)
        for a in range(4):
            sign = 1.0 if a < 2 else -1.0
            left = sign * (s_e if a % 2 == 0 else inner)
            right = sign * (inner if a % 2 == 0 else s_e)
            v, w = 0.5 * (left + right), (right - left) / track_width
            first = _arc_contact_time(seen, n_seen, v, w, t_e, d_prev)
            if _prefer(min(first, t_e), v, speed, best, chosen, going):
                best, chosen, going = min(first, t_e), True, _going(v, speed)
                evading[0], evading[1] = left, right
    return chosen


@numba.njit(cache=True, error_model="numpy")
def _step(pose, speed, target, arrived, held, detour, centre, radius_k, velocity, valid, zone,
          v_omax, robot_radius, track_width, static_speed, any_brake, any_evade, tflc, oaflc,
          mode_tflc, mode_oaflc, mode_arrived, mode_evade, mode_recover, wheels, mode, bad):
    batch, k_slots = valid.shape
    z_rows = zone.shape[0]
    n_t_in = tflc[0].shape[0]
    t_scratch, o_scratch = _scratch(tflc), _scratch(oaflc)
    x_t, x_o = np.empty(2), np.empty(3)
    out, blend, evading = np.empty(2), np.empty(2), np.empty(2)
    seen, d_prev = np.empty((k_slots, 6)), np.empty(k_slots)  # the arcs' scratch
    for b in range(batch):
        z = zone[b % z_rows]
        # NAVIGATOR_PARAMS' order (pack); tests/sim/test_numba_navigator.py holds the two to it
        gamma, horizon, bias, least = z[0], z[1], z[2], z[3]
        r_o, kappa, brake, margin = z[4], z[5], z[6], z[7]
        t_evade, s_evade, q_evade, spread = z[8], z[9], z[10], z[11]
        px, py, heading = pose[b, 0], pose[b, 1], pose[b, 2]
        cos_h, sin_h = math.cos(heading), math.sin(heading)
        robot_speed = max(speed[b], 0.0)

        # TFLC: error angle and distance to the waypoint (tflc_inputs).
        dx, dy = target[b, 0] - px, target[b, 1] - py
        x_t[0] = _wrap(math.atan2(dy, dx) - heading)
        x_t[1] = math.sqrt(dx * dx + dy * dy)
        k_bad = _infer(x_t, tflc, b, t_scratch, out)
        if k_bad >= 0:
            if bad[0] < 0:
                bad[0], bad[1] = b, k_bad
            continue
        left, right = out[0], out[1]

        # The zones (Eqs. 10-14), the OAFLC blend and the brake's free travel, per slot.
        blend[0] = blend[1] = 0.0
        norm = 0.0
        engaged = False
        gap = math.inf
        for k in range(k_slots):
            if not valid[b, k]:
                continue
            rx, ry = centre[b, k, 0] - px, centre[b, k, 1] - py
            along = rx * cos_h + ry * sin_h
            lateral = abs(ry * cos_h - rx * sin_h)
            reach = radius_k[b, k] + robot_radius  # the brake's contact distance [m]
            if along > 0 and lateral < reach:
                travel = along - math.sqrt(max(reach * reach - lateral * lateral, 0.0)) - margin
                gap = min(gap, travel)
            if detour[b]:
                continue  # recovering: TFLC alone drives the detour, the brake stays on
            rad = max(radius_k[b, k], r_o)
            r1 = rad + robot_radius + gamma  # Eq. (10)
            x = robot_speed * horizon  # Eq. (11)
            grow = kappa * r1
            if not _hull_contains(along, lateral, r1, x, v_omax * horizon + grow):  # Eq. (12)
                continue
            ux, uy = velocity[b, k, 0], velocity[b, k, 1]
            v_o = math.sqrt(ux * ux + uy * uy)
            if not _hull_contains(along, lateral, r1, x, min(v_o, v_omax) * horizon + grow):
                continue  # Eq. (14)
            clear = math.sqrt(along * along + lateral * lateral) - rad
            weight = 1.0 / max(clear, NEAR_FLOOR_M)
            # OAFLC inputs (oaflc_inputs), P_o moved to the passing side.
            bearing = _wrap(math.atan2(ry, rx) - heading)
            x_o[0] = v_o
            x_o[2] = _wrap(math.atan2(uy, ux) - heading) if v_o >= static_speed else -math.pi
            signed = ry * cos_h - rx * sin_h
            wx = cos_h * ux + sin_h * uy - robot_speed
            wy = cos_h * uy - sin_h * ux
            ww = wx * wx + wy * wy
            t_close = min(max(-(along * wx + signed * wy) / (ww if ww > 0 else 1.0), 0.0),
                          horizon)
            side = 1.0 if signed + wy * t_close + bias >= 0 else -1.0
            x_o[1] = side * max(abs(bearing), least) if abs(bearing) <= math.pi / 2 else bearing
            k_bad = _infer(x_o, oaflc, b, o_scratch, out)
            if k_bad >= 0:
                if bad[0] < 0:
                    bad[0], bad[1] = b, n_t_in + k_bad
                continue
            blend[0] += weight * out[0]
            blend[1] += weight * out[1]
            norm += weight
            engaged = True
        if engaged:
            left, right = blend[0] / norm, blend[1] / norm

        if any_brake:  # forward speed <= free travel / brake time; the turn is kept
            cap = max(gap, 0.0) / brake if brake > 0 else math.inf
            forward = min(0.5 * (left + right), cap)
            turn = 0.5 * (right - left)
            left, right = forward - turn, forward + turn
        evades = False
        if any_evade and t_evade > 0:  # on, back or aside, when a mover would hit
            evades = _evade_wheels(b, px, py, cos_h, sin_h, 0.5 * (left + right), speed[b],
                                   t_evade, s_evade, q_evade, spread, track_width, centre,
                                   radius_k, velocity, valid, robot_radius, held[b], evading,
                                   seen, d_prev)
        if arrived[b]:
            wheels[b, 0] = wheels[b, 1] = 0.0
            mode[b] = mode_arrived
        elif evades:
            wheels[b, 0], wheels[b, 1] = evading[0], evading[1]
            mode[b] = mode_evade
        else:
            wheels[b, 0], wheels[b, 1] = left, right
            mode[b] = mode_oaflc if engaged else (mode_recover if detour[b] else mode_tflc)
