"""The closed loop: a policy drives a batch of robots through a batch of worlds.

Controller parameters are per episode (the policy closes over them), so one rollout evaluates a
population x scenarios batch. Each control period of length T_s, for every running episode:

1. the lidar scans from the TRUE pose among the obstacles at time t;
2. perception updates its tracks from the scan with the ESTIMATED pose;
3. the route advances on the estimated pose (``advance_waypoints``); reaching the goal ends the
   episode here, at time t; a robot whose progress to the waypoint stalled gets a detour point
   on the scan as its target (``fuzzynav.controllers.recovery``);
4. the policy maps the :class:`Observation` to an :class:`Action`;
5. the wheel-speed and wheel-acceleration limits apply;
6. the true pose moves along the exact arc of the wheel travel (``arc_step``, where the paper
   writes the Euler step of Eqs. 4-6; optional wheel slip; with a command latency, two arcs:
   the previous wheel speeds for the latency, then the new ones), the encoders count pulses
   and dead-reckoning updates the estimate with the paper's Eqs. 7-9;
7. the obstacles move to t + T_s (reactive pedestrians by a Social Force step that sees the
   robot, ``fuzzynav.sim.social``), contact is checked and the metrics accumulate; an episode ends
   on its first contact (unless ``end_on_collision`` is off, then contacts are counted) or when
   t + T_s reaches the time limit.

This is the order "obstacles move, scan, perceive, ..." of the design with the obstacle move
placed at the end of the previous period, so that contact is checked with robot and obstacles
at the same instant. Ended episodes keep their place in the batch, frozen and masked: they scan
no returns and their contact is not checked, so the compiled kernels spend nothing on them. The
controller sees the estimated pose and the scan only; ``oracle`` gives it the true pose and the
true obstacles instead, for ablations. ``RolloutConfig.randomize`` draws each scenario's lidar
and drive from ranges (``fuzzynav.sim.randomize``): its noise levels, mount offset and beam
count (steps 1-2), acceleration limit (5), command latency, wheel slip and encoder miscounts (6).

Shape letters: B episodes, R beams, K obstacle slots, W waypoints, T control periods.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace

import numpy as np

from fuzzynav.controllers.navigator import MODE_ARRIVED, MODE_OAFLC, MODE_STOP, MODE_TFLC
from fuzzynav.controllers.obstacles import ObstacleEstimates
from fuzzynav.controllers.recovery import RecoveryParams, RecoveryState, recover
from fuzzynav.controllers.waypoints import advance_waypoints
from fuzzynav.robot import LidarParams, RobotParams
from fuzzynav.sim._trig import cos_sin
from fuzzynav.sim.backend import BACKENDS
from fuzzynav.sim.kernels import Kernels, select_kernels
from fuzzynav.sim.kinematics import (
    EncoderState,
    arc_step,
    dead_reckon,
    encoder_step,
    limit_wheel_speeds,
)
from fuzzynav.sim.lidar import beam_angles
from fuzzynav.sim.metrics import (
    END_ARRIVED,
    END_COLLISION,
    END_RUNNING,
    END_TIMEOUT,
    EpisodeMetrics,
    MetricsState,
    accumulate,
    finalize,
    route_length,
)
from fuzzynav.sim.noise import ScenarioNoise
from fuzzynav.sim.obstacles import ObstacleState
from fuzzynav.sim.perception import PerceptionParams, TrackState
from fuzzynav.sim.randomize import RandomizeParams, Variation, draw_variation
from fuzzynav.sim.social import SocialForceParams
from fuzzynav.sim.world import Obstacles, World

__all__ = [
    "MODE_ARRIVED",
    "MODE_OAFLC",
    "MODE_STOP",
    "MODE_TFLC",
    "Action",
    "Observation",
    "Policy",
    "RolloutConfig",
    "RolloutResult",
    "SimState",
    "Trajectory",
    "init_state",
    "rollout",
    "step",
]


@dataclass(frozen=True)
class Observation:
    """What the controller may know at one control step."""

    t_s: float  # time of the scan [s]
    dt_s: float  # control period T_s [s]
    est_pose: np.ndarray  # (B, 3) dead-reckoned pose x [m], y [m], theta [rad]
    est_wheel_speeds_mps: np.ndarray  # (B, 2) left, right from the last period's pulses [m/s]
    target_xy: np.ndarray  # (B, 2) the current waypoint [m]
    target_is_goal: np.ndarray  # (B,) bool, the current waypoint is the last one
    waypoint_index: np.ndarray  # (B,) int
    arrived: np.ndarray  # (B,) bool, the goal is reached (the episode ends now)
    running: np.ndarray  # (B,) bool, False for episodes that have already ended
    obstacles: ObstacleEstimates  # K perceived tracks (walls included as chains of circles)
    # (B, R) the scan, REP 117 conventions [m], and (R,) its beam angles in the body frame
    # [rad]; with beam counts drawn per scenario (randomize.n_beams) both are (B, R_max), NaN
    # past each episode's own beams
    ranges_m: np.ndarray
    angles_rad: np.ndarray
    prev_mode: np.ndarray  # (B,) int8, the mode of the previous step (MODE_TFLC at the start)
    # (B,) bool, progress stalled and target_xy is a detour point (fuzzynav.controllers.recovery)
    recovering: np.ndarray
    true_pose: np.ndarray | None = None  # (B, 3), only with the oracle switch on


@dataclass(frozen=True)
class Action:
    """The controller's command for one control period."""

    wheel_speeds_mps: np.ndarray  # (B, 2) left, right [m/s], before the robot's limits
    mode: np.ndarray  # (B,) int8, MODE_TFLC / MODE_OAFLC / MODE_ARRIVED / MODE_STOP


