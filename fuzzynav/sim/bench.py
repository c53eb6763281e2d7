"""Closed-loop throughput: robot-steps per second of the batched simulator against a per-episode
loop over the same code, and peak memory at the largest batch.

A robot-step is one control period of one episode: scan, perception, policy, limits,
kinematics, encoders, dead-reckoning, obstacle motion, contact check and metrics. The world is
the warehouse generator with ``n_moving`` people and forklifts and no pallets. The policy comes
from ``policy_factory(batch, backend) -> Policy`` so that the fuzzy navigator can be plugged
in (built for the backend being measured); the default is the go-to-target stand-in. Call
with OMP/OPENBLAS threads set to 1 for one-core numbers (``scripts/bench_sim.py`` does). Each
backend (numpy, the reference, and numba when installed) is measured in the same run, with its
own loop reference.
"""

from __future__ import annotations

import resource
import time
import tracemalloc
from collections.abc import Callable, Sequence

import numpy as np

from fuzzynav.robot import LidarParams
from fuzzynav.sim.backend import numba_available
from fuzzynav.sim.kernels import select_kernels
from fuzzynav.sim.perception import PerceptionParams
from fuzzynav.sim.policies import go_to_target_policy
from fuzzynav.sim.rollout import Policy, RolloutConfig, init_state, step
from fuzzynav.sim.scenarios.warehouse import WarehouseParams, generate_warehouse
from fuzzynav.sim.world import World, take_episodes

__all__ = ["bench_closed_loop", "bench_world"]


def bench_world(n_episodes: int, n_moving: int = 10, seed: int = 0) -> World:
    """Warehouse episodes with ``n_moving`` moving obstacles (one in five a forklift)."""
    forklifts = n_moving // 5
    params = WarehouseParams(n_people=n_moving - forklifts, n_forklifts=forklifts, n_pallets=0,
                             keep_clear_m=0.5)
    return generate_warehouse(params, n_episodes, seed)


def _run(config: RolloutConfig, world: World, policy: Policy, n_steps: int, seed: int) -> float:
    """Seconds for ``n_steps`` periods of the whole batch (episodes never end early here)."""
    rng = np.random.default_rng(seed)
    kernels = select_kernels(config.backend)
    state = init_state(config, world, kernels)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        state, _, _ = step(config, world, state, policy, rng, kernels)
    return time.perf_counter() - t0


def bench_closed_loop(
    batch_sizes: Sequence[int] = (1, 16, 64, 256, 1024, 4096),
    n_steps: int = 20,
    policy_factory: Callable[[int, str], Policy] | None = None,
    n_beams: int = 400,
    n_moving: int = 10,
    loop_episodes: int = 8,
    memory_batch: int | None = 4096,
    seed: int = 0,
    backends: Sequence[str] | None = None,
) -> dict:
    """Measure robot-steps/s per batch size, the per-episode loop reference, and memory, for
    each backend (``fuzzynav.sim.backend``) in the same run.

    Returns a JSON-ready dict with the settings and ``backends``: one entry per backend, with
    ``rows`` (one per batch size: batch, steps, seconds, robot_steps_per_s),
    ``loop_reference`` (the same code run episode by episode with B = 1), ``best`` and
    ``memory`` (peak traced numpy/Python allocation during a ``memory_batch`` run, and the
    process's max RSS so far). ``backends`` defaults to numpy, plus numba when installed.
    """
    if backends is None:
        backends = ("numpy", "numba") if numba_available() else ("numpy",)
    policy_factory = policy_factory or (lambda batch, backend: go_to_target_policy())
    largest = max(list(batch_sizes) + [memory_batch or 0, loop_episodes])
    world_all = bench_world(largest, n_moving, seed)
    results = {}
    for backend in backends:
        # Collisions and arrivals must not shrink the work: count contacts, never stop.
        config = RolloutConfig(lidar=LidarParams(n_beams=n_beams),
                               perception=PerceptionParams(n_slots=10), end_on_collision=False,
                               max_time_s=1e6, backend=backend)
        results[backend] = _bench_backend(config, world_all, batch_sizes, n_steps,
                                          policy_factory, loop_episodes, memory_batch, seed)
    return {"n_beams": n_beams, "n_moving": n_moving,
            "n_wall_segments": int(world_all.walls.shape[1]), "backends": results}


def _bench_backend(config: RolloutConfig, world_all: World, batch_sizes: Sequence[int],
                   n_steps: int, policy_factory: Callable[[int, str], Policy], loop_episodes: int,
                   memory_batch: int | None, seed: int) -> dict:
    rows = []
    for b in batch_sizes:
        world = take_episodes(world_all, slice(0, b))
        _run(config, world, policy_factory(b, config.backend), 1, seed)  # warm-up (and compilation)
        steps = max(2, min(n_steps, int(20_000 / b) + 2))
        sec = _run(config, world, policy_factory(b, config.backend), steps, seed)
        rows.append({"batch": b, "steps": steps, "seconds": sec,
                     "robot_steps_per_s": b * steps / sec})
    loop_sec = 0.0
    for e in range(loop_episodes):
        one = take_episodes(world_all, [e])
        loop_sec += _run(config, one, policy_factory(1, config.backend), n_steps, seed + e)
    loop = {"episodes": loop_episodes, "steps": n_steps, "seconds": loop_sec,
            "robot_steps_per_s": loop_episodes * n_steps / loop_sec}
    memory = None
    if memory_batch:
        world = take_episodes(world_all, slice(0, memory_batch))
        tracemalloc.start()
        _run(config, world, policy_factory(memory_batch, config.backend), 2, seed)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        memory = {"batch": memory_batch, "traced_peak_mib": peak / 2**20,
                  "max_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    best = max(rows, key=lambda r: r["robot_steps_per_s"])
    return {"rows": rows, "best": {"batch": best["batch"],
                                   "robot_steps_per_s": best["robot_steps_per_s"]},
            "loop_reference": loop, "memory": memory}
