"""The switch between TFLC and OAFLC (Section IV, Fig. 2), as one batched step.

TFLC drives, unless an obstacle is inside the safe zone and also inside the avoiding zone; then
OAFLC drives. When no obstacle is in both zones any longer, TFLC drives again. At the goal the
wheels stop. Two things here go beyond the paper, which avoids one obstacle at a time and feeds
the OAFLC the obstacle's bearing as it is:

- The passing side. A mirror-symmetric rule table cannot choose a side for an obstacle nearly
  dead ahead: both sides fire alike and the robot drives straight at it. So the navigator
  chooses, from the relative motion: the side on which the obstacle would pass at the closest
  approach (within the horizon dt), read ``pass_bias_m`` to the left so that a tie keeps right.
  An obstacle in the front half is fed to the OAFLC at a bearing on that side and at least
  ``pass_bearing_rad`` from dead ahead; behind the robot the bearing is fed as it is. A person
  about to cross in front is thereby passed behind, and an obstacle slightly off the line is
  passed on its wide side.
- Several obstacles. The OAFLC is evaluated for every obstacle in both zones and the wheel
  speeds are their average weighted by nearness (1 / clearance): between two obstacles the
  robot goes between them, slowed by both; with one, this is the paper's OAFLC.
- A brake. Whichever controller drives, the forward speed is capped at the robot's free travel
  over ``brake_time_s`` (0: no cap, the paper's): the distance it can drive straight on before
  its disc would touch a perceived obstacle's, less ``brake_margin_m``. Only obstacles across
  its path count (|lateral| < R + R_p): one beside the path does not stop the robot next to it.
  The turning part of the command is kept, so the robot can still turn away while it slows.
- Evasion. Braking is not enough when a person who does not see the robot walks into it after
  it has stopped for them: a differential-drive robot cannot step aside, but it can drive on,
  back away, or leave the walker's lane on an arc. If a perceived mover (``EVADE_MOVER_MPS`` or
  faster) would touch the robot standing still within ``evade_time_s`` (0: never, the paper's),
  the robot compares the command as it is, ``+evade_speed_mps`` and ``-evade_speed_mps``
  straight, and (``evade_turn`` > 0) the four arcs forward or back, turning left or right, whose
  outer wheel runs at ``evade_speed_mps`` and inner wheel at ``(1 - evade_turn)`` times that:
  for each, the time of its first contact with ANY perceived obstacle (movers at their
  estimated velocities, structure behind it included, so it never backs into what the
  360-degree scan shows), and drives the one that touches latest, up to ``evade_time_s`` (ties
  keep the command; among the others, one driving the way the robot already moves, forward or
  back, then that order: several motions clear for the whole ``evade_time_s`` would otherwise
  swap forward and back from step to step as the estimates jitter, and a robot that reverses
  every step stands where it is). Contact is the discs' first touch, solved exactly for
  the straight motions (:func:`contact_time`) and on a grid of ``EVADE_SAMPLE_S`` along an arc
  (:func:`arc_contact_time`); an obstacle the robot already overlaps counts only while they
  close. A mover need not keep its velocity: a forklift turns at the end of its aisle, a person
  steps aside. So the motions are ranked with each obstacle's contact distance growing as
  ``reach + evade_spread |u| t`` (u its estimated velocity; 0: the velocity is kept, the
  prediction of the trigger, which stays exact): a motion that only grazes a mover's
  predicted path ranks below one that leaves it room to turn. A static obstacle (u = 0) keeps
  its reach. The arcs are a departure of this project's: with straight motions alone, a robot
  backing down a corridor from a walker who keeps coming is caught where the corridor ends.
  An evasion, once begun, goes on while some motion touches later than the command (up to
  ``evade_time_s``), whether or not a mover still threatens: a walker's track that jumps or
  slows for a scan would otherwise hand the robot back to a command that drives into them.
  (The caller passes the previous step's mode.)
- Detours. While route following detours a stalled robot (``fuzzynav.controllers.recovery``;
  the caller passes ``recovering``), TFLC drives to the detour point and the OAFLC is off (mode
  ``RECOVER``); the brake and evasion stay on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fuzzynav.controllers.oaflc import build_oaflc, oaflc_inputs
from fuzzynav.controllers.obstacles import ObstacleEstimates
from fuzzynav.controllers.tflc import build_tflc, tflc_inputs
from fuzzynav.controllers.zones import along_lateral, hull_contains_along, navigator_zones
from fuzzynav.fis import FuzzySystem, evaluate, take_rows
from fuzzynav.params import NAVIGATOR_PARAMS, ControllerLimits, ControllerParams, NavigatorScalars
from fuzzynav.robot import RobotParams

__all__ = [
    "EVADE_MOVER_MPS",
    "MODE_ARRIVED",
    "MODE_EVADE",
    "MODE_NAMES",
    "MODE_OAFLC",
    "MODE_RECOVER",
    "MODE_STOP",
    "MODE_TFLC",
    "FuzzyNavigator",
    "NavigatorInputs",
    "NavigatorOutput",
    "arc_contact_time",
    "contact_time",
]

MODE_TFLC, MODE_OAFLC, MODE_ARRIVED, MODE_STOP, MODE_EVADE, MODE_RECOVER = 0, 1, 2, 3, 4, 5
NEAR_FLOOR_M = 0.05  # clearances below this weigh as this in the blend [m]
EVADE_MOVER_MPS = 0.1  # an obstacle this fast or faster is a mover the robot may evade [m/s]
EVADE_SAMPLE_S = 0.05  # an evading arc's contact time is found on a grid of this [s]
MODE_NAMES = ("TFLC", "OAFLC", "ARRIVED", "STOP", "EVADE", "RECOVER")  # RECOVER: TFLC to a
# detour point


@dataclass(frozen=True)
class NavigatorOutput:
    wheel_speeds_mps: np.ndarray  # (B, 2) left, right [m/s]
    mode: np.ndarray  # (B,) int8, MODE_*
    obstacle: np.ndarray  # (B,) int, the slot OAFLC avoided, -1 under TFLC
    in_safe_zone: np.ndarray  # (B, K) bool
    in_avoiding_zone: np.ndarray  # (B, K) bool


@dataclass(frozen=True)
class NavigatorInputs:
    """What the zones decided and what each controller is fed, before any inference."""

    tflc: np.ndarray  # (B, 2) error angle [rad], distance to the waypoint [m]
    oaflc: np.ndarray | None  # (B, 3) V_o [m/s], P_o (passing side), theta_o [rad] of the
    # nearest obstacle in both zones; None if no episode engages
    oaflc_slots: np.ndarray | None  # (B, K, 3) the same for each slot in both zones, NaN elsewhere
    weight: np.ndarray  # (B, K) blending weight of each slot [1/m], 0 outside the avoiding zone
    engaged: np.ndarray  # (B,) bool, OAFLC drives
    obstacle: np.ndarray  # (B,) int, the nearest slot OAFLC is fed, -1 under TFLC
    in_safe_zone: np.ndarray  # (B, K) bool
    in_avoiding_zone: np.ndarray  # (B, K) bool


@dataclass(frozen=True)
class FuzzyNavigator(NavigatorScalars):
    """TFLC + OAFLC + zones for a batch of B controllers (one per episode, or one shared).

    The fuzzy systems and the tuned scalars (``NavigatorScalars``: gamma_m, horizon_s,
    pass_bias_m, pass_bearing_rad, obstacle_radius_m, swept_fraction, brake_time_s,
    brake_margin_m, evade_time_s, evade_speed_mps, evade_turn, evade_spread) may carry a
    leading B axis (one candidate controller per episode) or none (one controller for the whole
    batch).
    """

    tflc: FuzzySystem
    oaflc: FuzzySystem
    obstacle_speed_max_mps: float = ControllerLimits.obstacle_speed_max_mps  # V_omax, Eq. (12)
    robot_radius_m: float = RobotParams.radius_m  # R_p [m]
    track_width_m: float = RobotParams.track_width_m  # the evading arcs' turn rate [m]

    @staticmethod
    def from_params(
        params: ControllerParams,
        limits: ControllerLimits,
        robot: RobotParams | None = None,
    ) -> FuzzyNavigator:
        """The navigator of decoded parameters (a batch of them if they carry a P axis) on
        ``robot`` (default: the nominal one)."""
        robot = RobotParams() if robot is None else robot
        return FuzzyNavigator(
            tflc=build_tflc(params, limits),
            oaflc=build_oaflc(params, limits),
            obstacle_speed_max_mps=limits.obstacle_speed_max_mps,
            robot_radius_m=robot.radius_m,
            track_width_m=robot.track_width_m,
            **{p.name: np.asarray(getattr(params, p.name), dtype=float)
               for p in NAVIGATOR_PARAMS},
        )

    def inputs(
        self,
        pose: np.ndarray,
        speed_mps: np.ndarray,
        target_xy: np.ndarray,
        obstacles: ObstacleEstimates,
    ) -> NavigatorInputs:
        """The zone tests and what each controller would be fed (see :meth:`step`)."""
        return self._inputs(pose, speed_mps, target_xy, obstacles, *_body_frame(pose, obstacles))

    def _inputs(self, pose: np.ndarray, speed_mps: np.ndarray, target_xy: np.ndarray,
                obstacles: ObstacleEstimates, along: np.ndarray,
                lateral: np.ndarray) -> NavigatorInputs:
        """:meth:`inputs`, given the obstacles' (B, K) along and |lateral| [m] (step shares
        them with the brake)."""
        gamma = np.asarray(self.gamma_m, dtype=float)
        horizon = np.asarray(self.horizon_s, dtype=float)
        if gamma.ndim:
            gamma, horizon = gamma[:, None], horizon[:, None]  # (B, 1)
        r_o = np.asarray(self.obstacle_radius_m, dtype=float)
        kappa = np.asarray(self.swept_fraction, dtype=float)
        vx, vy = obstacles.velocity_xy[..., 0], obstacles.velocity_xy[..., 1]
        obstacle_speed = np.sqrt(vx * vx + vy * vy)  # (B, K) [m/s]
        robot_speed = np.maximum(speed_mps, 0.0)[:, None]
        radius, r1, x, r2, r2_avoid = navigator_zones(  # (B, K) each
            obstacles.radius_m, obstacle_speed, robot_speed, self.robot_radius_m, gamma, horizon,
            r_o[:, None] if r_o.ndim else r_o, kappa[:, None] if kappa.ndim else kappa,
            self.obstacle_speed_max_mps)
        safe = obstacles.valid & hull_contains_along(along, lateral, r1, x, r2)  # Eqs. (10)-(12)
        avoid = safe & hull_contains_along(along, lateral, r1, x, r2_avoid)
        engaged = avoid.any(axis=1)  # (B,)

        clearance = np.sqrt(along * along + lateral * lateral) - radius  # (B, K) [m]
        weight = np.where(avoid, 1.0 / np.maximum(clearance, NEAR_FLOOR_M), 0.0)  # (B, K)
        nearest = np.argmin(np.where(avoid, clearance, np.inf), axis=1)  # (B,)
        slots = o_in = None
        if engaged.any():
            rows, cols = np.nonzero(avoid)  # (N,) the pairs OAFLC is fed
            slots = np.full((*avoid.shape, 3), np.nan)
            slots[rows, cols] = self._oaflc_inputs(
                pose[rows], robot_speed[rows, 0], obstacles.centre_xy[rows, cols],
                obstacles.velocity_xy[rows, cols], rows)
            o_in = slots[np.arange(pose.shape[0]), nearest]
        return NavigatorInputs(
            tflc_inputs(pose, target_xy), o_in, slots, weight, engaged,
            np.where(engaged, nearest, -1), safe, avoid,
        )

    def _oaflc_inputs(self, pose: np.ndarray, speed_mps: np.ndarray, centre_xy: np.ndarray,
                      velocity_xy: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(N, 3) V_o, P_o on the passing side, theta_o (module docstring) of N obstacles seen
        from (N, 3) poses at (N,) speeds; ``rows`` picks each one's controller parameters."""

        def per_row(value: np.ndarray) -> np.ndarray:
            value = np.asarray(value, dtype=float)
            return value[rows] if value.ndim else value

        o = oaflc_inputs(pose, centre_xy, velocity_xy)
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        rx, ry = (centre_xy - pose[:, :2]).T  # [m]
        ux, uy = velocity_xy.T
        along, lateral = c * rx + s * ry, c * ry - s * rx  # body frame [m]
        wx = c * ux + s * uy - speed_mps  # relative velocity, body frame [m/s]
        wy = c * uy - s * ux
        ww = wx * wx + wy * wy
        t_close = np.clip(-(along * wx + lateral * wy) / np.where(ww > 0, ww, 1.0), 0.0,
                          per_row(self.horizon_s))  # time of the closest approach, within dt [s]
        side = np.where(lateral + wy * t_close + per_row(self.pass_bias_m) >= 0, 1.0, -1.0)
        p_o = o[:, 1]  # side +1: the obstacle passes on the robot's left
        least = per_row(self.pass_bearing_rad)
        o[:, 1] = np.where(np.abs(p_o) <= np.pi / 2, side * np.maximum(np.abs(p_o), least), p_o)
        return o

    def _brake(self, wheels: np.ndarray, obstacles: ObstacleEstimates, along: np.ndarray,
               lateral: np.ndarray) -> np.ndarray:
        """(B, 2) wheel speeds with the forward speed capped at the free travel ahead over
        ``brake_time_s``; the turning part (R - L) / 2 is kept, so the robot can still turn away.
        ``along`` and ``lateral`` (B, K) place the obstacles in the body frame [m]."""
        brake = np.asarray(self.brake_time_s, dtype=float)
        if not np.any(brake > 0):
            return wheels
        margin = np.asarray(self.brake_margin_m, dtype=float)
        margin = margin[:, None] if margin.ndim else margin
        reach = obstacles.radius_m + self.robot_radius_m  # centre distance at contact (B, K) [m]
        in_path = obstacles.valid & (along > 0) & (lateral < reach)  # lateral is |across| [m]
        # driving straight on, the discs would touch after this; stop ``margin`` short of it [m]
        travel = along - np.sqrt(np.maximum(reach * reach - lateral * lateral, 0.0)) - margin
        gap = np.where(in_path, travel, np.inf).min(axis=1)  # (B,) [m]
        with np.errstate(divide="ignore", invalid="ignore"):  # brake 0: no cap
            cap = np.where(brake > 0, np.maximum(gap, 0.0) / brake, np.inf)  # (B,) [m/s]
        forward = 0.5 * (wheels[:, 0] + wheels[:, 1])
        turn = 0.5 * (wheels[:, 1] - wheels[:, 0])
        forward = np.minimum(forward, cap)
        return np.stack([forward - turn, forward + turn], axis=1)

    def _evade(self, wheels: np.ndarray, pose: np.ndarray, speed_mps: np.ndarray,
               obstacles: ObstacleEstimates, evading: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """(B, 2) wheel speeds with evasion (module docstring), and (B,) bool: the episode
        evades (its wheels are then a straight motion or an arc). ``speed_mps`` (B,): V_p;
        ``evading`` (B,) bool: it evaded the step before."""
        t_e = np.asarray(self.evade_time_s, dtype=float)
        batch = wheels.shape[0]
        if not np.any(t_e > 0):
            return wheels, np.zeros(batch, bool)
        s_e = np.broadcast_to(np.asarray(self.evade_speed_mps, dtype=float), (batch,))
        c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]  # (B, 1)
        rx = obstacles.centre_xy[..., 0] - pose[:, None, 0]  # (B, K) [m]
        ry = obstacles.centre_xy[..., 1] - pose[:, None, 1]
        along, across = c * rx + s * ry, c * ry - s * rx  # body frame [m]
        ux, uy = obstacles.velocity_xy[..., 0], obstacles.velocity_xy[..., 1]  # (B, K) [m/s]
        u_along, u_across = c * ux + s * uy, c * uy - s * ux
        reach = obstacles.radius_m + self.robot_radius_m  # (B, K) [m]
        speed_k = np.sqrt(ux * ux + uy * uy)  # (B, K) [m/s]
        mover = obstacles.valid & (speed_k >= EVADE_MOVER_MPS)
        t_still = np.where(mover, contact_time(along, across, u_along, u_across, reach), np.inf)
        t_e = np.broadcast_to(t_e, (batch,))
        threat = (t_still.min(axis=1) < t_e) | (evading & (t_e > 0))  # (B,) a mover reaches
        # the robot standing still, or the evasion goes on
        if not threat.any():
            return wheels, threat
        forward = 0.5 * (wheels[:, 0] + wheels[:, 1])
        spread = np.broadcast_to(np.asarray(self.evade_spread, dtype=float), (batch,))
        grow = spread[:, None] * speed_k  # (B, K) how fast each reach grows [m/s]
        speeds = np.stack([forward, s_e, -s_e], axis=1)  # (B, 3) the straight motions [m/s]
        first = np.where(  # (B, 3, K) -> (B, 3)
            obstacles.valid[:, None, :],
            contact_time(along[:, None], across[:, None], u_along[:, None] - speeds[..., None],
                         u_across[:, None], reach[:, None], grow[:, None]),
            np.inf,
        ).min(axis=2)
        moves = np.repeat(speeds[..., None], 2, axis=2)  # (B, 3, 2) left, right [m/s]
        turn = np.broadcast_to(np.asarray(self.evade_turn, dtype=float), (batch,))
        if np.any(turn > 0):  # the four arcs; an episode without them: -inf, never chosen
            inner = s_e * (1.0 - turn)  # (B,) [m/s]
            # forward turning right, forward turning left, back turning left, back turning right
            arcs = np.moveaxis(np.array([[s_e, inner], [inner, s_e], [-s_e, -inner],
                                         [-inner, -s_e]]), -1, 0)  # (B, 4, 2) left, right [m/s]
            v_arc = 0.5 * (arcs[..., 0] + arcs[..., 1])
            w_arc = (arcs[..., 1] - arcs[..., 0]) / self.track_width_m  # (B, 4) [rad/s]
            t_arc = np.where(
                obstacles.valid[:, None, :],
                arc_contact_time(along[:, None], across[:, None], u_along[:, None],
                                 u_across[:, None], reach[:, None], v_arc[..., None],
                                 w_arc[..., None], float(t_e.max()), grow[:, None]),
                np.inf,
            ).min(axis=2)  # (B, 4) [s]
            first = np.concatenate([first, np.where(turn[:, None] > 0, t_arc, -np.inf)], axis=1)
            moves = np.concatenate([moves, arcs], axis=1)
        capped = np.minimum(first, t_e[:, None])  # (B, M) [s]
        tied = capped == capped.max(axis=1, keepdims=True)
        # (B, M) the motion keeps the robot's direction (a robot at rest has none)
        going = (np.sign(moves.sum(axis=2)) == np.sign(speed_mps)[:, None]) & (
            speed_mps != 0)[:, None]
        rank = 2 * tied + (tied & going)  # of the latest: the robot's direction first
        rank[:, 0] = 4 * tied[:, 0]  # the command wins any tie it is in
        best = np.argmax(rank, axis=1)  # of equal ranks the first: forward, back, the arcs
        evade = threat & (best > 0)
        chosen = moves[np.arange(batch), best]  # (B, 2) [m/s]
        return np.where(evade[:, None], chosen, wheels), evade

    def step(
        self,
        pose: np.ndarray,
        speed_mps: np.ndarray,
        target_xy: np.ndarray,
        arrived: np.ndarray,
        obstacles: ObstacleEstimates,
        prev_mode: np.ndarray | None = None,
        recovering: np.ndarray | None = None,
    ) -> NavigatorOutput:
        """Wheel speeds for one control step.

        Args:
            pose: (B, 3) estimated pose x, y [m], theta [rad].
            speed_mps: (B,) estimated forward speed V_p [m/s].
            target_xy: (B, 2) the current waypoint [m].
            arrived: (B,) bool, the goal is reached.
            obstacles: K perceived obstacle slots.
            prev_mode: (B,) int, the mode this step returned the step before (None: the
                first step), which evasion goes on from.
            recovering: (B,) bool, progress stalled and ``target_xy`` is a detour point
                (``fuzzynav.controllers.recovery``): TFLC drives it, the OAFLC is off; the
                brake and evasion stay on. None: nobody recovers.
        """
        along, lateral = _body_frame(pose, obstacles)
        fed = self._inputs(pose, speed_mps, target_xy, obstacles, along, lateral)
        engaged = fed.engaged if recovering is None else fed.engaged & ~recovering
        wheels = evaluate(self.tflc, fed.tflc)
        if fed.oaflc_slots is not None:
            rows, cols = np.nonzero(fed.in_avoiding_zone)  # every pair in both zones at once
            w = fed.weight[rows, cols]
            out = w[:, None] * evaluate(take_rows(self.oaflc, rows), fed.oaflc_slots[rows, cols])
            b = pose.shape[0]
            total = np.stack([np.bincount(rows, out[:, i], b) for i in range(2)], axis=1)
            norm = fed.weight.sum(axis=1, keepdims=True)
            wheels = np.where(engaged[:, None], total / np.where(norm > 0, norm, 1.0), wheels)
        wheels = self._brake(wheels, obstacles, along, lateral)
        evading = np.zeros(pose.shape[0], bool) if prev_mode is None else prev_mode == MODE_EVADE
        wheels, evade = self._evade(wheels, pose, speed_mps, obstacles, evading)
        wheels = np.where(arrived[:, None], 0.0, wheels)
        tracking = MODE_TFLC if recovering is None else np.where(recovering, MODE_RECOVER,
                                                                  MODE_TFLC)
        mode = np.where(arrived, MODE_ARRIVED, np.where(
            evade, MODE_EVADE, np.where(engaged, MODE_OAFLC, tracking)))
        return NavigatorOutput(
            wheels, mode.astype(np.int8), fed.obstacle, fed.in_safe_zone, fed.in_avoiding_zone
        )


