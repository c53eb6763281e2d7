"""Drive logs and simulated episodes as MCAP files with ROS 2 messages (``fuzzynav.logs.messages``),
which Foxglove, ``ros2 bag`` (with its MCAP storage) and the ``mcap`` tools open.

:class:`McapLog` writes one control step at a time (:meth:`McapLog.step`) and the route and
static transforms once. :class:`DriveRecorder` is the drive loop's hook
(``fuzzynav.hardware.drive.drive(..., log=recorder, recorder=recorder.record)``), and
:func:`write_simulated_episode` drives one simulated episode through the same step function as
the batch simulator and logs every step, with the true pose and obstacles beside what the
robot perceived.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fuzzynav.logs import messages as msg

__all__ = ["LOG_PROFILE", "DriveRecorder", "McapLog", "StepRecord", "ZoneGeometry",
           "write_simulated_episode"]

LOG_PROFILE = "fuzzynav-log/1"  # the "fuzzynav" metadata record's format field


@dataclass(frozen=True)
class ZoneGeometry:
    """What the safe zone's outline needs (the controller file's navigation block)."""

    obstacle_radius_m: float  # R_o [m]
    robot_radius_m: float  # R_p [m]
    gamma_m: float  # [m]
    horizon_s: float  # dt [s]
    obstacle_speed_max_mps: float  # V_omax [m/s]

    def outline(self, pose: Sequence[float], speed_mps: float) -> np.ndarray:
        r1 = self.obstacle_radius_m + self.robot_radius_m + self.gamma_m  # Eq. (10)
        x = max(float(speed_mps), 0.0) * self.horizon_s  # Eq. (11)
        r2 = self.obstacle_speed_max_mps * self.horizon_s  # Eq. (12)
        return msg.hull_outline(pose[:2], float(pose[2]), r1, x, r2)

    @staticmethod
    def of_controller_file(file: Any) -> ZoneGeometry:
        n = file.navigation
        return ZoneGeometry(n.obstacle_radius_m, file.robot.radius_m, n.gamma_m, n.horizon_s,
                            n.obstacle_speed_max_mps)


@dataclass(frozen=True)
class StepRecord:
    """One control step as the log keeps it."""

    t_s: float  # scan time [s]
    angles_rad: np.ndarray  # (R,) beam angles, body frame [rad]
    ranges_m: np.ndarray  # (R,) [m], +inf where no return
    ticks: tuple[int, int]  # cumulative encoder pulses (left, right) the step read
    pose: tuple[float, float, float]  # the pose the step used (dead-reckoned) [m, m, rad]
    speed_mps: float  # the forward speed estimate V_p [m/s]
    v_left_mps: float  # the commanded wheel speeds [m/s]
    v_right_mps: float
    mode: str  # TFLC, OAFLC, EVADE, ARRIVED or STOP
    tracks: Sequence[tuple[float, float, float]] = ()  # perceived (x, y, radius) [m]
    true_pose: tuple[float, float, float] | None = None  # the simulator's or emulator's
    true_obstacles: Sequence[tuple[float, float, float]] = ()  # (x, y, radius) [m]


class McapLog:
    """An MCAP file of ROS 2 messages, written step by step; :meth:`close` finishes it."""

    def __init__(self, path: str | Path, *, robot: Any, lidar: Any, waypoints: Sequence,
                 start_pose: Sequence[float], zones: ZoneGeometry | None = None,
                 meta: dict[str, Any] | None = None) -> None:
        from mcap.writer import Writer
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("wb")
        # the mcap writer with rosbags' CDR serialiser (numpy arrays in one piece; mcap-ros2-
        # support's own encoder packs them number by number, 20 ms a step for a 400-beam scan)
        self._writer = Writer(self._file)
        self._writer.start(profile="ros2", library="fuzzynav")
        self._store = get_typestore(Stores.ROS2_HUMBLE)
        schemas = {t: self._writer.register_schema(t, "ros2msg", msg.msgdef(t).encode())
                   for t in sorted(set(msg.TOPICS.values()))}
        self._channels = {topic: self._writer.register_channel(topic, "cdr", schemas[t])
                          for topic, t in msg.TOPICS.items()}
        self.robot, self.lidar, self.zones = robot, lidar, zones
        self.waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        self.start_pose = tuple(float(v) for v in start_pose)
        self._meta = {"format": LOG_PROFILE, "waypoints": self.waypoints.tolist(),
                      "start_pose": list(self.start_pose),
                      "robot": asdict(robot) if is_dataclass(robot) else None,
                      **(meta or {})}
        self._started = False
        self._sequence = 0

    def _write(self, topic: str, t_s: float, message: dict[str, Any]) -> None:
        ns = msg.stamp_ns(t_s)
        typename = msg.TOPICS[topic]
        data = self._store.serialize_cdr(msg.build(message, typename, self._store), typename)
        self._writer.add_message(self._channels[topic], log_time=ns, data=bytes(data),
                                 publish_time=ns, sequence=self._sequence)

    def _start(self, t_s: float) -> None:
        self._started = True
        self._writer.add_metadata("fuzzynav", {k: json.dumps(v) for k, v in self._meta.items()})
        self._write("/fuzzynav/route", t_s, msg.path(t_s, self.waypoints))
        self._write("/tf_static", t_s, msg.transforms(t_s, [("base_link", "laser",
                                                              (0.0, 0.0, 0.0))]))

    def step(self, s: StepRecord) -> None:
        """Every topic of one step, stamped with the scan's time."""
        if not self._started:
            self._start(s.t_s)
        t, robot = s.t_s, self.robot
        v = 0.5 * (s.v_left_mps + s.v_right_mps)
        omega = (s.v_right_mps - s.v_left_mps) / robot.track_width_m
        self._write("/scan", t, msg.laser_scan(t, s.angles_rad, s.ranges_m,
                                               self.lidar.range_min_m, self.lidar.range_max_m,
                                               robot.control_period_s))
        self._write("/fuzzynav/scan_exact", t, msg.scan_exact(t, s.angles_rad, s.ranges_m))
        self._write("/joint_states", t, msg.joint_state(t, s.ticks, robot.ticks_per_rev,
                                                        (s.v_left_mps, s.v_right_mps),
                                                        robot.wheel_diameter_m))
        self._write("/odom", t, msg.odometry(t, s.pose, s.speed_mps, omega))
        frames = [("odom", "base_link", s.pose)]
        if s.true_pose is not None:
            self._write("/ground_truth/odom", t, msg.odometry(t, s.true_pose, v, omega))
            frames.append(("odom", "base_link_true", s.true_pose))
        self._write("/tf", t, msg.transforms(t, frames))
        self._write("/cmd_vel", t, msg.twist(v, omega))
        self._write("/wheel_cmd", t, msg.wheel_command(s.v_left_mps, s.v_right_mps))
        self._write("/fuzzynav/mode", t, msg.string(s.mode))
        self._write("/fuzzynav/obstacles", t, msg.obstacle_markers(t, s.tracks,
                                                                   s.true_obstacles))
        if self.zones is not None:
            self._write("/fuzzynav/zones", t,
                        msg.zone_markers(t, self.zones.outline(s.pose, s.speed_mps)))
        self._sequence += 1

    def note(self, name: str, fields: dict[str, Any]) -> None:
        """A metadata record (the drive's stop reason, an episode's outcome)."""
        self._writer.add_metadata(name, {k: json.dumps(v) for k, v in fields.items()})

    def close(self) -> None:
        if self._file.closed:
            return
        self._writer.finish()
        self._file.close()

    def __enter__(self) -> McapLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class DriveRecorder:
    """The drive loop's MCAP log: ``drive(..., log=rec, recorder=rec.record)``.

    :meth:`write` takes the loop's start and stop records (``fuzzynav.hardware.drive.DriveLog``'s
    interface) and keeps them as metadata; :meth:`record` logs each step's full scan, ticks
    and command. ``truth``, if given, returns the true pose (an emulator's) at each step.
    """

    def __init__(self, path: str | Path, controller: Any, waypoints: Sequence,
                 start_pose: Sequence[float], *, truth: Any = None,
                 meta: dict[str, Any] | None = None) -> None:
        file = getattr(controller, "file", None)
        zones = ZoneGeometry.of_controller_file(file) if file is not None else None
        self._log = McapLog(path, robot=controller.robot, lidar=controller.lidar,
                            waypoints=waypoints, start_pose=start_pose, zones=zones, meta=meta)
        self._controller = controller
        self._truth = truth
        self.path = self._log.path

    def write(self, record: dict[str, Any]) -> None:
        event = record.get("event")
        if event in ("start", "stop"):
            self._log.note(f"drive_{event}", {k: v for k, v in record.items()
                                              if _is_json(v)})

    def record(self, scan: Any, ticks: Sequence[int], cmd: Any, applied: Sequence[float]
               ) -> None:
        pose = tuple(float(v) for v in cmd.pose)
        tracks = getattr(self._controller, "obstacles", None)
        self._log.step(StepRecord(
            t_s=float(scan.t), angles_rad=np.asarray(scan.angles, float),
            ranges_m=np.asarray(scan.ranges, float), ticks=(int(ticks[0]), int(ticks[1])),
            pose=pose, speed_mps=float(getattr(self._controller, "speed_mps", cmd.v)),
            v_left_mps=float(cmd.v_left), v_right_mps=float(cmd.v_right), mode=str(cmd.mode),
            tracks=_tracks(tracks, 0) if tracks is not None else (),
            true_pose=None if self._truth is None else tuple(float(v) for v in self._truth())))

    def close(self) -> None:
        self._log.close()


