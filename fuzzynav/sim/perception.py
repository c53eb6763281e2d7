"""Perception: one lidar scan plus the estimated pose -> K tracked obstacle circles.

This module imports numpy alone: the deployable runtime calls :func:`perceive` on the robot with
B = 1, exactly as the simulator does for a batch.

Per scan:

1. A beam returns only if its range is finite and in ``[range_min, range_max)``; ``+inf``,
   ``-inf`` and ``nan`` (REP 117 and driver conventions) are no return. (Telling an invalid
   scan from a free one is the runtime's job: ``fuzzynav.runtime``.) The beam angles must be
   finite and go counter-clockwise within one turn; the angular beam step is the scan's own
   (:func:`beam_step`: ``2 pi / R`` for a full turn, the real step for a lidar that covers less),
   and a scan that covers less than a turn does not wrap round from its last beam to its first.
2. Returns are projected to the world frame with the ESTIMATED pose (the lidar sits at the
   robot's centre). Consecutive returns belong to one cluster unless they are farther apart than
   ``break_distance_m + break_angle_factor * range * angle_step``; up to ``max_gap_beams``
   missing beams inside a cluster are bridged (dropouts do not split an obstacle). The scan is
   circular: a cluster may span the last and the first beams.
3. Clusters longer than ``structure_extent_m`` (walls, racks) are cut into pieces no longer than
   ``2 * max_radius_m`` (distance from the cluster's first point), so a wall becomes a chain of
   circles of bounded radius. A shorter cluster (a person, a pallet, a large drum) is one piece,
   sized whole up to ``max_object_radius_m``: capping it at the wall pieces' radius made an
   obstacle of 0.58 m two circles of 0.5 m, smaller than it is, each.
4. Each piece becomes a circle: the half chord ``h`` of its end points (plus half a beam step)
   and the range ``rho`` of its nearest return give the radius of the circle that a sensor at
   ``rho + r`` from its centre would see with that chord, ``h = r sqrt(rho^2 + 2 rho r) /
   (rho + r)`` (solved by fixed-point iteration) within ``[min_radius_m, max_radius_m]`` for a
   piece of structure and ``[min_radius_m, max_object_radius_m]`` for a whole cluster; the
   centre lies ``r`` beyond the nearest return along its beam. The chord of a whole object's
   end returns falls short of its tangents (a disc of 0.6 m read 0.525 m at 1 m, one of 0.25 m
   0.234 m), so its radius is at least that of the disc seen between tangents ``phi`` apart,
   the angle between the end returns plus one beam step (each end return lies on average half
   a step inside its tangent): ``r = rho sin(phi/2) / (1 - sin(phi/2))``, from ``sin(phi/2) =
   r / (rho + r)``; within 1 % of the true radius at 1-6 m. The K nearest pieces are the
   detections.
5. Detections are associated with the previous scan's tracks (fixed K slots) by greedy nearest
   neighbour within ``gate_m`` of each track's predicted centre.
6. Each track's centre and velocity are a constant-velocity Kalman filter (per axis, white
   acceleration of std ``accel_noise_mps2``, centre measurements of std ``centre_noise_std_m``)
   over the (possibly irregular) time between its scans; a new track starts at its detection
   with velocity 0 of std ``initial_speed_std_mps``. The fitted centre of a partly seen disc
   moves by a centimetre or two from scan to scan; differencing it gave a static obstacle
   0.1-0.2 m/s of apparent speed, and the filter's velocity is a least-squares slope over the
   track's history instead. Because centres are in the world frame of the estimated pose, the
   robot's own motion is already compensated. Pieces of clusters longer than
   ``structure_extent_m`` (walls, racks) are static structure: centre as detected, velocity
   zero. Tracks not seen in a scan are dropped.

Shape letters: B episodes, R beams, K track slots.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fuzzynav.controllers.obstacles import ObstacleEstimates
from fuzzynav.sim._trig import cos_sin
from fuzzynav.sim.backend import resolve_backend

__all__ = ["PERCEIVE", "Detections", "PerceptionParams", "TrackState", "beam_step", "detect",
           "perceive"]


@dataclass(frozen=True)
class PerceptionParams:
    """Constants of the scan-to-obstacles pipeline."""

    n_slots: int = 10  # K, obstacle track slots
    range_min_m: float = 0.15  # returns below this are invalid [m]
    range_max_m: float = 12.0  # returns at or beyond this are no return [m]
    max_gap_beams: int = 2  # missing beams bridged inside one cluster
    break_distance_m: float = 0.15  # neighbouring returns farther apart start a new cluster [m]
    break_angle_factor: float = 3.0  # ... plus this many times range * beam step [-]
    min_radius_m: float = 0.05  # smallest circle fitted to a cluster [m]
    max_radius_m: float = 0.5  # largest circle of a chain along structure [m]
    max_object_radius_m: float = 1.0  # largest circle of a cluster shorter than structure [m]
    structure_extent_m: float = 2.3  # clusters longer than this are static structure [m]: longer
    # than any mover (a forklift is 2 m), whose velocity would otherwise be held at zero
    gate_m: float = 0.5  # association gate around a track's predicted centre [m]
    centre_noise_std_m: float = 0.03  # std of a fitted centre, per axis [m]
    accel_noise_mps2: float = 0.15  # std of an obstacle's acceleration, per axis [m/s^2]
    initial_speed_std_mps: float = 0.3  # std of a new track's velocity, per axis [m/s]
    max_speed_mps: float = 2.0  # estimated speeds are clipped to this [m/s]

    def __post_init__(self) -> None:
        if int(self.n_slots) != self.n_slots or self.n_slots < 1:
            raise ValueError("perception.n_slots must be an integer >= 1")
        if int(self.max_gap_beams) != self.max_gap_beams or self.max_gap_beams < 0:
            raise ValueError("perception.max_gap_beams must be an integer >= 0")
        for name in ("range_min_m", "break_distance_m", "min_radius_m", "gate_m",
                     "centre_noise_std_m", "accel_noise_mps2",
                     "initial_speed_std_mps", "max_speed_mps", "structure_extent_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"perception.{name} must be > 0")
        if not self.range_max_m > self.range_min_m:
            raise ValueError("perception.range_max_m must be greater than range_min_m")
        for name in ("max_radius_m", "max_object_radius_m"):
            if not getattr(self, name) >= self.min_radius_m:
                raise ValueError(f"perception.{name} must be >= min_radius_m")
        if self.break_angle_factor < 0:
            raise ValueError("perception.break_angle_factor must be >= 0")


@dataclass(frozen=True)
class TrackState:
    """K obstacle tracks per episode, carried from scan to scan."""

    centre_xy: np.ndarray  # (B, K, 2) world frame [m]
    radius_m: np.ndarray  # (B, K) [m]
    velocity_xy: np.ndarray  # (B, K, 2) world frame [m/s]
    cov: np.ndarray  # (B, K, 3) Kalman covariance per axis: var p [m^2], cov p v [m^2/s], var v
    t_last_s: np.ndarray  # (B, K) time of the scan that last updated the track [s]
    n_updates: np.ndarray  # (B, K) int, scans the track has been seen in
    structure: np.ndarray  # (B, K) bool, part of a wall or rack (velocity held at zero)
    valid: np.ndarray  # (B, K) bool

    @staticmethod
    def empty(batch: int, slots: int) -> TrackState:
        return TrackState(
            centre_xy=np.zeros((batch, slots, 2)),
            radius_m=np.zeros((batch, slots)),
            velocity_xy=np.zeros((batch, slots, 2)),
            cov=np.zeros((batch, slots, 3)),
            t_last_s=np.zeros((batch, slots)),
            n_updates=np.zeros((batch, slots), dtype=np.int64),
            structure=np.zeros((batch, slots), dtype=bool),
            valid=np.zeros((batch, slots), dtype=bool),
        )

    def estimates(self) -> ObstacleEstimates:
        """The tracks as the controllers' input contract."""
        v = self.valid
        return ObstacleEstimates(
            centre_xy=np.where(v[..., None], self.centre_xy, 0.0),
            radius_m=np.where(v, self.radius_m, 0.0),
            velocity_xy=np.where(v[..., None], self.velocity_xy, 0.0),
            valid=v.copy(),
        )


