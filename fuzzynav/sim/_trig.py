"""cos and sin of float64 arrays with the same bits on every CPU.

numpy's float64 ``cos`` and ``sin`` are dispatched by CPU: on AVX-512 machines they are SIMD
versions whose last bit differs from the C library's on some inputs, and the simulator's pose
update runs them on every episode at every step, so one bit becomes another trajectory. Here
they are fdlibm's kernels (the polynomials of FreeBSD's ``k_sin.c`` and ``k_cos.c``) after a
Cody-Waite reduction by pi/2, written in numpy's elementwise ``+``, ``-``, ``*`` and ``rint``,
each correctly rounded by IEEE 754 whatever the SIMD width, so the result is a function of the
input bits alone. Within about 1 ulp of the exact value for ``|x| < 2**20`` (the tests hold it
to ``math.cos`` and ``math.sin``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["cos_sin"]

_INV_PIO2 = 6.36619772367581382433e-01  # 2 / pi
_PIO2_1 = 1.57079632673412561417e00  # the first 33 bits of pi / 2: n * _PIO2_1 is exact
_PIO2_2 = 6.07710050630396597660e-11  # the next 33 bits: n * _PIO2_2 is exact too
_PIO2_2T = 2.02226624879595063154e-21  # pi / 2 - _PIO2_1 - _PIO2_2
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


def cos_sin(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cos x, sin x) of a float64 array [rad], each of x's shape."""
    x = np.asarray(x, dtype=np.float64)
    n = np.rint(x * _INV_PIO2)  # the quadrant: x = n pi/2 + r, |r| <= pi/4 (+ rounding)
    r = x - n * _PIO2_1  # in place below: one temporary at a time
    r -= n * _PIO2_2
    r -= n * _PIO2_2T
    z = r * r
    p = z * _S6  # sin: r + r^3 (S1 + z (S2 + ... + z S6)), Horner from the inside
    for coef in (_S5, _S4, _S3, _S2):
        p += coef
        p *= z
    p += _S1
    p *= z
    p *= r
    s = r + p
    p = z * _C6  # cos: w + (((1 - w) - hz) + z^2 (C1 + ... + z C6)), w = 1 - z / 2
    for coef in (_C5, _C4, _C3, _C2):
        p += coef
        p *= z
    p += _C1
    p *= z
    p *= z
    hz = 0.5 * z
    w = 1.0 - hz
    c = 1.0 - w
    c -= hz
    c += p
    c += w
    q = n.astype(np.int64) & 3  # 0: (c, s), 1: (-s, c), 2: (-c, -s), 3: (s, -c)
    odd = (q & 1) == 1
    cos = np.where(odd, s, c)
    cos *= _COS_SIGN[q]  # a product with +-1 is exact
    sin = np.where(odd, c, s)
    sin *= _SIN_SIGN[q]
    return cos, sin


_COS_SIGN = np.array([1.0, -1.0, -1.0, 1.0])  # by quadrant
_SIN_SIGN = np.array([1.0, 1.0, -1.0, -1.0])
