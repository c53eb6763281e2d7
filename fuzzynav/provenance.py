"""What can change a result besides the code, the config and the seed: the machine and the
numerical libraries, recorded beside every run, and the settings that make a tuning run the same
on every x86-64 CPU.

Two things made the same commit tune another controller on another machine:

- the lidar's range noise went through numpy's SIMD float32 ``log``/``sin``/``cos``, whose bits
  depend on the instructions the CPU offers (``fuzzynav/sim/noise.py`` now draws it with numpy's
  ziggurat, and the pose update uses ``fuzzynav/sim/_trig.py``);
- full CMA-ES samples through OpenBLAS (an eigendecomposition and matrix products), whose
  kernels are picked by CPU model and whose thread count splits sums differently: the same seed
  gave other candidates with the Haswell and the Sandybridge kernels, and with one thread and
  two (separable CMA-ES, the default above 100 coordinates, does not; the warm start's least
  squares do).

:func:`pin_numerics` fixes the second one through OpenBLAS's (and MKL's) environment variables;
they act only when set before numpy is first imported, so the ``fuzzynav`` command calls it
first thing, and the worker processes it starts inherit them. :func:`provenance` is what
``run.json`` records.
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import sys
from typing import Any

__all__ = ["PINNED_ENV", "pin_numerics", "provenance"]

PINNED_ENV: dict[str, str] = {
    "OPENBLAS_CORETYPE": "Prescott",  # OpenBLAS's SSE3 kernels, which every x86-64 CPU runs
    "OPENBLAS_NUM_THREADS": "1",  # a thread count splits dot products into other partial sums
    "MKL_CBWR": "COMPATIBLE",  # MKL's conditional numerical reproducibility, for an MKL numpy
    "MKL_NUM_THREADS": "1",
}

# environment variables that change which code paths numpy, numba or the C library take
_ENV_KEYS = (*PINNED_ENV, "NPY_DISABLE_CPU_FEATURES", "NPY_ENABLE_CPU_FEATURES", "NUMBA_CPU_NAME",
             "NUMBA_CPU_FEATURES", "NUMBA_OPT", "NUMBA_DISABLE_INTEL_SVML", "FUZZYNAV_NUMBA",
             "GLIBC_TUNABLES", "OMP_NUM_THREADS")

_PACKAGES = ("numpy", "numba", "llvmlite", "optuna", "cmaes", "scipy", "cvxpy", "fuzzynav")


def pin_numerics() -> bool:
    """Set :data:`PINNED_ENV` where the user has not set the variable; True when they take
    effect in this process (numpy not imported yet). A user's own setting is kept."""
    for key, value in PINNED_ENV.items():
        os.environ.setdefault(key, value)
    return "numpy" not in sys.modules


def provenance() -> dict[str, Any]:
    """The machine, the library versions and the numerical code paths of this process, as
    plain JSON values."""
    return {
        "python": sys.version.split()[0],
        "implementation": platform.python_implementation(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "libc": "-".join(platform.libc_ver()),
        "cpu": _cpu(),
        "packages": {name: _version(name) for name in _PACKAGES},
        "numpy_cpu": _numpy_cpu(),
        "blas": _blas(),
        "numba_cpu": _numba_cpu(),
        "environment": {k: os.environ[k] for k in _ENV_KEYS if k in os.environ},
    }


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def _cpu() -> dict[str, Any]:
    """Vendor, model and flags from /proc/cpuinfo (Linux), else what platform knows."""
    fields = {"vendor_id": "vendor", "model name": "model", "cpu family": "family",
              "model": "model_number", "stepping": "stepping", "flags": "flags",
              "Features": "flags"}  # the last: ARM
    info: dict[str, Any] = {"model": platform.processor() or None, "count": os.cpu_count()}
    seen: set[str] = set()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                key, _, value = (part.strip() for part in line.partition(":"))
                name = fields.get(key)
                if name is None or name in seen:  # the first processor speaks for all
                    continue
                seen.add(name)
                info[name] = value.split() if name == "flags" else value
    except OSError:
        pass
    return info


def _numpy_cpu() -> dict[str, Any]:
    """The SIMD features numpy was built for, dispatches to, and found enabled here."""
    try:
        from numpy._core._multiarray_umath import (  # numpy >= 2
            __cpu_baseline__,
            __cpu_dispatch__,
            __cpu_features__,
        )
    except ImportError:
        return {}
    return {"baseline": list(__cpu_baseline__), "dispatch": list(__cpu_dispatch__),
            "enabled": sorted(k for k, v in __cpu_features__.items() if v)}


def _blas() -> dict[str, Any]:
    """numpy's BLAS and LAPACK as its build recorded them, and the kernel OpenBLAS picked."""
    import numpy as np

    out: dict[str, Any] = {}
    try:
        deps = np.show_config(mode="dicts")["Build Dependencies"]
        for key in ("blas", "lapack"):
            dep = deps.get(key, {})
            out[key] = {k: dep.get(k) for k in ("name", "version", "openblas configuration")}
    except Exception:  # noqa: BLE001 - an old numpy or an unusual build: record what there is
        pass
    out["openblas"] = _openblas()
    return out


def _openblas() -> dict[str, Any] | None:
    """The kernel family OpenBLAS chose at load time and its thread count; None if numpy's
    BLAS is not a bundled OpenBLAS."""
    import ctypes
    import glob

    import numpy as np

    root = os.path.dirname(os.path.dirname(np.__file__))
    for pattern in ("numpy.libs/*openblas*", "scipy_openblas*/lib/*openblas*.so*"):
        for path in glob.glob(os.path.join(root, pattern)):
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for prefix, suffix in (("scipy_openblas", "64_"), ("openblas", "64_"),
                                   ("openblas", "")):
                core = getattr(lib, f"{prefix}_get_corename{suffix}", None)
                threads = getattr(lib, f"{prefix}_get_num_threads{suffix}", None)
                if core is not None and threads is not None:
                    core.restype = ctypes.c_char_p
                    return {"core": core().decode(), "threads": int(threads())}
    return None


def _numba_cpu() -> dict[str, Any] | None:
    """The CPU numba compiles for, and whether it vectorises math through Intel's SVML (whose
    results differ from the C library's); None without numba (nothing imported then)."""
    import importlib.util

    if importlib.util.find_spec("numba") is None:
        return None
    import llvmlite.binding as llvm
    import numba

    return {"cpu_name": numba.config.CPU_NAME or llvm.get_host_cpu_name(),
            "cpu_features": numba.config.CPU_FEATURES or llvm.get_host_cpu_features().flatten(),
            "svml": bool(numba.config.USING_SVML)}
