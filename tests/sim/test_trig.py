"""fuzzynav.sim._trig.cos_sin: within 2 ulp of the C library's cos and sin, any shape."""

from __future__ import annotations

import math

import numpy as np

from fuzzynav.sim._trig import cos_sin


def test_cos_sin_agrees_with_the_c_library():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-4.0, 4.0, 20_000), rng.uniform(-1e5, 1e5, 5_000),
                        [0.0, -0.0, np.pi, -np.pi, np.pi / 2, -np.pi / 2, 3 * np.pi / 4, 1e-300,
                         np.nextafter(np.pi / 4, 0), np.nextafter(np.pi / 4, 1)]])
    cos, sin = cos_sin(x)
    ref_cos = np.array([math.cos(v) for v in x])  # the plain loop reference
    ref_sin = np.array([math.sin(v) for v in x])
    for got, ref in ((cos, ref_cos), (sin, ref_sin)):
        assert np.max(np.abs(got - ref)) <= 2.3e-16  # [rad-free], ~1 ulp of 1
        close_to_one = np.abs(ref) > 1e-3
        ulps = np.abs(got - ref)[close_to_one] / np.spacing(np.abs(ref[close_to_one]))
        assert ulps.max() <= 2.0
    special = slice(25_000, None)
    assert sin[special][7] == 1e-300 and sin[special][1] == 0.0 and cos[special][0] == 1.0


def test_cos_sin_keeps_the_shape():
    theta = np.linspace(-3.0, 3.0, 12).reshape(4, 3, 1)
    cos, sin = cos_sin(theta)
    assert cos.shape == sin.shape == theta.shape
    np.testing.assert_allclose(cos * cos + sin * sin, 1.0, atol=4e-16)
