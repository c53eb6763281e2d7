"""Recovery when progress to the waypoint stalls: a detour point chosen on the scan.

A waypoint follower with a reactive avoider has traps: facing a pallet whose OAFLC outputs
cancel (one obstacle says turn left, the shelf beside it says turn right) while the brake
holds the forward speed at zero; dithering between TFLC and OAFLC at a box beside the path;
sliding along a rack with the waypoint behind it. The paper has no answer (its runs have no
such traps). Here, shared by the simulator and the runtime as route following is
(``fuzzynav.controllers.waypoints``):

- Progress is the least distance to the current waypoint reached so far. When it has not
  shrunk by ``stall_progress_m`` for ``stall_time_s`` (and the robot is not at the goal), the
  robot is stalled. A perceived mover ahead within ``mover_range_m`` holds the clock: waiting
  for people in the way is not a trap (detouring from head-on walkers in a corridor cost more
  than it gained), while a reader beside or behind a robot wedged at a chair does not.
- A stalled robot picks a detour point ``escape_distance_m`` away on the scan (or as far as
  the waypoint, if nearer): of ``N_HEADINGS`` headings spread evenly around the bearing to
  the waypoint, the one nearest that bearing along which its disc (with ``ESCAPE_MARGIN_M``
  to spare) travels that whole distance clear of every scan return; of two equally near, the
  one with more room. If no heading is clear that far, the one with the most room, as far as
  it is clear.
- While recovering, the detour point is the target and the navigator drives TFLC alone
  (OAFLC off: the avoider's cancelling outputs are the trap); the brake and the evasion of
  movers stay on, so the robot still stops short of what is in its way and still gets out of a
  walker's way.
- Recovery ends at the detour point (within the waypoint reach), after ``escape_time_s``, or
  when the waypoint changes; progress is then counted afresh from where the robot is.

Shape letters: B episodes, R beams, H headings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fuzzynav.controllers.navigator import EVADE_MOVER_MPS
from fuzzynav.controllers.obstacles import ObstacleEstimates
from fuzzynav.validate import check_bounds, spec

__all__ = ["ESCAPE_MARGIN_M", "N_HEADINGS", "RecoveryParams", "RecoveryState", "recover"]

N_HEADINGS = 16  # detour headings, evenly around the bearing to the waypoint
ESCAPE_MARGIN_M = 0.1  # the disc's clearance from scan returns along a detour heading [m]


@dataclass(frozen=True)
class RecoveryParams:
    """When a stalled robot detours, and how far (module docstring)."""

    stall_time_s: float = spec(6.0, ge=0.0)  # no progress this long is a stall; 0: never [s]
    stall_progress_m: float = spec(0.3, gt=0.0)  # progress is a gain of this much [m]
    escape_distance_m: float = spec(1.0, gt=0.0)  # how far the detour point lies [m]
    escape_time_s: float = spec(8.0, gt=0.0)  # the longest a detour lasts [s]
    mover_range_m: float = spec(1.5, ge=0.0)  # a mover ahead this near holds the stall clock
    # (its gap to the robot's disc [m]); 0: movers do not

    def __post_init__(self) -> None:
        check_bounds(self, "recovery")

    @property
    def active(self) -> bool:
        return self.stall_time_s > 0


@dataclass(frozen=True)
class RecoveryState:
    """Per episode: the progress to its waypoint and its detour, if any."""

    index: np.ndarray  # (B,) int, the waypoint progress is counted to
    best_m: np.ndarray  # (B,) least distance to it so far [m]
    since_s: np.ndarray  # (B,) when best_m last shrank by stall_progress_m [s]
    escape_xy: np.ndarray  # (B, 2) the detour point [m], NaN when not recovering
    until_s: np.ndarray  # (B,) when the detour ends at the latest [s]

    @staticmethod
    def start(batch: int) -> RecoveryState:
        """Before the first step: no waypoint yet (the first step counts from its time)."""
        return RecoveryState(index=np.full(batch, -1, np.int64), best_m=np.full(batch, np.inf),
                             since_s=np.zeros(batch), escape_xy=np.full((batch, 2), np.nan),
                             until_s=np.full(batch, -np.inf))

    @property
    def recovering(self) -> np.ndarray:
        return ~np.isnan(self.escape_xy[:, 0])


def recover(params: RecoveryParams, state: RecoveryState, t_s: float, pose: np.ndarray,
            index: np.ndarray, target_xy: np.ndarray, ranges_m: np.ndarray,
            angles_rad: np.ndarray, obstacles: ObstacleEstimates, robot_radius_m: float,
            reach_m: float, driving: np.ndarray) -> tuple[RecoveryState, np.ndarray, np.ndarray]:
    """One control step of stall detection and detours.

    Args:
        params: when to detour; ``stall_time_s`` 0 passes the target through.
        state: the previous step's (``RecoveryState.start`` at the first).
        t_s: time of the scan [s].
        pose: (B, 3) estimated pose.
        index: (B,) int, the current waypoint (after ``advance_waypoints``).
        target_xy: (B, 2) the current waypoint [m].
        ranges_m: (B, R) the scan, REP 117 (+inf: no return; NaN: no beam).
        angles_rad: (R,) or (B, R) beam angles in the body frame [rad].
        obstacles: the perceived tracks; a mover (``EVADE_MOVER_MPS`` or faster) ahead of the
            robot (in the front half-plane) within ``mover_range_m`` of its disc holds the
            stall clock: waiting for people in the way is not a trap.
        robot_radius_m: R_p [m].
        reach_m: a detour point counts as reached within this [m].
        driving: (B,) bool, the episode drives (running and not at the goal).

    Returns:
        (state, target_xy, recovering): the new state, (B, 2) the target to drive to [m] and
        (B,) bool, the episode detours this step.
    """
    if not params.active:
        return state, target_xy, np.zeros(len(index), bool)
    xy = pose[:, :2]
    dist = np.hypot(*(target_xy - xy).T)  # (B,) [m]
    fresh = index != state.index
    gained = dist <= state.best_m - params.stall_progress_m
    if params.mover_range_m > 0:
        speed = np.hypot(obstacles.velocity_xy[..., 0], obstacles.velocity_xy[..., 1])  # (B, K)
        rx = obstacles.centre_xy[..., 0] - xy[:, :1]  # (B, K) [m]
        ry = obstacles.centre_xy[..., 1] - xy[:, 1:]
        gap = np.hypot(rx, ry) - obstacles.radius_m - robot_radius_m  # to the disc [m]
        ahead = rx * np.cos(pose[:, 2:3]) + ry * np.sin(pose[:, 2:3]) > 0
        near = obstacles.valid & (speed >= EVADE_MOVER_MPS) & (gap <= params.mover_range_m)
        gained = gained | (near & ahead).any(axis=1)  # the clock waits with the robot
    best = np.where(fresh | gained, dist, state.best_m)
    since = np.where(fresh | gained, t_s, state.since_s)
    escape, until = state.escape_xy, state.until_s
    on = state.recovering
    done = on & (fresh | (t_s >= until) | (np.hypot(*(escape - xy).T) <= reach_m) | ~driving)
    if done.any():  # progress counts afresh from here
        escape = np.where(done[:, None], np.nan, escape)
        best, since = np.where(done, dist, best), np.where(done, t_s, since)
    stalled = driving & ~on & (t_s - since >= params.stall_time_s)  # (a detour just done
    # restarted its clock)
    if stalled.any():
        rows = np.flatnonzero(stalled)
        angles = angles_rad if angles_rad.ndim == 1 else angles_rad[rows]
        want = np.minimum(dist[rows], params.escape_distance_m)  # not past the waypoint [m]
        heading, room = detour_heading(pose[rows], target_xy[rows], ranges_m[rows], angles,
                                       robot_radius_m + ESCAPE_MARGIN_M, want)
        reach = np.minimum(room, want)
        escape = escape.copy()
        escape[rows] = xy[rows] + reach[:, None] * np.stack([np.cos(heading),
                                                             np.sin(heading)], axis=1)
        until = np.where(stalled, t_s + params.escape_time_s, until)
    new = RecoveryState(index=np.asarray(index).copy(), best_m=best, since_s=since,
                        escape_xy=escape, until_s=until)
    recovering = new.recovering & driving
    return new, np.where(recovering[:, None], escape, target_xy), recovering


def detour_heading(pose: np.ndarray, target_xy: np.ndarray, ranges_m: np.ndarray,
                   angles_rad: np.ndarray, clearance_m: float, distance_m: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(B,) world heading of the detour [rad] and (B,) how far the disc is clear along it [m]
    (module docstring): the heading nearest the bearing to ``target_xy`` along which a disc of
    radius ``clearance_m`` travels ``distance_m`` (B,) clear of the scan's returns."""
    bearing = np.arctan2(target_xy[:, 1] - pose[:, 1], target_xy[:, 0] - pose[:, 0])  # (B,)
    steps = np.arange(N_HEADINGS) - N_HEADINGS // 2 + 1  # -7 .. 8 for 16: 0 is the bearing
    heading = bearing[:, None] + steps * (2.0 * np.pi / N_HEADINGS)  # (B, H) [rad]
    rel = heading - pose[:, 2:3]  # body frame (B, H)
    r = np.where(np.isfinite(ranges_m) & (ranges_m > 0), ranges_m, np.nan)  # (B, R) returns
    px, py = r * np.cos(angles_rad), r * np.sin(angles_rad)  # body frame (B, R) [m]
    c, s = np.cos(rel)[..., None], np.sin(rel)[..., None]  # (B, H, 1)
    along = c * px[:, None] + s * py[:, None]  # (B, H, R)
    across = np.abs(c * py[:, None] - s * px[:, None])
    with np.errstate(invalid="ignore"):
        blocks = (along > 0) & (across < clearance_m)  # NaN (no return): False
        travel = along - np.sqrt(np.maximum(clearance_m ** 2 - across ** 2, 0.0))
    room = np.where(blocks, np.maximum(travel, 0.0), np.inf).min(axis=2)  # (B, H) [m]
    clear = room >= np.asarray(distance_m)[:, None]
    # nearest the bearing first, then more room: |step| in whole units, room [m] (to 1 km) a
    # fraction below 1
    key = np.abs(steps) - np.minimum(room, 1e3) / 2e3
    pick = np.where(clear.any(axis=1), np.argmin(np.where(clear, key, np.inf), axis=1),
                    np.argmax(room, axis=1))
    rows = np.arange(pose.shape[0])
    return heading[rows, pick], room[rows, pick]
