"""``fuzzynav drive``: run a controller file on the robot, lidar and motor board on serial ports.

``--emulate SCENARIO`` drives an emulated robot instead: episode ``--seed`` of a registered
scenario, its RPLIDAR A2 and motor board emulated on pseudo-terminals
(:class:`~fuzzynav.hardware.emulators.EmulatedRig`), read through the real ``rplidar`` client and
the motor protocol by the same drive loop; the route and start are the scenario's unless given.

Exit status: 0 arrived, 1 stopped by the watchdog, a fault, a failed link or an error, 2 bad
arguments, 3 time limit reached before arrival, 130 interrupted (Ctrl-C), 143 terminated
(SIGTERM) or 129 hung up (SIGHUP). The motors are told to stop on every one of them.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import traceback
from collections.abc import Callable
from typing import Any

from fuzzynav.cli_args import point, pose

HELP = "Drive the robot to a goal with a controller file (RPLIDAR A2 + motor board)."


PROGRESS_EVERY_S = 5.0  # a progress line this often [s, scan clock]


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value




def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("controller", help="controller JSON written by 'fuzzynav tune'")
    parser.add_argument("--lidar", metavar="PORT", help="RPLIDAR A2 serial port")
    parser.add_argument("--motors", metavar="PORT", help="motor board serial port")
    parser.add_argument("--emulate", metavar="SCENARIO",
                        help="drive an emulated robot in a scenario (e.g. paper_c) instead of "
                             "the ports: emulated lidar and motor board on pseudo-terminals")
    parser.add_argument("--seed", type=int, default=0,
                        help="with --emulate: the scenario episode's seed (default 0)")
    parser.add_argument("--goal", type=point, metavar="X,Y",
                        help="goal [m] (with --emulate, default: the scenario's)")
    parser.add_argument("--waypoint", action="append", default=[], type=point, metavar="X,Y",
                        help="intermediate waypoint [m], in order; repeat for more")
    parser.add_argument("--start", type=pose, default=None, metavar="X,Y,THETA",
                        help="start pose [m, m, rad] (default 0,0,0; the scenario's with "
                             "--emulate)")
    parser.add_argument("--log", metavar="FILE",
                        help="write every step to FILE: MCAP with ROS 2 messages if it ends in "
                             ".mcap (the logs extra), else JSON lines")
    parser.add_argument("--watchdog", type=_seconds, default=0.5, metavar="S",
                        help="stop when no scan arrives for S seconds (default 0.5)")
    parser.add_argument("--board-watchdog", type=_seconds, default=0.3, metavar="S",
                        help="the motor board's own watchdog (default 0.3)")
    parser.add_argument("--max-time", type=_seconds, default=None, metavar="S",
                        help="give up after S seconds of driving")
    parser.add_argument("--lidar-yaw", type=_finite, default=0.0, metavar="DEG",
                        help="direction of the lidar's 0 degrees, CCW from forward (default 0)")
    parser.add_argument("--lidar-baud", type=int, default=115200)
    parser.add_argument("--motor-baud", type=int, default=115200)
    parser.add_argument("--time-scale", type=_seconds, default=1.0, metavar="S",
                        help="scan timestamps run S times faster than real time; only for "
                             "emulated devices whose clock does the same (default 1)")


def _route(args: argparse.Namespace, world: Any) -> tuple[list[tuple[float, float]],
                                                       tuple[float, float, float]]:
    """The waypoints and start pose: the arguments', else the emulated scenario's."""
    start = args.start
    if world is not None and start is None:
        start = tuple(float(v) for v in world.start_pose[0])
    if args.goal is not None:
        return [*args.waypoint, args.goal], start or (0.0, 0.0, 0.0)
    n = int(world.n_waypoints[0])
    return [(float(x), float(y)) for x, y in world.waypoints[0, :n]], start


def _open_log(path: str, controller: Any, route: list, start: Any, meta: dict,
              truth: Callable[[], Any] | None) -> Any:
    """A DriveLog (JSON lines), or for ``*.mcap`` the MCAP recorder of ``fuzzynav.logs``."""
    from fuzzynav.hardware.drive import DriveLog

    if not path.endswith(".mcap"):
        return DriveLog(path)
    from fuzzynav.logs import DriveRecorder

    return DriveRecorder(path, controller, route, start, truth=truth, meta=meta)


def _progress(scale: float) -> Callable[[dict[str, Any]], None]:
    """Plain progress lines on stderr, one every PROGRESS_EVERY_S of scan time."""
    last: list[float] = []

    def line(record: dict[str, Any]) -> None:
        t = float(record["t"])
        if last and t - last[0] < PROGRESS_EVERY_S * scale:
            return
        last[:] = [t]
        pose = record.get("pose") or (math.nan, math.nan, math.nan)
        print(f"step {record['step']}: x {pose[0]:.2f} m, y {pose[1]:.2f} m, "
              f"mode {record['mode']}, v {record['v']:.2f} m/s", file=sys.stderr, flush=True)

    return line


def run(args: argparse.Namespace) -> int:
    from fuzzynav.hardware.drive import DriveConfig, DriveError, drive, stop_signals
    from fuzzynav.hardware.lidar import LidarError, RPLidarA2
    from fuzzynav.hardware.motors import MotorBoard, MotorBoardError

    try:
        from fuzzynav.runtime import Controller
    except ImportError as err:
        print(f"error: the controller runtime is not available: {err}", file=sys.stderr)
        return 2
    if args.emulate is None and not (args.lidar and args.motors and args.goal):
        print("error: give --lidar PORT, --motors PORT and --goal X,Y (or --emulate SCENARIO)",
              file=sys.stderr)
        return 2
    if args.emulate is not None and (args.lidar or args.motors):
        print("error: --emulate drives emulated devices; leave out --lidar and --motors",
              file=sys.stderr)
        return 2
    try:
        controller = Controller.load(args.controller)
    except (OSError, ValueError) as err:  # ControllerFileError is a ValueError naming the field
        print(f"error: cannot load {args.controller}: {err}", file=sys.stderr)
        return 2
    scale = float(args.time_scale)
    rig = world = None
    if args.emulate is not None:
        try:
            world, rig = _emulated_rig(args, controller)
        except (KeyError, ImportError, ValueError) as err:
            print(f"error: --emulate: {str(err).strip(chr(39))}", file=sys.stderr)
            return 2
    clock: Callable[[], float] = rig.clock if rig is not None else (
        time.monotonic if scale == 1.0 else (lambda: scale * time.monotonic()))
    config = DriveConfig(watchdog_s=args.watchdog, board_watchdog_s=args.board_watchdog,
                         max_time_s=args.max_time)
    route, start = _route(args, world)
    meta = {"controller": str(args.controller), "time_scale": scale,
            "lidar_port": rig.lidar.port if rig else args.lidar,
            "motor_port": rig.board.port if rig else args.motors,
            **({"emulated": {"scenario": args.emulate, "seed": args.seed}} if rig else {})}
    if rig is not None:
        print(f"emulating {args.emulate} (seed {args.seed}): lidar on {rig.lidar.port}, motor "
              f"board on {rig.board.port}, {scale:g}x real time", file=sys.stderr)

    def notify(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    log = motors = lidar = None
    try:
        log = _open_log(args.log, controller, route, start, meta,
                        rig.robot.pose if rig is not None else None) if args.log else None
        with stop_signals():  # from here on, SIGINT, SIGTERM and SIGHUP stop the motors
            motors = MotorBoard.open(meta["motor_port"], baudrate=args.motor_baud)
            try:
                lidar = RPLidarA2(meta["lidar_port"], baudrate=args.lidar_baud, clock=clock,
                                  mount_yaw_rad=math.radians(args.lidar_yaw))
            except LidarError:
                motors.stop()
                raise
            result = drive(controller, lidar, motors, route, start_pose=start, config=config,
                           log=log, clock=clock, meta=meta, notify=notify,
                           true_pose=rig.robot.pose if rig is not None else None,
                           on_step=_progress(scale), recorder=getattr(log, "record", None))
    except (DriveError, LidarError, MotorBoardError) as err:
        print(f"stopped: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # the log file
        print(f"error: {err}", file=sys.stderr)
        return 2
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
        if rig is not None:
            rig.close()
    if result.reason == "arrived":
        where = ""
        if rig is not None:
            x, y, _ = rig.robot.pose()
            where = f", true position ({x:.2f}, {y:.2f}) m"
        print(f"arrived after {result.steps} steps, {result.duration_s:.1f} s{where}")
        return 0
    print(f"stopped: {result.reason} after {result.steps} steps", file=sys.stderr)
    return 3


def _emulated_rig(args: argparse.Namespace, controller: Any) -> tuple[Any, Any]:
    """Episode ``args.seed`` of scenario ``args.emulate`` and its started emulated rig."""
    import numpy as np

    from fuzzynav.hardware.emulators import EmulatedRig
    from fuzzynav.sim.scenarios import get_scenario

    world = get_scenario(args.emulate)(1, args.seed)
    rig = EmulatedRig.build(world, scale=float(args.time_scale), robot_params=controller.robot,
                            lidar_params=controller.lidar,
                            rng=np.random.default_rng(args.seed)).start()
    return world, rig
