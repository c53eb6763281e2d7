"""The simulator's hot kernels of one backend, picked once per rollout.

``fuzzynav.sim.backend`` says which implementation runs (numpy, the reference, or numba, the
same algorithms compiled); :func:`select_kernels` resolves that choice once and returns the
functions of that backend, so a rollout's steps call them directly instead of resolving the
backend (an environment variable and a package lookup) in every kernel call. The public
functions (``lidar.sense``, ``perception.perceive``, ...) keep their ``backend`` argument for
callers outside a rollout.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from fuzzynav.sim.backend import resolve_backend
from fuzzynav.sim.lidar import SENSE
from fuzzynav.sim.metrics import CLEARANCE
from fuzzynav.sim.obstacles import ADVANCE, OBSTACLE_STATE
from fuzzynav.sim.perception import PERCEIVE

__all__ = ["Kernels", "select_kernels"]


@dataclass(frozen=True)
class Kernels:
    """One backend's kernels; each takes the arguments of its public function but ``backend``."""

    backend: str  # "numpy" or "numba"
    sense: Callable  # fuzzynav.sim.lidar.sense
    perceive: Callable  # fuzzynav.sim.perception.perceive (t_s positional)
    obstacle_state: Callable  # fuzzynav.sim.obstacles.obstacle_state
    advance_obstacles: Callable  # fuzzynav.sim.obstacles.advance_obstacles
    clearance: Callable  # fuzzynav.sim.metrics.clearance


def select_kernels(backend: str | None = None) -> Kernels:
    """The kernels of ``backend`` ("numpy", "numba", or None: automatic)."""
    name = resolve_backend(backend)
    return Kernels(name, SENSE[name], PERCEIVE[name], OBSTACLE_STATE[name], ADVANCE[name],
                   CLEARANCE[name])
