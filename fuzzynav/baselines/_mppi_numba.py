"""MPPI's step compiled (numba, the optional ``fast`` extra): :func:`fuzzynav.baselines.mppi.
mppi_update` written as a loop over episodes, samples and horizon periods.

Imported only when the numba backend is selected. The same operations as the numpy reference
(sums over the horizon are sequential here, pairwise in numpy, so the two agree to rounding);
``tests/baselines/test_mppi.py`` holds them to 1e-9. Unlike the reference it skips the slots that
cannot reach a rollout point, takes no square root for a point farther from a slot than every
threshold (its gap is then above them all and adds no cost), and computes no (A, K, T)
temporaries.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fuzzynav.baselines.mppi import (
    _F,
    COLLISION_COST,
    GOAL_THRESHOLD_M,
    MAX_ANGLE_TO_FURTHEST_RAD,
    NEAR_GOAL_M,
)
from fuzzynav.controllers.obstacles import ObstacleEstimates
from fuzzynav.robot import RobotParams

__all__ = ["update"]

_TEMPERATURE, _V_STD, _W_STD = _F["temperature"], _F["v_std_mps"], _F["omega_std_radps"]
_RHO = _F["noise_correlation"]
_CONSTRAINT, _CRITICAL, _REPULSION = (_F["constraint_weight"], _F["critical_weight"],
                                      _F["repulsion_weight"])
_MARGIN, _INFLATION = _F["collision_margin_m"], _F["inflation_radius_m"]
_GOAL, _ALIGN, _FOLLOW = _F["goal_weight"], _F["path_align_weight"], _F["path_follow_weight"]
_ANGLE, _FORWARD, _TWIRL = (_F["path_angle_weight"], _F["prefer_forward_weight"],
                            _F["twirling_weight"])


def update(robot: RobotParams, weights: np.ndarray, pose: np.ndarray, wheels: np.ndarray,
           target: np.ndarray, is_goal: np.ndarray, path_start: np.ndarray, U: np.ndarray,
           noise: np.ndarray, obstacles: ObstacleEstimates) -> np.ndarray:
    """:func:`fuzzynav.baselines.mppi.mppi_update`, compiled; the same arguments and result."""
    o = obstacles
    return _update(robot.track_width_m, robot.max_wheel_speed_mps,
                   robot.max_wheel_accel_mps2 * robot.control_period_s, robot.control_period_s,
                   robot.radius_m, np.ascontiguousarray(weights, dtype=np.float64),
                   np.ascontiguousarray(pose, dtype=np.float64),
                   np.ascontiguousarray(wheels, dtype=np.float64),
                   np.ascontiguousarray(target, dtype=np.float64),
                   np.ascontiguousarray(is_goal, dtype=np.bool_),
                   np.ascontiguousarray(path_start, dtype=np.float64),
                   np.ascontiguousarray(U, dtype=np.float64),
                   np.ascontiguousarray(noise, dtype=np.float64),
                   np.ascontiguousarray(o.centre_xy, dtype=np.float64),
                   np.ascontiguousarray(o.radius_m, dtype=np.float64),
                   np.ascontiguousarray(o.velocity_xy, dtype=np.float64),
                   np.ascontiguousarray(o.valid, dtype=np.bool_))


@numba.njit(cache=True, inline="always")
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def _update(track, vmax, dv, dt, robot_r, weights, pose, wheels, target, is_goal, path_start,
            U, noise, centre, radius, velocity, valid):
    n_a, n_t = U.shape[0], U.shape[1]
    n_k, n_s = noise.shape[0], centre.shape[1]
    out = np.empty((n_a, n_t, 2))
    left = np.empty((n_k, n_t))
    right = np.empty((n_k, n_t))
    cost = np.empty(n_k)
    ox = np.empty((n_s, n_t))
    oy = np.empty((n_s, n_t))
    slots = np.empty(n_s, np.int64)
    near_sq = np.empty(n_s)
    for a in range(n_a):
        wt = weights[a]
        # The obstacles' predicted centres; a slot farther than the robot can travel plus the
        # inflation is skipped (it contributes no cost; its gap stays above every threshold).
        n_on = 0
        travel = (vmax + dv) * dt * n_t  # the farthest a rollout point gets [m]
        for s in range(n_s):
            if not valid[a, s]:
                continue
            speed = math.hypot(velocity[a, s, 0], velocity[a, s, 1])
            d0 = math.hypot(centre[a, s, 0] - pose[a, 0], centre[a, s, 1] - pose[a, 1])
            limit = travel + speed * dt * n_t + radius[a, s] + robot_r + max(
                wt[_MARGIN], wt[_INFLATION])
            if d0 > limit:
                continue
            slots[n_on] = s
            near = radius[a, s] + robot_r + max(wt[_MARGIN], wt[_INFLATION])
            near_sq[n_on] = near * near
            n_on += 1
            for t in range(n_t):
                tau = dt * (t + 1)
                ox[s, t] = centre[a, s, 0] + velocity[a, s, 0] * tau
                oy[s, t] = centre[a, s, 1] + velocity[a, s, 1] * tau
        # The path.
        sx, sy = path_start[a, 0], path_start[a, 1]
        gx, gy = target[a, 0], target[a, 1]
        length = math.hypot(gx - sx, gy - sy)
        ux, uy = (gx - sx) / max(length, 1e-9), (gy - sy) / max(length, 1e-9)
        along = min(max((pose[a, 0] - sx) * ux + (pose[a, 1] - sy) * uy, 0.0), length)
        ahead_s = min(along + vmax * n_t * dt, length)
        hx, hy = sx + ahead_s * ux, sy + ahead_s * uy
        to_goal = math.hypot(gx - pose[a, 0], gy - pose[a, 1])
        near_goal = is_goal[a] and to_goal < GOAL_THRESHOLD_M
        at_goal = is_goal[a] and to_goal < NEAR_GOAL_M
        facing = abs(_wrap(math.atan2(hy - pose[a, 1], hx - pose[a, 0]) - pose[a, 2]))
        use_angle = (not at_goal) and facing > MAX_ANGLE_TO_FURTHEST_RAD
        rho = wt[_RHO]
        fresh = math.sqrt(1.0 - rho * rho)
        for k in range(n_k):
            e_v, e_w = noise[k, 0, 0], noise[k, 0, 1]
            pl, pr = wheels[a, 0], wheels[a, 1]
            cx, cy, ct = pose[a, 0], pose[a, 1], pose[a, 2]
            excess = critical = repulsive = goal = align = angle = backward = twirl = 0.0
            collided = False
            for t in range(n_t):
                v_nom = 0.5 * (U[a, t, 0] + U[a, t, 1])
                w_nom = (U[a, t, 1] - U[a, t, 0]) / track
                if t > 0:
                    e_v = rho * e_v + fresh * noise[k, t, 0]
                    e_w = rho * e_w + fresh * noise[k, t, 1]
                v_raw = v_nom + wt[_V_STD] * e_v
                w_raw = w_nom + wt[_W_STD] * e_w
                raw_l = v_raw - 0.5 * track * w_raw
                raw_r = v_raw + 0.5 * track * w_raw
                excess += max(abs(raw_l) - vmax, 0.0) + max(abs(raw_r) - vmax, 0.0)
                pl = pl + min(max(min(max(raw_l, -vmax), vmax) - pl, -dv), dv)
                pr = pr + min(max(min(max(raw_r, -vmax), vmax) - pr, -dv), dv)
                left[k, t], right[k, t] = pl, pr
                d = 0.5 * (pl * dt + pr * dt)
                dth = (pr * dt - pl * dt) / track
                cx = cx + d * math.cos(ct)
                cy = cy + d * math.sin(ct)
                ct = ct + dth
                gap = math.inf
                for i in range(n_on):
                    s = slots[i]
                    dx, dy = cx - ox[s, t], cy - oy[s, t]
                    d_sq = dx * dx + dy * dy
                    if d_sq < near_sq[i]:  # else its gap is above every threshold
                        gap = min(gap, math.sqrt(d_sq) - (radius[a, s] + robot_r))
                if gap <= 0.0:
                    collided = True
                critical += max(wt[_MARGIN] - gap, 0.0)
                repulsive += max(wt[_INFLATION] - gap, 0.0)
                goal += math.hypot(cx - gx, cy - gy)
                sp = min(max((cx - sx) * ux + (cy - sy) * uy, 0.0), length)
                align += math.hypot(cx - (sx + sp * ux), cy - (sy + sp * uy))
                angle += abs(_wrap(math.atan2(hy - cy, hx - cx) - ct))
                v = 0.5 * (pl + pr)
                backward += max(-v, 0.0)
                twirl += abs((pr - pl) / track)
            c = (COLLISION_COST if collided else 0.0) + wt[_CRITICAL] * critical \
                + wt[_REPULSION] * (repulsive / n_t)
            c = c + wt[_CONSTRAINT] * (excess / n_t)
            if near_goal:
                c = c + wt[_GOAL] * (goal / n_t)
            if not at_goal:
                c = c + wt[_ALIGN] * (align / n_t)
            if not near_goal:
                c = c + wt[_FOLLOW] * math.hypot(cx - hx, cy - hy)
            if use_angle:
                c = c + wt[_ANGLE] * (angle / n_t)
            if not at_goal:
                c = c + wt[_FORWARD] * (backward / n_t)
            cost[k] = c + wt[_TWIRL] * (twirl / n_t)
        low = cost.min()
        total = 0.0
        for k in range(n_k):
            cost[k] = math.exp(-(cost[k] - low) / wt[_TEMPERATURE])
            total += cost[k]
        for t in range(n_t):
            sl = sr = 0.0
            for k in range(n_k):
                sl += cost[k] / total * left[k, t]
                sr += cost[k] / total * right[k, t]
            out[a, t, 0], out[a, t, 1] = sl, sr
    return out
