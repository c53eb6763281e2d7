"""``fuzzynav bench``: how fast the framework is, measured side by side in one run.

1. the TFLC rule base on one core, beside scikit-fuzzy on the same system
   (``fuzzynav.fis_bench.bench_fis``);
2. closed-loop robot-steps/s at the best batch size, 400 beams, 10 moving obstacles among the
   warehouse's walls, beside the per-episode loop reference, with the fuzzy navigator as the
   policy, for each simulator backend (``fuzzynav.sim.bench.bench_closed_loop``);
3. the wall time of one tuning generation on the real warehouse objective with 1 and 2
   processes (``tuning.parallel.benchmark_generation``), at a small size;
4. the deployable runtime's time per step on a 400-beam scan (``fuzzynav.runtime``);
5. a floor map (``fuzzynav.sim.map_bench``): a 400-beam scan on a 30 x 30 m map at 5 cm by the
   grid march and by the segment caster, and the closed loop on that map beside the warehouse.
6. when ir-sim is installed (the ``irsim`` extra), the reference row: ir-sim's world-steps/s
   (one step and one lidar scan of the robot) on the closed loop's world (episode 0, the same
   beams and movers, converted by ``fuzzynav.evaluation.irsim``), measured right after the
   closed loop, and the closed loop's robot-steps/s as a multiple of it.

Numerical thread pools are pinned to one thread when this module is imported, which the
``fuzzynav`` command does before numpy loads; the result records the setting and whether it
took effect. The generation's worker processes inherit it, one thread each.
"""

from __future__ import annotations

import os
import sys

# Before numpy is imported: one core means one BLAS/OpenMP thread (worker processes inherit).
_ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
_PINNED_BEFORE_NUMPY = "numpy" not in sys.modules
for _name in _ONE_THREAD:
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict, dataclass, replace  # noqa: E402
from typing import Any  # noqa: E402

__all__ = ["FULL", "HELP", "QUICK", "BenchSizes", "add_arguments", "run", "run_bench"]

HELP = "Time the engine, simulator, a generation and the runtime."


@dataclass(frozen=True)
class BenchSizes:
    """How much work each part does."""

    fis_n: int  # engine batch [inputs]
    fis_repeats: int  # timed calls, the fastest counts
    skfuzzy_n: int  # inputs given to scikit-fuzzy
    loop_n: int  # inputs of the per-sample Python loop
    batch_sizes: tuple[int, ...]  # closed-loop batch sizes B tried
    sim_steps: int  # control periods timed per batch size
    loop_episodes: int  # episodes of the per-episode loop reference
    n_beams: int  # R of the closed loop and of the runtime scan
    n_moving: int  # moving obstacles in the closed loop
    population: int  # P of the tuning generation
    scenarios: int  # S of the tuning generation
    max_time_s: float  # episode length in the tuning generation [s]
    generation_repeats: int  # timed generations per n_jobs, the fastest counts
    runtime_steps: int  # runtime steps timed
    map_size_m: float = 30.0  # side of the square floor map [m]
    map_batch: int = 64  # episodes (scans) of the floor-map rows
    irsim_steps: int = 50  # ir-sim world-steps timed (when ir-sim is installed)


QUICK = BenchSizes(fis_n=50_000, fis_repeats=3, skfuzzy_n=300, loop_n=300,
                   batch_sizes=(16, 64, 256, 512), sim_steps=5, loop_episodes=2, n_beams=400,
                   n_moving=10, population=8, scenarios=8, max_time_s=10.0,
                   generation_repeats=1, runtime_steps=50, irsim_steps=20)
FULL = BenchSizes(fis_n=100_000, fis_repeats=5, skfuzzy_n=2_000, loop_n=2_000,
                  batch_sizes=(1, 16, 64, 256, 1024), sim_steps=20, loop_episodes=8,
                  n_beams=400, n_moving=10, population=16, scenarios=16, max_time_s=30.0,
                  generation_repeats=2, runtime_steps=300, irsim_steps=100)


def _paper_file():
    from fuzzynav.controller_file import ControllerFile
    from fuzzynav.controllers import paper_baseline
    from fuzzynav.params import ControllerLimits

    return ControllerFile.from_params(paper_baseline(), ControllerLimits())


def _fis(s: BenchSizes) -> dict[str, Any]:
    from fuzzynav.fis_bench import bench_fis

    return bench_fis(n=s.fis_n, repeats=s.fis_repeats, n_skfuzzy=s.skfuzzy_n, n_loop=s.loop_n,
                     verbose=False)


