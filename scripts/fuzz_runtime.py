"""Fuzz ``fuzzynav.runtime.Controller.step`` with hypothesis: many episodes of fuzzed scans, times,
beam layouts, encoder counts and poses (``tests/runtime_fuzz.py``), checking that nothing but
ValueError escapes, that no command is non-finite or over the wheel limit, and that every
invalid scan commands STOP.

    python scripts/fuzz_runtime.py [--examples 100000] [--jobs 2] [--seed 0] [--json out.json]

``--jobs N`` splits the examples over N processes, seeds ``seed .. seed + N - 1``. Prints a
plain progress line every ``--every`` examples (per process) and the summed totals at the end.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402
from runtime_fuzz import episodes, make_controller, run_episode  # noqa: E402


def fuzz(examples: int, seed_: int, every: int) -> dict[str, float]:
    """Run ``examples`` hypothesis examples with seed ``seed_``; the totals (raises on a
    property violation, with hypothesis' report of the failing example)."""
    ctrl = make_controller()
    totals = {"examples": 0, "steps": 0, "commands": 0, "value_errors": 0}
    t0 = time.monotonic()

    @seed(seed_)
    @settings(max_examples=examples, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(episodes)
    def run(steps):
        n_cmd, n_err = run_episode(ctrl, steps)
        totals["examples"] += 1
        totals["steps"] += len(steps)
        totals["commands"] += n_cmd
        totals["value_errors"] += n_err
        if totals["examples"] % every == 0:
            elapsed = time.monotonic() - t0
            eta = elapsed / totals["examples"] * (examples - totals["examples"])
            print(f"[seed {seed_}] {totals['examples']} examples, {totals['steps']} steps, "
                  f"{elapsed:.0f} s elapsed, ETA {eta:.0f} s", file=sys.stderr, flush=True)

    run()
    totals["seconds"] = round(time.monotonic() - t0, 1)
    return totals


def _job(args: tuple[int, int, int]) -> dict[str, float]:
    return fuzz(*args)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=100_000)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--every", type=int, default=5_000, help="progress line interval")
    parser.add_argument("--json", help="also write the summary here")
    args = parser.parse_args(argv)
    jobs = [(args.examples // args.jobs + (i < args.examples % args.jobs), args.seed + i,
             args.every) for i in range(args.jobs)]
    t0 = time.monotonic()
    if args.jobs == 1:
        parts = [fuzz(*jobs[0])]
    else:
        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            parts = pool.map(_job, jobs)
    totals = {k: sum(p[k] for p in parts) for k in ("examples", "steps", "commands",
                                                    "value_errors")}
    totals.update(jobs=args.jobs, seeds=[j[1] for j in jobs],
                  seconds=round(time.monotonic() - t0, 1))
    print(json.dumps(totals))
    if args.json:
        Path(args.json).write_text(json.dumps(totals, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
