"""Compiled kernels (numba, the optional ``fast`` extra): the numpy algorithms of
``fuzzynav.sim.lidar`` and ``fuzzynav.sim.perception`` written as per-episode loops.

Imported only when the numba backend is selected (``fuzzynav.sim.backend``). Every kernel does
the same floating-point operations in the same order as its numpy reference, and
``tests/sim/test_numba.py`` asserts that the two agree to 1e-12. Compiled with ``cache=True``,
so the compilation cost (a few seconds) is paid once per machine, not once per process.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["associate", "cast_rays", "clearance", "detect", "obstacle_state"]

_INSIDE_MARGIN = 1e-9  # as fuzzynav.sim.lidar._INSIDE_MARGIN


@numba.njit(cache=True, inline="always")
def _window(lo: float, hi: float, full: bool, n_beams: int):
    lo_f = math.floor(lo) - 1.0
    count = math.ceil(hi) + 1.0 - lo_f + 1.0
    if full or not count < n_beams:
        return 0, n_beams
    return int(lo_f), int(count)


@numba.njit(cache=True, inline="always")
def _near_zero(x: float, y: float) -> bool:
    """hypot(x, y) < 1e-9, with the hypot only when both components are that small."""
    return abs(x) < 1e-9 and abs(y) < 1e-9 and math.hypot(x, y) < 1e-9


@numba.njit(cache=True, inline="always")
def _ring(i: int, n: int) -> int:
    """i % n for i a few turns either side of [0, n), without an integer division."""
    while i < 0:
        i += n
    while i >= n:
        i -= n
    return i


@numba.njit(cache=True, inline="always", error_model="numpy")
def _hit_segment(dx, dy, best, lo, hi, ax, ay, ex, ey, num_t):
    """Beams lo..hi-1 against one segment; branch-free so that the loop vectorises."""
    for i in range(lo, hi):
        den = dx[i] * ey - dy[i] * ex
        t = num_t / den
        u = (ax * dy[i] - ay * dx[i]) / den
        hit = (den != 0) & (t >= 0) & (u >= 0) & (u <= 1) & (t < best[i])
        best[i] = t if hit else best[i]


@numba.njit(cache=True, error_model="numpy")
def _cast(pose, ca, sa, even, walls, wall_valid, centre_xy, radius_m, active, out):
    batch, n_beams = out.shape
    step = 2.0 * math.pi / max(n_beams, 1)
    dx = np.empty(n_beams)
    dy = np.empty(n_beams)
    for b in range(batch):
        ox, oy, th = pose[b, 0], pose[b, 1], pose[b, 2]
        ct, st = math.cos(th), math.sin(th)
        best = out[b]
        for i in range(n_beams):
            dx[i] = ca[i] * ct - sa[i] * st
            dy[i] = sa[i] * ct + ca[i] * st
            best[i] = np.inf
        for s in range(walls.shape[1]):
            if not wall_valid[b, s]:
                continue
            ax = walls[b, s, 0, 0] - ox
            ay = walls[b, s, 0, 1] - oy
            bx = walls[b, s, 1, 0] - ox
            by = walls[b, s, 1, 1] - oy
            b0 = math.atan2(ay, ax) - th
            span = (math.atan2(by, bx) - th - b0 + math.pi) % (2.0 * math.pi) - math.pi
            full = (abs(span) > math.pi - 1e-6 or _near_zero(ax, ay) or _near_zero(bx, by)
                    or not even)
            start, count = _window(min(b0, b0 + span) / step, max(b0, b0 + span) / step, full,
                                   n_beams)
            ex = walls[b, s, 1, 0] - walls[b, s, 0, 0]
            ey = walls[b, s, 1, 1] - walls[b, s, 0, 1]
            num_t = ax * ey - ay * ex
            first = start % n_beams
            _hit_segment(dx, dy, best, first, min(first + count, n_beams), ax, ay, ex, ey, num_t)
            _hit_segment(dx, dy, best, 0, first + count - n_beams, ax, ay, ex, ey, num_t)
        for k in range(centre_xy.shape[1]):
            if not active[b, k]:
                continue
            fx = centre_xy[b, k, 0] - ox
            fy = centre_xy[b, k, 1] - oy
            r = radius_m[b, k]
            r2 = r ** 2
            d2 = fx * fx + fy * fy
            half_width = math.asin(min(r / math.sqrt(d2), 1.0)) if d2 > 0 else math.pi
            bearing = math.atan2(fy, fx) - th
            full = d2 <= r2 * (1.0 + _INSIDE_MARGIN) or not even
            start, count = _window((bearing - half_width) / step, (bearing + half_width) / step,
                                   full, n_beams)
            first = start % n_beams
            for j in range(count):
                i = first + j if first + j < n_beams else first + j - n_beams
                tca = fx * dx[i] + fy * dy[i]
                disc = r2 - (fx * fx + fy * fy - tca * tca)
                if disc < 0:
                    continue
                half = math.sqrt(disc)
                near = tca - half
                t = near if near >= 0 else tca + half
                if t >= 0 and t < best[i]:
                    best[i] = t


def cast_rays(pose, angles, walls, wall_valid, centre_xy, radius_m, active, even) -> np.ndarray:
    """``fuzzynav.sim.lidar.cast_rays`` compiled; same arguments, (B, R) ranges [m]."""
    out = np.empty((pose.shape[0], angles.shape[0]))
    _cast(np.ascontiguousarray(pose, dtype=np.float64), np.cos(angles), np.sin(angles),
          bool(even), np.ascontiguousarray(walls, dtype=np.float64),
          np.ascontiguousarray(wall_valid, dtype=np.bool_),
          np.ascontiguousarray(centre_xy, dtype=np.float64),
          np.ascontiguousarray(radius_m, dtype=np.float64),
          np.ascontiguousarray(active, dtype=np.bool_), out)
    return out


@numba.njit(cache=True, error_model="numpy")
def _detect(ranges, angles, ca, sa, pose, range_min, range_max, max_gap, break_d, break_f, min_r,
            max_r, extent_m, k_slots, out_c, out_r, out_rho, out_s, out_v):
    batch, n = ranges.shape
    step = 2.0 * math.pi / n
    ok = np.empty(n, np.bool_)
    px = np.empty(n)
    py = np.empty(n)
    d0 = np.empty(n)
    start = np.empty(n, np.bool_)
    q_rho = np.empty(n)
    q_cx = np.empty(n)
    q_cy = np.empty(n)
    q_rad = np.empty(n)
    q_s = np.empty(n, np.bool_)
    members = np.empty(n, np.int64)
    for b in range(batch):
        x0, y0, th = pose[b, 0], pose[b, 1], pose[b, 2]
        ct, st = math.cos(th), math.sin(th)
        for i in range(n):  # the body-frame beam directions rotated by the heading: no trig
            r = ranges[b, i]
            ok[i] = math.isfinite(r) and r >= range_min and r < range_max
            rr = r if ok[i] else 0.0
            px[i] = x0 + rr * (ca[b, i] * ct - sa[b, i] * st)
            py[i] = y0 + rr * (sa[b, i] * ct + ca[b, i] * st)
        first = -1
        for i in range(n):  # Step 2: links to the nearest valid predecessor
            linked = False
            if ok[i]:
                for s in range(1, max_gap + 2):
                    j = _ring(i - s, n)
                    if j == i:
                        break
                    if ok[j]:
                        wrapped = angles[b, i] - angles[b, j] + math.pi
                        if not 0.0 <= wrapped < 2.0 * math.pi:  # else x % 2 pi is x exactly
                            wrapped = wrapped % (2.0 * math.pi)
                        dang = abs(wrapped - math.pi)
                        if dang <= (max_gap + 1.5) * step:
                            lim = break_d + break_f * min(ranges[b, i], ranges[b, j]) * dang
                            ex, ey = px[i] - px[j], py[i] - py[j]
                            linked = math.sqrt(ex * ex + ey * ey) <= lim
                        break
            start[i] = ok[i] and not linked
            if start[i] and first < 0:
                first = i
        if first < 0:
            first = 0
        n_q = 0
        m = 0
        while m < n:  # clusters in scan order from the first start (the scan is a ring)
            i0 = _ring(first + m, n)
            if not ok[i0]:
                m += 1
                continue
            n_mem = 0
            members[n_mem] = i0
            n_mem += 1
            m += 1
            while m < n:
                i = _ring(first + m, n)
                if ok[i]:
                    if start[i]:
                        break
                    members[n_mem] = i
                    n_mem += 1
                m += 1
            # Step 3: pieces of at most 2 max_r from the cluster's first point.
            fx, fy = px[members[0]], py[members[0]]
            reach = 0.0
            for a in range(n_mem):
                ex, ey = px[members[a]] - fx, py[members[a]] - fy
                d0[a] = math.sqrt(ex * ex + ey * ey)
                reach = max(reach, d0[a])
            struct = reach > extent_m
            reach = 0.0
            p0 = 0
            num_prev = 0.0
            for a in range(n_mem + 1):
                if a < n_mem:
                    reach = max(reach, d0[a])
                    num = math.floor(reach / (2.0 * max_r))
                    if a == 0 or num == num_prev:
                        num_prev = num
                        continue
                    num_prev = num
                # Step 4: a circle for members[p0:a].
                near = members[p0]
                for c in range(p0, a):
                    if ranges[b, members[c]] < ranges[b, near]:
                        near = members[c]
                rho = ranges[b, near]
                ia, ib = members[p0], members[a - 1]
                h = 0.5 * math.hypot(px[ib] - px[ia], py[ib] - py[ia]) + 0.5 * rho * step
                rad = min(max(h, min_r), max_r)
                for _ in range(3):
                    rad = h * (rho + rad) / math.sqrt(rho * rho + 2.0 * rho * rad)
                rad = min(max(rad, min_r), max_r)
                q_rho[n_q] = rho
                q_cx[n_q] = px[near] + rad * ((px[near] - x0) / rho)
                q_cy[n_q] = py[near] + rad * ((py[near] - y0) / rho)
                q_rad[n_q] = rad
                q_s[n_q] = struct
                n_q += 1
                p0 = a
        order = np.argsort(q_rho[:n_q], kind="mergesort")  # stable: scan order breaks ties
        for slot in range(k_slots):
            if slot < n_q:
                g = order[slot]
                out_c[b, slot, 0] = q_cx[g]
                out_c[b, slot, 1] = q_cy[g]
                out_r[b, slot] = q_rad[g]
                out_rho[b, slot] = q_rho[g]
                out_s[b, slot] = q_s[g]
                out_v[b, slot] = True
            else:
                out_c[b, slot, 0] = 0.0
                out_c[b, slot, 1] = 0.0
                out_r[b, slot] = 0.0
                out_rho[b, slot] = np.inf
                out_s[b, slot] = False
                out_v[b, slot] = False


def detect(params, ranges_m, angles, est_pose):
    """Steps 1-4 of ``fuzzynav.sim.perception`` compiled: (centre, radius, range, structure,
    valid) arrays of ``Detections``."""
    batch, n_beams = ranges_m.shape
    k = int(params.n_slots)
    out = (np.empty((batch, k, 2)), np.empty((batch, k)), np.empty((batch, k)),
           np.empty((batch, k), np.bool_), np.empty((batch, k), np.bool_))
    angles = np.asarray(angles, dtype=np.float64)
    shape = (batch, n_beams)  # (R,) angles are broadcast (stride 0), not copied
    _detect(np.ascontiguousarray(ranges_m, dtype=np.float64), np.broadcast_to(angles, shape),
            np.broadcast_to(np.cos(angles), shape), np.broadcast_to(np.sin(angles), shape),
            np.ascontiguousarray(est_pose, dtype=np.float64), float(params.range_min_m),
            float(params.range_max_m), int(params.max_gap_beams), float(params.break_distance_m),
            float(params.break_angle_factor), float(params.min_radius_m),
            float(params.max_radius_m), float(params.structure_extent_m), k, *out)
    return out


@numba.njit(cache=True, error_model="numpy")
def _associate(t, c_old, v_old, p_old, t_old, n_old, valid_old, det_c, det_r, det_s, det_v,
               gate_m, q, r_meas, p_v0, max_speed, out_c, out_r, out_v, out_p, out_t, out_n,
               out_s, out_valid):
    batch, k = det_v.shape
    cost = np.empty((k, k))
    track_of_det = np.empty(k, np.int64)
    taken = np.empty(k, np.bool_)
    free = np.empty(k, np.int64)
    for b in range(batch):
        for ti in range(k):  # Step 5: gated distances from the predicted centres
            dtt = max(t[b] - t_old[b, ti], 0.0)
            pred_x = c_old[b, ti, 0] + v_old[b, ti, 0] * dtt
            pred_y = c_old[b, ti, 1] + v_old[b, ti, 1] * dtt
            for di in range(k):
                ex, ey = pred_x - det_c[b, di, 0], pred_y - det_c[b, di, 1]
                d = math.sqrt(ex * ex + ey * ey)
                ok = valid_old[b, ti] and det_v[b, di] and d <= gate_m
                cost[ti, di] = d if ok else np.inf
        for di in range(k):
            track_of_det[di] = -1
            taken[di] = False
        for _ in range(k):  # greedy: the globally nearest pair first, ties in flat order
            best, bt, bd = np.inf, -1, -1
            for ti in range(k):
                for di in range(k):
                    if cost[ti, di] < best:
                        best, bt, bd = cost[ti, di], ti, di
            if bt < 0:
                break
            track_of_det[bd] = bt
            taken[bt] = True
            for a in range(k):
                cost[bt, a] = np.inf
                cost[a, bd] = np.inf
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
                scale = min(1.0, max_speed / max(math.hypot(vx, vy), 1e-300))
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
               kind_cv, kind_patrol, out_c, out_v, out_active):
    batch, k = valid.shape
    n_pts = patrol_xy.shape[2]
    length = np.empty(n_pts)
    end = np.empty(n_pts)
    for b in range(batch):
        for o in range(k):
            elapsed = max(t_s - t_appear[b, o], 0.0)
            out_active[b, o] = valid[b, o] and t_s >= t_appear[b, o]
            moving = kind[b, o] == kind_cv
            cx = start_xy[b, o, 0] + (velocity_xy[b, o, 0] * elapsed if moving else 0.0)
            cy = start_xy[b, o, 1] + (velocity_xy[b, o, 1] * elapsed if moving else 0.0)
            vx = velocity_xy[b, o, 0] if moving else 0.0
            vy = velocity_xy[b, o, 1] if moving else 0.0
            if kind[b, o] == kind_patrol:  # along the closed polyline, by arc length
                n = max(n_patrol[b, o], 1)
                total = 0.0
                for p in range(n_pts):
                    q = (p + 1) % n
                    ex = patrol_xy[b, o, q, 0] - patrol_xy[b, o, p, 0]
                    ey = patrol_xy[b, o, q, 1] - patrol_xy[b, o, p, 1]
                    length[p] = math.hypot(ex, ey) if p < n else 0.0
                    total += length[p]
                    end[p] = total
                s = (speed[b, o] * elapsed) % total if total > 0 else 0.0
                j = 0
                for p in range(n_pts):
                    if end[p] <= s:
                        j += 1
                j = min(j, n - 1)
                q = (j + 1) % n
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
            out_v[b, o, 0] = vx if elapsed > 0 else 0.0
            out_v[b, o, 1] = vy if elapsed > 0 else 0.0


def obstacle_state(obstacles, t_s, kind_cv, kind_patrol):
    """``fuzzynav.sim.obstacles.obstacle_state`` compiled: (centre, velocity, active)."""
    batch, k = obstacles.valid.shape
    out = np.empty((batch, k, 2)), np.empty((batch, k, 2)), np.empty((batch, k), np.bool_)
    f64, c = np.float64, np.ascontiguousarray
    _obstacles(float(t_s), c(obstacles.start_xy, f64), c(obstacles.velocity_xy, f64),
               c(obstacles.kind, np.int64), c(obstacles.t_appear_s, f64),
               c(obstacles.patrol_xy, f64), c(obstacles.n_patrol, np.int64),
               c(obstacles.speed_mps, f64), c(obstacles.valid, np.bool_), int(kind_cv),
               int(kind_patrol), *out)
    return out


@numba.njit(cache=True, error_model="numpy")
def _clearance(walls, wall_valid, centre_xy, radius_m, active, xy, robot_radius_m, out):
    for b in range(xy.shape[0]):
        x, y = xy[b, 0], xy[b, 1]
        gap_w = np.inf
        for s in range(walls.shape[1]):
            ax, ay = walls[b, s, 0, 0], walls[b, s, 0, 1]
            ex, ey = walls[b, s, 1, 0] - ax, walls[b, s, 1, 1] - ay
            rx, ry = x - ax, y - ay
            ee = ex * ex + ey * ey
            u = min(max((rx * ex + ry * ey) / (ee if ee > 0 else 1.0), 0.0), 1.0)
            g = math.hypot(rx - u * ex, ry - u * ey)
            if wall_valid[b, s] and g < gap_w:
                gap_w = g
        gap_o = np.inf
        for o in range(centre_xy.shape[1]):
            g = math.hypot(x - centre_xy[b, o, 0], y - centre_xy[b, o, 1]) - radius_m[b, o]
            if active[b, o] and g < gap_o:
                gap_o = g
        out[b] = min(gap_w, gap_o) - robot_radius_m


def clearance(walls, wall_valid, centre_xy, radius_m, active, xy, robot_radius_m):
    """``fuzzynav.sim.metrics.clearance`` compiled: (B,) gap [m]."""
    out = np.empty(xy.shape[0])
    f64, c = np.float64, np.ascontiguousarray
    _clearance(c(walls, f64), c(wall_valid, np.bool_), c(centre_xy, f64), c(radius_m, f64),
               c(active, np.bool_), c(xy, f64), float(robot_radius_m), out)
    return out
