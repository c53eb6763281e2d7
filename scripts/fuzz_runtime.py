"""Fuzz ``fuzzynav.runtime.Controller.step`` with hypothesis: many episodes of fuzzed scans, times,
beam layouts, encoder counts and poses (``tests/runtime_fuzz.py``), checking that nothing but
ValueError escapes, that no command is non-finite or over the wheel limit, and that every
invalid scan commands STOP.

    python scripts/fuzz_runtime.py [--examples 100000] [--seed 0] [--json out.json]

Prints a plain progress line every ``--every`` examples and a summary at the end.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from hypothesis import HealthCheck, given, seed, settings  # noqa: E402
from runtime_fuzz import episodes, make_controller, run_episode  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--every", type=int, default=5_000, help="progress line interval")
    parser.add_argument("--json", help="also write the summary here")
    args = parser.parse_args(argv)
    ctrl = make_controller()
    totals = {"examples": 0, "steps": 0, "commands": 0, "value_errors": 0}
    t0 = time.monotonic()

    @seed(args.seed)
    @settings(max_examples=args.examples, deadline=None, database=None, derandomize=False,
              suppress_health_check=list(HealthCheck))
    @given(episodes)
    def fuzz(steps):
        n_cmd, n_err = run_episode(ctrl, steps)
        totals["examples"] += 1
        totals["steps"] += len(steps)
        totals["commands"] += n_cmd
        totals["value_errors"] += n_err
        if totals["examples"] % args.every == 0:
            elapsed = time.monotonic() - t0
            eta = elapsed / totals["examples"] * (args.examples - totals["examples"])
            print(f"{totals['examples']} examples, {totals['steps']} steps, "
                  f"{elapsed:.0f} s elapsed, ETA {eta:.0f} s", file=sys.stderr, flush=True)

    fuzz()
    totals["seconds"] = round(time.monotonic() - t0, 1)
    print(json.dumps(totals))
    if args.json:
        Path(args.json).write_text(json.dumps(totals, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
