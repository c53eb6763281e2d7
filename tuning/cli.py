"""``fuzzynav tune CONFIG``: tune a controller, resumably, on one or many machines."""

from __future__ import annotations

import argparse
import sys

HELP = "Tune a controller with the config's sampler; rerun to resume."

EXIT_INTERRUPTED = 130  # stopped by Ctrl-C (SIGINT), after exporting what it had


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", help="YAML config, e.g. configs/warehouse.yaml")
    parser.add_argument("--storage", metavar="URL",
                        help="journal file path or postgresql://user:password@host/db to share a "
                             "study between workers (default: <run dir>/journal.log); the "
                             "password is never written to the outputs")
    parser.add_argument("--study", metavar="NAME",
                        help="study name; workers with the same storage and name cooperate")
    parser.add_argument("--seed", type=int, help="this worker's seed (default: search.seed)")
    parser.add_argument("--n-jobs", type=int, metavar="N",
                        help="processes per generation (default: the config's n_jobs)")
    parser.add_argument("--out", metavar="DIR",
                        help="run directory (default: runs/<name>, which git ignores; "
                             "results/ holds the shipped reference)")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress (default: a bar on a terminal, plain lines off it)")
    parser.add_argument("--benchmark", action="store_true",
                        help="only time one generation with 1 and 2 processes, then exit")


def run(args: argparse.Namespace) -> int:
    from tuning import objective as objective_module
    from tuning.config import ConfigError, load_config
    from tuning.run import FolderInUse, run_tuning
    from tuning.storage import StorageError

    def fail(message: object) -> int:
        print(f"fuzzynav tune: {message}", file=sys.stderr)
        return 2

    try:
        base = load_config(args.config)
        overrides: dict[str, object] = {}
        if args.storage is not None:
            overrides["storage.url"] = args.storage
        if args.study is not None:
            overrides["storage.study"] = args.study
        if args.seed is not None:
            overrides["search.seed"] = args.seed
        if args.n_jobs is not None:
            overrides["n_jobs"] = args.n_jobs
        if args.out is not None:  # an explicit --study wins over the config's name
            overrides = {**base.out_overrides(args.out), **overrides}
        config = load_config(args.config, overrides) if overrides else base
    except (ConfigError, OSError) as err:
        return fail(err)
    objective = objective_module.build_objective(config)
    if args.benchmark:
        times = objective.benchmark((1, 2))
        print(f"one generation ({config.search.population} candidates x "
              f"{config.scenarios.train.count} scenarios): {times[1]:.3f} s with 1 process, "
              f"{times[2]:.3f} s with 2; speedup {times[1] / times[2]:.2f}x")
        return 0
    try:
        result = run_tuning(config, objective, progress=False if args.no_progress else None,
                            handle_sigint=True)
    except (StorageError, FolderInUse) as err:
        return fail(err)
    outcome = result.outcome
    if not result.exported:
        print(f"nothing to do: study {outcome.study.study_name!r} holds its "
              f"{outcome.n_complete} complete trials and {result.run_dir} their outputs",
              file=sys.stderr)
        return 0
    state = "stopped early" if outcome.interrupted else "done"
    print(f"{state}: {outcome.n_complete} complete trials in study "
          f"{outcome.study.study_name!r}; outputs in {result.run_dir}", file=sys.stderr)
    return EXIT_INTERRUPTED if outcome.interrupted else 0
