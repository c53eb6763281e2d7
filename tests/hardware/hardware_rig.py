"""Emulated hardware for the tests: a simulated robot in a room, its lidar and its motor board,
and a test double of the runtime's controller."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fuzzynav.hardware.emulators import EmulatedRig
from fuzzynav.robot import LidarParams, RobotParams
from fuzzynav.sim.world import Obstacles, World, rectangles_to_segments

TIME_SCALE = 2.0  # simulated seconds per real second in the loop tests
TEST_LIDAR = LidarParams(n_beams=90)  # small scans: the client parses them in pure Python


def room_world(goal: tuple[float, float] = (2.0, 0.0), half_size_m: float = 3.0) -> World:
    """One episode: a square room of walls around the origin, no obstacles."""
    h = half_size_m
    walls = rectangles_to_segments(np.array([[-h, -h, h, h]]))[None]  # (1, 4, 2, 2)
    return World(walls=walls, wall_valid=np.ones((1, 4), dtype=bool),
                 obstacles=Obstacles.empty(1), start_pose=np.zeros((1, 3)),
                 waypoints=np.array([[goal]], dtype=float), n_waypoints=np.array([1]))


@dataclass
class Command:
    """What a controller step returns (the runtime's command, for the test double)."""

    v_left: float
    v_right: float
    v: float
    omega: float
    mode: str
    arrived: bool
    fault: str | None = None


@dataclass
class GoToGoal:
    """A test double of ``fuzzynav.runtime.Controller``: proportional go-to-goal on odometry.

    Same ``reset``/``step`` signature as the runtime; dead-reckons the ticks with the
    simulator's Eqs. (7)-(9). ``fail_at_step`` raises inside ``step`` to test the watchdog.
    """

    robot: RobotParams = field(default_factory=RobotParams)
    speed_mps: float = 0.2
    tolerance_m: float = 0.1
    fail_at_step: int | None = None
    steps: int = 0
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    calls: list[dict] = field(default_factory=list)

    def reset(self, pose, waypoints) -> None:
        self.pose = tuple(float(v) for v in pose)
        self.goal = tuple(waypoints[-1])
        self._last_ticks = np.zeros((1, 2))
        self.steps = 0
        self.calls = []

    def step(self, ranges, t, angles=None, angle_min=None, angle_increment=None,
             range_max=None, pose=None, ticks=None) -> Command:
        from fuzzynav.sim.kinematics import dead_reckon

        self.calls.append({"t": t, "n": len(ranges), "ticks": ticks})
        if self.fail_at_step is not None and self.steps >= self.fail_at_step:
            raise RuntimeError("controller failure for the test")
        self.steps += 1
        now = np.array([ticks], dtype=float)
        est = dead_reckon(self.robot, np.array([self.pose]), now - self._last_ticks)[0]
        self._last_ticks = now
        self.pose = tuple(float(v) for v in est)
        dx, dy = self.goal[0] - est[0], self.goal[1] - est[1]
        if np.hypot(dx, dy) < self.tolerance_m:
            return Command(0.0, 0.0, 0.0, 0.0, "ARRIVED", True)
        heading = np.arctan2(dy, dx) - est[2]
        heading = (heading + np.pi) % (2 * np.pi) - np.pi
        omega = float(np.clip(1.5 * heading, -1.0, 1.0))
        v = self.speed_mps * max(0.0, float(np.cos(heading)))
        half = 0.5 * omega * self.robot.track_width_m
        return Command(v - half, v + half, v, omega, "TFLC", False)


Rig = EmulatedRig


def make_rig(world: World | None = None, *, scale: float = TIME_SCALE,
             lidar_params: LidarParams = TEST_LIDAR, robot_params: RobotParams | None = None,
             rng: np.random.Generator | None = None, **board_kwargs) -> Rig:
    world = world if world is not None else room_world()
    return EmulatedRig.build(world, scale=scale, robot_params=robot_params,
                             lidar_params=lidar_params, rng=rng, **board_kwargs).start()


def close_rig(rig: Rig) -> None:
    rig.lidar.close()
    rig.board.close()
    assert rig.lidar.error is None, rig.lidar.error
    assert rig.board.error is None, rig.board.error
