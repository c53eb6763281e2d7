"""Run several controllers on the same scenarios (paired) and keep their per-episode metrics.

Scenario ``j`` of a split is what the tuner draws for it: generator ``j mod len(generators)``
seeded with the split's ``j``-th scenario seed, sensor noise from the same seed
(``fuzzynav.sim.noise.ScenarioNoise``). An episode depends on its seed alone, so running the
split in chunks (for the progress bar) changes nothing and every controller meets exactly the
same scenarios with exactly the same noise.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fuzzynav.evaluation.stats import difficulty
from fuzzynav.sim.noise import ScenarioNoise
from fuzzynav.sim.rollout import Action, Observation, Policy, RolloutConfig, Trajectory, rollout
from fuzzynav.sim.scenarios import scenario_batch, scenario_seeds
from fuzzynav.sim.world import World, take_episodes

__all__ = ["Contender", "EvaluationRun", "baseline_contender", "controller_contender",
           "evaluate_contenders", "split_root_seed", "split_scenarios"]

_METRICS = ("arrived", "collided", "timeout", "path_ratio", "time_to_goal_s", "min_clearance_m",
            "mean_abs_jerk_mps3", "turn_reversals_per_m", "path_length_m", "goal_error_m")


@dataclass(frozen=True)
class Contender:
    """A named controller: ``make()`` returns its policy (called once per chunk)."""

    name: str
    make: Callable[[], Policy]
    kind: str = "controller"  # "controller" (a controller file) or "baseline"
    note: str = ""  # where its parameters came from
    # its own robot, lidar, perception and route following (a controller file's), over the
    # evaluation's time limit and noise; None: the evaluation's settings
    settings: Callable[[RolloutConfig], RolloutConfig] | None = None


def controller_contender(path: str | Path, name: str | None = None) -> Contender:
    """A controller file, driven by its own fuzzy systems and zone parameters under the robot,
    lidar and perception it was tuned for (``ControllerFile.rollout_config``)."""
    from fuzzynav.controller_file import load_controller
    from fuzzynav.sim.policies import navigator_policy

    file = load_controller(path)
    file.perception_params()  # a bad perception section fails here, not mid-evaluation
    navigator = file.navigator()
    return Contender(name or Path(path).stem, lambda: navigator_policy(navigator),
                     "controller", str(path), file.rollout_config)


def baseline_contender(name: str, robot, weights=None, note: str = "") -> Contender:
    """A registered baseline (``fuzzynav.baselines``) for ``robot``'s limits."""
    from fuzzynav.baselines import get_baseline

    baseline = get_baseline(name)
    return Contender(name, lambda: baseline.policy(robot, weights), "baseline", note)


@dataclass(frozen=True)
class EvaluationRun:
    """Per-episode results of every contender on the same E scenarios."""

    names: tuple[str, ...]
    seeds: np.ndarray  # (E,) uint64 scenario seeds, shared by every contender
    kinds: np.ndarray  # (E,) generator index of each scenario
    difficulty: dict[str, np.ndarray]  # each (E,), from the worlds' obstacles
    metrics: dict[str, dict[str, np.ndarray]]  # contender -> metric -> (E,)
    compute_s: dict[str, float]  # contender -> wall time inside its policy [s]
    robot_steps: dict[str, int]  # contender -> control periods driven, all episodes
    single_s: dict[str, float]  # contender -> wall time inside its policy, batch of one [s]
    single_steps: dict[str, int]  # contender -> control periods of that episode
    shown: dict[str, tuple[World, Trajectory]]  # contender -> recorded first episodes
    # the first contender's failures drawn (``failures``): their episode indices (F,), and
    # the F scenarios driven again, recorded, with their metrics; None if none were asked for
    failed: tuple[np.ndarray, World, Trajectory, dict[str, np.ndarray]] | None = None


def split_root_seed(config, split: str, seed: int | None = None) -> int:
    """The root seed a split's scenarios are drawn from: the split's own, or ``seed``."""
    if seed is None:
        return int(getattr(config.scenarios, split).seed)
    if not 0 <= int(seed) < 2**63:
        raise ValueError(f"seed must be in [0, 2**63), got {seed}")
    return int(seed)


