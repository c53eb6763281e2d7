"""Lidar noise: the dropout draw is a Bernoulli trial per beam, the range error has its std, and
per-scenario noise depends on the scenario alone."""

from __future__ import annotations

import numpy as np

from fuzzynav.robot import LidarParams
from fuzzynav.sim.lidar import scan
from fuzzynav.sim.noise import (
    ScenarioNoise,
    bernoulli_positions,
    gaussian_f32,
    range_perturbation,
)


def test_bernoulli_positions_statistics():
    rng = np.random.default_rng(0)
    n, p = 400_000, 0.01
    pos = bernoulli_positions(rng, n, p)
    assert np.all(np.diff(pos) > 0) and pos[0] >= 0 and pos[-1] < n
    assert abs(len(pos) - n * p) < 4 * np.sqrt(n * p * (1 - p))
    per_beam = np.bincount(pos % 400, minlength=400) / (n // 400)  # no position is favoured
    assert abs(per_beam.mean() - p) < 1e-3 and per_beam.std() < 2 * np.sqrt(p / (n // 400))
    assert len(bernoulli_positions(rng, n, 0.0)) == 0
    np.testing.assert_array_equal(bernoulli_positions(rng, 7, 1.0), np.arange(7))


class _AlwaysOne:
    """Every gap is one beam: forces the draw to continue past its first chunk."""

    def geometric(self, p, size):
        return np.ones(size, np.int64)


def test_bernoulli_positions_draws_until_the_end():
    np.testing.assert_array_equal(bernoulli_positions(_AlwaysOne(), 5000, 0.01), np.arange(5000))



def test_gaussian_f32_is_normal():
    n = 400_001
    z = gaussian_f32(np.random.default_rng(3), n, 2.0)
    assert z.shape == (n,) and z.dtype == np.float32 and np.isfinite(z).all()
    z = z.astype(float) / 2.0
    tol = 4.0 / np.sqrt(n)
    assert abs(z.mean()) < tol and abs(z.std() - 1.0) < tol
    assert abs((np.abs(z) > 2.0).mean() - 0.0455) < 0.0015  # two-sided 2-sigma tail
    assert abs(np.mean(z ** 4) - 3.0) < 0.05  # kurtosis
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < tol  # successive draws


def test_gaussian_f32_is_the_generators_ziggurat_scaled():
    """No SIMD transcendental in between: the draws are numpy's float32 normals times std,
    rounded once."""
    got = gaussian_f32(np.random.default_rng(4), 1001, 0.03)
    ref = np.random.default_rng(4).standard_normal(1001, dtype=np.float32)
    np.testing.assert_array_equal(got, ref * np.float32(0.03))


def test_range_perturbation_std_and_dropouts():
    out = range_perturbation(np.random.default_rng(1), (256, 400), 0.01, 0.05)
    dropped = np.isposinf(out)
    assert abs(dropped.mean() - 0.05) < 0.003
    assert abs(out[~dropped].std() - 0.01) < 2e-4 and abs(out[~dropped].mean()) < 2e-4
    assert not np.isnan(out).any()
    assert np.all(range_perturbation(np.random.default_rng(1), (2, 8), 0.0, 0.0) == 0.0)


def test_scenario_noise_scan_depends_on_the_scenario_alone():
    lidar = LidarParams(n_beams=64, dropout_prob=0.1)
    seeds, repeats = [11, 12, 13], 4
    exact = np.random.default_rng(2).uniform(0.0, 14.0, (3, 64))  # one exact scan per scenario
    batch = np.tile(exact, (repeats, 1))  # (repeats * S, R), candidate outer
    noise = ScenarioNoise(seeds, repeats)
    own = [np.random.default_rng(s) for s in seeds]
    for _ in range(3):
        got = scan(lidar, batch, noise)
        for j, rng in enumerate(own):
            alone = scan(lidar, exact[j:j + 1], rng)[0]  # scenario j on its own generator
            for i in range(repeats):
                np.testing.assert_array_equal(got[i * 3 + j], alone)
