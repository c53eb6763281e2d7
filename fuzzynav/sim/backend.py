"""Which implementation of the hot kernels (ray casting, scan clustering, track association, and
the fuzzy navigator's step in the simulator) runs: ``"numpy"``, the reference, or ``"numba"``,
the same algorithm compiled (the optional ``fast`` extra).

``backend=None`` means automatic: the environment variable ``FUZZYNAV_NUMBA`` forces it (``0``:
numpy, ``1``: numba, an error if numba is missing); unset, numba is used when it is installed.
Checking for numba does not import it; it is imported on the first compiled call only, so that
``fuzzynav.runtime`` imports numpy alone until it actually runs a compiled kernel.
"""

from __future__ import annotations

import importlib.util
import os

__all__ = ["BACKENDS", "numba_available", "resolve_backend"]

BACKENDS = ("numpy", "numba")


def numba_available() -> bool:
    """numba is installed (without importing it)."""
    return importlib.util.find_spec("numba") is not None


def resolve_backend(backend: str | None = None) -> str:
    """``"numpy"`` or ``"numba"`` for an explicit choice, or None for the automatic one."""
    if backend is None:
        flag = os.environ.get("FUZZYNAV_NUMBA", "").strip()
        if flag == "0":
            return "numpy"
        if flag not in ("", "1"):
            raise ValueError(f"FUZZYNAV_NUMBA must be 0 or 1, got {flag!r}")
        if flag == "1" or numba_available():
            backend = "numba"
        else:
            return "numpy"
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS} or None, got {backend!r}")
    if backend == "numba" and not numba_available():
        raise ValueError("backend 'numba' needs numba installed (the 'fast' extra)")
    return backend
