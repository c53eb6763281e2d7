"""``fuzzynav evaluate CONTROLLER.json ... [--baseline NAME ...] --config CONFIG``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HELP = "Compare controllers and baselines, paired seeds."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("controllers", nargs="*", metavar="CONTROLLER.json",
                        help="controller files to evaluate")
    parser.add_argument("--baseline", action="append", default=[], metavar="NAME",
                        help="a registered baseline (paper, straight, dwa, mppi); repeat for "
                             "several")
    parser.add_argument("--dwa-weights", metavar="PATH",
                        help="tuned DWA weights (default: dwa.json beside the first controller "
                             "file, else in the config's run dir, else DWA's hand-set defaults)")
    parser.add_argument("--mppi-weights", metavar="PATH",
                        help="tuned MPPI weights (default: mppi.json beside the first "
                             "controller file, else in the config's run dir, else nav2's "
                             "defaults)")
    parser.add_argument("--config", required=True,
                        help="YAML config: scenarios, time limit, noise, and the robot the "
                             "baselines drive (a controller file drives its own robot, lidar "
                             "and perception)")
    parser.add_argument("--simulator", choices=("batch", "irsim"), default="batch",
                        help="batch: the project's simulator; irsim: the controller files "
                             "driven by the runtime in ir-sim (the 'irsim' extra), in the "
                             "split's worlds converted")
    parser.add_argument("--split", choices=("train", "validation", "test"), default="test")
    parser.add_argument("--episodes", type=int, metavar="N",
                        help="the first N scenarios of the split (default: all of it)")
    parser.add_argument("--seed", type=int, metavar="N",
                        help="draw the scenarios from this root seed instead of the split's "
                             "(a fresh set, e.g. to check a result beyond the test set)")
    parser.add_argument("--per-family", type=int, metavar="N",
                        help="a set of N scenarios of every family (generator) of the config, "
                             "each family's own, instead of the split's mix")
    parser.add_argument("--max-time", type=float, metavar="S",
                        help="episode time limit [s] (default: the config's simulation)")
    parser.add_argument("--show", type=int, default=3, metavar="N",
                        help="scenarios drawn in the trajectory grid (0: none)")
    parser.add_argument("--failures", type=int, default=6, metavar="N",
                        help="with --out, up to N episodes the first controller did not arrive "
                             "in, every failing family in turn, drawn in failures.png (0: none)")
    parser.add_argument("--json", action="store_true", help="print one JSON list")
    parser.add_argument("--out", metavar="DIR",
                        help="write evaluation.json and evaluation.png here (default: no files)")
    parser.add_argument("--no-report", action="store_true",
                        help="write no files even with --out (the default without it)")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress (default: a bar on a terminal, plain lines off it)")


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from fuzzynav.baselines import BASELINES
    from fuzzynav.controller_file import ControllerFileError
    from fuzzynav.evaluation import (
        baseline_contender,
        controller_contender,
        evaluate_contenders,
        format_table,
        rows,
        split_root_seed,
        split_scenarios,
    )
    from tuning.config import ConfigError, load_config
    from tuning.simulation import rollout_config

    def fail(message: str) -> int:
        print(f"fuzzynav evaluate: {message}", file=sys.stderr)
        return 2

    if not args.controllers and not args.baseline:
        return fail("give at least one controller file or --baseline")
    try:
        config = load_config(args.config)
    except (ConfigError, OSError) as err:
        return fail(str(err))
    settings = rollout_config(config)
    if args.max_time is not None:
        settings = dataclasses.replace(settings, max_time_s=args.max_time)
    contenders = []
    try:
        for path in args.controllers:
            stem = Path(path).stem
            name = stem if stem not in [c.name for c in contenders] else str(path)
            contenders.append(controller_contender(path, name))
        for name in dict.fromkeys(args.baseline):
            if name not in BASELINES:
                return fail(f"unknown baseline {name!r}; known: {sorted(BASELINES)}")
            weights, note = None, "defaults"
            baseline = BASELINES[name]
            if baseline.tunable:
                given = getattr(args, f"{name}_weights", None)
                beside = [Path(args.controllers[0]).parent] if args.controllers else []
                found = [d / f"{name}.json" for d in (*beside, config.run_dir)
                         if (d / f"{name}.json").is_file()]
                path = Path(given) if given else (found[0] if found else None)
                if path is not None:
                    weights, note = dataclasses.asdict(baseline.load_weights(path)), str(path)
            contenders.append(baseline_contender(name, config.robot, weights, note))
        seeds, kinds = split_scenarios(config, args.split, args.episodes, args.seed,
                                       args.per_family)
        root = split_root_seed(config, args.split, args.seed)
    except (ControllerFileError, ValueError, OSError) as err:
        return fail(str(err))
    generators = tuple((g.type, g.params) for g in config.scenarios.generators)
    if args.simulator == "irsim":
        return _run_irsim(args, config, generators, seeds, kinds, settings.max_time_s, fail)
    report = args.out is not None and not args.no_report
    result = evaluate_contenders(contenders, generators, settings, seeds, kinds,
                                 show=args.show if report else 0,
                                 progress=False if args.no_progress else None,
                                 failures=max(args.failures, 0) if report else 0)
    table = rows(result, contenders, args.split if args.seed is None else None, root,
                 config.scenarios.families, config.scenarios.held_out)
    if args.json:
        print(json.dumps(table, indent=2))
    else:
        drawn = f"{args.split} split" if args.seed is None else f"root seed {args.seed}"
        print(f"{config.name}, {drawn}: {len(seeds)} scenarios, the same for every controller")
        print(format_table(table))
    if report:
        from fuzzynav.plots.evaluation import plot_evaluation

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "evaluation.json").write_text(json.dumps(table, indent=2) + "\n",
                                             encoding="utf-8")
        plot_evaluation(table, result.shown, result.metrics, out / "evaluation.png")
        written = [out / "evaluation.png", out / "evaluation.json"]
        if result.failed is not None:
            from fuzzynav.plots.evaluation import plot_failures

            index, world, trajectory, again = result.failed
            families = [config.scenarios.families[k] for k in kinds[index]]
            plot_failures(result.names[0], index, families, world, trajectory, again,
                          out / "failures.png")
            written.append(out / "failures.png")
        print(f"report: {', '.join(map(str, written))}", file=sys.stderr)
    return 0


def _run_irsim(args, config, generators, seeds, kinds, max_time_s: float, fail) -> int:
    """``--simulator irsim``: each controller file on the split's worlds in ir-sim."""
    from fuzzynav.evaluation.irsim import evaluate_irsim, format_irsim_table, irsim_available
    from tuning.simulation import scenario_batch

    if args.baseline:
        return fail("--simulator irsim drives controller files through the runtime; "
                    "baselines run in the batch simulator only")
    if not args.controllers:
        return fail("--simulator irsim needs a controller file")
    if not irsim_available():
        return fail("--simulator irsim needs ir-sim (pip install 'fuzzynav[irsim]')")
    world = scenario_batch(generators, seeds, kinds)
    tty = sys.stderr.isatty() and not args.no_progress

    def progress(done: int, total: int) -> None:
        if args.no_progress:
            return
        if tty:
            print(f"\rir-sim: {done}/{total} episodes", end="" if done < total else "\n",
                  file=sys.stderr, flush=True)
        elif done == total or done % 10 == 0:
            print(f"ir-sim: {done}/{total} episodes", file=sys.stderr, flush=True)

    table = [evaluate_irsim(path, world, max_time_s, seed=int(seeds[0]), progress=progress)
             for path in args.controllers]
    if args.json:
        print(json.dumps(table, indent=2))
    else:
        print(f"{config.name}, {args.split} split in ir-sim: {len(seeds)} scenarios")
        print(format_irsim_table(table))
    if args.out is not None and not args.no_report:  # files only where told, as above
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "evaluation_irsim.json").write_text(json.dumps(table, indent=2) + "\n",
                                                   encoding="utf-8")
        print(f"report: {out / 'evaluation_irsim.json'}", file=sys.stderr)
    return 0
