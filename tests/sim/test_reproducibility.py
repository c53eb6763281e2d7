"""The simulator gives the same bits whatever SIMD the CPU offers.

Another CPU is emulated in a subprocess: numpy's dispatch limited to its baseline
(``NPY_DISABLE_CPU_FEATURES``) and numba compiling for a generic x86-64 (``NUMBA_CPU_NAME``).
Small warehouse and corridor rollouts (lidar noise, wheel slip, perception, social-force
walkers, both backends) must hash the same under each setting; numpy's own float32 ``sin`` is
hashed beside it to show the setting did change what the CPU computes.

Not covered, as README's "Reproducibility" says: on an AVX-512 host numpy's own float64 ``exp``
and ``arctan2`` differ from glibc's in the last bit, and the numpy social force calls both, so
there the numpy corridor rollout is not held to its baseline-SIMD twin (the compiled one is).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from fuzzynav.sim.backend import numba_available

_PROBE = r"""
import hashlib, json
import numpy as np
from fuzzynav.controllers import FuzzyNavigator, paper_baseline
from fuzzynav.params import ControllerLimits
from fuzzynav.sim.noise import ScenarioNoise
from fuzzynav.sim.policies import navigator_policy
from fuzzynav.sim.rollout import RolloutConfig, rollout
from fuzzynav.sim.scenarios import get_scenario
from fuzzynav.sim.world import stack_worlds

def digest(*arrays):
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()

out = {"numpy_f32_sin": digest(np.sin(np.linspace(-10, 10, 10001, dtype=np.float32)))}
seeds = [3, 4]
navigator = FuzzyNavigator.from_params(paper_baseline(), ControllerLimits())
for name in ("warehouse", "corridor"):  # the corridor's people are social-force walkers
    scenario = get_scenario(name)
    world = stack_worlds([scenario.generate(scenario.params_type(), 1, np.random.default_rng(s))
                          for s in seeds])
    for backend in BACKENDS:
        config = RolloutConfig(max_time_s=8.0, wheel_slip_std=0.02, backend=backend, record=True)
        result = rollout(world, navigator_policy(navigator, backend), config,
                         ScenarioNoise(seeds, 1))
        t = result.trajectory
        out[name + " " + backend] = digest(t.pose, t.est_pose, t.mode, t.obstacle_xy,
                                           result.final.tracks.centre_xy)
print(json.dumps(out))
"""

_SETTINGS = {
    "host": {},
    "numpy baseline SIMD": {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4"},
    "numba generic x86-64": {"NUMBA_CPU_NAME": "generic"},
}


def _run(env_extra: dict[str, str], backends: tuple[str, ...]) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("NPY_DISABLE_CPU_FEATURES", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")}
    env.update(env_extra)
    code = f"BACKENDS = {backends!r}\n" + _PROBE
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _host_has(*features: str) -> bool:
    try:
        from numpy._core._multiarray_umath import __cpu_features__
    except ImportError:
        return False
    return any(__cpu_features__.get(f) for f in features)


@pytest.mark.skipif(not _host_has("X86_V3", "AVX2"),
                    reason="needs a CPU whose numpy dispatch can be limited (AVX2 or better)")
def test_a_rollout_is_bitwise_the_same_under_other_cpu_features():
    backends = ("numpy", "numba") if numba_available() else ("numpy",)
    runs = {name: _run(env, backends) for name, env in _SETTINGS.items()}
    host = runs["host"]
    # the emulation is real: numpy's own SIMD float32 sin changes with its dispatch
    assert runs["numpy baseline SIMD"]["numpy_f32_sin"] != host["numpy_f32_sin"]
    keys = [k for k in host if k != "numpy_f32_sin"]
    assert len(keys) == 2 * len(backends)
    # numpy's AVX-512 exp and arctan2 in the social force (see the module docstring)
    exempt = {("numpy baseline SIMD", "corridor numpy")} if _host_has("AVX512F") else set()
    for name, run in runs.items():
        for key in keys:
            if (name, key) not in exempt:
                assert run[key] == host[key], (name, key)
    # and both backends agree bitwise where no social force runs (its numpy and compiled
    # versions are held to each other to a tolerance, not bitwise)
    assert len({host[f"warehouse {b}"] for b in backends}) == 1

