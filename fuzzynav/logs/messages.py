"""The topics of a fuzzynav log and their ROS 2 messages, as the plain dicts the MCAP writer
encodes.

One control step is one scan; every message of a step carries the scan's time stamp, so a
reader groups a step by stamp. Frames: ``odom`` (the world frame of the route), ``base_link``
(the robot's body: x forward, y left), ``laser`` (at ``base_link``; beam angles are CCW from
forward, REP 117 ranges: ``+inf`` where there was no return).

=======================  ===============================  ==========================================
topic                    type                             what
=======================  ===============================  ==========================================
``/scan``                sensor_msgs/msg/LaserScan        the scan (float32; angles spread evenly)
``/fuzzynav/scan_exact`` std_msgs/msg/Float64MultiArray   ``[t_s, angles (R), ranges (R)]``, the
                                                          controller's input to the last bit
``/joint_states``        sensor_msgs/msg/JointState       wheel encoders: position [rad] =
                                                          ticks * 2 pi / ticks_per_rev
``/odom``                nav_msgs/msg/Odometry            the dead-reckoned pose the step used
``/ground_truth/odom``   nav_msgs/msg/Odometry            the true pose (simulator, emulator)
``/cmd_vel``             geometry_msgs/msg/Twist          the command: v [m/s], omega [rad/s]
``/wheel_cmd``           std_msgs/msg/Float64MultiArray   the command: ``[v_left, v_right]`` [m/s]
``/fuzzynav/mode``       std_msgs/msg/String              TFLC, OAFLC, EVADE, ARRIVED or STOP
``/fuzzynav/obstacles``  visualization_msgs/msg/...Array  perceived tracks (and true obstacles)
``/fuzzynav/zones``      visualization_msgs/msg/...Array  the safe zone (Eqs. 10-12)
``/fuzzynav/route``      nav_msgs/msg/Path                the waypoints; the last is the goal
``/tf``, ``/tf_static``  tf2_msgs/msg/TFMessage           odom -> base_link, base_link -> laser
=======================  ===============================  ==========================================
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cache
from typing import Any

import numpy as np

__all__ = ["TOPICS", "WHEEL_JOINTS", "msgdef", "stamp_ns"]

TOPICS: dict[str, str] = {
    "/scan": "sensor_msgs/msg/LaserScan",
    "/fuzzynav/scan_exact": "std_msgs/msg/Float64MultiArray",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/odom": "nav_msgs/msg/Odometry",
    "/ground_truth/odom": "nav_msgs/msg/Odometry",
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/wheel_cmd": "std_msgs/msg/Float64MultiArray",
    "/fuzzynav/mode": "std_msgs/msg/String",
    "/fuzzynav/obstacles": "visualization_msgs/msg/MarkerArray",
    "/fuzzynav/zones": "visualization_msgs/msg/MarkerArray",
    "/fuzzynav/route": "nav_msgs/msg/Path",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
}
WHEEL_JOINTS = ("left_wheel_joint", "right_wheel_joint")

_SPHERE, _CYLINDER, _LINE_STRIP, _DELETEALL = 2, 3, 4, 3  # Marker.type / Marker.action codes


@cache
def msgdef(typename: str) -> str:
    """The ROS 2 message definition text of ``typename`` with its dependencies, as MCAP's
    ``ros2msg`` schema encoding wants it (from rosbags' copy of the ROS 2 Humble messages)."""
    from rosbags.typesys import Stores, get_typestore

    text, _ = get_typestore(Stores.ROS2_HUMBLE).generate_msgdef(typename, ros_version=2)
    return text


def stamp_ns(t_s: float) -> int:
    """A time [s] as integer nanoseconds (MCAP's log time)."""
    return int(round(float(t_s) * 1e9))


def _time(t_s: float) -> dict[str, int]:
    ns = stamp_ns(t_s)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def header(t_s: float, frame: str) -> dict[str, Any]:
    return {"stamp": _time(t_s), "frame_id": frame}


def _quaternion(yaw_rad: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(0.5 * yaw_rad), "w": math.cos(0.5 * yaw_rad)}


def _pose(x: float, y: float, yaw: float) -> dict[str, Any]:
    return {"position": {"x": float(x), "y": float(y), "z": 0.0}, "orientation": _quaternion(yaw)}


def yaw_of(orientation: Any) -> float:
    """The heading [rad] of a planar quaternion (a dict or a message object)."""
    get = orientation.get if isinstance(orientation, dict) else lambda k: getattr(orientation, k)
    return 2.0 * math.atan2(float(get("z")), float(get("w")))


def laser_scan(t_s: float, angles: np.ndarray, ranges: np.ndarray, range_min_m: float,
               range_max_m: float, scan_time_s: float) -> dict[str, Any]:
    """REP 117: +inf (no return) stays +inf; the angles are spread evenly from the first to
    the last beam (exact ones are in ``/fuzzynav/scan_exact``)."""
    n = len(ranges)
    a0 = float(angles[0]) if n else 0.0
    a1 = float(angles[-1]) if n else 0.0
    inc = (a1 - a0) / (n - 1) if n > 1 else 0.0
    return {"header": header(t_s, "laser"), "angle_min": a0, "angle_max": a1,
            "angle_increment": inc, "time_increment": scan_time_s / max(n, 1),
            "scan_time": scan_time_s, "range_min": range_min_m, "range_max": range_max_m,
            "ranges": np.asarray(ranges, dtype=np.float32), "intensities": []}


def float64_array(labels: Sequence[tuple[str, int]], data: np.ndarray) -> dict[str, Any]:
    dims, stride = [], int(sum(size for _, size in labels))
    for label, size in labels:
        dims.append({"label": label, "size": int(size), "stride": stride})
    return {"layout": {"dim": dims, "data_offset": 0},
            "data": np.asarray(data, np.float64)}


def scan_exact(t_s: float, angles: np.ndarray, ranges: np.ndarray) -> dict[str, Any]:
    n = len(ranges)
    data = np.concatenate([[float(t_s)], np.asarray(angles, float), np.asarray(ranges, float)])
    return float64_array([("t_s", 1), ("angle_rad", n), ("range_m", n)], data)


def joint_state(t_s: float, ticks: Sequence[int], ticks_per_rev: int,
                wheel_speeds_mps: Sequence[float], wheel_diameter_m: float) -> dict[str, Any]:
    rad_per_tick = 2.0 * math.pi / ticks_per_rev
    return {"header": header(t_s, "base_link"), "name": list(WHEEL_JOINTS),
            "position": [ticks[0] * rad_per_tick, ticks[1] * rad_per_tick],
            "velocity": [float(v) * 2.0 / wheel_diameter_m for v in wheel_speeds_mps],
            "effort": []}


def odometry(t_s: float, pose: Sequence[float], v_mps: float, omega_radps: float
             ) -> dict[str, Any]:
    cov = [0.0] * 36
    return {"header": header(t_s, "odom"), "child_frame_id": "base_link",
            "pose": {"pose": _pose(*pose), "covariance": cov},
            "twist": {"twist": twist(v_mps, omega_radps), "covariance": cov}}


def twist(v_mps: float, omega_radps: float) -> dict[str, Any]:
    return {"linear": {"x": float(v_mps), "y": 0.0, "z": 0.0},
            "angular": {"x": 0.0, "y": 0.0, "z": float(omega_radps)}}


def wheel_command(v_left_mps: float, v_right_mps: float) -> dict[str, Any]:
    return float64_array([("v_left_mps,v_right_mps", 2)], np.array([v_left_mps, v_right_mps]))


def string(text: str) -> dict[str, Any]:
    return {"data": str(text)}


def transforms(t_s: float, pairs: Sequence[tuple[str, str, Sequence[float]]]) -> dict[str, Any]:
    """(parent, child, (x, y, yaw)) planar transforms."""
    out = []
    for parent, child, (x, y, yaw) in pairs:
        out.append({"header": header(t_s, parent), "child_frame_id": child,
                    "transform": {"translation": {"x": float(x), "y": float(y), "z": 0.0},
                                  "rotation": _quaternion(float(yaw))}})
    return {"transforms": out}


def path(t_s: float, waypoints: np.ndarray) -> dict[str, Any]:
    poses = [{"header": header(t_s, "odom"), "pose": _pose(x, y, 0.0)} for x, y in waypoints]
    return {"header": header(t_s, "odom"), "poses": poses}


def _color(r: float, g: float, b: float, a: float) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _marker(t_s: float, ns: str, mid: int, kind: int, **fields: Any) -> dict[str, Any]:
    marker = {"header": header(t_s, "odom"), "ns": ns, "id": mid, "type": kind, "action": 0,
              "pose": _pose(0.0, 0.0, 0.0), "scale": {"x": 1.0, "y": 1.0, "z": 1.0},
              "color": _color(1.0, 1.0, 1.0, 1.0), "lifetime": {"sec": 0, "nanosec": 0},
              "frame_locked": False, "points": [], "colors": [], "texture_resource": "",
              "texture": {"header": header(t_s, "odom"), "format": "", "data": b""},
              "uv_coordinates": [], "text": "", "mesh_resource": "",
              "mesh_file": {"filename": "", "data": b""}, "mesh_use_embedded_materials": False}
    marker.update(fields)
    return marker


def obstacle_markers(t_s: float, tracks: Sequence[tuple[float, float, float]],
                     true: Sequence[tuple[float, float, float]] = ()) -> dict[str, Any]:
    """(x, y, radius) perceived tracks (orange) and true obstacles (grey, the simulator's)."""
    markers = [_marker(t_s, "", 0, _SPHERE, action=_DELETEALL)]  # last step's markers go
    for ns, items, color, height in (("tracks", tracks, _color(1.0, 0.55, 0.0, 0.6), 0.4),
                                     ("true", true, _color(0.5, 0.5, 0.5, 0.4), 0.2)):
        for i, (x, y, r) in enumerate(items):
            markers.append(_marker(t_s, ns, i, _CYLINDER, pose=_pose(x, y, 0.0),
                                   scale={"x": 2.0 * r, "y": 2.0 * r, "z": height},
                                   color=color))
    return {"markers": markers}


def zone_markers(t_s: float, outline_xy: np.ndarray) -> dict[str, Any]:
    """The safe zone's outline (M, 2) [m] as a closed line (violet, as in the pictures)."""
    points = [{"x": float(x), "y": float(y), "z": 0.0} for x, y in outline_xy]
    return {"markers": [_marker(t_s, "safe_zone", 0, _LINE_STRIP, points=points,
                                scale={"x": 0.02, "y": 0.0, "z": 0.0},
                                color=_color(0.58, 0.4, 0.74, 0.9))]}


def hull_outline(centre_xy: Sequence[float], heading_rad: float, r1: float, x: float, r2: float,
                 n: int = 24) -> np.ndarray:
    """(M, 2) closed outline of the convex hull of the disc (centre, r1) and the disc of
    radius r2 at x ahead along the heading: a zone of Eqs. (10)-(12).

    The outer tangents touch both discs at the angle phi from the heading with
    ``cos phi = (r1 - r2) / x``: the outline is the second disc's arc within phi of the
    heading and the first disc's arc behind (the larger disc alone when one holds the other).
    """
    c1 = np.asarray(centre_xy, float)
    r2 = max(float(r2), 0.0)
    if x <= abs(r1 - r2):  # one disc inside the other
        c, r = (c1, r1) if r1 >= r2 else (c1 + x * np.array([math.cos(heading_rad),
                                                               math.sin(heading_rad)]), r2)
        a = heading_rad + np.linspace(0.0, 2.0 * np.pi, 2 * n + 1)
        return c + r * np.stack([np.cos(a), np.sin(a)], axis=1)
    c2 = c1 + x * np.array([math.cos(heading_rad), math.sin(heading_rad)])
    phi = math.acos((r1 - r2) / x)
    front = heading_rad + np.linspace(-phi, phi, n)
    back = heading_rad + np.linspace(phi, 2.0 * np.pi - phi, n)
    pts = np.vstack([c2 + r2 * np.stack([np.cos(front), np.sin(front)], axis=1),
                     c1 + r1 * np.stack([np.cos(back), np.sin(back)], axis=1)])
    return np.vstack([pts, pts[:1]])
def build(value: Any, typename: str, store: Any) -> Any:
    """The rosbags message object ``typename`` of ``store`` with the fields of ``value`` (a dict
    as built here, or another message object); fields it lacks are zero or empty. Sequences of
    numbers become numpy arrays, which rosbags serialises in one piece."""
    from rosbags.typesys.store import Nodetype

    def get(obj: Any, name: str) -> Any:
        if obj is None:
            return None
        return obj.get(name) if isinstance(obj, dict) else getattr(obj, name, None)

    def field(v: Any, spec: tuple) -> Any:
        kind, detail = spec
        if kind == Nodetype.NAME:
            return build(v, detail, store)
        if kind == Nodetype.BASE:
            base = detail[0]
            if v is None:
                return "" if base == "string" else False if base == "bool" else 0
            return v
        (inner_kind, inner), _ = detail  # a SEQUENCE or an ARRAY
        items = [] if v is None else v
        if inner_kind == Nodetype.BASE:
            if inner[0] == "string":
                return list(items)
            dtype = np.dtype(_DTYPES.get(inner[0], inner[0]))
            if isinstance(items, bytes | bytearray):
                return np.frombuffer(items, dtype=np.uint8).astype(dtype)
            return np.asarray(items, dtype=dtype)
        return [build(item, inner, store) for item in items]

    fields = store.fielddefs[typename][1]
    return store.types[typename](**{name: field(get(value, name), spec) for name, spec in fields})


_DTYPES = {"byte": "uint8", "char": "uint8", "octet": "uint8"}
