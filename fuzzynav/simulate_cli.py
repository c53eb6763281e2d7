"""``fuzzynav simulate``: drive a controller through a registered scenario and draw it.

    fuzzynav simulate paper_b --out fig7b.png
    fuzzynav simulate warehouse --controller results/warehouse/controller.json --seed 3 --gif
    fuzzynav simulate configs/floor.yaml --controller results/floor/controller.json

The picture is the paper's Fig. 7: the robot's path coloured by the active controller, the
obstacles' paths, and the zones where the controller switched. A config drives its first
generator under its own `simulation` section (time limit, noise, randomisation, people's
model), as ``fuzzynav evaluate`` does, read by the application installed beside the library
(entry point group ``fuzzynav.configs``); a controller file brings its own robot, lidar and
perception.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "Drive a controller through a scenario and draw it (like the paper's Fig. 7)."

_REPO = Path(__file__).resolve().parents[1]
DEFAULT_MAX_TIME_S = 90.0  # episode limit of a registered scenario [s]
CONFIG_READERS = "fuzzynav.configs"  # entry points: config path -> (scenario, params, settings)
# scenario -> the tuned controller shipped for it (used when --controller is not given)
SHIPPED: dict[str, Path] = {"warehouse": _REPO / "results" / "warehouse" / "controller.json"}
OUT_DIR = Path("simulations")  # default folder of the pictures, relative to the working dir


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario", help="a registered scenario (paper_a, paper_b, paper_c, warehouse, library, "
        "aisles, hall, corridor, clutter, map), or a tuning config (.yaml) whose first "
        "generator is used, e.g. configs/floor.yaml"
    )
    parser.add_argument(
        "--controller",
        type=Path,
        default=None,
        help="controller JSON (default: the shipped tuned controller of the scenario, "
             "results/warehouse/controller.json for warehouse; else the paper baseline)",
    )
    parser.add_argument("--baseline", action="store_true",
                        help="drive the paper baseline even where a tuned controller is shipped")
    parser.add_argument("--seed", type=int, default=0, help="scenario and noise seed")
    parser.add_argument("--max-time", type=float, default=None,
                        help=f"episode limit [s] (default: a config's simulation.max_time_s, "
                             f"else {DEFAULT_MAX_TIME_S:g})")
    parser.add_argument("--out", type=Path, default=None,
                        help=f"PNG path (default: {OUT_DIR}/SCENARIO-seedN.png)")
    parser.add_argument("--gif", action="store_true", help="also write an animated GIF")
    parser.add_argument("--log", type=Path, metavar="FILE.mcap", default=None,
                        help="also write the episode as MCAP with ROS 2 messages (the logs extra)")


def run(args: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from fuzzynav.controller_file import ControllerFile, ControllerFileError, load_controller
    from fuzzynav.controllers import paper_baseline
    from fuzzynav.params import ControllerLimits
    from fuzzynav.plots.trajectory import animate_episode, plot_episode
    from fuzzynav.sim.policies import navigator_policy
    from fuzzynav.sim.rollout import RolloutConfig, rollout
    try:
        scenario, scenario_params, settings = _scenario(args.scenario)
    except (KeyError, ValueError, OSError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) else str(exc)
        print(f"fuzzynav simulate: {message}", file=sys.stderr)
        return 2
    controller_path = args.controller
    if controller_path is None and not args.baseline and args.scenario in SHIPPED:
        if SHIPPED[args.scenario].is_file():
            controller_path = SHIPPED[args.scenario]
        else:
            print(f"fuzzynav simulate: no shipped controller at {SHIPPED[args.scenario]}; "
                  "driving the paper baseline", file=sys.stderr)
    if controller_path is None:
        ctrl = ControllerFile.from_params(paper_baseline(), ControllerLimits())
        name = "paper baseline"
    else:
        try:
            ctrl = load_controller(controller_path)
            ctrl.perception_params()
        except ControllerFileError as exc:
            print(f"fuzzynav simulate: {exc}", file=sys.stderr)
            return 2
        name = (str(controller_path.resolve().relative_to(_REPO))
                if controller_path.resolve().is_relative_to(_REPO) else str(controller_path))
    nav = ctrl.navigator()
    base = settings or RolloutConfig(max_time_s=DEFAULT_MAX_TIME_S)
    max_time = base.max_time_s if args.max_time is None else args.max_time
    config = ctrl.rollout_config(dataclasses.replace(base, max_time_s=max_time, record=True))
    world = scenario.generate(scenario_params, 1, np.random.default_rng(args.seed))
    policy = navigator_policy(nav)
    result = rollout(world, policy, config, rng=args.seed)
    m = result.metrics
    outcome = "arrived" if m.arrived[0] else "collided" if m.collided[0] else "timed out"
    title = (
        f"{args.scenario} (seed {args.seed}), {name}: {outcome} at {m.end_time_s[0]:.1f} s, "
        f"path ratio {m.path_ratio[0]:.2f}"
    )
    out = args.out or OUT_DIR / f"{Path(args.scenario).stem}-seed{args.seed}.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    plot_episode(world, result.trajectory, 0, out, zones=nav, title=title)
    print(f"{title}\nwrote {out}")
    if args.gif:
        gif = out.with_suffix(".gif")
        animate_episode(world, result.trajectory, gif, robot_radius_m=ctrl.robot.radius_m,
                        progress=_Progress(f"writing {gif}"))
        print(f"wrote {gif}")
    if args.log is not None:
        from fuzzynav.logs import ZoneGeometry, write_simulated_episode

        write_simulated_episode(args.log, world, policy, dataclasses.replace(config, record=False),
                                np.random.default_rng(args.seed),
                                zones=ZoneGeometry.of_controller_file(ctrl),
                                meta={"scenario": args.scenario, "seed": args.seed,
                                      "controller": name})
        print(f"wrote {args.log}")
    return 0


class _Progress:
    """``(i, n)`` -> progress on stderr: a line redrawn in place on a terminal, else a plain
    line every tenth of the way."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.tty = sys.stderr.isatty()
        self._last = -1

    def __call__(self, i: int, n: int) -> None:
        done = i + 1
        if self.tty:
            end = "\n" if done >= n else ""
            print(f"\r{self.label}: frame {done}/{n}", end=end, file=sys.stderr, flush=True)
            return
        tenth = (10 * done) // max(n, 1)
        if tenth > self._last:
            self._last = tenth
            print(f"{self.label}: frame {done}/{n} ({100 * done // max(n, 1)} %)",
                  file=sys.stderr, flush=True)


