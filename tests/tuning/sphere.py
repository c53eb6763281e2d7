"""A cheap deterministic stand-in for the simulator: shifted spheres with per-scenario noise.

Episode (i, j) depends only on candidate ``X[i]`` and scenario seed ``seeds[j]``, as the real
episode function must, so splitting a batch over processes cannot change any result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tuning.config import TuneConfig, register_generator_params
from tuning.objective import BatchObjective

CENTRE = np.array([0.3, 0.7, 0.45, 0.2, 0.6, 0.55])  # optimum of path_ratio
AWAY = np.array([0.8, 0.2, 0.5, 0.7, 0.3, 0.4])  # optimum of clearance


@dataclass(frozen=True)
class DummyGeneratorParams:
    """A scenario generator's settings, as the simulator's registry would provide them."""

    n_obstacles: int = 3  # obstacles per scenario
    obstacle_speed_mps: float = 0.2  # [m/s]

    def __post_init__(self) -> None:
        if self.n_obstacles < 0:
            raise ValueError(f"n_obstacles must be >= 0, got {self.n_obstacles}")


register_generator_params("dummy", DummyGeneratorParams)


@dataclass(frozen=True)
class SphereEpisodes:
    """Metrics per (candidate, scenario); ``nan_above`` turns far candidates' costs into NaN."""

    dim: int = 4
    delay_s: float = 0.0  # sleep per call, so that a test can interrupt an evaluation
    nan_above: float | None = None

    def __call__(self, X: np.ndarray, seeds: np.ndarray, kinds: np.ndarray
                 ) -> dict[str, np.ndarray]:
        if self.delay_s:
            time.sleep(self.delay_s)
        P, S = X.shape[0], seeds.shape[0]
        out = {k: np.zeros((P, S)) for k in ("path_ratio", "clearance_m", "smoothness")}
        out["collision"] = np.zeros((P, S), bool)
        out["timeout"] = np.zeros((P, S), bool)
        for j, seed in enumerate(seeds):
            rng = np.random.default_rng(int(seed))
            shift = rng.normal(0.0, 0.02, self.dim) + 0.01 * kinds[j]  # the scenario
            threshold = rng.uniform(0.2, 0.4)
            d2 = np.sum((X - CENTRE[: self.dim] - shift) ** 2, axis=1)
            out["path_ratio"][:, j] = 1.0 + d2
            out["clearance_m"][:, j] = 1.0 - np.sum((X - AWAY[: self.dim]) ** 2, axis=1)
            out["smoothness"][:, j] = np.abs(X - 0.5).sum(axis=1)
            out["collision"][:, j] = d2 > threshold
            out["timeout"][:, j] = d2 > 2 * threshold
            if self.nan_above is not None:
                out["path_ratio"][d2 > self.nan_above, j] = np.nan
        return out


def sphere_objective(config: TuneConfig, dim: int = 4, **kwargs: object) -> BatchObjective:
    names = tuple(f"c{i}" for i in range(dim))
    return BatchObjective(episodes=SphereEpisodes(dim=dim, **kwargs), names=names,
                          x0=np.full(dim, 0.5), config=config)


def fuzzynav_main(argv: list[str], delay_s: float = 0.0) -> int:
    """``fuzzynav ARGS...`` (the real command line) with this objective in place of the
    simulator's, so that a test can run ``fuzzynav tune`` in a subprocess in a second."""
    import tuning.objective
    from fuzzynav.cli import main as cli_main

    tuning.objective.build_objective = lambda config: sphere_objective(config, delay_s=delay_s)
    return cli_main(argv)


def main(argv: list[str]) -> int:
    """``python sphere.py CONFIG [DELAY_S] [--storage URL --study NAME --seed N]``: one worker;
    ``python sphere.py fuzzynav [--delay S] ARGS...``: the ``fuzzynav`` command (above)."""
    import argparse

    if argv[:1] == ["fuzzynav"]:
        delay = 0.0
        if argv[1:2] == ["--delay"]:
            delay, argv = float(argv[2]), [argv[0], *argv[3:]]
        return fuzzynav_main(argv[1:], delay)

    from tuning.config import load_config
    from tuning.run import run_tuning

    parser = argparse.ArgumentParser()
    parser.add_argument("config")
    parser.add_argument("--delay", type=float, default=0.0)
    parser.add_argument("--storage")
    parser.add_argument("--study")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--out")
    parser.add_argument("--barrier", help="write DIR/ready-<pid>, then wait for DIR/go")
    parser.add_argument("--create-delay", type=float, default=0.0,
                        help="sleep this long [s] before each trial is created, so that a test "
                             "can kill the run while it makes a generation")
    args = parser.parse_args(argv)
    if args.create_delay:
        import optuna

        add_trial = optuna.Study.add_trial

        def slow_add_trial(self: optuna.Study, trial: object) -> None:
            time.sleep(args.create_delay)
            add_trial(self, trial)

        optuna.Study.add_trial = slow_add_trial  # type: ignore[method-assign]
    if args.barrier:
        import os
        from pathlib import Path

        barrier = Path(args.barrier)
        (barrier / f"ready-{os.getpid()}").touch()
        while not (barrier / "go").exists():
            time.sleep(0.01)
    overrides: dict[str, object] = {}
    if args.storage:
        overrides.update({"storage.url": args.storage, "storage.study": args.study})
    if args.seed is not None:
        overrides["search.seed"] = args.seed
    if args.out:
        overrides["results_dir"] = args.out
    config = load_config(args.config, overrides)
    run_tuning(config, sphere_objective(config, delay_s=args.delay), progress=False,
               handle_sigint=True)
    return 0


if __name__ == "__main__":
    import sys

    raise SystemExit(main(sys.argv[1:]))