def _is_json(value: Any) -> bool:
    try:
        json.dumps(value)
    except (TypeError, ValueError):
        return False
    return True


def _tracks(estimates: Any, b: int) -> list[tuple[float, float, float]]:
    """Valid slots of episode ``b`` of an ObstacleEstimates as (x, y, radius)."""
    valid = np.asarray(estimates.valid[b], bool)
    xy, r = np.asarray(estimates.centre_xy[b]), np.asarray(estimates.radius_m[b])
    return [(float(xy[k, 0]), float(xy[k, 1]), float(r[k])) for k in np.flatnonzero(valid)]


def write_simulated_episode(path: str | Path, world: Any, policy: Any, config: Any,
                            rng: np.random.Generator, *, zones: ZoneGeometry | None = None,
                            meta: dict[str, Any] | None = None) -> Any:
    """Run episode 0 of ``world`` with ``fuzzynav.sim.rollout.step`` (as ``rollout`` does, the
    same draws from ``rng``) and log every step it drives; the final SimState is returned."""
    from fuzzynav.controllers import MODE_NAMES
    from fuzzynav.sim.rollout import init_state, step

    route = world.waypoints[0, : int(world.n_waypoints[0])]
    state = init_state(config, world)
    with McapLog(path, robot=config.robot, lidar=config.lidar, waypoints=route,
                 start_pose=world.start_pose[0], zones=zones, meta=meta) as log:
        for _ in range(config.n_steps):
            if not state.running.any():
                break
            ticks = state.encoders.ticks[0].copy()  # the counts at the time of this scan
            true_pose, active = state.pose[0].copy(), state.obstacles.active[0]
            true = [(float(x), float(y), float(r)) for (x, y), r, a in
                    zip(state.obstacles.centre_xy[0], state.obstacles.radius_m[0], active,
                        strict=True) if a]
            new, obs, _action = step(config, world, state, policy, rng)
            wheels = new.wheel_speeds_mps[0]
            log.step(StepRecord(
                t_s=float(obs.t_s), angles_rad=obs.angles_rad, ranges_m=obs.ranges_m[0],
                ticks=(int(ticks[0]), int(ticks[1])),
                pose=tuple(float(v) for v in obs.est_pose[0]),
                speed_mps=float(obs.est_wheel_speeds_mps[0].mean()),
                v_left_mps=float(wheels[0]), v_right_mps=float(wheels[1]),
                mode=MODE_NAMES[int(new.mode[0])], tracks=_tracks(obs.obstacles, 0),
                true_pose=tuple(float(v) for v in true_pose), true_obstacles=true))
            state = new
        log.note("episode", {"end_reason": int(state.end_reason[0]), "steps": int(state.k),
                             "duration_s": state.k * config.robot.control_period_s})
    return state