def _body_frame(pose: np.ndarray, obstacles: ObstacleEstimates) -> tuple[np.ndarray, np.ndarray]:
    """(B, K) each obstacle centre's distance along the heading and |across| it [m]."""
    return along_lateral(obstacles.centre_xy, pose[:, None, :2], pose[:, None, 2])


def arc_contact_time(along: np.ndarray, across: np.ndarray, u_along: np.ndarray,
                     u_across: np.ndarray, reach: np.ndarray, v_mps: np.ndarray,
                     omega_radps: np.ndarray, horizon_s: float,
                     grow_mps: np.ndarray | float = 0.0) -> np.ndarray:
    """When the robot, driving an arc of speed ``v_mps`` and turn rate ``omega_radps`` from
    the origin of its body frame, first touches an obstacle at (along, across) [m] moving at
    (u_along, u_across) [m/s] in that frame, at centre distance ``reach + grow_mps t`` [m]:
    the first time on the grid ``EVADE_SAMPLE_S, 2 EVADE_SAMPLE_S, ...`` up to ``horizon_s``
    at which the discs touch and close (their distance less ``grow_mps t`` shrank since the
    grid's previous time), else ``inf``. Broadcasts its arguments."""
    n = max(int(math.ceil(horizon_s / EVADE_SAMPLE_S - 1e-9)), 1)
    t = EVADE_SAMPLE_S * np.arange(n + 1)  # (S + 1,) [s]
    v, w = np.asarray(v_mps)[..., None], np.asarray(omega_radps)[..., None]
    turn = w * t  # (..., S + 1) [rad], the robot's path once per arc, not per obstacle
    straight = np.abs(w) < 1e-9
    w_safe = np.where(straight, 1.0, w)
    x = np.where(straight, v * t, v * np.sin(turn) / w_safe)  # the robot's path [m]
    y = np.where(straight, 0.0, v * (1.0 - np.cos(turn)) / w_safe)
    dx = np.asarray(along)[..., None] + np.asarray(u_along)[..., None] * t - x
    dy = np.asarray(across)[..., None] + np.asarray(u_across)[..., None] * t - y
    gap = np.sqrt(dx * dx + dy * dy) - np.asarray(grow_mps)[..., None] * t  # (..., S + 1) [m]
    hit = (gap[..., 1:] <= np.asarray(reach)[..., None]) & (gap[..., 1:] < gap[..., :-1])
    return np.where(hit.any(axis=-1), t[1 + np.argmax(hit, axis=-1)], np.inf)


