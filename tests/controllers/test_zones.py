"""The safe and avoiding zones (Eqs. 10-15): the point test against a brute-force loop, the area
against an independent polygon and Monte Carlo estimate, the paper's Eq. (13), degenerate
cases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from fuzzynav.controllers import hull_area, hull_contains, zone_radii

S_GRID = np.linspace(0.0, 1.0, 4001)  # interpolation parameter of the discs along the axis


def _brute_gap(q: np.ndarray, p: np.ndarray, heading: float, r1: float, x: float, r2: float):
    """min over a fine grid of s of |q - c(s)| - r(s), with c(s) = p + s x (cos, sin) heading
    and r(s) = r1 + s (r2 - r1): negative inside the hull of the two discs. One point q."""
    axis = np.array([np.cos(heading), np.sin(heading)])
    centres = p + S_GRID[:, None] * x * axis  # (S, 2)
    radii = r1 + S_GRID * (r2 - r1)  # (S,)
    return float(np.min(np.hypot(*(q - centres).T) - radii))


CASES = [
    # r1, x, r2 [m]
    (0.7, 0.6, 0.6),  # the paper's defaults: R_o 0.3, R_p 0.2, gamma 0.2, V_p 0.3, dt 2
    (0.5, 2.0, 1.2),  # far disc larger
    (1.2, 1.5, 0.3),  # far disc smaller
    (0.7, 1.5, 0.0),  # R2 = 0: disc and a point outside it
    (0.7, 0.0, 0.6),  # X = 0
    (0.7, 0.3, 1.4),  # the far disc contains the near one
    (1.4, 0.3, 0.7),  # the near disc contains the far one
    (0.7, 0.4, 0.0),  # R2 = 0, the point inside the disc
]


@pytest.mark.parametrize(("r1", "x", "r2"), CASES)
def test_hull_contains_equals_the_brute_force_loop_away_from_the_boundary(
    r1: float, x: float, r2: float
) -> None:
    rng = np.random.default_rng(int(100 * (r1 + x + r2)))
    p = rng.uniform(-2, 2, 2)
    heading = float(rng.uniform(-np.pi, np.pi))
    extent = max(r1, r2) + x + 0.5
    q = p + rng.uniform(-extent, extent, (300, 2))
    got = hull_contains(q, np.broadcast_to(p, q.shape), np.full(300, heading), r1, x, r2)
    gaps = np.array([_brute_gap(qi, p, heading, r1, x, r2) for qi in q])
    away = np.abs(gaps) > 2e-3  # the grid of s resolves the boundary to well within this
    assert away.sum() > 250
    np.testing.assert_array_equal(got[away], gaps[away] <= 0)
    assert got.any() and not got.all()


def test_hull_contains_broadcasts_over_episodes_and_slots() -> None:
    """(B, K, 2) points against (B, 1) zones, as the navigator calls it."""
    rng = np.random.default_rng(3)
    b, k = 4, 3
    centre = rng.uniform(-1, 1, (b, 1, 2))
    heading = rng.uniform(-np.pi, np.pi, (b, 1))
    r1, x, r2 = (
        rng.uniform(0.4, 1.0, (b, 1)),
        rng.uniform(0, 1.5, (b, 1)),
        rng.uniform(0, 1, (b, 1)),
    )
    q = centre + rng.uniform(-2, 2, (b, k, 2))
    got = hull_contains(q, centre, heading, r1, x, r2)
    assert got.shape == (b, k)
    for i in range(b):
        for j in range(k):
            args = (centre[i, 0], heading[i, 0], r1[i, 0], x[i, 0], r2[i, 0])
            gap = _brute_gap(q[i, j], *args)
            if abs(gap) > 2e-3:
                assert got[i, j] == (gap <= 0)


def _polygon_area(r1: float, x: float, r2: float, n: int = 20000) -> float:
    """Area of the convex hull of finely sampled points on both circles."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([np.cos(t), np.sin(t)], axis=1)
    pts = np.concatenate([r1 * ring, np.array([x, 0.0]) + max(r2, 1e-12) * ring])
    return float(ConvexHull(pts).volume)  # in 2-D, volume is the area