def split_scenarios(config, split: str, episodes: int | None = None,
                    seed: int | None = None,
                    per_family: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(seeds, kinds) of a config's split, the first ``episodes`` of it (the split's count by
    default; more than the count extends the same seed sequence); ``seed`` draws them from that
    root seed instead of the split's (another set of scenarios of the same kinds).

    ``per_family``: instead, a set of that many scenarios of every family (generator) in turn,
    family f's seeds drawn from ``(root seed, f)``, so each family's set is its own.
    """
    section = getattr(config.scenarios, split)
    root = split_root_seed(config, split, seed)
    if per_family is not None:
        if per_family < 1:
            raise ValueError("per_family must be >= 1")
        n = len(config.scenarios.generators)
        seeds = np.concatenate([np.random.SeedSequence([root, f]).generate_state(
            per_family, dtype=np.uint64) for f in range(n)])
        return seeds, np.repeat(np.arange(n), per_family)
    count = section.count if episodes is None else int(episodes)
    if count < 1:
        raise ValueError("episodes must be >= 1")
    return scenario_seeds(root, count), config.scenarios.kinds(split, count)


def _timed(policy: Policy, clock: list[float]) -> Policy:
    def timed(obs: Observation) -> Action:
        t0 = time.perf_counter()
        action = policy(obs)
        clock[0] += time.perf_counter() - t0
        return action

    return timed


def evaluate_contenders(
    contenders: Sequence[Contender],
    generators: Sequence[tuple[str, object]],
    rollout_config: RolloutConfig,
    seeds: np.ndarray,
    kinds: np.ndarray,
    chunk: int = 50,
    show: int = 3,
    progress: bool | None = None,
    failures: int = 0,
) -> EvaluationRun:
    """Every contender on every scenario ``(seeds, kinds)``; the first ``show`` episodes are run
    again with recording on, for pictures, and so are up to ``failures`` episodes the first
    contender did not arrive in (:func:`pick_failures`). ``progress``: a bar on a terminal,
    plain lines off it (None), or nothing (False); ``fuzzynav.progress``.

    The policy's time per step is measured twice: over the batches (``compute_s``, shared out
    over the episodes that drove in each call), and driving the first scenario alone, a batch
    of one, as one robot runs it (``single_s``)."""
    from fuzzynav.progress import Progress

    names = tuple(c.name for c in contenders)
    if len(set(names)) != len(names):
        raise ValueError(f"contender names must be unique, got {list(names)}")
    seeds = np.asarray(seeds, dtype=np.uint64)
    kinds = np.asarray(kinds, dtype=int)
    starts = range(0, len(seeds), chunk)
    worlds = [scenario_batch(generators, seeds[s:s + chunk], kinds[s:s + chunk]) for s in starts]
    diff: dict[str, list[np.ndarray]] = {}
    for w in worlds:
        for key, value in difficulty(w).items():
            diff.setdefault(key, []).append(value)
    metrics: dict[str, dict[str, np.ndarray]] = {}
    compute_s: dict[str, float] = {}
    robot_steps: dict[str, int] = {}
    single_s: dict[str, float] = {}
    single_steps: dict[str, int] = {}
    shown: dict[str, tuple[World, Trajectory]] = {}
    bar = Progress(len(seeds) * len(contenders), "evaluate", "episodes", enabled=progress)
    try:
        for c in contenders:
            bar.fields["controller"] = c.name
            settings = c.settings(rollout_config) if c.settings else rollout_config
            clock = [0.0]
            parts: dict[str, list[np.ndarray]] = {k: [] for k in _METRICS}
            steps = 0
            for s, world in zip(starts, worlds, strict=True):
                noise = ScenarioNoise(seeds[s:s + chunk], 1)
                result = rollout(world, _timed(c.make(), clock), settings, noise)
                for key in _METRICS:
                    parts[key].append(np.asarray(getattr(result.metrics, key)))
                steps += int(result.final.metrics.n_steps.sum())
                bar.update(bar.done + world.batch)
            metrics[c.name] = {k: np.concatenate(v) for k, v in parts.items()}
            compute_s[c.name] = clock[0]
            robot_steps[c.name] = steps
            alone, one = [0.0], take_episodes(worlds[0], slice(0, 1))
            result = rollout(one, _timed(c.make(), alone), rollout_config,
                             ScenarioNoise(seeds[:1], 1))
            single_s[c.name] = alone[0]
            single_steps[c.name] = int(result.final.metrics.n_steps.sum())
            if show > 0:
                n = min(show, len(seeds))
                few = take_episodes(worlds[0], slice(0, n)) if n <= worlds[0].batch else \
                    scenario_batch(generators, seeds[:n], kinds[:n])
                rec = rollout(few, c.make(), dataclasses.replace(settings, record=True),
                              ScenarioNoise(seeds[:n], 1))
                shown[c.name] = (few, rec.trajectory)
    finally:
        bar.close()
    failed = None
    if failures > 0 and contenders:
        first = contenders[0]
        index = pick_failures(metrics[first.name]["arrived"], kinds, failures)
        if len(index):
            few = scenario_batch(generators, seeds[index], kinds[index])
            settings = first.settings(rollout_config) if first.settings else rollout_config
            rec = rollout(few, first.make(), dataclasses.replace(settings, record=True),
                          ScenarioNoise(seeds[index], 1))
            again = {k: np.asarray(getattr(rec.metrics, k)) for k in _METRICS}
            failed = (index, few, rec.trajectory, again)
    return EvaluationRun(names=names, seeds=seeds, kinds=kinds,
                         difficulty={k: np.concatenate(v) for k, v in diff.items()},
                         metrics=metrics, compute_s=compute_s, robot_steps=robot_steps,
                         single_s=single_s, single_steps=single_steps, shown=shown,
                         failed=failed)


def pick_failures(arrived: np.ndarray, kinds: np.ndarray, n: int) -> np.ndarray:
    """Indices of up to ``n`` episodes that did not arrive, one family at a time in turn (each
    family's first failures first), so a few pictures show every family that fails."""
    queues = [list(np.flatnonzero(~np.asarray(arrived, bool) & (kinds == k)))
              for k in np.unique(kinds)]
    picked: list[int] = []
    while len(picked) < n and any(queues):
        for q in queues:
            if q and len(picked) < n:
                picked.append(int(q.pop(0)))
    return np.array(picked, dtype=int)