def _scenario(name: str):
    """(scenario, params, settings): a registered scenario with its default params and no
    settings, or a config file's first generator with the config's simulator settings (time
    limit, noise, randomisation, people's model) as the installed application reads them
    (``CONFIG_READERS``); without one, the generator alone."""
    from importlib.metadata import entry_points

    from fuzzynav.sim.scenarios import get_scenario

    if not name.endswith((".yaml", ".yml")):
        scenario = get_scenario(name)
        return scenario, scenario.params_type(), None
    readers = sorted(entry_points(group=CONFIG_READERS), key=lambda ep: ep.name)
    if readers:
        return readers[0].load()(name)
    # The library alone: the first generator, read with the library's own validator (a
    # relative map path is the config's folder's, as the tuning config has it).
    import yaml

    from fuzzynav.validate import ValidationError, from_data

    path = Path(name)
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    generators = (data.get("scenarios") or {}).get("generators") if isinstance(data, dict) else None
    if not isinstance(generators, list) or not generators:
        raise ValueError(f"{name}: scenarios.generators must be a non-empty list")
    entry = {"type": generators[0]} if isinstance(generators[0], str) else dict(generators[0])
    if isinstance(entry.get("map"), str) and not Path(entry["map"]).is_absolute():
        entry["map"] = str(path.parent / entry["map"])
    scenario = get_scenario(str(entry.pop("type", "")))
    try:
        return scenario, from_data(scenario.params_type, entry, "scenarios.generators[0]"), None
    except ValidationError as exc:
        raise ValueError(f"{name}: {exc}") from exc
