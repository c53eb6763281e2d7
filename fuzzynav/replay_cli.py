"""``fuzzynav replay``: run a controller over a recorded log and report where its commands differ
from the recorded ones (``fuzzynav.logs.replay``).

    fuzzynav replay drive.mcap --controller results/warehouse/controller.json
    fuzzynav replay robot.bag --controller new.json --scan-topic /base_scan --odom-topic /odom \\
        --cmd-vel-topic /cmd_vel --joint-topic none --goal 5,0

Exit status: 0 the commands agree within the tolerance, 1 they differ somewhere, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fuzzynav.cli_args import point, pose

HELP = "Run a controller over a recorded log (MCAP, ROS 1/2 bag) and compare its commands."




def add_arguments(parser: argparse.ArgumentParser) -> None:
    from fuzzynav.logs.replay import Topics

    d = Topics()
    parser.add_argument("log", type=Path, help="an .mcap file, a ROS 1 .bag or a ROS 2 bag folder")
    parser.add_argument("--controller", required=True, type=Path, help="controller JSON")
    parser.add_argument("--use", choices=("auto", "encoders", "odometry"), default="auto",
                        help="dead-reckon the wheel encoders, or take the odometry pose "
                             "(default: encoders where logged)")
    parser.add_argument("--tolerance", type=float, default=1e-6, metavar="MPS",
                        help="a step differs when a wheel differs by more [m/s] (default 1e-6)")
    parser.add_argument("--start", type=pose, metavar="X,Y,THETA",
                        help="start pose (default: the first odometry pose)")
    parser.add_argument("--goal", type=point, metavar="X,Y",
                        help="the goal, when the log has no route topic")
    parser.add_argument("--waypoint", action="append", default=[], type=point, metavar="X,Y",
                        help="intermediate waypoint before --goal; repeat for more")
    for name, default in (("scan", d.scan), ("scan-exact", d.scan_exact), ("joint", d.joints),
                          ("odom", d.odom), ("wheel-cmd", d.wheel_cmd), ("cmd-vel", d.cmd_vel),
                          ("mode", d.mode), ("route", d.route)):
        parser.add_argument(f"--{name}-topic", default=default, metavar="TOPIC",
                            help=f"(default {default}; 'none' to ignore it)")
    parser.add_argument("--left-joint", default=d.left_joint, metavar="NAME")
    parser.add_argument("--right-joint", default=d.right_joint, metavar="NAME")
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write every step here")


def run(args: argparse.Namespace) -> int:
    from fuzzynav.controller_file import ControllerFileError
    from fuzzynav.logs.replay import Topics, read_log, replay
    from fuzzynav.runtime import Controller

    try:
        controller = Controller.load(args.controller)
    except (OSError, ControllerFileError) as err:
        print(f"fuzzynav replay: {err}", file=sys.stderr)
        return 2
    topics = Topics(scan=args.scan_topic, scan_exact=args.scan_exact_topic,
                    joints=args.joint_topic, odom=args.odom_topic, wheel_cmd=args.wheel_cmd_topic,
                    cmd_vel=args.cmd_vel_topic, mode=args.mode_topic, route=args.route_topic,
                    left_joint=args.left_joint, right_joint=args.right_joint)
    route = [*args.waypoint, args.goal] if args.goal is not None else None
    if args.waypoint and args.goal is None:
        print("fuzzynav replay: --waypoint needs --goal", file=sys.stderr)
        return 2
    try:
        log = read_log(args.log, topics, track_width_m=controller.robot.track_width_m)
        report = replay(log, controller, start_pose=args.start, route=route, use=args.use,
                        tolerance_mps=args.tolerance)
    except (OSError, ValueError) as err:
        print(f"fuzzynav replay: {err}", file=sys.stderr)
        return 2
    print(report.summary())
    if args.json is not None:
        args.json.write_text(report.to_json() + "\n", encoding="utf-8")
    return 0 if report.agrees else 1
