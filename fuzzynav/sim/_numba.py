"""Compiled kernels (numba, the optional ``fast`` extra): the numpy algorithms of
``fuzzynav.sim.lidar`` and ``fuzzynav.sim.perception`` written as per-episode loops.

Imported only when the numba backend is selected (``fuzzynav.sim.backend``). Every kernel does
the same floating-point operations in the same order as its numpy reference, and
``tests/sim/test_numba.py`` asserts that the two agree to 1e-12; the ray caster also skips
work that cannot change a range (``_cast_episode``), and ``tests/sim/test_boundary.py`` holds
it to the reference bit for bit on a map's walls. Compiled with ``cache=True``,
so the compilation cost (a few seconds) is paid once per machine, not once per process.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fuzzynav.sim._trig import cos_sin

__all__ = ["associate", "cast_rays", "clearance", "detect", "obstacle_state", "scan", "sense"]

_INSIDE_MARGIN = 1e-9  # as fuzzynav.sim.lidar._INSIDE_MARGIN
# A segment's beams are those within its angular span widened by this [rad]: 50 times the
# error of _bearing (2e-7 rad), and far above the rounding of the window's arithmetic and of a
# hit test at a segment's end (~1e-13 rad for a 5 cm segment 30 m away).
_TIGHT_MARGIN_RAD = 1e-5


@numba.njit(cache=True, inline="always")
def _window(lo: float, hi: float, full: bool, n_beams: int):
    lo_f = math.floor(lo) - 1.0
    count = math.ceil(hi) + 1.0 - lo_f + 1.0
    if full or not count < n_beams:
        return 0, n_beams
    return int(lo_f), int(count)


@numba.njit(cache=True, inline="always")
def _tight_window(lo_rad: float, hi_rad: float, per_rad: float, full: bool, n_beams: int):
    """First beam (may be negative) and beam count of the beams whose angle lies in
    [lo_rad, hi_rad] (body frame, beam i at i / per_rad) widened by ``_TIGHT_MARGIN_RAD``; every
    beam when ``full`` or when that is at least a turn (or NaN). The segment kernel's window:
    :func:`_window`'s beam of margin on each side is a beam or two more per segment, where a
    map has hundreds of short segments most beams miss."""
    first = np.ceil((lo_rad - _TIGHT_MARGIN_RAD) * per_rad)
    count = np.floor((hi_rad + _TIGHT_MARGIN_RAD) * per_rad) - first + 1.0
    if full or not count < n_beams:
        return 0, n_beams
    return int(first), max(int(count), 0)


@numba.njit(cache=True, inline="always")
def _bearing(y: float, x: float) -> float:
    """atan2(y, x) to within 2e-7 rad, for the beam windows only: their beam of margin (0.016
    rad at 400 beams) absorbs the error, so the windows still hold every beam that can hit and
    no range changes, at a fraction of the cost of libm's atan2. Octant reduction, then atan(z)
    for |z| <= tan(pi/8) by its Taylor series to z^13 (error below |z|^15 / 15)."""
    ax, ay = abs(x), abs(y)
    hi, lo = max(ax, ay), min(ax, ay)
    far = lo > 0.41421356237309503 * hi  # lo / hi above tan(pi / 8)
    # z = (a - 1) / (a + 1) for a = lo / hi beyond tan(pi / 8), else a: one division
    num = lo - hi if far else lo
    den = lo + hi if far else hi
    z = num / den if den > 0 else 0.0
    z2 = z * z
    t = z * (1.0 + z2 * (-1.0 / 3.0 + z2 * (1.0 / 5.0 + z2 * (-1.0 / 7.0 + z2 * (
        1.0 / 9.0 + z2 * (-1.0 / 11.0 + z2 * (1.0 / 13.0)))))))
    t = t + math.pi / 4.0 if far else t
    t = math.pi / 2.0 - t if ay > ax else t
    t = math.pi - t if x < 0 else t
    return -t if y < 0 else t


@numba.njit(cache=True, inline="always")
def _mod_2pi(x: float) -> float:
    """x % (2 pi) as Python and numpy compute it, without the call for x in [-2 pi, 4 pi):
    fmod is x - 2 pi there (exact), or x itself, to which a negative x adds 2 pi (rounded)."""
    m = 2.0 * math.pi
    if 0.0 <= x < m:
        return x
    if m <= x < 2.0 * m:
        return x - m
    if -m <= x < 0.0:
        return x + m
    return x % m


@numba.njit(cache=True, inline="always")
def _ring_index(i: int, n: int) -> int:
    """i % n for n > 0, without the integer division for i in [-n, 2 n) (a window's first
    beam, but for headings of many turns)."""
    if i < -n or i >= 2 * n:
        return i % n
    if i < 0:
        return i + n
    return i - n if i >= n else i


@numba.njit(cache=True, inline="always")
def _near_zero(x: float, y: float) -> bool:
    """hypot(x, y) < 1e-9, with the hypot only when both components are that small."""
    return abs(x) < 1e-9 and abs(y) < 1e-9 and math.hypot(x, y) < 1e-9


@numba.njit(cache=True, inline="always", error_model="numpy")
def _hit_segment(dx, dy, best, ax, ay, ex, ey, num_t):
    """Beams (slices of the directions and the ranges) against one segment; branch-free and
    indexed from 0 (no negative-index wraparound) so that the loop vectorises."""
    for i in range(best.shape[0]):
        den = dx[i] * ey - dy[i] * ex
        t = num_t / den
        num_u = ax * dy[i] - ay * dx[i]  # u = num_u / den in [0, 1], without the division
        hit = ((den != 0) & (t >= 0) & (num_u >= min(den, 0.0)) & (num_u <= max(den, 0.0))
               & (t < best[i]))
        best[i] = t if hit else best[i]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _hit_disc(dx, dy, best, fx, fy, r2):
    """Beams (slices, as for ``_hit_segment``) against one disc; from inside, its far side."""
    for i in range(best.shape[0]):
        tca = fx * dx[i] + fy * dy[i]  # distance to the point of closest approach
        disc = r2 - (fx * fx + fy * fy - tca * tca)
        half = math.sqrt(max(disc, 0.0))
        near = tca - half
        t = near if near >= 0 else tca + half
        hit = (disc >= 0) & (t >= 0) & (t < best[i])
        best[i] = t if hit else best[i]


@numba.njit(cache=True, inline="always")
def _quad_turn(walls, wall_valid, b, q) -> float:
    """+1 (-1) if segments q..q+3 close a convex quad turning left (right) at every corner,
    else 0 (as ``fuzzynav.sim.lidar._quad_turns``)."""
    left = right = 0
    for f in range(4):
        g = q + (f + 1) % 4
        if not (wall_valid[b, q + f] and walls[b, q + f, 1, 0] == walls[b, g, 0, 0]
                and walls[b, q + f, 1, 1] == walls[b, g, 0, 1]):
            return 0.0
        cross = ((walls[b, q + f, 1, 0] - walls[b, q + f, 0, 0])
                 * (walls[b, g, 1, 1] - walls[b, g, 0, 1])
                 - (walls[b, q + f, 1, 1] - walls[b, q + f, 0, 1])
                 * (walls[b, g, 1, 0] - walls[b, g, 0, 0]))
        left += cross > 0
        right += cross < 0
    return 1.0 if left == 4 else (-1.0 if right == 4 else 0.0)


@numba.njit(cache=True, inline="always")
def _limit_row(best, error, range_min, range_max):
    """One scan in place: exact ranges plus the error, then the range limits."""
    for i in range(best.shape[0]):
        r = best[i] + error[i]
        best[i] = np.inf if r >= range_max else (-np.inf if r < range_min else r)


@numba.njit(cache=True, inline="always")
def _box_distance2(ax, ay, bx, by) -> float:
    """Squared distance from the sensor (the origin) to the bounding box of the segment a-b:
    at most the segment's own, and equal to it for a segment along an axis (a map's) [m^2]."""
    gx = max(min(ax, bx), -max(ax, bx), 0.0)
    gy = max(min(ay, by), -max(ay, by), 0.0)
    return gx * gx + gy * gy


@numba.njit(cache=True, inline="always")
def _num_t(walls, b, s, ox, oy) -> float:
    """a' x e of segment s, with a' = a - o; its sign: the side the sensor o is on."""
    return ((walls[b, s, 0, 0] - ox) * (walls[b, s, 1, 1] - walls[b, s, 0, 1])
            - (walls[b, s, 0, 1] - oy) * (walls[b, s, 1, 0] - walls[b, s, 0, 0]))


@numba.njit(cache=True, inline="always", error_model="numpy")
def _cast_episode(b, pose, ca, sa, even, walls, wall_valid, centre_xy, radius_m, active, reach,
                  best, dx, dy, num_t, back):
    """Episode b's exact ranges into ``best`` (R,) where they are within ``reach`` [m] (beyond
    it: a range beyond it, or +inf); dx, dy, num_t, back are scratch.

    Where the reference (``fuzzynav.sim.lidar``) tests each segment against a window of beams
    a beam wider than its angular span on each side, this kernel skips the segments farther
    than ``reach`` and tests each other one against the beams inside its span alone (widened by
    ``_TIGHT_MARGIN_RAD``): neither can change a range, so the ranges are the reference's bit
    for bit, and a map's hundreds of short, mostly distant cell edges cost a fraction.
    """
    n_beams, n_walls = best.shape[0], walls.shape[1]
    step = 2.0 * math.pi / max(n_beams, 1)
    per_rad = 1.0 / step  # [beams/rad]
    ox, oy, th = pose[b, 0], pose[b, 1], pose[b, 2]
    ct, st = math.cos(th), math.sin(th)
    for i in range(n_beams):
        dx[i] = ca[i] * ct - sa[i] * st
        dy[i] = sa[i] * ct + ca[i] * st
        best[i] = np.inf
    for s in range(n_walls):
        back[s] = False
    for q in range(0, n_walls - 3, 4):  # back faces of the closed quads the sensor is out of
        turn = _quad_turn(walls, wall_valid, b, q)
        if turn != 0.0:
            outside = False
            for f in range(q, q + 4):
                num_t[f] = _num_t(walls, b, f, ox, oy)
                outside |= turn * num_t[f] < 0
            for f in range(q, q + 4):
                back[f] = outside and turn * num_t[f] > 0
    # The segments within reach (by the distance to their bounding box, a lower bound of any
    # range to them), each against the beams of its window. A map's walls are closed chains:
    # where a segment starts at the previous one's end, that end's bearing is reused.
    reach2 = (reach * (1.0 + 1e-9) + 1e-9) ** 2
    last, bearing_end = -2, 0.0  # the last segment whose bearings are known, its end's
    for s in range(n_walls):
        if not wall_valid[b, s] or back[s]:
            continue
        ax = walls[b, s, 0, 0] - ox
        ay = walls[b, s, 0, 1] - oy
        bx = walls[b, s, 1, 0] - ox
        by = walls[b, s, 1, 1] - oy
        if _box_distance2(ax, ay, bx, by) > reach2:
            continue
        chained = (last == s - 1 and walls[b, s, 0, 0] == walls[b, last, 1, 0]
                   and walls[b, s, 0, 1] == walls[b, last, 1, 1])
        b0 = (bearing_end if chained else _bearing(ay, ax)) - th
        bearing_end = _bearing(by, bx)
        last = s
        span = _mod_2pi(bearing_end - th - b0 + math.pi) - math.pi
        full = ((abs(span) > math.pi - 1e-6) | _near_zero(ax, ay) | _near_zero(bx, by)
                | (not even))
        start, count = _tight_window(min(b0, b0 + span), max(b0, b0 + span), per_rad, full,
                                     n_beams)  # no beam at all between two beams
        first = _ring_index(start, n_beams)
        end = min(first + count, n_beams)
        wrap = max(first + count - n_beams, 0)  # the window's part past the last beam
        ex = walls[b, s, 1, 0] - walls[b, s, 0, 0]
        ey = walls[b, s, 1, 1] - walls[b, s, 0, 1]
        nt = _num_t(walls, b, s, ox, oy)
        _hit_segment(dx[first:end], dy[first:end], best[first:end], ax, ay, ex, ey, nt)
        _hit_segment(dx[:wrap], dy[:wrap], best[:wrap], ax, ay, ex, ey, nt)
    for k in range(centre_xy.shape[1]):
        if not active[b, k]:
            continue
        fx = centre_xy[b, k, 0] - ox
        fy = centre_xy[b, k, 1] - oy
        r = radius_m[b, k]
        r2 = r ** 2
        d2 = fx * fx + fy * fy
        half_width = math.asin(min(r / math.sqrt(d2), 1.0)) if d2 > 0 else math.pi
        bearing = _bearing(fy, fx) - th
        full = d2 <= r2 * (1.0 + _INSIDE_MARGIN) or not even
        start, count = _window((bearing - half_width) / step, (bearing + half_width) / step,
                               full, n_beams)
        first = _ring_index(start, n_beams)
        end = min(first + count, n_beams)
        wrap = max(first + count - n_beams, 0)
        _hit_disc(dx[first:end], dy[first:end], best[first:end], fx, fy, r2)
        _hit_disc(dx[:wrap], dy[:wrap], best[:wrap], fx, fy, r2)


def _scratch(n_beams: int, n_walls: int) -> tuple:
    """dx, dy, num_t, back for ``_cast_episode``."""
    return (np.empty(n_beams), np.empty(n_beams), np.empty(n_walls),
            np.empty(n_walls, np.bool_))


@numba.njit(cache=True, error_model="numpy")
def _cast(pose, ca, sa, even, walls, wall_valid, centre_xy, radius_m, active, out, dx, dy,
          num_t, back):
    for b in range(out.shape[0]):
        _cast_episode(b, pose, ca, sa, even, walls, wall_valid, centre_xy, radius_m, active,
                      np.inf, out[b], dx, dy, num_t, back)


@numba.njit(cache=True, error_model="numpy")
def _sense(pose, ca, sa, even, walls, wall_valid, centre_xy, radius_m, active, error, range_min,
           range_max, live, out, dx, dy, num_t, back):
    rows = error.shape[0]
    for b in range(out.shape[0]):  # each row scanned while it is still in cache
        if not live[b]:  # an ended episode: no returns, nothing cast
            out[b, :] = np.inf
            continue
        low = 0.0  # the row's most negative error: a range beyond range_max - low reads +inf
        for i in range(error.shape[1]):
            e = error[b % rows, i]
            low = e if e < low else low  # a NaN error (a NaN range either way) is passed over
        _cast_episode(b, pose, ca, sa, even, walls, wall_valid, centre_xy, radius_m, active,
                      range_max - low, out[b], dx, dy, num_t, back)
        _limit_row(out[b], error[b % rows], range_min, range_max)


def cast_rays(pose, angles, walls, wall_valid, centre_xy, radius_m, active, even) -> np.ndarray:
    """``fuzzynav.sim.lidar.cast_rays`` compiled; same arguments, (B, R) ranges [m]."""
    out = np.empty((pose.shape[0], angles.shape[0]))
    _cast(np.ascontiguousarray(pose, dtype=np.float64), *cos_sin(angles),
          bool(even), np.ascontiguousarray(walls, dtype=np.float64),
          np.ascontiguousarray(wall_valid, dtype=np.bool_),
          np.ascontiguousarray(centre_xy, dtype=np.float64),
          np.ascontiguousarray(radius_m, dtype=np.float64),
          np.ascontiguousarray(active, dtype=np.bool_), out,
          *_scratch(angles.shape[0], walls.shape[1]))
    return out


def sense(pose, angles, walls, wall_valid, centre_xy, radius_m, active, even, error, range_min_m,
          range_max_m, live=None) -> np.ndarray:
    """``fuzzynav.sim.lidar.sense`` compiled: the ray casting and ``scan`` after the draw (the
    (S, R) error, episode b takes row b % S; None: no error) in one pass, each episode's row
    cast, perturbed and limited while it is in cache. (B, R) scan [m]; ``live`` (B,) bool:
    the rows to scan, the others read +inf (None: all)."""
    out = np.empty((pose.shape[0], angles.shape[0]))
    if error is None:
        error = np.zeros((1, angles.shape[0]), np.float32)
    if live is None:
        live = np.ones(pose.shape[0], np.bool_)
    f64, c = np.float64, np.ascontiguousarray
    _sense(c(pose, f64), *cos_sin(angles), bool(even), c(walls, f64),
           c(wall_valid, np.bool_), c(centre_xy, f64), c(radius_m, f64), c(active, np.bool_),
           c(error).reshape(-1, angles.shape[0]), float(range_min_m), float(range_max_m),
           c(live, np.bool_), out,
           *_scratch(angles.shape[0], walls.shape[1]))
    return out


@numba.njit(cache=True)
def _scan(exact, error, range_min, range_max, out):
    batch, n_beams = exact.shape
    rows = error.shape[0]
    for b in range(batch):
        row = b % rows
        for i in range(n_beams):
            r = exact[b, i] + error[row, i]
            out[b, i] = np.inf if r >= range_max else (-np.inf if r < range_min else r)


def scan(exact_m, error, range_min_m, range_max_m) -> np.ndarray:
    """``fuzzynav.sim.lidar.scan`` after the draw: (B, R) exact ranges plus the (S, R) error
    (episode b takes row b % S; None: no error), then the range limits."""
    exact_m = np.ascontiguousarray(exact_m, dtype=np.float64)
    if error is None:
        error = np.zeros((1, exact_m.shape[1]), np.float32)
    out = np.empty(exact_m.shape)
    _scan(exact_m, np.ascontiguousarray(error).reshape(-1, exact_m.shape[1]), float(range_min_m),
          float(range_max_m), out)
    return out


@numba.njit(cache=True, inline="always")
def _linked(xi, yi, ri, ai, xj, yj, rj, aj, gap, max_gap, max_dang, break_d, break_f) -> bool:
    """Step 2 for return i and the previous return j, ``gap`` beams before it."""
    if gap > max_gap + 1:
        return False
    wrapped = ai - aj + math.pi
    if not 0.0 <= wrapped < 2.0 * math.pi:  # else x % 2 pi is x exactly
        wrapped = wrapped % (2.0 * math.pi)
    dang = abs(wrapped - math.pi)
    if not dang <= max_dang:
        return False
    lim = break_d + break_f * min(ri, rj) * dang
    ex, ey = xi - xj, yi - yj
    return math.sqrt(ex * ex + ey * ey) <= lim


@numba.njit(cache=True, error_model="numpy")
def _detect(ranges, angles, ca, sa, steps, pose, range_min, range_max, max_gap, break_d, break_f,
            min_r, max_r, max_obj_r, extent_m, k_slots, out_c, out_r, out_rho, out_s, out_v):
    batch, n = ranges.shape
    # The returns of one scan, in beam order (a ring): beam index, world point, range, angle.
    beam = np.empty(n, np.int64)
    px = np.empty(2 * n)  # 2 n: the ring's wrap repeated (steps 3-4)
    py = np.empty(2 * n)
    pr = np.empty(2 * n)
    pa = np.empty(n)
    start = np.empty(2 * n, np.bool_)
    # Pieces: nearest return, first and last return, cluster; the K nearest, nearest first
    # (an insertion into K slots, no sort). Only those K get a circle: the fit does not rank.
    q_near = np.empty(n, np.int64)
    q_first = np.empty(n, np.int64)
    q_last = np.empty(n, np.int64)
    q_cluster = np.empty(n, np.int64)
    q_near_r = np.empty(n)
    c_struct = np.empty(n, np.bool_)
    top_rho = np.empty(k_slots)
    top_q = np.empty(k_slots, np.int64)
    for b in range(batch):
        step = steps[b]  # the scan's beam step [rad] (perception.beam_step)
        max_dang = (max_gap + 1.5) * step
        x0, y0, th = pose[b, 0], pose[b, 1], pose[b, 2]
        ct, st = math.cos(th), math.sin(th)
        n_ok = 0
        for i in range(n):  # Step 1: the returns, compacted without a branch
            r = ranges[b, i]
            beam[n_ok] = i
            px[n_ok] = x0 + r * (ca[b, i] * ct - sa[b, i] * st)  # rotated body-frame direction
            py[n_ok] = y0 + r * (sa[b, i] * ct + ca[b, i] * st)
            pr[n_ok] = r
            pa[n_ok] = angles[b, i]
            n_ok += (r >= range_min) & (r < range_max)  # False for nan and +-inf too
        wrapped_all = True
        for m in range(1, n_ok):  # Step 2: each return linked to the previous one (vectorised)
            wrapped = pa[m] - pa[m - 1] + math.pi
            wrapped_all &= (wrapped >= 0.0) & (wrapped < 2.0 * math.pi)
            dang = abs(wrapped - math.pi)
            lim = break_d + break_f * min(pr[m], pr[m - 1]) * dang
            ex, ey = px[m] - px[m - 1], py[m] - py[m - 1]
            start[m] = not ((beam[m] - beam[m - 1] <= max_gap + 1) & (dang <= max_dang)
                            & (math.sqrt(ex * ex + ey * ey) <= lim))
        if not wrapped_all:  # angle steps that need the modulo: the exact test
            for m in range(1, n_ok):
                j = m - 1
                start[m] = not _linked(px[m], py[m], pr[m], pa[m], px[j], py[j], pr[j], pa[j],
                                       beam[m] - beam[j], max_gap, max_dang, break_d, break_f)
        if n_ok > 1:  # the first return's predecessor is the last one (the ring)
            j = n_ok - 1
            start[0] = not _linked(px[0], py[0], pr[0], pa[0], px[j], py[j], pr[j], pa[j],
                                   beam[0] - beam[j] + n, max_gap, max_dang, break_d, break_f)
        elif n_ok == 1:
            start[0] = True
        first = 0
        for m in range(n_ok):
            if start[m]:
                first = m
                break
        # Steps 3-4 in one pass around the ring from the first start: clusters, cut into pieces
        # of at most 2 max_r from the cluster's first point; when a cluster closes, the pieces
        # of a short one (not structure) are merged into one, and the K nearest are kept.
        # The reach is tracked squared: sqrt is monotone, so sqrt(max d^2) is max d exactly,
        # and the piece number is only recomputed near the next multiple of 2 max_r. The
        # returns before the first start are repeated after the last one, so the pass runs
        # over indices first .. first + n_ok - 1 without wrapping (piece ends may lie there).
        n_q = 0
        q0 = 0  # the first piece of the open cluster
        n_top = 0
        n_c = -1
        fx = fy = reach2 = next2 = 0.0
        num_prev = 0.0
        p0 = near = 0
        near_r = 0.0
        if n_ok > 0:
            start[first] = True  # a ring of linked returns is one cluster from return 0
        for m in range(first):  # the returns before the first start, again after the last
            px[n_ok + m], py[n_ok + m], pr[n_ok + m] = px[m], py[m], pr[m]
            start[n_ok + m] = start[m]
        for m in range(n_ok + 1):
            a = first + m  # in the repeated range past n_ok: no wrap in the loop
            if m < n_ok:
                ex, ey = px[a] - fx, py[a] - fy
                d2 = max(reach2, ex * ex + ey * ey)
                if not (start[a] or d2 >= next2):  # the common case: same piece
                    reach2 = d2
                    near += (a - near) * (pr[a] < near_r)  # arithmetic: no branch to mispredict
                    near_r = min(near_r, pr[a])
                    continue
            new_cluster = m == n_ok or m == 0 or start[a]
            cut = new_cluster
            if not new_cluster:
                reach2 = d2
                num = math.floor(math.sqrt(reach2) / (2.0 * max_r))
                cut = num != num_prev
                num_prev = num
                next2 = ((num + 1.0) * (2.0 * max_r)) ** 2 * (1.0 - 1e-9)
            if cut and m > 0:  # close the piece p0 .. a - 1
                q_near[n_q] = near
                q_near_r[n_q] = near_r
                q_first[n_q] = p0
                q_last[n_q] = a - 1
                q_cluster[n_q] = n_c
                n_q += 1
            if new_cluster and m > 0:  # close the cluster: its pieces q0 .. n_q - 1
                c_struct[n_c] = math.sqrt(reach2) > extent_m
                if not c_struct[n_c]:  # one piece: the first nearest return of them all
                    for g in range(q0 + 1, n_q):
                        if q_near_r[g] < q_near_r[q0]:
                            q_near[q0], q_near_r[q0] = q_near[g], q_near_r[g]
                    q_last[q0] = q_last[n_q - 1]
                    n_q = q0 + 1
                for g in range(q0, n_q):
                    piece_r = q_near_r[g]
                    if n_top < k_slots or piece_r < top_rho[n_top - 1]:  # ties: scan order
                        pos = min(n_top, k_slots - 1)
                        while pos > 0 and top_rho[pos - 1] > piece_r:
                            top_rho[pos] = top_rho[pos - 1]
                            top_q[pos] = top_q[pos - 1]
                            pos -= 1
                        top_rho[pos] = piece_r
                        top_q[pos] = g
                        n_top = min(n_top + 1, k_slots)
                q0 = n_q
            if m == n_ok:
                break
            if new_cluster:
                n_c += 1
                fx, fy = px[a], py[a]
                reach2 = num_prev = 0.0
                next2 = (2.0 * max_r) ** 2 * (1.0 - 1e-9)
            if cut:
                p0 = near = a
                near_r = pr[a]
            elif pr[a] < near_r:
                near, near_r = a, pr[a]
        for slot in range(k_slots):  # Step 4: a circle for each of the K nearest pieces
            if slot < n_top:
                g = top_q[slot]
                near = q_near[g]
                rho = pr[near]
                ia, ib = q_first[g], q_last[g]
                chord_x, chord_y = px[ib] - px[ia], py[ib] - py[ia]
                h = 0.5 * math.sqrt(chord_x * chord_x + chord_y * chord_y) + 0.5 * rho * step
                cap = max_r if c_struct[q_cluster[g]] else max_obj_r
                rad = min(max(h, min_r), cap)
                for _ in range(3):
                    rad = h * (rho + rad) / math.sqrt(rho * rho + 2.0 * rho * rad)
                if not c_struct[q_cluster[g]]:
                    ax, ay = px[ia] - x0, py[ia] - y0
                    bx, by = px[ib] - x0, py[ib] - y0
                    span = math.atan2(abs(ax * by - ay * bx), ax * bx + ay * by)
                    sin_half = math.sin(0.5 * (span + step))
                    rad = max(rad, rho * sin_half / max(1.0 - sin_half, rho * sin_half / cap))
                rad = min(max(rad, min_r), cap)
                out_c[b, slot, 0] = px[near] + rad * ((px[near] - x0) / rho)
                out_c[b, slot, 1] = py[near] + rad * ((py[near] - y0) / rho)
                out_r[b, slot] = rad
                out_rho[b, slot] = rho
                out_s[b, slot] = c_struct[q_cluster[g]]
                out_v[b, slot] = True
            else:
                out_c[b, slot, 0] = 0.0
                out_c[b, slot, 1] = 0.0
                out_r[b, slot] = 0.0
                out_rho[b, slot] = np.inf
                out_s[b, slot] = False
                out_v[b, slot] = False


def detect(params, ranges_m, angles, est_pose, steps):
    """Steps 1-4 of ``fuzzynav.sim.perception`` compiled: (centre, radius, range, structure,
    valid) arrays of ``Detections``.

    One pass over the beams compacts the returns (without a branch), one vectorised pass links
    each to the previous one, one pass around the ring cuts clusters into pieces and keeps the
    K nearest; nothing is allocated per episode. ``steps``: (B,) or (1,) beam steps [rad]."""
    batch, n_beams = ranges_m.shape
    k = int(params.n_slots)
    out = (np.empty((batch, k, 2)), np.empty((batch, k)), np.empty((batch, k)),
           np.empty((batch, k), np.bool_), np.empty((batch, k), np.bool_))
    angles = np.asarray(angles, dtype=np.float64)
    shape = (batch, n_beams)  # (R,) angles are broadcast (stride 0), not copied
    cos, sin = cos_sin(angles)
    _detect(np.ascontiguousarray(ranges_m, dtype=np.float64), np.broadcast_to(angles, shape),
            np.broadcast_to(cos, shape), np.broadcast_to(sin, shape),
            np.broadcast_to(np.asarray(steps, dtype=np.float64), (batch,)),
            np.ascontiguousarray(est_pose, dtype=np.float64), float(params.range_min_m),
            float(params.range_max_m), int(params.max_gap_beams), float(params.break_distance_m),
            float(params.break_angle_factor), float(params.min_radius_m),
            float(params.max_radius_m), float(params.max_object_radius_m),
            float(params.structure_extent_m), k, *out)
    return out


@numba.njit(cache=True, error_model="numpy")
def _associate(t, c_old, v_old, p_old, t_old, n_old, valid_old, det_c, det_r, det_s, det_v,
               gate_m, q, r_meas, p_v0, max_speed, out_c, out_r, out_v, out_p, out_t, out_n,
               out_s, out_valid):
    batch, k = det_v.shape
    pair_d = np.empty(k * k)  # the gated (track, detection) pairs, nearest first
    pair_f = np.empty(k * k, np.int64)  # ... as the flat index track * K + detection
    track_of_det = np.empty(k, np.int64)
    taken = np.empty(k, np.bool_)
    free = np.empty(k, np.int64)
    gate2 = gate_m * gate_m * (1.0 + 1e-9)  # sqrt(d2) <= gate_m implies d2 <= gate2
    for b in range(batch):
        n_pairs = 0
        for ti in range(k):  # Step 5: gated distances from the predicted centres
            if not valid_old[b, ti]:
                continue
            dtt = max(t[b] - t_old[b, ti], 0.0)
            pred_x = c_old[b, ti, 0] + v_old[b, ti, 0] * dtt
            pred_y = c_old[b, ti, 1] + v_old[b, ti, 1] * dtt
            for di in range(k):
                if not det_v[b, di]:
                    continue
                ex, ey = pred_x - det_c[b, di, 0], pred_y - det_c[b, di, 1]
                d2 = ex * ex + ey * ey
                if not d2 <= gate2:  # surely outside the gate (a margin for the rounding)
                    continue
                d = math.sqrt(d2)
                if d <= gate_m:  # sorted insertion; pairs come in flat order, so ties keep it
                    pos = n_pairs
                    while pos > 0 and pair_d[pos - 1] > d:
                        pair_d[pos] = pair_d[pos - 1]
                        pair_f[pos] = pair_f[pos - 1]
                        pos -= 1
                    pair_d[pos] = d
                    pair_f[pos] = ti * k + di
                    n_pairs += 1
        for di in range(k):
            track_of_det[di] = -1
            taken[di] = False
        # Greedy: the globally nearest pair first, ties in flat order. Going down the sorted
        # pairs and keeping those whose track and detection are both still free is the same.
        for p in range(n_pairs):
            bt, bd = pair_f[p] // k, pair_f[p] % k
            if not taken[bt] and track_of_det[bd] < 0:
                track_of_det[bd] = bt
                taken[bt] = True
        n_free = 0
        for s in range(k):  # free slots, in slot order
            if not taken[s]:
                free[n_free] = s
                n_free += 1
        for s in range(k):
            out_c[b, s, 0] = 0.0
            out_c[b, s, 1] = 0.0
            out_r[b, s] = 0.0
            out_v[b, s, 0] = 0.0
            out_v[b, s, 1] = 0.0
            out_p[b, s, 0] = 0.0
            out_p[b, s, 1] = 0.0
            out_p[b, s, 2] = 0.0
            out_t[b, s] = 0.0
            out_n[b, s] = 0
            out_s[b, s] = False
            out_valid[b, s] = False
        n_new = 0
        for di in range(k):  # Step 6: per-axis constant-velocity Kalman update
            if not det_v[b, di]:
                continue
            ti = track_of_det[di]
            if ti >= 0:
                slot = ti
            else:
                slot = free[n_new]
                n_new += 1
            cx, cy = det_c[b, di, 0], det_c[b, di, 1]
            vx, vy = 0.0, 0.0
            pp, pv, vv = r_meas, 0.0, p_v0
            if ti >= 0 and not det_s[b, di]:
                dt = max(t[b] - t_old[b, ti], 0.0)
                dt2 = dt * dt
                p_pp = (p_old[b, ti, 0] + 2.0 * dt * p_old[b, ti, 1] + dt2 * p_old[b, ti, 2]
                        + q * dt2 * dt2 / 4.0)
                p_pv = p_old[b, ti, 1] + dt * p_old[b, ti, 2] + q * dt2 * dt / 2.0
                p_vv = p_old[b, ti, 2] + q * dt2
                gain_p = p_pp / (p_pp + r_meas)
                gain_v = p_pv / (p_pp + r_meas)
                ix = cx - (c_old[b, ti, 0] + v_old[b, ti, 0] * dt)
                iy = cy - (c_old[b, ti, 1] + v_old[b, ti, 1] * dt)
                cx = cx - (1.0 - gain_p) * ix
                cy = cy - (1.0 - gain_p) * iy
                vx = v_old[b, ti, 0] + gain_v * ix
                vy = v_old[b, ti, 1] + gain_v * iy
                pp, pv, vv = (1.0 - gain_p) * p_pp, (1.0 - gain_p) * p_pv, p_vv - gain_v * p_pv
                scale = min(1.0, max_speed / max(math.sqrt(vx * vx + vy * vy), 1e-300))
                vx, vy = vx * scale, vy * scale
            out_c[b, slot, 0] = cx
            out_c[b, slot, 1] = cy
            out_r[b, slot] = det_r[b, di]
            out_v[b, slot, 0] = vx
            out_v[b, slot, 1] = vy
            out_p[b, slot, 0] = pp
            out_p[b, slot, 1] = pv
            out_p[b, slot, 2] = vv
            out_t[b, slot] = t[b]
            out_n[b, slot] = n_old[b, ti] + 1 if ti >= 0 else 1
            out_s[b, slot] = det_s[b, di]
            out_valid[b, slot] = True


def associate(params, state, det, t):
    """Steps 5-6 of ``fuzzynav.sim.perception`` compiled: the arrays of the new ``TrackState``
    (centre, radius, velocity, cov, t_last, n_updates, structure, valid)."""
    batch, k = det.valid.shape
    out = (np.empty((batch, k, 2)), np.empty((batch, k)), np.empty((batch, k, 2)),
           np.empty((batch, k, 3)), np.empty((batch, k)), np.empty((batch, k), np.int64),
           np.empty((batch, k), np.bool_), np.empty((batch, k), np.bool_))
    f64, c = np.float64, np.ascontiguousarray
    _associate(c(t, f64), c(state.centre_xy, f64), c(state.velocity_xy, f64), c(state.cov, f64),
               c(state.t_last_s, f64), c(state.n_updates, np.int64), c(state.valid, np.bool_),
               c(det.centre_xy, f64), c(det.radius_m, f64), c(det.structure, np.bool_),
               c(det.valid, np.bool_), float(params.gate_m), float(params.accel_noise_mps2) ** 2,
               float(params.centre_noise_std_m) ** 2, float(params.initial_speed_std_mps) ** 2,
               float(params.max_speed_mps), *out)
    return out


@numba.njit(cache=True, error_model="numpy")
def _obstacles(t_s, start_xy, velocity_xy, kind, t_appear, patrol_xy, n_patrol, speed, valid,
               go_s, pause_s, kind_cv, kind_patrol, kind_social, out_c, out_v, out_active):
    batch, k = valid.shape
    n_pts = patrol_xy.shape[2]
    length = np.empty(n_pts)
    end = np.empty(n_pts)
    for b in range(batch):
        for o in range(k):
            since = max(t_s - t_appear[b, o], 0.0)
            elapsed, walking = since, True  # stop and go: the walk's own clock
            if pause_s[b, o] > 0:
                cycle = go_s[b, o] + pause_s[b, o]
                n = math.floor(since / cycle)
                into = since - n * cycle
                elapsed = n * go_s[b, o] + min(into, go_s[b, o])
                walking = into < go_s[b, o]
            out_active[b, o] = valid[b, o] and t_s >= t_appear[b, o]
            moving = kind[b, o] == kind_cv
            cx = start_xy[b, o, 0] + (velocity_xy[b, o, 0] * elapsed if moving else 0.0)
            cy = start_xy[b, o, 1] + (velocity_xy[b, o, 1] * elapsed if moving else 0.0)
            vx = velocity_xy[b, o, 0] if moving else 0.0
            vy = velocity_xy[b, o, 1] if moving else 0.0
            if kind[b, o] == kind_patrol or kind[b, o] == kind_social:  # by arc length
                n = max(n_patrol[b, o], 1)
                total = 0.0
                for p in range(n_pts):
                    q = p + 1 if p + 1 < n else 0  # (p + 1) % n where it matters, p < n
                    ex = patrol_xy[b, o, q, 0] - patrol_xy[b, o, p, 0]
                    ey = patrol_xy[b, o, q, 1] - patrol_xy[b, o, p, 1]
                    length[p] = math.sqrt(ex * ex + ey * ey) if p < n else 0.0
                    total += length[p]
                    end[p] = total
                s = (speed[b, o] * elapsed) % total if total > 0 else 0.0
                j = 0
                for p in range(n_pts):
                    if end[p] <= s:
                        j += 1
                j = min(j, n - 1)
                q = j + 1 if j + 1 < n else 0  # (j + 1) % n, j < n
                dx = patrol_xy[b, o, q, 0] - patrol_xy[b, o, j, 0]
                dy = patrol_xy[b, o, q, 1] - patrol_xy[b, o, j, 1]
                seg = length[j]
                safe = seg if seg > 0 else 1.0
                frac = (s - (end[j] - seg)) / safe if seg > 0 else 0.0
                cx = patrol_xy[b, o, j, 0] + dx * frac
                cy = patrol_xy[b, o, j, 1] + dy * frac
                walk = speed[b, o] if seg > 0 else 0.0
                vx = dx / safe * walk
                vy = dy / safe * walk
            out_c[b, o, 0] = cx
            out_c[b, o, 1] = cy
            out_v[b, o, 0] = vx if since > 0 and walking else 0.0
            out_v[b, o, 1] = vy if since > 0 and walking else 0.0


def obstacle_state(obstacles, t_s, kind_cv, kind_patrol, kind_social):
    """``fuzzynav.sim.obstacles.obstacle_state`` compiled: (centre, velocity, active)."""
    batch, k = obstacles.valid.shape
    out = np.empty((batch, k, 2)), np.empty((batch, k, 2)), np.empty((batch, k), np.bool_)
    f64, c = np.float64, np.ascontiguousarray
    _obstacles(float(t_s), c(obstacles.start_xy, f64), c(obstacles.velocity_xy, f64),
               c(obstacles.kind, np.int64), c(obstacles.t_appear_s, f64),
               c(obstacles.patrol_xy, f64), c(obstacles.n_patrol, np.int64),
               c(obstacles.speed_mps, f64), c(obstacles.valid, np.bool_),
               c(obstacles.go_s, f64), c(obstacles.pause_s, f64), int(kind_cv),
               int(kind_patrol), int(kind_social), *out)
    return out


@numba.njit(cache=True, error_model="numpy")
def _clearance(walls, wall_valid, centre_xy, radius_m, active, xy, robot_radius_m, live, out):
    for b in range(xy.shape[0]):
        if not live[b]:  # an ended episode: nothing measured
            out[b] = np.inf
            continue
        x, y = xy[b, 0], xy[b, 1]
        gap2_w = np.inf  # the least square distance; its sqrt is the least distance exactly
        for s in range(walls.shape[1]):
            ax, ay = walls[b, s, 0, 0], walls[b, s, 0, 1]
            ex, ey = walls[b, s, 1, 0] - ax, walls[b, s, 1, 1] - ay
            rx, ry = x - ax, y - ay
            ee = ex * ex + ey * ey
            u = min(max((rx * ex + ry * ey) / (ee if ee > 0 else 1.0), 0.0), 1.0)
            gx, gy = rx - u * ex, ry - u * ey
            g2 = gx * gx + gy * gy
            if wall_valid[b, s] and g2 < gap2_w:
                gap2_w = g2
        gap_w = math.sqrt(gap2_w)
        gap_o = np.inf
        for o in range(centre_xy.shape[1]):
            dx, dy = x - centre_xy[b, o, 0], y - centre_xy[b, o, 1]
            g = math.sqrt(dx * dx + dy * dy) - radius_m[b, o]
            if active[b, o] and g < gap_o:
                gap_o = g
        out[b] = min(gap_w, gap_o) - robot_radius_m


def clearance(walls, wall_valid, centre_xy, radius_m, active, xy, robot_radius_m, live=None):
    """``fuzzynav.sim.metrics.clearance`` compiled: (B,) gap [m]; ``live`` (B,) bool: the rows
    to measure, the others read +inf (None: all)."""
    out = np.empty(xy.shape[0])
    if live is None:
        live = np.ones(xy.shape[0], np.bool_)
    f64, c = np.float64, np.ascontiguousarray
    _clearance(c(walls, f64), c(wall_valid, np.bool_), c(centre_xy, f64), c(radius_m, f64),
               c(active, np.bool_), c(xy, f64), float(robot_radius_m), c(live, np.bool_), out)
    return out