Policy = Callable[[Observation], Action]


@dataclass(frozen=True)
class RolloutConfig:
    """Everything about a rollout that is not the world or the controller."""

    robot: RobotParams = field(default_factory=RobotParams)
    lidar: LidarParams = field(default_factory=LidarParams)
    perception: PerceptionParams = field(default_factory=PerceptionParams)
    social: SocialForceParams = field(default_factory=SocialForceParams)  # reactive pedestrians
    max_time_s: float = 60.0  # episodes still running then end by timeout [s]
    reach_m: float = 0.3  # an intermediate waypoint is passed within this [m]
    goal_tolerance_m: float = 0.15  # the goal is reached within this [m]
    recovery: RecoveryParams = field(default_factory=RecoveryParams)  # detours when stalled
    end_on_collision: bool = True  # False: keep driving and count contacts
    sensor_noise: bool = True  # lidar range noise and dropouts from the rng
    wheel_slip_std: float = 0.0  # relative std of ground travel vs wheel rotation [-]
    randomize: RandomizeParams | None = None  # the robot drawn per scenario; None: nominal
    oracle: bool = False  # the policy sees the true pose and obstacles (ablations only)
    record: bool = False  # keep a Trajectory (for pictures; costs memory and time)
    backend: str | None = None  # "numpy", "numba" or None: automatic (fuzzynav.sim.backend)

    def __post_init__(self) -> None:
        for name in ("max_time_s", "reach_m", "goal_tolerance_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"rollout.{name} must be > 0")
        if self.wheel_slip_std < 0:
            raise ValueError("rollout.wheel_slip_std must be >= 0")
        if self.backend not in (None, *BACKENDS):
            raise ValueError(f"rollout.backend must be one of {BACKENDS} or None")
        latency = self.randomize.command_latency_s if self.randomize is not None else None
        if latency is not None and latency[1] > self.robot.control_period_s:
            raise ValueError(f"rollout.randomize.command_latency_s must be at most the control "
                             f"period ({self.robot.control_period_s} s), got {latency[1]}")

    @property
    def randomized(self) -> bool:
        """Some quantity is drawn per scenario (``randomize`` sets a range)."""
        return self.randomize is not None and self.randomize.active

    @property
    def n_steps(self) -> int:
        """Control periods until the time limit."""
        return int(math.ceil(self.max_time_s / self.robot.control_period_s - 1e-9))


@dataclass(frozen=True)
class SimState:
    """The full closed-loop state of a batch at the start of a control period."""

    k: int  # control periods done; t = k * T_s
    pose: np.ndarray  # (B, 3) true pose
    wheel_speeds_mps: np.ndarray  # (B, 2) true wheel speeds [m/s]
    encoders: EncoderState
    est_pose: np.ndarray  # (B, 3) dead-reckoned pose
    est_wheel_speeds_mps: np.ndarray  # (B, 2) from the last period's pulses [m/s]
    tracks: TrackState
    waypoint_index: np.ndarray  # (B,) int
    recovery: RecoveryState  # progress to the waypoint and the detour, if any
    mode: np.ndarray  # (B,) int8, mode of the last period
    obstacles: ObstacleState  # true obstacles at t
    appear_delay_s: np.ndarray  # (B, K) how long each obstacle's appearance was held back [s]
    end_reason: np.ndarray  # (B,) int8, END_*
    end_time_s: np.ndarray  # (B,) [s], nan while running
    metrics: MetricsState

    @property
    def running(self) -> np.ndarray:
        return self.end_reason == END_RUNNING


@dataclass(frozen=True)
class Trajectory:
    """Recorded history; T + 1 instants for states, T periods for modes."""

    t_s: np.ndarray  # (T + 1,) [s]
    pose: np.ndarray  # (B, T + 1, 3) true
    est_pose: np.ndarray  # (B, T + 1, 3)
    est_speed_mps: np.ndarray  # (B, T + 1) estimated forward speed V_p [m/s]
    mode: np.ndarray  # (B, T) int8, mode of each period (MODE_STOP once ended)
    running: np.ndarray  # (B, T + 1) bool
    obstacle_xy: np.ndarray  # (B, T + 1, K, 2) true obstacle centres [m]
    obstacle_active: np.ndarray  # (B, T + 1, K) bool
    perceived: list[ObstacleEstimates]  # T entries, what the controller saw each period


@dataclass(frozen=True)
class RolloutResult:
    metrics: EpisodeMetrics
    final: SimState
    trajectory: Trajectory | None


def init_state(config: RolloutConfig, world: World, kernels: Kernels | None = None) -> SimState:
    """The state at t = 0: at rest at the start pose, the estimate exact, no tracks.
    ``kernels``: the backend's (default: ``config.backend``'s, resolved here)."""
    kernels = kernels or select_kernels(config.backend)
    b = world.batch
    obstacles = kernels.obstacle_state(world.obstacles, 0.0)
    gap = kernels.clearance(world, obstacles, world.start_pose[:, :2], config.robot.radius_m)
    metrics = MetricsState.start(gap)
    end = np.where(config.end_on_collision & (gap <= 0), END_COLLISION, END_RUNNING)
    return SimState(
        k=0,
        pose=world.start_pose.astype(float).copy(),
        wheel_speeds_mps=np.zeros((b, 2)),
        encoders=EncoderState.zeros(b),
        est_pose=world.start_pose.astype(float).copy(),
        est_wheel_speeds_mps=np.zeros((b, 2)),
        tracks=TrackState.empty(b, config.perception.n_slots),
        waypoint_index=np.zeros(b, dtype=np.int64),
        recovery=RecoveryState.start(b),
        mode=np.full(b, MODE_TFLC, np.int8),
        obstacles=obstacles,
        appear_delay_s=np.zeros(world.obstacles.valid.shape),
        end_reason=end.astype(np.int8),
        end_time_s=np.where(end != END_RUNNING, 0.0, np.nan),
        metrics=metrics,
    )


def step(config: RolloutConfig, world: World, state: SimState, policy: Policy,
         rng: np.random.Generator | ScenarioNoise, kernels: Kernels | None = None,
         variation: Variation | None = None) -> tuple[SimState, Observation, Action]:
    """One control period (module docstring, steps 1-7). Pure apart from calling ``policy``.
    ``kernels``: the backend's (default: ``config.backend``'s, resolved here; :func:`rollout`
    resolves it once). ``variation``: the drawn robot of ``config.randomize``
    (:func:`fuzzynav.sim.randomize.draw_variation`, which :func:`rollout` calls once); None
    with a randomised config draws it here, from a ScenarioNoise only."""
    kernels = kernels or select_kernels(config.backend)
    if variation is None and config.randomized:
        if not isinstance(rng, ScenarioNoise):
            raise ValueError("step: a randomised config needs its variation, or a ScenarioNoise "
                             "to draw it from")
        variation = draw_variation(config.randomize, rng, world.batch)
    vary = variation or _NOMINAL
    robot, dt = config.robot, config.robot.control_period_s
    b = world.batch
    t = state.k * dt
    running = state.running
    obs_now = state.obstacles
    cast_pose = state.pose  # the lidar's: beams at the nominal angles + the mount offset
    if vary.mount_offset_rad is not None:
        cast_pose = state.pose.copy()
        cast_pose[:, 2] += vary.per_episode(vary.mount_offset_rad, b)
    seen_pose = state.pose if config.oracle else state.est_pose
    levels = _noise_levels(config, vary)
    noise = rng if config.sensor_noise else None
    if vary.n_beams is None:
        angles = beam_angles(config.lidar)
        ranges = kernels.sense(config.lidar, cast_pose, angles, world.walls, world.wall_valid,
                               obs_now.centre_xy, obs_now.radius_m, obs_now.active, noise,
                               levels, running)  # 1. (B, R); ended episodes: no returns
        tracks, perceived = kernels.perceive(config.perception, state.tracks, ranges, angles,
                                             seen_pose, t)  # 2.
    else:  # 1.-2. for the episodes of each drawn beam count in turn
        ranges, angles, tracks, perceived = _sense_and_perceive_by_beams(
            config, world, state, cast_pose, seen_pose, t, noise, levels, vary, kernels)
    if config.oracle:
        perceived = _oracle_obstacles(obs_now, tracks)
    index, arrived = advance_waypoints(state.waypoint_index, seen_pose[:, :2], world.waypoints,
                                       world.n_waypoints, config.reach_m,
                                       config.goal_tolerance_m)  # 3.
    index = np.where(running, index, state.waypoint_index)
    arrived = arrived & running
    driving = running & ~arrived
    rows = np.arange(world.batch)
    recovery, target, recovering = recover(
        config.recovery, state.recovery, t, seen_pose, index, world.waypoints[rows, index],
        ranges, angles, perceived, robot.radius_m, config.reach_m, driving)  # 3. detours
    obs = Observation(
        t_s=t, dt_s=dt, est_pose=seen_pose, est_wheel_speeds_mps=state.est_wheel_speeds_mps,
        target_xy=target, target_is_goal=index == world.n_waypoints - 1,
        waypoint_index=index, arrived=arrived, running=running, obstacles=perceived,
        ranges_m=ranges, angles_rad=angles, prev_mode=state.mode, recovering=recovering,
        true_pose=state.pose if config.oracle else None,
    )
    action = policy(obs)  # 4.
    command = np.where(driving[:, None], action.wheel_speeds_mps, 0.0)
    accel = (None if vary.wheel_accel_factor is None
             else vary.per_episode(vary.wheel_accel_factor, b))
    wheels = limit_wheel_speeds(robot, command, state.wheel_speeds_mps, accel)  # 5.
    wheels = np.where(driving[:, None], wheels, 0.0)  # ended episodes stand still
    # (B, 2) rim travel of each wheel [m] of each part of the period: with a command latency
    # the previous speeds hold for it (ended episodes stand still), then the new ones
    if vary.command_latency_s is None:
        parts = [wheels * dt]
    else:
        latency = vary.per_episode(vary.command_latency_s, b)[:, None]  # (B, 1) [s]
        held = np.where(driving[:, None], state.wheel_speeds_mps, 0.0)
        parts = [held * latency, wheels * (dt - latency)]
    rotation = parts[0] if len(parts) == 1 else parts[0] + parts[1]  # (B, 2) [m]
    slip = None  # (B, 2) ground travel / rim travel of each wheel this period [-]
    if vary.wheel_slip_std is not None:
        std = vary.per_episode(vary.wheel_slip_std, b)[:, None]
        slip = 1.0 + std * rng.standard_normal(rotation.shape)
    elif config.wheel_slip_std > 0:
        slip = 1.0 + config.wheel_slip_std * rng.standard_normal(rotation.shape)
    pose = state.pose
    for part in parts:  # 6. exact arcs, not Eqs. (4)-(6)
        pose = arc_step(pose, part if slip is None else part * slip, robot.track_width_m)
    ground = rotation if slip is None else rotation * slip
    encoders, dticks = encoder_step(robot, state.encoders, rotation)
    if vary.encoder_jitter_ticks is not None:  # miscounts: the count drifts from the rotation
        std = vary.per_episode(vary.encoder_jitter_ticks, b)[:, None]  # (B, 1) [pulses]
        miss = np.rint(std * rng.standard_normal(rotation.shape)).astype(np.int64)  # (B, 2)
        dticks = dticks + miss
        encoders = replace(encoders, ticks=encoders.ticks + miss)
    est_pose = dead_reckon(robot, state.est_pose, dticks)  # Eqs. (7)-(9)
    est_wheels = dticks * robot.metres_per_tick / dt

    t_next = (state.k + 1) * dt
    # 7. An obstacle does not appear on top of the robot (nobody drops a pallet onto it), nor
    # closer than the robot's stopping distance (a pallet 2 cm in front of a robot at 0.5 m/s
    # is a collision that no controller can avoid): its appearance waits, a period at a time,
    # until the robot's disc is that far from it.
    # Reactive pedestrians see the robot where it was at t, driving at its wheels' speed then.
    delay = state.appear_delay_s
    heading = np.stack(cos_sin(state.pose[:, 2]), axis=-1)  # the same bits on every CPU
    robot_velocity = state.wheel_speeds_mps.mean(axis=1)[:, None] * heading  # (B, 2) [m/s]
    obs_next = kernels.advance_obstacles(_delayed(world.obstacles, delay), world.walls,
                                         world.wall_valid, state.obstacles, t_next, dt,
                                         state.pose[:, :2], robot_velocity, config.social)
    appearing = obs_next.active & ~state.obstacles.active  # (B, K)
    if appearing.any():
        reach = np.hypot(*(obs_next.centre_xy - pose[:, None, :2]).transpose(2, 0, 1))
        speed = np.abs(wheels.mean(axis=1))  # (B,) [m/s]
        decel = robot.max_wheel_accel_mps2 * (1.0 if accel is None else np.asarray(accel))
        stopping = speed * dt + speed * speed / (2.0 * decel)  # (B,) [m]
        blocked = appearing & (reach <= obs_next.radius_m + robot.radius_m + stopping[:, None])
        if blocked.any():
            delay = delay + np.where(blocked, dt, 0.0)
            obs_next = replace(obs_next, active=obs_next.active & ~blocked)
    gap = kernels.clearance(world, obs_next, pose[:, :2], robot.radius_m, live=driving)
    moved = np.hypot(pose[:, 0] - state.pose[:, 0], pose[:, 1] - state.pose[:, 1])
    v = 0.5 * (ground[:, 0] + ground[:, 1]) / dt  # true forward speed [m/s]
    omega = (ground[:, 1] - ground[:, 0]) / (robot.track_width_m * dt)  # [rad/s]
    mode = np.where(driving, action.mode,
                    np.where(arrived | (state.end_reason == END_ARRIVED), MODE_ARRIVED,
                             MODE_STOP)).astype(np.int8)
    metrics = accumulate(state.metrics, driving, moved, v, omega, gap, mode, t_next, dt,
                         oaflc_mode=MODE_OAFLC)
    end = np.where(arrived, END_ARRIVED, state.end_reason)
    end_time = np.where(arrived, t, state.end_time_s)
    hit = driving & (gap <= 0) & config.end_on_collision
    out_of_time = driving & ~hit & (t_next >= config.max_time_s - 1e-9)
    end = np.where(hit, END_COLLISION, np.where(out_of_time, END_TIMEOUT, end))
    end_time = np.where(hit | out_of_time, t_next, end_time)
    new = SimState(
        k=state.k + 1, pose=pose, wheel_speeds_mps=wheels, encoders=encoders, est_pose=est_pose,
        est_wheel_speeds_mps=est_wheels, tracks=tracks, waypoint_index=index,
        recovery=recovery, mode=mode,
        obstacles=obs_next, appear_delay_s=delay, end_reason=end.astype(np.int8),
        end_time_s=end_time,
        metrics=metrics,
    )
    return new, obs, action


_NOMINAL = Variation()  # nothing drawn


def _sense_and_perceive_by_beams(
    config: RolloutConfig, world: World, state: SimState, cast_pose: np.ndarray,
    seen_pose: np.ndarray, t: float, noise: np.random.Generator | ScenarioNoise | None,
    levels: tuple[np.ndarray, np.ndarray] | None, vary: Variation, kernels: Kernels,
) -> tuple[np.ndarray, np.ndarray, TrackState, ObstacleEstimates]:
    """Steps 1-2 where each noise row draws its beam count: the episodes of one count are
    scanned and perceived together (a lidar of that count), in increasing order of the count,
    and put back in their places. A ScenarioNoise's scenarios draw from their own generators
    as they would alone. The scan comes back as (B, R_max) ranges and (B, R_max) angles, NaN
    past each episode's own beams."""
    b, obs = world.batch, state.obstacles
    rows = vary.rows
    counts = vary.n_beams  # (rows,)
    width = int(counts.max())
    ranges = np.full((b, width), np.nan)
    angles = np.full((b, width), np.nan)
    tracks = {f.name: getattr(state.tracks, f.name).copy() for f in fields(TrackState)}
    perceived: dict[str, np.ndarray] = {}
    for n_beams in np.unique(counts):
        mine = np.flatnonzero(counts == n_beams)  # (g,) its noise rows
        episodes = (np.arange(b // rows)[:, None] * rows + mine).ravel()  # repeat index outer
        lidar = replace(config.lidar, n_beams=int(n_beams))
        beams = beam_angles(lidar)
        sub_noise = noise.subset(mine) if isinstance(noise, ScenarioNoise) else noise
        sub_levels = None if levels is None else (levels[0][mine], levels[1][mine])
        scan = kernels.sense(lidar, cast_pose[episodes], beams, world.walls[episodes],
                             world.wall_valid[episodes], obs.centre_xy[episodes],
                             obs.radius_m[episodes], obs.active[episodes], sub_noise,
                             sub_levels, state.running[episodes])  # (g B / rows, n_beams)
        part = TrackState(**{k: v[episodes] for k, v in tracks.items()})
        new, seen = kernels.perceive(config.perception, part, scan, beams, seen_pose[episodes],
                                     t)
        ranges[episodes, :n_beams] = scan
        angles[episodes, :n_beams] = beams
        for f in fields(TrackState):
            tracks[f.name][episodes] = getattr(new, f.name)
        for f in fields(ObstacleEstimates):
            value = getattr(seen, f.name)
            if f.name not in perceived:
                perceived[f.name] = np.zeros((b, *value.shape[1:]), value.dtype)
            perceived[f.name][episodes] = value
    return ranges, angles, TrackState(**tracks), ObstacleEstimates(**perceived)


def _noise_levels(config: RolloutConfig, vary: Variation
                  ) -> tuple[np.ndarray, np.ndarray] | None:
    """Each noise row's lidar range noise std [m] and dropout probability, each (rows,), where
    either is drawn; None: the lidar's own levels."""
    std, dropout = vary.range_noise_std_m, vary.dropout_prob
    if std is None and dropout is None:
        return None
    rows = vary.rows
    return (np.full(rows, config.lidar.range_noise_std_m) if std is None else std,
            np.full(rows, config.lidar.dropout_prob) if dropout is None else dropout)


def _delayed(obstacles: Obstacles, delay_s: np.ndarray) -> Obstacles:
    """The obstacles with their appearance put off by ``delay_s`` (B, K) [s]."""
    if not delay_s.any():
        return obstacles
    return replace(obstacles, t_appear_s=obstacles.t_appear_s + delay_s)


def _oracle_obstacles(true: ObstacleState, tracks: TrackState) -> ObstacleEstimates:
    """True obstacles followed by the perceived wall pieces."""
    walls = tracks.valid & tracks.structure
    return ObstacleEstimates(
        centre_xy=np.concatenate([true.centre_xy, np.where(walls[..., None],
                                                           tracks.centre_xy, 0.0)], axis=1),
        radius_m=np.concatenate([true.radius_m, np.where(walls, tracks.radius_m, 0.0)], axis=1),
        velocity_xy=np.concatenate([true.velocity_xy, np.zeros_like(tracks.velocity_xy)], axis=1),
        valid=np.concatenate([true.active, walls], axis=1),
    )


def rollout(world: World, policy: Policy, config: RolloutConfig | None = None,
            rng: np.random.Generator | ScenarioNoise | int | None = 0) -> RolloutResult:
    """Run every episode of ``world`` to its end (or the time limit).

    Args:
        world: B episodes.
        policy: called once per control period with the whole batch (ended episodes included,
            their commands are ignored).
        config: rollout constants; defaults to ``RolloutConfig()``.
        rng: a Generator or a seed for lidar noise and wheel slip, or a ScenarioNoise (one
            stream per scenario, shared by the candidates that drive it).
    """
    config = config or RolloutConfig()
    if not hasattr(rng, "standard_normal"):  # a Generator, or ScenarioNoise, passes through
        rng = np.random.default_rng(rng)
    kernels = select_kernels(config.backend)  # once per rollout, not per kernel call
    variation = draw_variation(config.randomize, rng, world.batch) if config.randomized else None
    state = init_state(config, world, kernels)
    rec: dict[str, list] = {key: [] for key in ("pose", "est", "speed", "mode", "running",
                                                "obs", "active", "perceived")}

    def keep(s: SimState) -> None:
        rec["pose"].append(s.pose)
        rec["est"].append(s.est_pose)
        rec["speed"].append(s.est_wheel_speeds_mps.mean(axis=1))
        rec["running"].append(s.running)
        rec["obs"].append(s.obstacles.centre_xy)
        rec["active"].append(s.obstacles.active)

    if config.record:
        keep(state)
    for _ in range(config.n_steps):
        if not state.running.any():
            break
        state, obs, _action = step(config, world, state, policy, rng, kernels, variation)
        if config.record:
            keep(state)
            rec["mode"].append(state.mode)
            rec["perceived"].append(obs.obstacles)
    t_end = state.k * config.robot.control_period_s
    end_time = np.where(np.isnan(state.end_time_s), t_end, state.end_time_s)
    goal_error = np.hypot(*(state.pose[:, :2] - world.goal_xy).T)
    metrics = finalize(state.metrics, state.end_reason, end_time, goal_error,
                       route_length(world), np.minimum(state.waypoint_index,
                                                       world.n_waypoints - 1))
    trajectory = None
    if config.record:
        n = len(rec["pose"])
        trajectory = Trajectory(
            t_s=np.arange(n) * config.robot.control_period_s,
            pose=np.stack(rec["pose"], axis=1),
            est_pose=np.stack(rec["est"], axis=1),
            est_speed_mps=np.stack(rec["speed"], axis=1),
            mode=(np.stack(rec["mode"], axis=1) if rec["mode"]
                  else np.zeros((world.batch, 0), np.int8)),
            running=np.stack(rec["running"], axis=1),
            obstacle_xy=np.stack(rec["obs"], axis=1),
            obstacle_active=np.stack(rec["active"], axis=1),
            perceived=rec["perceived"],
        )
    return RolloutResult(metrics=metrics, final=state, trajectory=trajectory)
