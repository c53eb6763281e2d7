"""Route following: which waypoint is the current target.

A route is W waypoints; the last is the goal. The robot targets waypoint ``index`` until its
estimated position comes within ``reach_m`` of it, then the next one. Reaching the goal (within
``goal_tolerance_m``) is arrival. The simulator and the runtime share this one function so that
they switch targets at exactly the same step.
"""

from __future__ import annotations

import numpy as np

__all__ = ["advance_waypoints"]


def advance_waypoints(
    index: np.ndarray,
    xy: np.ndarray,
    waypoints: np.ndarray,
    n_waypoints: np.ndarray,
    reach_m: float,
    goal_tolerance_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Move each episode's target index past every waypoint already reached.

    Args:
        index: (B,) int, the current target.
        xy: (B, 2) estimated robot position [m].
        waypoints: (B, W, 2) route; entries at or after ``n_waypoints`` are ignored.
        n_waypoints: (B,) int >= 1, the route length; waypoint ``n - 1`` is the goal.
        reach_m: distance at which an intermediate waypoint counts as passed [m].
        goal_tolerance_m: distance at which the goal counts as reached [m].

    Returns:
        (new_index, arrived): (B,) int and (B,) bool. ``new_index`` stays at the goal once
        there; ``arrived`` is True when every intermediate waypoint has been passed and the goal
        is within tolerance.
    """
    index = np.asarray(index).copy()
    last = np.asarray(n_waypoints) - 1
    rows = np.arange(index.shape[0])
    # A waypoint reached on this step may put the next one within reach too; W is small.
    for _ in range(waypoints.shape[1]):
        target = waypoints[rows, index]  # (B, 2)
        dist = np.hypot(*(target - xy).T)  # (B,)
        passed = (index < last) & (dist <= reach_m)
        if not passed.any():
            break
        index = index + passed
    goal = waypoints[rows, last]
    arrived = (index == last) & (np.hypot(*(goal - xy).T) <= goal_tolerance_m)
    return index, arrived