@dataclass(frozen=True)
class Detections:
    """The K nearest circles of one scan, nearest first."""

    centre_xy: np.ndarray  # (B, K, 2) world frame [m]
    radius_m: np.ndarray  # (B, K) [m]
    range_m: np.ndarray  # (B, K) range of the nearest return [m]; inf in empty slots
    structure: np.ndarray  # (B, K) bool
    valid: np.ndarray  # (B, K) bool


def perceive(
    params: PerceptionParams,
    state: TrackState,
    ranges_m: np.ndarray,
    angles_rad: np.ndarray,
    est_pose: np.ndarray,
    t_s: float | np.ndarray,
    *,
    backend: str | None = None,
) -> tuple[TrackState, ObstacleEstimates]:
    """Update the tracks with one scan.

    Args:
        params: pipeline constants; ``params.n_slots`` must equal the state's K.
        state: tracks after the previous scan (``TrackState.empty`` before the first).
        ranges_m: (B, R) scan [m]; non-finite or out-of-range entries are no return.
        angles_rad: (B, R) or (R,) beam angles, counter-clockwise in the body frame [rad].
        est_pose: (B, 3) estimated pose at the scan, x [m], y [m], theta [rad].
        t_s: scan time [s], a scalar or (B,); it must increase from scan to scan.
        backend: the implementation of :func:`detect` (None: automatic).

    Returns:
        (new_state, estimates).
    """
    return PERCEIVE[resolve_backend(backend)](params, state, ranges_m, angles_rad, est_pose,
                                              t_s)


