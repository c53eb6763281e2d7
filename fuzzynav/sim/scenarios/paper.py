"""The paper's three scenarios (Section V, Figs. 7-8), in one room with one route.

Route: start (0, 0) facing +x, intermediate target (5, 0), goal (5, 4); the room is
[-2, 9] x [-2.5, 6.5] m, so that no wall comes within the safe zone of the route.

Zone geometry (paper defaults: R_o = 0.8 m, R_p = 0.2 m, gamma = 0.2 m, dt = 2 s,
V_omax = 0.3 m/s; R1 = 1.2 m; at the nominal V_p = 0.5 m/s, X = 1.0 m and R2 = 0.6 m). R_o is the
obstacle radius the zones assume; the obstacle discs themselves are smaller (``obstacle_radius_m``).

- (a) ``paper_a``: no obstacle.
- (b) ``paper_b``: two static obstacles appear suddenly. The first appears past the
  intermediate target, 1.4 m ahead and 0.3 m to the right of it: when the robot reaches the
  target it lies inside the safe zone (0.5 m from the second disc's centre, R2 = 0.6 m) but it
  never comes within R1 = 1.2 m of the route (1.43 m at the closest), and a static obstacle's
  avoiding zone is the R1 disc (R2' = V_o dt = 0); so TFLC keeps driving. The second appears on
  the second leg, 2 m before the goal: inside both zones as the robot approaches, so OAFLC takes
  over and the robot goes around it.
- (c) ``paper_c``: another robot comes head-on along the first leg at 0.15 m/s.

``tests/sim/test_scenarios.py`` checks these zone facts along the straight route.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fuzzynav.robot import RobotParams
from fuzzynav.sim.scenarios._build import ObstacleSpec, episode, validate_episode
from fuzzynav.sim.world import KIND_PATROL, World, stack_worlds

__all__ = ["PaperParams", "generate_paper_a", "generate_paper_b", "generate_paper_c"]

ROOM = (-2.0, -2.5, 9.0, 6.5)  # x_min, y_min, x_max, y_max of the walls [m]
START = (0.0, 0.0, 0.0)  # x [m], y [m], theta [rad]
ROUTE = ((5.0, 0.0), (5.0, 4.0))  # intermediate target, goal [m]


@dataclass(frozen=True)
class PaperParams:
    """The few choices the paper leaves open."""

    obstacle_radius_m: float = 0.3  # disc radius of the static obstacles of (b) [m]
    first_xy: tuple[float, float] = (6.4, -0.3)  # (b) obstacle in the safe zone only [m]
    first_appear_s: float = 6.0  # (b) when it appears (the robot is ~3 m along leg 1) [s]
    second_xy: tuple[float, float] = (5.05, 2.0)  # (b) obstacle in both zones [m]
    second_appear_s: float = 12.0  # (b) when it appears (the robot is on leg 2) [s]
    other_robot_xy: tuple[float, float] = (4.0, 0.0)  # (c) where the other robot starts [m]
    other_robot_speed_mps: float = 0.15  # (c) its speed toward us [m/s] (paper: 0.15)
    other_robot_radius_m: float = 0.25  # (c) its bounding circle [m]
    robot_radius_m: float = RobotParams.radius_m  # R_p, for the refusal checks [m]

    def __post_init__(self) -> None:
        for name in ("obstacle_radius_m", "other_robot_radius_m", "robot_radius_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"scenarios.paper.{name} must be > 0")
        if not 0 <= self.other_robot_speed_mps <= 0.3:
            raise ValueError("scenarios.paper.other_robot_speed_mps must be in [0, 0.3]")
        for name in ("first_appear_s", "second_appear_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"scenarios.paper.{name} must be >= 0")


def _repeat(world: World, params: PaperParams, n_episodes: int) -> World:
    validate_episode(world, params.robot_radius_m)
    if n_episodes < 1:
        raise ValueError("n_episodes must be >= 1")
    return stack_worlds([world] * n_episodes)


def generate_paper_a(params: PaperParams, n_episodes: int, rng=None) -> World:
    """(a) No obstacle: through the intermediate target to the goal. ``rng`` is unused."""
    return _repeat(episode(np.zeros((0, 4)), [], START, ROUTE, ROOM), params, n_episodes)


def generate_paper_b(params: PaperParams, n_episodes: int, rng=None) -> World:
    """(b) Two static obstacles that appear suddenly (module docstring)."""
    obstacles = [ObstacleSpec(params.first_xy, params.obstacle_radius_m,
                              t_appear_s=params.first_appear_s),
                 ObstacleSpec(params.second_xy, params.obstacle_radius_m,
                              t_appear_s=params.second_appear_s)]
    return _repeat(episode(np.zeros((0, 4)), obstacles, START, ROUTE, ROOM), params, n_episodes)


def generate_paper_c(params: PaperParams, n_episodes: int, rng=None) -> World:
    """(c) Another robot coming head-on along the first leg; it walks back and forth between
    its start and x = -1.5 m, so it never leaves the room."""
    x0, y0 = params.other_robot_xy
    other = ObstacleSpec((x0, y0), params.other_robot_radius_m, kind=KIND_PATROL,
                         patrol_xy=((x0, y0), (-1.5, y0)),
                         speed_mps=params.other_robot_speed_mps)
    return _repeat(episode(np.zeros((0, 4)), [other], START, ROUTE, ROOM), params, n_episodes)
