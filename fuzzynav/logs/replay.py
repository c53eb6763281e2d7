"""Run a controller over a recorded log and say where its commands differ from the recorded ones.

A log is an MCAP file (the project's own, or any ROS 2 recording) or a ROS 1 / ROS 2 bag, read
with the ``mcap`` reader or ``rosbags``. Each scan is one step: its ranges and angles (the exact
float64 ones of ``/fuzzynav/scan_exact`` where the log has them, else the ``LaserScan``'s), the
robot's position from the wheel encoders (``JointState`` positions, turned back into pulses) or
from an ``Odometry`` topic (taken as an outside localiser), and the command recorded at that
step (``/wheel_cmd``, else the ``Twist`` on ``/cmd_vel`` turned into wheel speeds). The
controller (``fuzzynav.runtime.Controller``) is reset at the start pose and the route and
stepped scan by scan.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fuzzynav.logs.messages import WHEEL_JOINTS, stamp_ns, yaw_of

__all__ = ["LoggedStep", "ReplayReport", "Topics", "read_log", "replay"]


@dataclass(frozen=True)
class Topics:
    """Where a log keeps what the replay needs (the defaults are this project's)."""

    scan: str = "/scan"
    scan_exact: str = "/fuzzynav/scan_exact"
    joints: str = "/joint_states"
    odom: str = "/odom"
    wheel_cmd: str = "/wheel_cmd"
    cmd_vel: str = "/cmd_vel"
    mode: str = "/fuzzynav/mode"
    route: str = "/fuzzynav/route"
    left_joint: str = WHEEL_JOINTS[0]
    right_joint: str = WHEEL_JOINTS[1]


@dataclass(frozen=True)
class LoggedStep:
    """One scan of a log and what was recorded with it."""

    t_s: float  # [s]
    angles_rad: np.ndarray  # (R,)
    ranges_m: np.ndarray  # (R,)
    wheel_rad: tuple[float, float] | None  # wheel positions [rad] (encoders), if logged
    pose: tuple[float, float, float] | None  # odometry pose [m, m, rad], if logged
    command: tuple[float, float] | None  # recorded (v_left, v_right) [m/s], if logged
    mode: str | None  # recorded mode, if logged


@dataclass
class RecordedLog:
    steps: list[LoggedStep]
    route: np.ndarray | None  # (W, 2) [m], if the log has it
    topics: dict[str, str] = field(default_factory=dict)  # topic -> type, as found


def _messages(path: Path) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time [ns], decoded message) in time order, from an MCAP file or a bag."""
    if path.is_file() and path.suffix == ".mcap":
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        with path.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, decoded in reader.iter_decoded_messages(
                    log_time_order=True):
                yield channel.topic, message.log_time, decoded
        return
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        for conn, t_ns, raw in reader.messages():
            yield conn.topic, t_ns, reader.deserialize(raw, conn.msgtype)


def _topic_types(path: Path) -> dict[str, str]:
    if path.is_file() and path.suffix == ".mcap":
        from mcap.reader import make_reader

        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
        if summary is None:
            return {}
        return {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        return {c.topic: c.msgtype for c in reader.connections}


def _stamp(message: Any, fallback_ns: int) -> int:
    h = getattr(message, "header", None)
    if h is None:
        return fallback_ns
    return int(h.stamp.sec) * 1_000_000_000 + int(h.stamp.nanosec)


def read_log(path: str | Path, topics: Topics | None = None,
             track_width_m: float | None = None) -> RecordedLog:
    """Every scan of the log as a :class:`LoggedStep`, with the route if the log has one.

    Messages are matched to a scan by time stamp: the encoder, odometry and command messages
    stamped at the scan's time, else the latest one before it (commands: the first after it).
    ``track_width_m`` turns a ``Twist`` into wheel speeds when there is no wheel command.
    """
    path, topics = Path(path), topics or Topics()
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such log")
    found = _topic_types(path)
    scans, exact, joints, odom, wheel_cmd, cmd_vel, modes = {}, {}, [], [], [], [], []
    route = None
    for topic, t_ns, m in _messages(path):
        if topic == topics.scan:
            scans[_stamp(m, t_ns)] = m
        elif topic == topics.scan_exact:
            data = np.asarray(m.data, dtype=float)
            n = (len(data) - 1) // 2
            exact[stamp_ns(data[0])] = (float(data[0]), data[1:1 + n], data[1 + n:])
        elif topic == topics.joints:
            names = list(m.name)
            try:
                i, j = names.index(topics.left_joint), names.index(topics.right_joint)
            except ValueError:
                continue
            joints.append((_stamp(m, t_ns), (float(m.position[i]), float(m.position[j]))))
        elif topic == topics.odom:
            p = m.pose.pose
            odom.append((_stamp(m, t_ns), (float(p.position.x), float(p.position.y),
                                           yaw_of(p.orientation))))
        elif topic == topics.wheel_cmd:
            wheel_cmd.append((t_ns, (float(m.data[0]), float(m.data[1]))))
        elif topic == topics.cmd_vel:
            cmd_vel.append((t_ns, (float(m.linear.x), float(m.angular.z))))
        elif topic == topics.mode:
            modes.append((t_ns, str(m.data)))
        elif topic == topics.route and route is None:
            route = np.array([[p.pose.position.x, p.pose.position.y] for p in m.poses], float)
    if not scans and not exact:
        raise ValueError(f"{path}: no scans on {topics.scan!r} or {topics.scan_exact!r} "
                         f"(topics: {', '.join(sorted(found)) or 'none'})")
    if not wheel_cmd and cmd_vel and track_width_m is not None:
        half = 0.5 * track_width_m
        wheel_cmd = [(t, (v - w * half, v + w * half)) for t, (v, w) in cmd_vel]
    steps = []
    for ns in sorted(set(scans) | set(exact)):
        if ns in exact:
            t, angles, ranges = exact[ns]
        else:
            s = scans[ns]
            ranges = np.asarray(s.ranges, dtype=float)
            angles = float(s.angle_min) + float(s.angle_increment) * np.arange(len(ranges))
            t = ns * 1e-9
        steps.append(LoggedStep(t_s=t, angles_rad=angles, ranges_m=ranges,
                                wheel_rad=_at(joints, ns), pose=_at(odom, ns),
                                command=_at(wheel_cmd, ns, after=True),
                                mode=_at(modes, ns, after=True)))
    return RecordedLog(steps=steps, route=route, topics=found)


def _at(series: list[tuple[int, Any]], ns: int, after: bool = False) -> Any:
    """The value stamped ``ns``, else the latest before it (``after``: the first after it)."""
    if not series:
        return None
    stamps = np.fromiter((s for s, _ in series), dtype=np.int64, count=len(series))
    i = int(np.searchsorted(stamps, ns, side="left"))
    if i < len(series) and stamps[i] == ns:
        return series[i][1]
    if after:
        return series[i][1] if i < len(series) else None
    return series[i - 1][1] if i > 0 else None


@dataclass(frozen=True)
class ReplayReport:
    """How the replayed commands compare with the recorded ones."""

    steps: int  # scans replayed
    compared: int  # of them with a recorded command
    tolerance_mps: float  # a step differs when either wheel differs by more [m/s]
    max_abs_diff_mps: float  # over the compared steps [m/s]
    differing: list[dict[str, Any]]  # runs of consecutive differing steps
    mode_mismatches: int  # steps whose recorded mode (if any) is not the replayed one
    arrived_at_s: float | None  # when the replayed controller reported arrival [s]
    rows: list[dict[str, Any]]  # per step: t, recorded, replayed, diff, modes

    @property
    def agrees(self) -> bool:
        return self.compared > 0 and not self.differing and self.mode_mismatches == 0

    def summary(self) -> str:
        lines = [f"{self.steps} scans replayed, {self.compared} with a recorded command; "
                 f"largest wheel-speed difference {self.max_abs_diff_mps:.3g} m/s "
                 f"(tolerance {self.tolerance_mps:g} m/s)"]
        if self.mode_mismatches:
            lines.append(f"{self.mode_mismatches} steps in another mode than recorded")
        if not self.differing:
            lines.append("the commands agree with the recorded ones at every step"
                         if self.compared else "nothing to compare: no recorded commands")
        for run in self.differing:
            lines.append(f"differs from t = {run['t_start_s']:.2f} s to {run['t_end_s']:.2f} s "
                         f"({run['steps']} steps, up to {run['max_abs_diff_mps']:.3g} m/s)")
        if self.arrived_at_s is not None:
            lines.append(f"the replayed controller arrives at t = {self.arrived_at_s:.2f} s")
        return "\n".join(lines)

    def to_json(self) -> str:
        doc = {k: getattr(self, k) for k in ("steps", "compared", "tolerance_mps",
                                             "max_abs_diff_mps", "differing",
                                             "mode_mismatches", "arrived_at_s", "rows")}
        return json.dumps(doc, indent=1, allow_nan=False, default=float)


def replay(log: RecordedLog, controller: Any, *, start_pose: tuple[float, float, float] | None
           = None, route: np.ndarray | None = None, use: str = "auto",
           tolerance_mps: float = 1e-9) -> ReplayReport:
    """Step ``controller`` (a ``fuzzynav.runtime.Controller``) through the log.

    ``use``: ``"encoders"`` (dead-reckon the wheel positions), ``"odometry"`` (take the logged
    pose), or ``"auto"`` (encoders where logged). The start pose is the first odometry pose
    unless given; the route is the log's unless given.
    """
    steps = log.steps
    route = log.route if route is None else np.asarray(route, float)
    if route is None or len(route) == 0:
        raise ValueError("the log has no route (/fuzzynav/route): give the goal and waypoints")
    if use == "auto":
        use = "encoders" if steps[0].wheel_rad is not None else "odometry"
    if use not in ("encoders", "odometry"):
        raise ValueError(f"use must be encoders, odometry or auto, got {use!r}")
    if start_pose is None:
        first = next((s.pose for s in steps if s.pose is not None), None)
        if first is None:
            raise ValueError("the log has no odometry to start from: give the start pose")
        start_pose = first
    ticks_per_rad = controller.robot.ticks_per_rev / (2.0 * math.pi)
    controller.reset(pose=start_pose, waypoints=route)
    rows, diffs, runs, mismatches, arrived_at = [], [], [], 0, None
    run: dict[str, Any] | None = None
    for s in steps:
        if use == "encoders":
            if s.wheel_rad is None:
                raise ValueError(f"no encoder reading at or before t = {s.t_s:.3f} s")
            ticks = (int(np.rint(s.wheel_rad[0] * ticks_per_rad)),
                     int(np.rint(s.wheel_rad[1] * ticks_per_rad)))
            cmd = controller.step(s.ranges_m, s.t_s, angles=s.angles_rad, ticks=ticks)
        else:
            if s.pose is None:
                raise ValueError(f"no odometry at or before t = {s.t_s:.3f} s")
            cmd = controller.step(s.ranges_m, s.t_s, angles=s.angles_rad, pose=s.pose)
        row: dict[str, Any] = {"t_s": s.t_s, "replayed": [cmd.v_left, cmd.v_right],
                               "mode": cmd.mode, "recorded": None, "diff_mps": None,
                               "recorded_mode": s.mode}
        if s.mode is not None and s.mode != cmd.mode and not cmd.arrived:
            mismatches += 1
        if s.command is not None and not cmd.arrived:  # the simulator zeroes the wheels there
            d = max(abs(cmd.v_left - s.command[0]), abs(cmd.v_right - s.command[1]))
            row["recorded"], row["diff_mps"] = list(s.command), d
            diffs.append(d)
            if d > tolerance_mps:
                if run is None:
                    run = {"t_start_s": s.t_s, "t_end_s": s.t_s, "steps": 0,
                           "max_abs_diff_mps": 0.0}
                    runs.append(run)
                run["t_end_s"], run["steps"] = s.t_s, run["steps"] + 1
                run["max_abs_diff_mps"] = max(run["max_abs_diff_mps"], d)
            else:
                run = None
        rows.append(row)
        if cmd.arrived:
            arrived_at = s.t_s
            break
    return ReplayReport(steps=len(rows), compared=len(diffs), tolerance_mps=tolerance_mps,
                        max_abs_diff_mps=max(diffs) if diffs else 0.0, differing=runs,
                        mode_mismatches=mismatches, arrived_at_s=arrived_at, rows=rows)
