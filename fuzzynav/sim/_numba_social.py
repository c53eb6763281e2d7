"""The Social Force Model compiled; ``fuzzynav.sim.social`` is the reference. The wall force
generates the same sample points on the fly and skips segments whose nearest point is out of
reach (none of their points can be nearer than it); the other forces loop over the agents."""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["forces", "wall_force"]


@numba.njit(cache=True, error_model="numpy")
def _wall_force(walls, wall_valid, rows, r_a, radius, resolution, threshold, sigma, factor,
                out):
    for i in range(rows.shape[0]):
        b = rows[i]
        px, py = r_a[i, 0], r_a[i, 1]
        reach = threshold + 2.0 * radius[i]  # |p - q| below this counts: w_eff < thr + r
        fx, fy = 0.0, 0.0
        for s in range(walls.shape[1]):
            if not wall_valid[b, s]:
                continue
            x0, y0 = walls[b, s, 0, 0], walls[b, s, 0, 1]
            x1, y1 = walls[b, s, 1, 0], walls[b, s, 1, 1]
            ex, ey = x1 - x0, y1 - y0
            ee = ex * ex + ey * ey
            u = min(max(((px - x0) * ex + (py - y0) * ey) / (ee if ee > 0 else 1.0), 0.0), 1.0)
            gx, gy = px - x0 - u * ex, py - y0 - u * ey
            if math.sqrt(gx * gx + gy * gy) >= reach + 1e-9:
                continue
            n = int(math.sqrt((x0 - x1) ** 2 + (y0 - y1) ** 2) * resolution)
            if n == 0:
                continue
            sx = (x1 - x0) / (n - 1) if n > 1 else 0.0  # np.linspace: start + i * step ...
            sy = (y1 - y0) / (n - 1) if n > 1 else 0.0
            for j in range(n):
                qx = x1 if (j == n - 1 and n > 1) else j * sx + x0  # ... and the end exactly
                qy = y1 if (j == n - 1 and n > 1) else j * sy + y0
                wx, wy = px - qx, py - qy
                w = math.sqrt(wx * wx + wy * wy)
                eff = w - radius[i]
                if eff < threshold + radius[i] and w > 0:
                    k = math.exp(-eff / sigma) / w
                    fx += wx * k
                    fy += wy * k
        out[i, 0] = factor * fx
        out[i, 1] = factor * fy


def wall_force(p, walls, wall_valid, rows, r_a, radius):
    """(N, 2) the wall force on N pedestrians of episodes ``rows``."""
    out = np.zeros((rows.shape[0], 2))
    f64, c = np.float64, np.ascontiguousarray
    _wall_force(c(walls, f64), c(wall_valid, np.bool_), c(rows, np.int64), c(r_a, f64),
                c(radius, f64), float(p.wall_resolution_per_m), float(p.obstacle_threshold_m),
                float(p.obstacle_sigma_m), float(p.obstacle_factor), out)
    return out


@numba.njit(cache=True, error_model="numpy")
def _unit(x, y):
    n = math.sqrt(x * x + y * y)
    if n > 0:
        return x / n, y / n, n
    return 0.0, 0.0, n


@numba.njit(cache=True, error_model="numpy")
def _forces(pos, vel, agent, social, rows, slots, goal, desired, group, tau, goal_thr, factor, lam,
            gamma, n_turn, n_decel, rep_thr, out):
    n_agents = pos.shape[1]
    k = goal.shape[1]
    for i in range(rows.shape[0]):
        b, a = rows[i], slots[i]
        px, py = pos[b, a, 0], pos[b, a, 1]
        vx, vy = vel[b, a, 0], vel[b, a, 1]
        ex, ey, dist = _unit(goal[b, a, 0] - px, goal[b, a, 1] - py)
        if dist > goal_thr:  # DesiredForce
            fx, fy = (ex * desired[b, a] - vx) / tau, (ey * desired[b, a] - vy) / tau
        else:
            fx, fy = -vx / tau, -vy / tau
        sx, sy = 0.0, 0.0  # SocialForce
        for o in range(n_agents):
            if o == a or not agent[b, o]:
                continue
            dx, dy, dlen = _unit(px - pos[b, o, 0], py - pos[b, o, 1])
            tx, ty, tlen = _unit(lam * (vel[b, o, 0] - vx) + dx, lam * (vel[b, o, 1] - vy) + dy)
            theta = math.atan2(ty, tx) - math.atan2(dy, dx)
            bl = gamma * tlen
            decel = math.exp(-dlen / bl - (n_decel * bl * theta) ** 2)
            sign = 1.0 if theta > 0 else (-1.0 if theta < 0 else 0.0)
            turn = -sign * math.exp(-dlen / bl - (n_turn * bl * theta) ** 2)
            sx += decel * tx + turn * -ty
            sy += decel * ty + turn * tx
        fx += factor * sx
        fy += factor * sy
        g = group[b, a]
        if g >= 0:  # the group forces (social._group_forces)
            size = 0
            cx, cy = 0.0, 0.0
            rx, ry = 0.0, 0.0
            for o in range(k):
                if group[b, o] != g or not social[b, o]:
                    continue
                size += 1
                cx += pos[b, o, 0]
                cy += pos[b, o, 1]
                if o != a:
                    qx, qy = px - pos[b, o, 0], py - pos[b, o, 1]
                    if math.sqrt(qx * qx + qy * qy) <= rep_thr:
                        rx += qx
                        ry += qy
            soft = (math.tanh(0.0 - (size - 1) / 2) + 1) / 2
            fx += (cx / size - px) * soft + rx
            fy += (cy / size - py) * soft + ry
            if size > 1:
                ox, oy = (cx - px) / (size - 1) - px, (cy - py) / (size - 1) - py
                ux, uy, cdist = _unit(ox, oy)
                w = cdist * (ex * ux + ey * uy) / dist
                fx += w * ex
                fy += w * ey
        out[b, a, 0] += fx
        out[b, a, 1] += fy


def forces(p, pos, vel, agent, social, rows, slots, goal, desired, group, out):
    """Adds the desired, social and group forces of pedestrians (rows, slots) to ``out``."""
    f64, c = np.float64, np.ascontiguousarray
    _forces(c(pos, f64), c(vel, f64), c(agent, np.bool_), c(social, np.bool_),
            c(rows, np.int64), c(slots, np.int64),
            c(goal, f64), c(desired, f64), c(group, np.int64), float(p.relaxation_time_s),
            float(p.goal_threshold_m), float(p.social_factor), float(p.lambda_importance),
            float(p.gamma), float(p.n), float(p.n_prime), float(p.group_repulsive_threshold_m),
            out)
