"""Closed-loop simulator benchmark: robot-steps/s for 1..4096 episodes, the per-episode loop
reference, and memory at 4096 episodes, numpy and numba side by side. One core: thread pools
are pinned to one thread.

    python scripts/bench_sim.py [--steps 20] [--beams 400] [--moving 10] [--backends numpy,numba]
                                [--policy stand-in|fuzzy] [--json out.json]

``--policy fuzzy`` drives with the real navigator (TFLC/OAFLC of the paper's baseline
parameters, one controller shared by the batch); ``stand-in`` is the go-to-target policy.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402

from fuzzynav.sim.bench import bench_closed_loop  # noqa: E402
from fuzzynav.sim.policies import go_to_target_policy, navigator_policy  # noqa: E402


def _policy_factory(name: str):
    if name == "stand-in":
        return lambda batch, backend: go_to_target_policy()
    from fuzzynav.controllers import FuzzyNavigator, paper_baseline
    from fuzzynav.params import ControllerLimits

    navigator = FuzzyNavigator.from_params(paper_baseline(), ControllerLimits())
    return lambda batch, backend: navigator_policy(navigator, backend)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", default="1,16,64,256,1024,4096",
                        help="comma-separated batch sizes")
    parser.add_argument("--steps", type=int, default=20, help="control periods per batch size")
    parser.add_argument("--beams", type=int, default=400)
    parser.add_argument("--moving", type=int, default=10, help="moving obstacles per episode")
    parser.add_argument("--loop-episodes", type=int, default=8)
    parser.add_argument("--memory-batch", type=int, default=4096, help="0 to skip")
    parser.add_argument("--backends", default="",
                        help="comma-separated, e.g. numpy,numba (default: numpy, and numba if "
                             "installed)")
    parser.add_argument("--policy", choices=("stand-in", "fuzzy"), default="stand-in",
                        help="go-to-target stand-in, or the fuzzy navigator (paper baseline)")
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args(argv)
    out = bench_closed_loop(
        batch_sizes=[int(b) for b in args.batches.split(",")], n_steps=args.steps,
        policy_factory=_policy_factory(args.policy), n_beams=args.beams, n_moving=args.moving,
        loop_episodes=args.loop_episodes,
        memory_batch=args.memory_batch or None,
        backends=args.backends.split(",") if args.backends else None,
    )
    res = out["backends"]
    names = list(res)
    print(f"{args.beams} beams, {args.moving} moving obstacles, "
          f"{out['n_wall_segments']} wall segments; {args.policy} policy; one core")
    print(f"{'batch':>6} " + " ".join(f"{n + ' steps/s':>16}" for n in names))
    for i, row in enumerate(res[names[0]]["rows"]):
        rates = " ".join(f"{res[n]['rows'][i]['robot_steps_per_s']:>16,.0f}" for n in names)
        print(f"{row['batch']:>6} {rates}")
    print(f"{'loop':>6} " + " ".join(
        f"{res[n]['loop_reference']['robot_steps_per_s']:>16,.0f}" for n in names)
        + f"   (B=1 per episode, {args.loop_episodes} episodes)")
    for n in names:
        best, loop = res[n]["best"], res[n]["loop_reference"]["robot_steps_per_s"]
        line = (f"{n}: best batch {best['batch']}: {best['robot_steps_per_s']:,.0f} "
                f"robot-steps/s, {best['robot_steps_per_s'] / loop:.1f}x its loop")
        if n != names[0]:
            ref = res[names[0]]["best"]["robot_steps_per_s"]
            line += f", {best['robot_steps_per_s'] / ref:.1f}x {names[0]}'s best"
        if res[n]["memory"]:
            m = res[n]["memory"]
            line += (f"; at {m['batch']} episodes traced peak {m['traced_peak_mib']:.0f} MiB,"
                     f" max RSS so far {m['max_rss_mib']:.0f} MiB")
        print(line)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({**out, "policy": args.policy}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
