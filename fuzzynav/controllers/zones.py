"""The safe zone and the avoiding zone (Eqs. 10-15).

Both zones are the convex hull of two discs: the robot's disc ``(P, R1)`` with
``R1 = R_o + R_p + gamma`` (Eq. 10), and a disc of radius ``R2`` whose centre lies ``X = V_p dt``
ahead along the robot's heading (Eq. 11). The safe zone takes ``R2 = V_omax dt`` (Eq. 12), the
avoiding zone ``R2' = V_o dt`` (Eq. 14). An obstacle is in a zone when its centre is (``R1``
already contains the obstacle's radius).

The navigator can grow the second disc by ``kappa R1`` (``swept_fraction``; 0, the paper's zone,
in the baseline). With the paper's radii a static obstacle's avoiding zone (``R2' = 0``) narrows
to the single point X ahead, so an obstacle a little off the robot's line is only caught when it
is near; ``kappa = 1`` carries the whole robot-plus-obstacle disc forward to the predicted
position and makes the zone the region the robot sweeps in ``dt``. The tuner chooses.

The hull of two discs is the union of the discs interpolated between them,
``disc(c1 + s (c2 - c1), r1 + s (r2 - r1))`` for ``s`` in [0, 1]; the point test minimises that
convex distance in closed form.

Area. With ``d = r2 - r1`` and ``X > |d|`` the exact area is

    A = r1^2 (pi - psi) + r2^2 psi + (r1 + r2) sqrt(X^2 - d^2),   psi = arccos(-d / X),

where ``psi`` is the angle between the axis and the radius to a tangent point. The paper's
Eqs. (13) and (15) print ``arccos(sqrt(X^2 - d^2) / X)`` (that is ``arcsin(|d| / X)``) in place of
``pi - psi`` and ``1 - ...`` in place of ``psi``; they do not hold (with ``d = 0`` they give
``r^2 + 2 r X`` instead of ``pi r^2 + 2 r X``), so the exact geometry is used and the tests check
it against a Monte Carlo estimate. Degenerate cases: ``X = 0`` or ``|d| >= X`` (one disc inside
the other): the zone is the larger disc.
"""

from __future__ import annotations

import numpy as np

__all__ = ["along_lateral", "hull_area", "hull_contains", "hull_contains_along", "navigator_zones",
           "zone_radii"]


def zone_radii(
    obstacle_radius_m: np.ndarray,
    robot_radius_m: float,
    gamma_m: np.ndarray,
    robot_speed_mps: np.ndarray,
    horizon_s: np.ndarray,
    second_speed_mps: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """R1 (Eq. 10), X (Eq. 11) and R2 = speed * dt (Eqs. 12 and 14), broadcast together."""
    r1 = obstacle_radius_m + robot_radius_m + gamma_m  # Eq. (10)
    x = robot_speed_mps * horizon_s  # Eq. (11)
    r2 = second_speed_mps * horizon_s  # Eq. (12) with V_omax, Eq. (14) with V_o
    return r1, x, r2


def navigator_zones(
    perceived_radius_m: np.ndarray,
    obstacle_speed_mps: np.ndarray,
    robot_speed_mps: np.ndarray,
    robot_radius_m: float,
    gamma_m: np.ndarray,
    horizon_s: np.ndarray,
    obstacle_radius_m: np.ndarray,
    swept_fraction: np.ndarray,
    obstacle_speed_max_mps: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The zones the navigator tests an obstacle against, all broadcast together.

    The obstacle counts with the larger of its perceived radius and ``obstacle_radius_m``
    (R_o); the second disc grows by ``swept_fraction`` R1 (module docstring).

    Returns:
        (radius, r1, x, r2_safe, r2_avoid): the radius the zones assume [m], R1 (Eq. 10),
        X (Eq. 11), the safe zone's second radius (Eq. 12) and the avoiding zone's (Eq. 14,
        V_o capped at V_omax) [m].
    """
    radius = np.maximum(perceived_radius_m, obstacle_radius_m)
    r1, x, r2 = zone_radii(radius, robot_radius_m, gamma_m, robot_speed_mps, horizon_s,
                           obstacle_speed_max_mps)
    grow = swept_fraction * r1  # the carried-forward disc
    r2_avoid = np.minimum(obstacle_speed_mps, obstacle_speed_max_mps) * horizon_s + grow
    return radius, r1, x, r2 + grow, r2_avoid


def hull_contains(
    point_xy: np.ndarray,
    centre_xy: np.ndarray,
    heading_rad: np.ndarray,
    r1: np.ndarray,
    x: np.ndarray,
    r2: np.ndarray,
) -> np.ndarray:
    """Whether points lie in the hull of disc(centre, r1) and disc(centre + x * heading, r2).

    Args:
        point_xy: (..., 2) query points [m].
        centre_xy: (..., 2) robot centre P [m]; heading_rad (...) [rad].
        r1, x, r2: (...) radii and offset [m], all broadcast with the points.

    Returns:
        (...) bool.
    """
    return hull_contains_along(*along_lateral(point_xy, centre_xy, heading_rad), r1, x, r2)


def along_lateral(
    point_xy: np.ndarray, centre_xy: np.ndarray, heading_rad: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(...) coordinates of points along the heading from the centre, and |across| it [m]."""
    rel = point_xy - centre_xy
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    return rel[..., 0] * c + rel[..., 1] * s, np.abs(rel[..., 1] * c - rel[..., 0] * s)


def hull_contains_along(
    along: np.ndarray, lateral: np.ndarray, r1: np.ndarray, x: np.ndarray, r2: np.ndarray
) -> np.ndarray:
    """:func:`hull_contains` for points given by :func:`along_lateral` (so that several zones
    around the same robot share them)."""
    d = r2 - r1
    x_safe = np.where(x > 0, x, 1.0)
    kappa = np.clip(d / x_safe, -1.0, 1.0)
    nested = (x <= np.abs(d)) | (x <= 0)
    # Minimiser of |q - c(s)| - r(s) over the axis; see the module docstring.
    lam = (along + kappa * lateral / np.sqrt(np.maximum(1.0 - kappa**2, 1e-300))) / x_safe
    lam = np.clip(lam, 0.0, 1.0)
    lam = np.where(nested, np.asarray(d > 0, dtype=float), lam)  # nested: the larger disc alone
    da = along - lam * x
    gap = np.sqrt(da * da + lateral * lateral) - (r1 + lam * d)
    return gap <= 0.0


def hull_area(r1: np.ndarray, x: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Exact area of the hull of two discs with radii r1, r2 and centres x apart [m^2]."""
    r1, x, r2 = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (r1, x, r2)))
    d = r2 - r1
    nested = x <= np.abs(d)
    x_safe = np.where(nested, 1.0, x)
    psi = np.arccos(np.clip(-d / x_safe, -1.0, 1.0))
    tangent = np.sqrt(np.maximum(x_safe**2 - d**2, 0.0))
    area = r1**2 * (np.pi - psi) + r2**2 * psi + (r1 + r2) * tangent
    return np.where(nested, np.pi * np.maximum(r1, r2) ** 2, area)