def _closed_loop(s: BenchSizes) -> dict[str, Any]:
    from fuzzynav.sim.bench import bench_closed_loop
    from fuzzynav.sim.policies import navigator_policy

    navigator = _paper_file().navigator()  # one shared controller, any batch size
    def policy(batch: int, backend: str):
        return navigator_policy(navigator, backend)

    return bench_closed_loop(batch_sizes=s.batch_sizes, n_steps=s.sim_steps,
                             policy_factory=policy,
                             n_beams=s.n_beams, n_moving=s.n_moving,
                             loop_episodes=s.loop_episodes, memory_batch=None)


def _irsim(s: BenchSizes) -> dict[str, Any] | None:
    """ir-sim's world-steps/s on the closed loop's world, or None without ir-sim."""
    from fuzzynav.evaluation.irsim import irsim_available

    if not irsim_available():
        return None
    import numpy as np

    from fuzzynav.evaluation.irsim import make_env, world_document
    from fuzzynav.robot import LidarParams, RobotParams
    from fuzzynav.sim.bench import bench_world

    world = bench_world(1, n_moving=s.n_moving)
    env = make_env(world_document(world, 0, RobotParams(), LidarParams(n_beams=s.n_beams),
                                  60.0))
    try:
        action = np.array([[0.2], [0.1]])  # [m/s], [rad/s]: a slow arc, clear of the racks
        env.robot.get_lidar_scan()
        env.step(action=action)  # warm-up
        t0 = time.perf_counter()
        for _ in range(s.irsim_steps):
            env.robot.get_lidar_scan()
            env.step(action=action)
        seconds = time.perf_counter() - t0
    finally:
        env.end(0)
    return {"world_steps": s.irsim_steps, "n_beams": s.n_beams, "n_moving": s.n_moving,
            "world_steps_per_s": s.irsim_steps / seconds}


def _generation(s: BenchSizes) -> dict[str, Any]:
    from tuning.config import config_from_data
    from tuning.objective import build_objective

    config = config_from_data({
        "name": "bench",
        "scenarios": {"generators": [{"type": "warehouse", "n_people": 2, "n_forklifts": 1,
                                      "n_pallets": 2}],
                      "train": {"count": s.scenarios, "seed": 0, "resample": True}},
        "search": {"population": s.population},
        "simulation": {"max_time_s": s.max_time_s},
    })
    times = build_objective(config).benchmark((1, 2), repeats=s.generation_repeats)
    return {"population": s.population, "scenarios": s.scenarios, "max_time_s": s.max_time_s,
            "seconds": {str(k): v for k, v in times.items()}}


def _runtime(s: BenchSizes) -> dict[str, Any]:
    import numpy as np

    from fuzzynav.robot import LidarParams
    from fuzzynav.runtime import Controller
    from fuzzynav.sim.lidar import beam_angles, cast_rays
    from fuzzynav.sim.obstacles import obstacle_state
    from fuzzynav.sim.scenarios import get_scenario

    ctrl = Controller(replace(_paper_file(), lidar=LidarParams(n_beams=s.n_beams)))
    world = get_scenario("warehouse")(1, rng=0)
    obstacles = obstacle_state(world.obstacles, 0.0)
    angles = beam_angles(ctrl.lidar)
    ranges = cast_rays(world.start_pose, angles, world.walls, world.wall_valid,
                       obstacles.centre_xy, obstacles.radius_m, obstacles.active)[0]  # (R,)
    route = world.waypoints[0, : world.n_waypoints[0]]
    ctrl.reset(world.start_pose[0], route)
    dt = ctrl.robot.control_period_s
    ctrl.step(ranges, 0.0, angles=angles, ticks=(0, 0))  # warm-up
    times = []
    for k in range(1, s.runtime_steps + 1):
        t0 = time.perf_counter()
        ctrl.step(ranges, k * dt, angles=angles, ticks=(3 * k, 3 * k))
        times.append(time.perf_counter() - t0)
    ms = 1e3 * np.asarray(times)
    return {"n_beams": s.n_beams, "steps": s.runtime_steps, "mean_ms": float(ms.mean()),
            "median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99))}


def _floor_map(s: BenchSizes) -> dict[str, Any]:
    from fuzzynav.sim.map_bench import bench_map_cast, bench_map_closed_loop
    from fuzzynav.sim.policies import navigator_policy

    navigator = _paper_file().navigator()
    cast = bench_map_cast(batch=s.map_batch, n_beams=s.n_beams, repeats=s.fis_repeats,
                          size_m=s.map_size_m)
    loop = bench_map_closed_loop(lambda batch, backend: navigator_policy(navigator, backend),
                                 batch=s.map_batch, n_steps=s.sim_steps, n_beams=s.n_beams,
                                 size_m=s.map_size_m)
    return {"cast": cast, "closed_loop": loop}


def run_bench(sizes: BenchSizes = FULL, progress: bool = True) -> dict[str, Any]:
    """Every measurement in one run; the headline keys first, the details after."""
    def say(message: str) -> None:
        if progress:
            print(message, file=sys.stderr, flush=True)

    started = time.perf_counter()
    say("fuzzy engine vs scikit-fuzzy ...")
    fis = _fis(sizes)
    say("closed loop ...")
    loop = _closed_loop(sizes)
    say("ir-sim reference ...")
    peer = _irsim(sizes)
    say("one tuning generation with 1 and 2 processes ...")
    generation = _generation(sizes)
    say("runtime ...")
    runtime = _runtime(sizes)
    say("floor map ...")
    floor = _floor_map(sizes)
    backend, best = max(loop["backends"].items(),
                        key=lambda item: item[1]["best"]["robot_steps_per_s"])
    return {
        "fis_evals_per_s": fis["engine_evals_per_s"],
        "skfuzzy_evals_per_s": fis["skfuzzy_evals_per_s"],
        "closed_loop_steps_per_s": best["best"]["robot_steps_per_s"],
        "closed_loop_batch": best["best"]["batch"],
        "closed_loop_backend": backend,
        "reference_steps_per_s": best["loop_reference"]["robot_steps_per_s"],
        "generation_s_1job": generation["seconds"]["1"],
        "generation_s_2jobs": generation["seconds"]["2"],
        "runtime_step_ms": runtime["mean_ms"],
        "irsim_world_steps_per_s": peer["world_steps_per_s"] if peer else None,
        "closed_loop_vs_irsim": (best["best"]["robot_steps_per_s"] / peer["world_steps_per_s"]
                                 if peer else None),
        "total_s": time.perf_counter() - started,
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "python": platform.python_version(), "cpus": os.cpu_count(),
                    "threads_env": {k: os.environ.get(k, "") for k in _ONE_THREAD},
                    "pinned_before_numpy": _PINNED_BEFORE_NUMPY},
        "sizes": asdict(sizes),
        "fis": fis,
        "closed_loop": loop,
        "generation": generation,
        "runtime": runtime,
        "floor_map": floor,
        "irsim": peer,
    }


