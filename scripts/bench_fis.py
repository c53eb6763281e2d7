"""Fuzzy engine benchmark: paper-baseline TFLC evaluations/s on one core, next to scikit-fuzzy
and the per-sample loop reference. Thread pools are pinned to one thread.

    python scripts/bench_fis.py [--n 100000] [--repeats 5] [--json out.json]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402

from fuzzynav.fis_bench import bench_fis, format_bench  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000, help="engine batch size")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls; the fastest counts")
    parser.add_argument("--skfuzzy-n", type=int, default=2_000, help="inputs for scikit-fuzzy")
    parser.add_argument("--loop-n", type=int, default=2_000, help="inputs for the loop")
    parser.add_argument("--sk-resolution", type=int, default=101, help="output grid points")
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args(argv)
    out = bench_fis(
        n=args.n,
        repeats=args.repeats,
        n_skfuzzy=args.skfuzzy_n,
        n_loop=args.loop_n,
        sk_resolution=args.sk_resolution,
        verbose=False,
    )
    print(format_bench(out))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