def contact_time(along: np.ndarray, across: np.ndarray, w_along: np.ndarray,
                 w_across: np.ndarray, reach: np.ndarray,
                 grow_mps: np.ndarray | float = 0.0) -> np.ndarray:
    """When two discs first touch: an obstacle at (along, across) from the robot [m], moving
    relative to it at (w_along, w_across) [m/s], touches at centre distance ``reach + grow_mps
    t`` [m] (``grow_mps`` >= 0: a reach that grows as the obstacle's possible turns do).

    The least root of |p + w t| = reach + g t, t >= 0 (``inf``: never; 0: they overlap and
    close), a root of q2 t^2 + 2 q1 t + q0 with q0 = |p|^2 - reach^2, q1 = p.w - reach g and
    q2 = |w|^2 - g^2. Written as q0 / (-q1 + sqrt(q1^2 - q2 q0)), which does not cancel as the
    textbook root does. Discs apart touch when they close (q1 < 0) fast enough (q1^2 >= q2 q0),
    or whenever the reach outgrows their relative speed (q2 < 0). With g = 0 every step is the
    exact contact of discs at fixed reach, bit for bit.
    """
    q0 = along * along + across * across - reach * reach  # > 0: apart
    q1 = along * w_along + across * w_across - reach * grow_mps  # < 0: closing
    q2 = w_along * w_along + w_across * w_across - grow_mps * grow_mps
    disc = q1 * q1 - q2 * q0
    closing = ((q1 < 0.0) & (disc >= 0.0)) | ((q2 < 0.0) & (q0 > 0.0))
    t = np.divide(q0, np.sqrt(np.maximum(disc, 0.0)) - q1, out=np.zeros(np.shape(closing)),
                  where=closing & (q0 > 0.0))  # the denominator is > 0 there
    return np.where(closing, t, np.inf)