def _perceive_with(backend: str) -> Callable[..., tuple[TrackState, ObstacleEstimates]]:
    """:func:`perceive` of one resolved backend (``PERCEIVE``)."""

    def perceive_(params: PerceptionParams, state: TrackState, ranges_m: np.ndarray,
                  angles_rad: np.ndarray, est_pose: np.ndarray, t_s: float | np.ndarray
                  ) -> tuple[TrackState, ObstacleEstimates]:
        _check_scan(ranges_m)
        det = detect_(params, ranges_m, angles_rad, est_pose)
        _check_slots(state, det)
        t = np.broadcast_to(np.asarray(t_s, dtype=float), (est_pose.shape[0],))
        new = associate(params, state, det, t)
        return new, new.estimates()

    detect_, associate = _DETECT[backend], _ASSOCIATE[backend]

    return perceive_


_FULL_TURN_RTOL = 1e-6  # angles whose mean step is 2 pi / R to this relative tolerance: a full turn


def beam_step(angles_rad: np.ndarray) -> np.ndarray:
    """(B,) angular step between neighbouring beams [rad] of (R,) or (B, R) beam angles.

    The angles must be finite and go counter-clockwise (each step in [0, 2 pi) modulo a turn,
    as ``scan.angles`` of an RPLIDAR or ``angle_min + k * angle_increment``), within one turn.
    The step is the mean over the scan's span, ``(a[R-1] - a[0] mod 2 pi) / (R - 1)``; where that
    is a full turn's ``2 pi / R`` (to ``_FULL_TURN_RTOL``, as for the simulator's evenly spaced
    beams) it is exactly ``2 pi / R``, so full-turn results do not depend on the rounding of the
    angles. A single beam has the step of a full turn.

    Raises:
        ValueError: no beams, a non-finite angle, or angles that turn back or wrap round twice.
    """
    a = np.atleast_2d(np.asarray(angles_rad, dtype=float))  # (B or 1, R)
    n_beams = a.shape[1]
    if n_beams == 0:
        raise ValueError("empty scan: no beams")
    if not np.isfinite(a).all():
        raise ValueError("beam angles must be finite (drop beams whose angle is unknown)")
    turn = 2.0 * math.pi
    full = np.full(a.shape[0], turn / n_beams)
    if n_beams == 1:
        return full
    steps = np.mod(np.diff(a, axis=1), turn)  # (B, R - 1), each in [0, 2 pi)
    if np.any(steps.sum(axis=1) > turn * (1.0 + 1e-9)):
        raise ValueError("beam angles must go counter-clockwise in order, within one turn "
                         "(reverse a clockwise scan)")
    mean = np.mod(a[:, -1] - a[:, 0], turn) / (n_beams - 1)  # (B,)
    if np.any(mean <= 0.0):
        raise ValueError("beam angles must span more than one direction")
    return np.where(np.abs(mean * n_beams / turn - 1.0) <= _FULL_TURN_RTOL, full, mean)


