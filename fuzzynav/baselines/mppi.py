"""Model Predictive Path Integral control (Williams et al. 2017), as nav2's MPPI controller does it.

Each control period, for every driving episode (B), with its warm start U, the wheel-speed
sequence (T, 2) kept from the last period:

1. sample K control sequences around U: noise on the forward and angular speed (nav2's
   ``vx_std``, ``wz_std``), one standard-normal draw (K, T, 2) per period from the policy's own
   ``numpy.random.Generator``, correlated over the horizon as an AR(1) process,
   ``e_t = rho e_(t-1) + sqrt(1 - rho^2) n_t`` (the same spread per period); sample 0 is U
   itself. nav2 samples white noise (``rho = 0``): around a standstill its samples then average
   out over the horizon, and in front of an obstacle on the path none of them leaves the path
   (nav2's global planner routes the path round it; here there is none), so the robot waited
   there until the timeout. Correlated ("coloured") noise is the usual remedy in the MPPI
   literature;
2. roll each out for T periods of T_s with the robot's model: the wheel-speed limit and the
   wheel-acceleration limit applied period by period from the current wheel speeds (as the
   simulator applies them, and as nav2's motion model applies its acceleration limits), then
   Euler steps of Eqs. (4)-(6) (the dead-reckoning's model; the simulator moves the true pose
   along the exact arc, under a centimetre apart in a period); the perceived obstacles move on
   at their estimated velocities (constant-velocity prediction, as the DWA predicts them);
3. score each rollout with nav2's critics (below);
4. weight the rollouts by ``exp(-(S - min S) / temperature)`` and take the weighted mean of
   their (limited) wheel-speed sequences: the new U; its first entry is the command, and U
   shifted by one period is the next warm start. The limits are convex, so the mean of feasible
   sequences is feasible.

Critics, named as in nav2's MPPI documentation (``nav2_mppi_controller``); distances are between
the robot's disc and an obstacle's (the clearance ``gap``, 0 at contact):

- ``ConstraintCritic``: the sampled wheel speeds beyond the speed limit, mean over the horizon.
- ``ObstaclesCritic``: ``collision_cost`` for a rollout with any contact; ``critical_weight``
  times the summed shortfall of ``gap`` below ``collision_margin_m``; ``repulsion_weight`` times
  the mean shortfall below ``inflation_radius_m``.
- ``GoalCritic``: within ``GOAL_THRESHOLD_M`` of the goal, the mean distance to it.
- ``PathAlignCritic``: the mean distance from the path, off the last ``NEAR_GOAL_M`` to the goal.
- ``PathFollowCritic``: farther than ``GOAL_THRESHOLD_M`` from the goal, the distance from the
  rollout's end to the path point a horizon's reach (``v_max T T_s``) ahead of the robot.
- ``PathAngleCritic``: when the robot faces more than ``MAX_ANGLE_TO_FURTHEST_RAD`` away from
  that point, the mean angle between each rollout pose and it.
- ``PreferForwardCritic``: the mean backward speed.
- ``TwirlingCritic``: the mean absolute angular speed.

The path is the straight segment from where the current waypoint became the target (the start,
or the waypoint before) to it: the route the fuzzy controller follows. nav2 follows a global
planner's path around static obstacles; here walls are obstacles like any other, so the critics
that pull toward the path are tuned against the ones that keep clear. ``GoalAngleCritic`` is left
out (the goals have no orientation), as are nav2's ``CostCritic`` (it reads a costmap; the
``ObstaclesCritic`` reads the same obstacles the fuzzy controller reads), the control-cost term
``gamma`` and the Savitzky-Golay smoothing of U.

MPPI sees what the fuzzy controller sees: the estimated pose and wheel speeds, the current
waypoint and the perceived obstacle tracks (walls and racks as chains of circles) with their
estimated velocities. Every weight is one number or an array (B,), one value per episode (a
population of weight sets times scenarios in one rollout, ``tuning.baseline_tuning``). The noise
draw is shared by the batch (common random numbers): an episode's commands depend on its own
observations and the period number alone, so a batch gives each episode what it gets alone. The
policy resets its warm start and its generator at t = 0.

The numpy step (:func:`mppi_update`) is the reference; ``fuzzynav.baselines._mppi_numba`` is the
same computation compiled, episode by episode, chosen once by ``fuzzynav.sim.backend``.
Shape letters: B episodes, A driving episodes, K samples, T horizon periods, S obstacle slots,
F weights.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from fuzzynav.baselines._weights import BoxCodec, Weight, WeightSet, load_weights, save_weights
from fuzzynav.controllers.navigator import MODE_ARRIVED, MODE_TFLC
from fuzzynav.controllers.obstacles import ObstacleEstimates
from fuzzynav.robot import RobotParams
from fuzzynav.sim.backend import resolve_backend
from fuzzynav.sim.rollout import Action, Observation, Policy

__all__ = ["COLLISION_COST", "GOAL_THRESHOLD_M", "MAX_ANGLE_TO_FURTHEST_RAD", "MPPI_BOUNDS",
           "MPPI_FORMAT", "NEAR_GOAL_M", "MppiCodec", "MppiParams", "load_mppi_weights",
           "mppi_policy", "mppi_update", "save_mppi_weights"]

MPPI_FORMAT = "fuzzynav-mppi/1"

# nav2's defaults for what is not tuned.
GOAL_THRESHOLD_M = 1.4  # GoalCritic on, PathFollowCritic off, nearer the goal than this [m]
NEAR_GOAL_M = 0.5  # PathAlign/PathAngle/PreferForward critics off nearer the goal than this [m]
MAX_ANGLE_TO_FURTHEST_RAD = 0.785  # PathAngleCritic on beyond this heading error [rad]
COLLISION_COST = 10000.0  # ObstaclesCritic's cost of a rollout with a contact [-]

# name -> (low, high): the box the tuner searches; every point in it is a valid MPPI.
MPPI_BOUNDS: dict[str, tuple[float, float]] = {
    "temperature": (0.01, 2.0),  # lambda [-]
    "v_std_mps": (0.02, 0.6),  # vx_std [m/s]
    "omega_std_radps": (0.05, 2.0),  # wz_std [rad/s]
    "noise_correlation": (0.0, 0.98),  # [-]
    "constraint_weight": (0.0, 20.0),  # [1/(m/s)]
    "critical_weight": (0.0, 100.0),  # [1/m]
    "repulsion_weight": (0.0, 20.0),  # [1/m]
    "collision_margin_m": (0.0, 0.3),  # [m]
    "inflation_radius_m": (0.05, 1.5),  # [m]
    "goal_weight": (0.0, 20.0),  # [1/m]
    "path_align_weight": (0.0, 20.0),  # [1/m]
    "path_follow_weight": (0.0, 20.0),  # [1/m]
    "path_angle_weight": (0.0, 20.0),  # [1/rad]
    "prefer_forward_weight": (0.0, 20.0),  # [1/(m/s)]
    "twirling_weight": (0.0, 20.0),  # [1/(rad/s)]
}


@dataclass(frozen=True, eq=False)
class MppiParams(WeightSet):
    """MPPI's temperature, sampling spread and critic weights (module docstring).

    The defaults are nav2's where it has the same quantity (temperature 0.3, ``vx_std`` 0.2,
    ``wz_std`` 0.4 and its critics' default weights), except the TwirlingCritic's and the
    PathAlignCritic's weights, 1 here for nav2's 10: with 10 the robot failed to turn at a
    waypoint or to leave the straight path round a pallet in a fifth of 40 warehouse validation
    episodes, with 1 in none. The tuner searches :data:`MPPI_BOUNDS`. Every field is a number,
    or an array (B,) of per-episode values.
    """

    PREFIX: ClassVar[str] = "mppi"
    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = MPPI_BOUNDS

    temperature: Weight = 0.3  # lambda: lower follows the best rollout more closely [-]
    v_std_mps: Weight = 0.2  # sampling std of the forward speed [m/s]
    omega_std_radps: Weight = 0.4  # sampling std of the angular speed [rad/s]
    noise_correlation: Weight = 0.9  # rho, of the noise from one period to the next [-]
    constraint_weight: Weight = 4.0  # ConstraintCritic [1/(m/s)]
    critical_weight: Weight = 20.0  # ObstaclesCritic, within collision_margin_m [1/m]
    repulsion_weight: Weight = 1.5  # ObstaclesCritic, within inflation_radius_m [1/m]
    collision_margin_m: Weight = 0.1  # ObstaclesCritic's severe margin, clearance [m]
    inflation_radius_m: Weight = 0.55  # ObstaclesCritic's repulsion reach, clearance [m]
    goal_weight: Weight = 5.0  # GoalCritic [1/m]
    path_align_weight: Weight = 1.0  # PathAlignCritic [1/m] (nav2: 10)
    path_follow_weight: Weight = 5.0  # PathFollowCritic [1/m]
    path_angle_weight: Weight = 2.2  # PathAngleCritic [1/rad]
    prefer_forward_weight: Weight = 5.0  # PreferForwardCritic [1/(m/s)]
    twirling_weight: Weight = 1.0  # TwirlingCritic [1/(rad/s)] (nav2: 10)


class MppiCodec(BoxCodec, params=MppiParams):
    """The flat unit-box vector of :class:`MppiParams`: names, bounds, encode/decode (linear)."""


_F = {name: i for i, name in enumerate(MPPI_BOUNDS)}  # weight -> column of the packed (B, F)


def _packed(params: MppiParams, batch: int) -> np.ndarray:
    """The weights as one float array (B, F), columns in :data:`MPPI_BOUNDS` order."""
    return np.column_stack([np.broadcast_to(np.asarray(getattr(params, n), dtype=float),
                                            (batch,)) for n in MPPI_BOUNDS])


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def mppi_update(robot: RobotParams, weights: np.ndarray, pose: np.ndarray, wheels: np.ndarray,
                target: np.ndarray, is_goal: np.ndarray, path_start: np.ndarray, U: np.ndarray,
                noise: np.ndarray, obstacles: ObstacleEstimates) -> np.ndarray:
    """One MPPI iteration (module docstring, steps 1-4) for A episodes: the new U (A, T, 2).

    Args:
        weights: (A, F) packed :class:`MppiParams` (:data:`MPPI_BOUNDS` order).
        pose: (A, 3) estimated pose; wheels: (A, 2) estimated wheel speeds [m/s].
        target: (A, 2) current waypoint [m]; is_goal: (A,) bool, it is the last one.
        path_start: (A, 2) where the path to ``target`` starts [m].
        U: (A, T, 2) warm start, left and right wheel speeds [m/s].
        noise: (K, T, 2) standard normals, forward then angular; sample 0 should be zeros.
        obstacles: S slots per episode (A, S, ...).
    """
    track, vmax = robot.track_width_m, robot.max_wheel_speed_mps  # [m], [m/s]
    dt = robot.control_period_s  # [s]
    dv = robot.max_wheel_accel_mps2 * dt  # reachable change of a wheel in one period [m/s]
    n_a, n_t = U.shape[0], U.shape[1]

    def w(name: str) -> np.ndarray:
        return weights[:, _F[name]][:, None]  # (A, 1)

    # 1. Samples around U in (v, omega), as wheel speeds; AR(1) noise over the horizon.
    rho = w("noise_correlation")[..., None]  # (A, 1, 1)
    fresh = np.sqrt(1.0 - rho * rho)
    e = np.empty((n_a,) + noise.shape)  # (A, K, T, 2)
    e[:, :, 0] = noise[None, :, 0]
    for t in range(1, n_t):
        e[:, :, t] = rho * e[:, :, t - 1] + fresh * noise[None, :, t]
    v_nom = 0.5 * (U[..., 0] + U[..., 1])  # (A, T) [m/s]
    w_nom = (U[..., 1] - U[..., 0]) / track  # (A, T) [rad/s]
    v_raw = v_nom[:, None] + w("v_std_mps")[..., None] * e[..., 0]  # (A, K, T)
    w_raw = w_nom[:, None] + w("omega_std_radps")[..., None] * e[..., 1]
    raw_l = v_raw - 0.5 * track * w_raw  # (A, K, T) [m/s]
    raw_r = v_raw + 0.5 * track * w_raw
    excess = (np.maximum(np.abs(raw_l) - vmax, 0.0)
              + np.maximum(np.abs(raw_r) - vmax, 0.0))  # (A, K, T) [m/s]

    # 2. The limits period by period, then Eqs. (4)-(6).
    n_k = noise.shape[0]
    left = np.empty((n_a, n_k, n_t))
    right = np.empty((n_a, n_k, n_t))
    x, y, th = np.empty_like(left), np.empty_like(left), np.empty_like(left)
    pl = np.broadcast_to(wheels[:, 0:1], (n_a, n_k))  # (A, K) [m/s]
    pr = np.broadcast_to(wheels[:, 1:2], (n_a, n_k))
    cx = np.broadcast_to(pose[:, 0:1], (n_a, n_k))  # (A, K) [m]
    cy = np.broadcast_to(pose[:, 1:2], (n_a, n_k))
    ct = np.broadcast_to(pose[:, 2:3], (n_a, n_k))  # [rad]
    for t in range(n_t):
        pl = pl + np.clip(np.clip(raw_l[:, :, t], -vmax, vmax) - pl, -dv, dv)
        pr = pr + np.clip(np.clip(raw_r[:, :, t], -vmax, vmax) - pr, -dv, dv)
        left[:, :, t], right[:, :, t] = pl, pr
        d = 0.5 * (pl * dt + pr * dt)  # centre travel [m]
        dth = (pr * dt - pl * dt) / track  # [rad]
        cx = cx + d * np.cos(ct)  # Eq. (4)
        cy = cy + d * np.sin(ct)  # Eq. (5)
        ct = ct + dth  # Eq. (6), unwrapped
        x[:, :, t], y[:, :, t], th[:, :, t] = cx, cy, ct
    v = 0.5 * (left + right)  # (A, K, T) [m/s]
    omega = (right - left) / track  # (A, K, T) [rad/s]

    # 3. Critics. ObstaclesCritic on the clearance to the predicted obstacles.
    tau = dt * np.arange(1, n_t + 1)  # (T,) time of each rollout point [s]
    gap = np.full(left.shape, np.inf)  # (A, K, T) [m]
    o = obstacles
    for s in np.flatnonzero(o.valid.any(axis=0)):
        ox = o.centre_xy[:, s, 0:1] + o.velocity_xy[:, s, 0:1] * tau  # (A, T) [m]
        oy = o.centre_xy[:, s, 1:2] + o.velocity_xy[:, s, 1:2] * tau
        g = np.hypot(x - ox[:, None], y - oy[:, None]) - (o.radius_m[:, s, None, None]
                                                          + robot.radius_m)
        gap = np.minimum(gap, np.where(o.valid[:, s, None, None], g, np.inf))
    collided = (gap <= 0.0).any(axis=-1)  # (A, K)
    critical = np.maximum(w("collision_margin_m")[..., None] - gap, 0.0).sum(axis=-1)
    repulsive = np.maximum(w("inflation_radius_m")[..., None] - gap, 0.0).mean(axis=-1)
    cost = (np.where(collided, COLLISION_COST, 0.0) + w("critical_weight") * critical
            + w("repulsion_weight") * repulsive)  # (A, K)
    cost = cost + w("constraint_weight") * excess.mean(axis=-1)

    # The path: the segment path_start -> target; the point a horizon's reach ahead on it.
    seg = target - path_start  # (A, 2) [m]
    length = np.hypot(seg[:, 0], seg[:, 1])  # (A,) [m]
    unit = seg / np.maximum(length, 1e-9)[:, None]  # (A, 2), zero for a zero-length path
    along = np.clip((pose[:, 0] - path_start[:, 0]) * unit[:, 0]
                    + (pose[:, 1] - path_start[:, 1]) * unit[:, 1], 0.0, length)  # (A,) [m]
    ahead_s = np.minimum(along + vmax * n_t * dt, length)
    ahead = path_start + ahead_s[:, None] * unit  # (A, 2) [m]
    to_goal = np.hypot(target[:, 0] - pose[:, 0], target[:, 1] - pose[:, 1])  # (A,) [m]
    near_goal = (is_goal & (to_goal < GOAL_THRESHOLD_M))[:, None]  # (A, 1)
    at_goal = (is_goal & (to_goal < NEAR_GOAL_M))[:, None]
    facing = np.abs(_wrap(np.arctan2(ahead[:, 1] - pose[:, 1], ahead[:, 0] - pose[:, 0])
                          - pose[:, 2]))[:, None]  # (A, 1) [rad]

    tx, ty = target[:, 0, None, None], target[:, 1, None, None]  # (A, 1, 1)
    goal = np.hypot(x - tx, y - ty).mean(axis=-1)  # GoalCritic (A, K) [m]
    s_pt = np.clip((x - path_start[:, 0, None, None]) * unit[:, 0, None, None]
                   + (y - path_start[:, 1, None, None]) * unit[:, 1, None, None],
                   0.0, length[:, None, None])  # (A, K, T) [m]
    align = np.hypot(x - (path_start[:, 0, None, None] + s_pt * unit[:, 0, None, None]),
                     y - (path_start[:, 1, None, None] + s_pt * unit[:, 1, None, None])
                     ).mean(axis=-1)  # PathAlignCritic [m]
    ax, ay = ahead[:, 0, None], ahead[:, 1, None]  # (A, 1)
    follow = np.hypot(x[..., -1] - ax, y[..., -1] - ay)  # PathFollowCritic [m]
    angle = np.abs(_wrap(np.arctan2(ay[..., None] - y, ax[..., None] - x) - th)
                   ).mean(axis=-1)  # PathAngleCritic [rad]
    backward = np.maximum(-v, 0.0).mean(axis=-1)  # PreferForwardCritic [m/s]
    twirl = np.abs(omega).mean(axis=-1)  # TwirlingCritic [rad/s]
    cost = cost + np.where(near_goal, w("goal_weight") * goal, 0.0)
    cost = cost + np.where(at_goal, 0.0, w("path_align_weight") * align)
    cost = cost + np.where(near_goal, 0.0, w("path_follow_weight") * follow)
    cost = cost + np.where(~at_goal & (facing > MAX_ANGLE_TO_FURTHEST_RAD),
                           w("path_angle_weight") * angle, 0.0)
    cost = cost + np.where(at_goal, 0.0, w("prefer_forward_weight") * backward)
    cost = cost + w("twirling_weight") * twirl  # (A, K)

    # 4. The softmax-weighted mean of the limited sequences.
    weight = np.exp(-(cost - cost.min(axis=1, keepdims=True)) / w("temperature"))  # (A, K)
    weight = weight / weight.sum(axis=1, keepdims=True)
    return np.stack([np.einsum("ak,akt->at", weight, left),
                     np.einsum("ak,akt->at", weight, right)], axis=-1)  # (A, T, 2)


def mppi_policy(robot: RobotParams, params: MppiParams | None = None, n_samples: int = 64,
                horizon_steps: int = 20, seed: int = 0, backend: str | None = None) -> Policy:
    """The MPPI policy for ``robot``'s limits (module docstring).

    Per-episode weights (``params.batch`` B) must match the batch of every observation.

    Args:
        n_samples: K, sampled control sequences per episode and period (nav2: 1000).
        horizon_steps: T, control periods of each rollout (T x T_s = 2 s by default; nav2:
            56 x 0.05 s).
        seed: of the Generator the noise is drawn from (reset at t = 0).
        backend: ``"numpy"`` (:func:`mppi_update`), ``"numba"`` (the same step compiled) or
            None: automatic (``fuzzynav.sim.backend``).
    """
    p = params or MppiParams()
    if n_samples < 1 or horizon_steps < 1:
        raise ValueError("mppi: n_samples and horizon_steps must be >= 1")
    if resolve_backend(backend) == "numba":
        from fuzzynav.baselines import _mppi_numba

        update = _mppi_numba.update
    else:
        update = mppi_update
    memory: dict[str, Any] = {}

    def policy(obs: Observation) -> Action:
        b = obs.est_pose.shape[0]
        if p.batch is not None and p.batch != b:
            raise ValueError(f"mppi: weights for {p.batch} episodes, a batch of {b}")
        if obs.t_s == 0.0 or memory.get("batch") != b:
            memory.update(batch=b, U=np.zeros((b, horizon_steps, 2)),
                          start=obs.est_pose[:, :2].copy(), index=obs.waypoint_index.copy(),
                          target=obs.target_xy.copy(), rng=np.random.default_rng(seed),
                          weights=_packed(p, b))
        passed = obs.waypoint_index != memory["index"]  # (B,) a new target since last period
        memory["start"] = np.where(passed[:, None], memory["target"], memory["start"])
        memory["index"], memory["target"] = obs.waypoint_index.copy(), obs.target_xy.copy()
        noise = memory["rng"].standard_normal((n_samples, horizon_steps, 2))  # (K, T, 2)
        noise[0] = 0.0  # sample 0 is the warm start itself
        command = np.zeros((b, 2))
        act = np.flatnonzero(obs.running & ~obs.arrived)  # (A,)
        if act.size:
            o = obs.obstacles
            U = update(robot, memory["weights"][act], obs.est_pose[act],
                       obs.est_wheel_speeds_mps[act], obs.target_xy[act],
                       obs.target_is_goal[act], memory["start"][act], memory["U"][act], noise,
                       ObstacleEstimates(centre_xy=o.centre_xy[act], radius_m=o.radius_m[act],
                                         velocity_xy=o.velocity_xy[act], valid=o.valid[act]))
            command[act] = U[:, 0]
            memory["U"][act] = np.concatenate([U[:, 1:], U[:, -1:]], axis=1)  # shifted
        mode = np.where(obs.arrived, MODE_ARRIVED, MODE_TFLC).astype(np.int8)
        return Action(wheel_speeds_mps=command, mode=mode)

    return policy


def save_mppi_weights(path: str | Path, params: MppiParams,
                      provenance: Mapping[str, Any] | None = None) -> None:
    """Write ``params`` (one weight set) as a small JSON file (format ``fuzzynav-mppi/1``)."""
    save_weights(path, params, MPPI_FORMAT, provenance)


def load_mppi_weights(path: str | Path) -> MppiParams:
    """Read and validate an MPPI weights file; every weight must be present and in bounds."""
    return load_weights(path, MppiParams, MPPI_FORMAT)
