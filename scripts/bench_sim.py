"""Closed-loop simulator benchmark: robot-steps/s for 1..4096 episodes, the per-episode loop
reference, and memory at 4096 episodes. One core: thread pools are pinned to one thread.

    python scripts/bench_sim.py [--steps 20] [--beams 400] [--moving 10] [--json out.json]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402

from fuzzynav.sim.bench import bench_closed_loop  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", default="1,16,64,256,1024,4096",
                        help="comma-separated batch sizes")
    parser.add_argument("--steps", type=int, default=20, help="control periods per batch size")
    parser.add_argument("--beams", type=int, default=400)
    parser.add_argument("--moving", type=int, default=10, help="moving obstacles per episode")
    parser.add_argument("--loop-episodes", type=int, default=8)
    parser.add_argument("--memory-batch", type=int, default=4096, help="0 to skip")
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args(argv)
    out = bench_closed_loop(
        batch_sizes=[int(b) for b in args.batches.split(",")], n_steps=args.steps,
        n_beams=args.beams, n_moving=args.moving, loop_episodes=args.loop_episodes,
        memory_batch=args.memory_batch or None,
    )
    print(f"{args.beams} beams, {args.moving} moving obstacles, "
          f"{out['n_wall_segments']} wall segments; go-to-target stand-in policy")
    print(f"{'batch':>6} {'steps':>6} {'seconds':>9} {'robot-steps/s':>14}")
    for r in out["rows"]:
        rate = r["robot_steps_per_s"]
        print(f"{r['batch']:>6} {r['steps']:>6} {r['seconds']:>9.3f} {rate:>14,.0f}")
    lr = out["loop_reference"]
    print(f"loop reference (B=1 per episode, {lr['episodes']} episodes): "
          f"{lr['robot_steps_per_s']:,.0f} robot-steps/s")
    print(f"best batch {out['best']['batch']}: {out['best']['robot_steps_per_s']:,.0f} "
          f"robot-steps/s, {out['best']['robot_steps_per_s'] / lr['robot_steps_per_s']:.1f}x "
          "the loop")
    if out["memory"]:
        m = out["memory"]
        print(f"memory at {m['batch']} episodes: traced peak {m['traced_peak_mib']:.0f} MiB, "
              f"max RSS {m['max_rss_mib']:.0f} MiB")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