def detect(params: PerceptionParams, ranges_m: np.ndarray, angles_rad: np.ndarray,
           est_pose: np.ndarray, backend: str | None = None) -> Detections:
    """Steps 1-4 of the module docstring: the K nearest circles of one scan.

    ``backend``: ``"numpy"`` (the reference), ``"numba"`` (the same algorithm compiled) or None
    for automatic (``fuzzynav.sim.backend``).

    Raises:
        ValueError: an empty scan, or beam angles :func:`beam_step` refuses.
    """
    _check_scan(ranges_m)
    return _DETECT[resolve_backend(backend)](params, ranges_m, angles_rad, est_pose)


def _check_scan(ranges_m: np.ndarray) -> None:
    if np.ndim(ranges_m) != 2 or np.shape(ranges_m)[1] == 0:
        raise ValueError(f"ranges must be (B, R) with R >= 1 beams, got shape {np.shape(ranges_m)}")


def _detect_numba(params: PerceptionParams, ranges_m: np.ndarray, angles_rad: np.ndarray,
                  est_pose: np.ndarray) -> Detections:
    from fuzzynav.sim import _numba

    step_b = beam_step(angles_rad)  # (B,) or (1,) [rad]
    c, r, rho, s, v = _numba.detect(params, ranges_m, angles_rad, est_pose, step_b)
    return Detections(centre_xy=c, radius_m=r, range_m=rho, structure=s, valid=v)