def _monte_carlo_area(r1: float, x: float, r2: float, n: int = 60_000) -> tuple[float, float]:
    """Hit-or-miss estimate with the brute-force gap (vectorised over the s grid), and its sd."""
    rng = np.random.default_rng(7)
    lo = np.array([-max(r1, r2 - x), -max(r1, r2)])
    hi = np.array([max(r1, x + r2), max(r1, r2)])
    q = rng.uniform(lo, hi, (n, 2))
    s = np.linspace(0, 1, 101)
    inside = np.zeros(n, dtype=bool)
    for si in s:  # the discs interpolated between the two
        inside |= np.hypot(q[:, 0] - si * x, q[:, 1]) <= r1 + si * (r2 - r1)
    box = float(np.prod(hi - lo))
    frac = inside.mean()
    return box * frac, box * np.sqrt(frac * (1 - frac) / n)


@pytest.mark.parametrize(("r1", "x", "r2"), CASES)
def test_hull_area_equals_the_polygon_and_monte_carlo_estimates(
    r1: float, x: float, r2: float
) -> None:
    exact = float(hull_area(r1, x, r2))
    assert exact == pytest.approx(_polygon_area(r1, x, r2), rel=1e-6)
    mc, sd = _monte_carlo_area(r1, x, r2)
    assert abs(exact - mc) < 4 * sd + 1e-3 * exact


def _paper_eq13(r1: float, x: float, r2: float) -> float:
    """Eq. (13) as printed (Eq. (15) is the same with R2')."""
    root = np.sqrt(x**2 - (r2 - r1) ** 2)
    return r1**2 * np.arccos(root / x) + r2**2 * (1 - np.arccos(root / x)) + (r1 + r2) * root


def test_paper_eq13_differs_from_the_exact_area() -> None:
    """Eq. (13) as printed does not give the hull's area, so the exact geometry is used (the
    zones module says so). With equal radii it gives r^2 + 2 r X, a stadium needs pi r^2 + 2 r X;
    at the paper's defaults it is off by more than half the area."""
    r, x = 0.7, 0.6
    exact = float(hull_area(r, x, r))
    assert exact == pytest.approx(np.pi * r**2 + 2 * r * x, rel=1e-12)
    printed = _paper_eq13(r, x, r)
    assert printed == pytest.approx(r**2 + 2 * r * x, rel=1e-12)
    assert exact - printed == pytest.approx((np.pi - 1) * r**2, rel=1e-12)
    # Unequal radii: still off, by far more than the polygon's error.
    r1, x, r2 = 0.5, 2.0, 1.2
    assert abs(_paper_eq13(r1, x, r2) - _polygon_area(r1, x, r2)) > 0.5


def test_degenerate_cases_are_the_larger_disc() -> None:
    """X = 0, or one disc inside the other (|R2 - R1| >= X): the zone is the larger disc."""
    for r1, x, r2 in [
        (0.7, 0.0, 0.6),
        (0.6, 0.0, 0.7),
        (0.7, 0.3, 1.4),
        (1.4, 0.3, 0.7),
        (0.7, 0.4, 0.0),
        (0.7, 0.7, 0.0),
        (0.5, 0.0, 0.0),
    ]:
        big = max(r1, r2)
        assert float(hull_area(r1, x, r2)) == pytest.approx(np.pi * big**2, rel=1e-12)
        centre = np.array([0.0, 0.0]) if r1 >= r2 else np.array([x, 0.0])
        ang = np.linspace(-np.pi, np.pi, 64)
        ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        inside = centre + 0.999 * big * ring
        outside = centre + 1.001 * big * ring
        z = np.zeros(64)
        assert hull_contains(inside, np.zeros((64, 2)), z, r1, x, r2).all()
        assert not hull_contains(outside, np.zeros((64, 2)), z, r1, x, r2).any()


def test_r2_zero_is_a_disc_and_its_tangent_cone() -> None:
    """R2 = 0 with X > R1 (a static obstacle's avoiding zone at speed): disc plus the cone to the
    point X ahead; the area is r1^2 (pi - psi) + r1 sqrt(X^2 - r1^2), cos psi = r1 / X."""
    r1, x = 0.7, 1.5
    psi = np.arccos(r1 / x)
    expected = r1**2 * (np.pi - psi) + r1 * np.sqrt(x**2 - r1**2)
    assert float(hull_area(r1, x, 0.0)) == pytest.approx(expected, rel=1e-12)
    tip = np.array([[x - 1e-3, 0.0], [x + 1e-3, 0.0]])
    assert hull_contains(tip, np.zeros((2, 2)), np.zeros(2), r1, x, 0.0).tolist() == [True, False]


def test_zone_radii_follow_eqs_10_to_12() -> None:
    r1, x, r2 = zone_radii(np.array(0.8), 0.2, np.array(0.2), np.array(0.25), np.array(2.0), 0.3)
    assert (float(r1), float(x), float(r2)) == pytest.approx((1.2, 0.5, 0.6))