def format_bench(r: dict[str, Any]) -> str:
    """The headline numbers as a table."""
    g = r["generation"]
    rows = [
        ("TFLC evaluations/s, one core", f"{r['fis_evals_per_s']:,.0f}",
         f"scikit-fuzzy {r['skfuzzy_evals_per_s']:,.0f}"),
        (f"closed loop robot-steps/s (B={r['closed_loop_batch']}, {r['closed_loop_backend']})",
         f"{r['closed_loop_steps_per_s']:,.0f}",
         f"per-episode loop {r['reference_steps_per_s']:,.0f}"),
        (f"tuning generation, {g['population']} x {g['scenarios']} x {g['max_time_s']:g} s",
         f"{r['generation_s_1job']:.2f} s (1 job)", f"{r['generation_s_2jobs']:.2f} s (2 jobs)"),
        (f"runtime step, {r['runtime']['n_beams']} beams", f"{r['runtime_step_ms']:.2f} ms",
         f"p99 {r['runtime']['p99_ms']:.2f} ms"),
    ]
    if "floor_map" in r:
        c, f = r["floor_map"]["cast"], r["floor_map"]["closed_loop"]
        rows += [
            (f"map scan, {c['n_beams']} beams, {c['map_pixels'][0]} x {c['map_pixels'][1]} px, "
             "CPU", f"{c['segments_us_per_scan']:.0f} us (segments)",
             f"grid march {c['grid_march_us_per_scan']:.0f} us"),
            (f"closed loop on the map (B={f['batch']}), CPU",
             f"{f['map_robot_steps_per_s']:,.0f} steps/s",
             f"warehouse {f['warehouse_robot_steps_per_s']:,.0f} "
             f"(x{f['map_over_warehouse']:.2f})"),
        ]
    if r.get("irsim"):
        rows.append((f"ir-sim world-steps/s ({r['irsim']['n_beams']} beams, "
                     f"{r['irsim']['n_moving']} movers)", f"{r['closed_loop_vs_irsim']:,.0f} x",
                     f"ir-sim {r['irsim_world_steps_per_s']:,.1f}"))
    lines = [f"{'measurement':<52} {'fuzzynav':>20}   reference"]
    lines += [f"{a:<52} {b:>20}   {c}" for a, b, c in rows]
    m = r["machine"]
    lines.append(f"machine: {m['platform']}, {m['cpus']} CPUs, Python {m['python']}; "
                 f"threads {m['threads_env']}; total {r['total_s']:.1f} s")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="small sizes, under a minute")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    result = run_bench(QUICK if args.quick else FULL, progress=not args.json)
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return 0