def _detect_numpy(params: PerceptionParams, ranges_m: np.ndarray, angles_rad: np.ndarray,
                  est_pose: np.ndarray) -> Detections:
    step_b = beam_step(angles_rad)  # (B,) or (1,) [rad]
    batch, n_beams = ranges_m.shape
    k_slots = int(params.n_slots)
    angles = np.broadcast_to(angles_rad, (batch, n_beams))
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(ranges_m) & (ranges_m >= params.range_min_m) & (
            ranges_m < params.range_max_m)  # (B, R)
    r = np.where(valid, ranges_m, 0.0)
    ca, sa = cos_sin(angles_rad)  # (R,) or (B, R) body-frame directions
    ct, st = np.cos(est_pose[:, 2:3]), np.sin(est_pose[:, 2:3])  # (B, 1)
    px = est_pose[:, 0:1] + r * (ca * ct - sa * st)  # (B, R) world-frame return [m]
    py = est_pose[:, 1:2] + r * (sa * ct + ca * st)
    step = np.broadcast_to(step_b, (batch,))[:, None]  # (B, 1) beam step [rad]

    # Step 2: link each return to the previous return within max_gap_beams + 1 beams.
    prev = np.full((batch, n_beams), -1)
    for s in range(params.max_gap_beams + 1, 0, -1):  # nearest predecessor wins: it is last
        cand = np.roll(valid, s, axis=1)
        prev = np.where(cand, (np.arange(n_beams) - s) % n_beams, prev)
    has_prev = valid & (prev >= 0) & (prev != np.arange(n_beams))
    j = np.maximum(prev, 0)
    pj_x = np.take_along_axis(px, j, axis=1)
    pj_y = np.take_along_axis(py, j, axis=1)
    rj = np.take_along_axis(r, j, axis=1)
    dang = np.abs((angles - np.take_along_axis(angles, j, axis=1) + math.pi)
                  % (2.0 * math.pi) - math.pi)  # (B, R) [rad]
    limit = params.break_distance_m + params.break_angle_factor * np.minimum(r, rj) * dang
    gx, gy = px - pj_x, py - pj_y  # (B, R) from the predecessor [m]
    link = has_prev & (dang <= (params.max_gap_beams + 1.5) * step) & (
        np.sqrt(gx * gx + gy * gy) <= limit)  # sqrt, not hypot: the compiled kernel's 2 ns
    start = valid & ~link  # (B, R) first return of a cluster

    # Rotate each scan to begin at a cluster start so that clusters are contiguous runs.
    shift = np.where(start.any(axis=1), np.argmax(start, axis=1), 0)  # (B,)
    order = (np.arange(n_beams)[None, :] + shift[:, None]) % n_beams  # (B, R)
    valid_o = np.take_along_axis(valid, order, axis=1)
    start_o = np.take_along_axis(start, order, axis=1)
    first_valid = np.argmax(valid_o, axis=1)
    start_o[np.arange(batch), first_valid] |= valid_o[np.arange(batch), first_valid]  # rings

    empty = Detections(centre_xy=np.zeros((batch, k_slots, 2)), radius_m=np.zeros((batch, k_slots)),
                       range_m=np.full((batch, k_slots), np.inf),
                       structure=np.zeros((batch, k_slots), bool),
                       valid=np.zeros((batch, k_slots), bool))
    if not valid_o.any():
        return empty
    sel = valid_o  # flatten the returns in scan order, episode-major
    ep = np.broadcast_to(np.arange(batch)[:, None], (batch, n_beams))[sel]  # (n,)
    fr = np.take_along_axis(r, order, axis=1)[sel]
    fx = np.take_along_axis(px, order, axis=1)[sel]
    fy = np.take_along_axis(py, order, axis=1)[sel]
    fstart = start_o[sel]
    n = fr.shape[0]
    cluster = np.cumsum(fstart) - 1  # (n,)
    c_first = np.flatnonzero(fstart)  # (C,)

    # Step 3: structure in pieces of at most 2 * max_radius from the cluster's first point
    # (made monotone); a shorter cluster is one piece.
    gx, gy = fx - fx[c_first][cluster], fy - fy[c_first][cluster]
    d0 = np.sqrt(gx * gx + gy * gy)  # (n,) from the cluster's first point [m]
    big = 4.0 * params.range_max_m + 1.0
    reach = np.maximum.accumulate(d0 + cluster * big) - cluster * big  # (n,)
    c_last = np.append(c_first[1:], n) - 1
    extent = reach[c_last]  # (C,) [m]
    long = extent[cluster] > params.structure_extent_m  # (n,) the return's cluster is structure
    piece_no = np.where(long, np.floor(reach / (2.0 * params.max_radius_m)), 0.0)
    p_start = fstart.copy()
    p_start[1:] |= piece_no[1:] != piece_no[:-1]
    p_first = np.flatnonzero(p_start)  # (Q,)
    p_last = np.append(p_first[1:], n) - 1
    piece = np.cumsum(p_start) - 1  # (n,)

    # Step 4: a circle per piece.
    rho = np.minimum.reduceat(fr, p_first)  # (Q,) [m]
    idx = np.arange(n)
    near = np.minimum.reduceat(np.where(fr == rho[piece], idx, n), p_first)  # (Q,)
    ex0, ey0 = est_pose[ep[near], 0], est_pose[ep[near], 1]  # sensor position
    ux, uy = (fx[near] - ex0) / rho, (fy[near] - ey0) / rho
    chord_x, chord_y = fx[p_last] - fx[p_first], fy[p_last] - fy[p_first]  # (Q,) [m]
    h = 0.5 * np.sqrt(chord_x * chord_x + chord_y * chord_y) + 0.5 * rho * step[ep[near], 0]
    struct = long[p_first]  # (Q,)
    cap = np.where(struct, params.max_radius_m, params.max_object_radius_m)  # (Q,) [m]
    rad = np.clip(h, params.min_radius_m, cap)
    for _ in range(3):
        rad = h * (rho + rad) / np.sqrt(rho * rho + 2.0 * rho * rad)
    ax, ay = fx[p_first] - ex0, fy[p_first] - ey0
    bx, by = fx[p_last] - ex0, fy[p_last] - ey0
    span = np.arctan2(np.abs(ax * by - ay * bx), ax * bx + ay * by)  # (Q,) [rad]
    sin_half = np.sin(0.5 * (span + step[ep[near], 0]))  # (Q,) > 0
    filled = rho * sin_half / np.maximum(1.0 - sin_half, rho * sin_half / cap)
    rad = np.where(struct, rad, np.maximum(rad, filled))
    rad = np.clip(rad, params.min_radius_m, cap)
    cx, cy = fx[near] + rad * ux, fy[near] + rad * uy

    # The K nearest pieces of each episode, nearest first (stable: scan order breaks ties).
    q_ep = ep[p_first]  # (Q,)
    counts = np.bincount(q_ep, minlength=batch)
    offset = np.concatenate([[0], np.cumsum(counts)[:-1]])
    local = np.arange(q_ep.shape[0]) - offset[q_ep]
    width = max(int(counts.max()), k_slots)
    dist = np.full((batch, width), np.inf)
    dist[q_ep, local] = rho
    glob = np.zeros((batch, width), dtype=np.int64)
    glob[q_ep, local] = np.arange(q_ep.shape[0])
    pick = np.argsort(dist, axis=1, kind="stable")[:, :k_slots]  # (B, K)
    ok = np.isfinite(np.take_along_axis(dist, pick, axis=1))
    g = np.take_along_axis(glob, pick, axis=1)
    return Detections(
        centre_xy=np.where(ok[..., None], np.stack([cx[g], cy[g]], axis=-1), 0.0),
        radius_m=np.where(ok, rad[g], 0.0),
        range_m=np.where(ok, rho[g], np.inf),
        structure=ok & struct[g],
        valid=ok,
    )


