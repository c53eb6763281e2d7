"""``fuzzynav drive``: run a controller file on the robot, lidar and motor board on serial ports.

Exit status: 0 arrived, 1 stopped by the watchdog, a failed link or an error, 3 time limit
reached before arrival, 130 interrupted (Ctrl-C) or 143 terminated (SIGTERM). The motors are
told to stop on every one of them.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

HELP = "Drive the robot to a goal with a controller file (RPLIDAR A2 + motor board)."


def _point(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"non-finite point {text!r}")
    return x, y


def _pose(text: str) -> tuple[float, float, float]:
    try:
        x, y, theta = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y,THETA (m, m, rad), got {text!r}") from None
    return x, y, theta


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("controller", help="controller JSON written by 'fuzzynav tune'")
    parser.add_argument("--lidar", required=True, metavar="PORT", help="RPLIDAR A2 serial port")
    parser.add_argument("--motors", required=True, metavar="PORT", help="motor board serial port")
    parser.add_argument("--goal", required=True, type=_point, metavar="X,Y", help="goal [m]")
    parser.add_argument("--waypoint", action="append", default=[], type=_point, metavar="X,Y",
                        help="intermediate waypoint [m], in order; repeat for more")
    parser.add_argument("--start", type=_pose, default=(0.0, 0.0, 0.0), metavar="X,Y,THETA",
                        help="start pose [m, m, rad] (default 0,0,0)")
    parser.add_argument("--log", metavar="FILE", help="write every step as JSON lines to FILE")
    parser.add_argument("--watchdog", type=float, default=0.5, metavar="S",
                        help="stop when no scan arrives for S seconds (default 0.5)")
    parser.add_argument("--board-watchdog", type=float, default=0.3, metavar="S",
                        help="the motor board's own watchdog (default 0.3)")
    parser.add_argument("--max-time", type=float, default=None, metavar="S",
                        help="give up after S seconds of driving")
    parser.add_argument("--lidar-yaw", type=float, default=0.0, metavar="DEG",
                        help="direction of the lidar's 0 degrees, CCW from forward (default 0)")
    parser.add_argument("--lidar-baud", type=int, default=115200)
    parser.add_argument("--motor-baud", type=int, default=115200)
    parser.add_argument("--time-scale", type=float, default=1.0, metavar="S",
                        help="scan timestamps run S times faster than real time; only for "
                             "emulated devices whose clock does the same (default 1)")


def _terminate(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def run(args: argparse.Namespace) -> int:
    from fuzzynav.hardware.drive import DriveConfig, DriveError, DriveLog, drive
    from fuzzynav.hardware.lidar import LidarError, RPLidarA2
    from fuzzynav.hardware.motors import MotorBoard, MotorBoardError

    try:
        from fuzzynav.runtime import Controller
    except ImportError as err:
        print(f"error: the controller runtime is not available: {err}", file=sys.stderr)
        return 2
    if not args.time_scale > 0:
        print("error: --time-scale must be > 0", file=sys.stderr)
        return 2
    try:
        controller = Controller.load(args.controller)
    except (OSError, ValueError) as err:  # ControllerFileError is a ValueError naming the field
        print(f"error: cannot load {args.controller}: {err}", file=sys.stderr)
        return 2
    scale = float(args.time_scale)
    clock: Callable[[], float] = time.monotonic if scale == 1.0 else \
        (lambda: scale * time.monotonic())
    config = DriveConfig(watchdog_s=args.watchdog, board_watchdog_s=args.board_watchdog,
                         max_time_s=args.max_time)
    route = [*args.waypoint, args.goal]
    meta = {"controller": str(args.controller), "lidar_port": args.lidar,
            "motor_port": args.motors, "time_scale": scale}

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    log = DriveLog(args.log) if args.log else None
    motors = lidar = None
    try:
        motors = MotorBoard.open(args.motors, baudrate=args.motor_baud)
        try:
            lidar = RPLidarA2(args.lidar, baudrate=args.lidar_baud, clock=clock,
                              mount_yaw_rad=math.radians(args.lidar_yaw))
        except LidarError:
            motors.stop()
            raise
        result = drive(controller, lidar, motors, route, start_pose=args.start, config=config,
                       log=log, clock=clock, meta=meta)
    except (DriveError, LidarError, MotorBoardError) as err:
        print(f"stopped: {err}", file=sys.stderr)
        return 1
    except SystemExit as err:
        print("terminated", file=sys.stderr)
        return int(err.code) if isinstance(err.code, int) else 143
    except Exception:  # noqa: BLE001 - a controller bug: the motors are already stopped
        traceback.print_exc()
        return 1
    finally:
        if lidar is not None:
            lidar.close()
        if motors is not None:
            motors.close()
        if log is not None:
            log.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    if result.reason == "arrived":
        print(f"arrived after {result.steps} steps, {result.duration_s:.1f} s")
        return 0
    print(f"stopped: {result.reason} after {result.steps} steps", file=sys.stderr)
    return 3