def _associate(params: PerceptionParams, state: TrackState, det: Detections,
               t: np.ndarray, backend: str | None = None) -> TrackState:
    """Steps 5-6: match detections to tracks, update slots and velocities.

    ``backend`` as for :func:`detect`; the numba kernel is :func:`_associate_numpy` compiled.
    """
    _check_slots(state, det)
    return _ASSOCIATE[resolve_backend(backend)](params, state, det, t)


def _check_slots(state: TrackState, det: Detections) -> None:
    if state.valid.shape != det.valid.shape:
        raise ValueError(f"perception state has shape {state.valid.shape}, scan needs "
                         f"{det.valid.shape}")


def _associate_numba(params: PerceptionParams, state: TrackState, det: Detections,
                     t: np.ndarray) -> TrackState:
    from fuzzynav.sim import _numba

    return TrackState(*_numba.associate(params, state, det, t))


def _associate_numpy(params: PerceptionParams, state: TrackState, det: Detections,
                     t: np.ndarray) -> TrackState:
    """The numpy reference of :func:`_associate`."""
    batch, k = det.valid.shape
    rows = np.arange(batch)
    dt_track = t[:, None] - state.t_last_s  # (B, K) [s]
    predicted = state.centre_xy + state.velocity_xy * np.maximum(dt_track, 0.0)[..., None]
    diff = predicted[:, :, None, :] - det.centre_xy[:, None, :, :]  # (B, K tracks, K dets, 2)
    cost = np.sqrt(diff[..., 0] ** 2 + diff[..., 1] ** 2)  # (B, K, K) [m]
    allowed = state.valid[:, :, None] & det.valid[:, None, :] & (cost <= params.gate_m)
    cost = np.where(allowed, cost, np.inf)
    track_of_det = np.full((batch, k), -1)  # (B, K dets)
    for _ in range(k):
        flat = cost.reshape(batch, k * k)
        best = np.argmin(flat, axis=1)
        ok = np.isfinite(flat[rows, best])
        if not ok.any():
            break
        ti, di = best // k, best % k
        track_of_det[rows[ok], di[ok]] = ti[ok]
        cost[rows[ok], ti[ok], :] = np.inf
        cost[rows[ok], :, di[ok]] = np.inf

    matched = track_of_det >= 0  # (B, K dets)
    taken = np.zeros((batch, k), dtype=bool)  # slots kept by matched tracks
    taken[np.nonzero(matched)[0], track_of_det[matched]] = True
    free_order = np.argsort(taken, axis=1, kind="stable")  # free slots first, in slot order
    new_det = det.valid & ~matched
    new_rank = np.cumsum(new_det, axis=1) - 1
    slot = np.where(matched, track_of_det,
                    np.take_along_axis(free_order, np.maximum(new_rank, 0), axis=1))  # (B, K)

    ti = np.maximum(track_of_det, 0)
    old_c = state.centre_xy[rows[:, None], ti]  # (B, K dets, 2)
    old_v = state.velocity_xy[rows[:, None], ti]
    old_p = state.cov[rows[:, None], ti]  # (B, K dets, 3)
    old_n = state.n_updates[rows[:, None], ti]
    dt = np.maximum(t[:, None] - state.t_last_s[rows[:, None], ti], 0.0)  # (B, K dets) [s]
    q = params.accel_noise_mps2 ** 2
    r_meas = params.centre_noise_std_m ** 2
    # Predict, x' = F x and P' = F P F^T + Q with F = [[1, dt], [0, 1]] and the discrete white
    # acceleration Q = q [[dt^4 / 4, dt^3 / 2], [dt^3 / 2, dt^2]].
    dt2 = dt * dt
    p_pp = old_p[..., 0] + 2.0 * dt * old_p[..., 1] + dt2 * old_p[..., 2] + q * dt2 * dt2 / 4.0
    p_pv = old_p[..., 1] + dt * old_p[..., 2] + q * dt2 * dt / 2.0
    p_vv = old_p[..., 2] + q * dt2
    gain_p = p_pp / (p_pp + r_meas)  # (B, K dets) Kalman gains of an update
    gain_v = p_pv / (p_pp + r_meas)  # [1/s]
    innov = det.centre_xy - (old_c + old_v * dt[..., None])  # (B, K dets, 2) [m]
    c_kf = det.centre_xy - (1.0 - gain_p[..., None]) * innov
    v = old_v + gain_v[..., None] * innov
    p_new = np.stack([(1.0 - gain_p) * p_pp, (1.0 - gain_p) * p_pv, p_vv - gain_v * p_pv],
                     axis=-1)
    speed = np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1])
    v = v * np.minimum(1.0, params.max_speed_mps / np.maximum(speed, 1e-300))[..., None]
    keep = matched & ~det.structure  # (B, K dets) filtered tracks
    centre = np.where(keep[..., None], c_kf, det.centre_xy)
    v = np.where(keep[..., None], v, 0.0)
    p_start = np.array([r_meas, 0.0, params.initial_speed_std_mps ** 2])
    p_new = np.where(keep[..., None], p_new, p_start)
    n_upd = np.where(matched, old_n + 1, 1)

    out = TrackState.empty(batch, k)
    b_idx, d_idx = np.nonzero(det.valid)
    s_idx = slot[b_idx, d_idx]
    out.centre_xy[b_idx, s_idx] = centre[b_idx, d_idx]
    out.radius_m[b_idx, s_idx] = det.radius_m[b_idx, d_idx]
    out.velocity_xy[b_idx, s_idx] = v[b_idx, d_idx]
    out.cov[b_idx, s_idx] = p_new[b_idx, d_idx]
    out.t_last_s[b_idx, s_idx] = t[b_idx]
    out.n_updates[b_idx, s_idx] = n_upd[b_idx, d_idx]
    out.structure[b_idx, s_idx] = det.structure[b_idx, d_idx]
    out.valid[b_idx, s_idx] = True
    return out


# backend -> :func:`perceive` of that backend (``fuzzynav.sim.kernels`` picks one per rollout)
_DETECT = {"numpy": _detect_numpy, "numba": _detect_numba}
_ASSOCIATE = {"numpy": _associate_numpy, "numba": _associate_numba}
PERCEIVE = {name: _perceive_with(name) for name in _DETECT}
