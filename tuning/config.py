"""The tuning config: one YAML file -> nested frozen dataclasses, validated on load.

Every field carries a comment saying what it is and its unit. Loading rejects unknown keys and
bad values with a message naming the dotted field (``search.population must be >= 4, got 2``).
Fields whose value is a mapping with a ``type:`` key (``search.sampler``,
each of ``scenarios.generators``) pick a registered variant; the rest of that mapping fills the
variant's own dataclass. :func:`dump_config` writes the resolved config that each run saves
beside its results, and :func:`load_config` reads it back to an equal object.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import re
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import yaml

from fuzzynav.controllers.recovery import RecoveryParams
from fuzzynav.params import SearchRanges
from fuzzynav.robot import LidarParams, RobotParams
from fuzzynav.sim.perception import PerceptionParams
from fuzzynav.sim.randomize import RandomizeParams
from fuzzynav.sim.social import SocialForceParams
from tuning._validate import (
    ConfigError,
    Named,
    VariantRegistry,
    from_data,
    short_repr,
    spec,
    to_data,
)
from tuning.redact import redact_url

__all__ = [
    "CmaesSampler",
    "ConfigError",
    "ControllerConfig",
    "Named",
    "CostConfig",
    "Nsga2Sampler",
    "ScenariosConfig",
    "SearchConfig",
    "SepCmaesSampler",
    "SimulationConfig",
    "SplitConfig",
    "StorageConfig",
    "TpeSampler",
    "TuneConfig",
    "config_from_data",
    "config_record",
    "dump_config",
    "get_generator_params",
    "get_sampler_config",
    "load_config",
    "read_yaml",
    "register_generator_params",
    "register_sampler_config",
]


# --- registries -------------------------------------------------------------------------------


def _simulator_scenarios() -> ModuleType | None:
    try:
        return importlib.import_module("fuzzynav.sim.scenarios")
    except ImportError:
        return None


def _resolve_generator(name: str) -> type | None:
    """A scenario generator's ``Params`` dataclass, from the simulator's own registry."""
    scenarios = _simulator_scenarios()
    if scenarios is None:
        return None
    try:
        params = scenarios.get_scenario(name).params_type
    except KeyError:
        return None
    return params if dataclasses.is_dataclass(params) else None


def _known_generators() -> list[str]:
    scenarios = _simulator_scenarios()
    return sorted(getattr(scenarios, "SCENARIOS", {})) if scenarios is not None else []


_GENERATORS = VariantRegistry(
    "scenario generator", resolve=_resolve_generator, known=_known_generators, named=True
)
_SAMPLERS = VariantRegistry("sampler")


def register_generator_params(name: str, params_cls: type) -> None:
    """Make a ``scenarios.generators`` entry ``type: name`` build ``params_cls``."""
    _GENERATORS.register(name, params_cls)


def get_generator_params(name: str) -> type:
    """The ``Params`` dataclass of scenario generator ``name``."""
    cls = _GENERATORS.get(name)
    if cls is None:
        raise KeyError(f"unknown scenario generator {name!r}; known: {_GENERATORS.names()}")
    return cls


def register_sampler_config(name: str, cls: type) -> None:
    """Make ``search.sampler.type: name`` build ``cls``."""
    _SAMPLERS.register(name, cls)


def get_sampler_config(name: str) -> type:
    """The settings dataclass of sampler ``name``."""
    cls = _SAMPLERS.get(name)
    if cls is None:
        raise KeyError(f"unknown sampler {name!r}; known: {_SAMPLERS.names()}")
    return cls


# --- sampler settings -------------------------------------------------------------------------


@dataclass(frozen=True)
class CmaesSampler:
    """CMA-ES (Hansen 2016); the separable variant (Ros & Hansen 2008) for large D."""

    sigma0: float = spec(0.1, gt=0.0, le=1.0)  # initial step size, in unit-box coordinates
    separable: bool | None = None  # diagonal covariance; null: only when D > separable_above_dim
    separable_above_dim: int = spec(100, ge=1)  # the D above which null picks the separable form


@dataclass(frozen=True)
class SepCmaesSampler(CmaesSampler):
    """CMA-ES with a diagonal covariance whatever D is."""

    separable: bool | None = True  # always separable; kept so the resolved config reads true


@dataclass(frozen=True)
class TpeSampler:
    """Tree-structured Parzen estimator (Bergstra et al. 2011)."""

    n_startup_trials: int = spec(10, ge=0)  # random trials before the model is used
    multivariate: bool = True  # model the coordinates jointly


@dataclass(frozen=True)
class Nsga2Sampler:
    """NSGA-II (Deb et al. 2002) for several objectives; ``search.population`` is its size."""

    crossover_prob: float = spec(0.9, ge=0.0, le=1.0)  # probability of a crossover per child
    mutation_prob: float | None = spec(None, ge=0.0, le=1.0)  # per coordinate; null: 1 / D


register_sampler_config("cmaes", CmaesSampler)
register_sampler_config("sep-cmaes", SepCmaesSampler)
register_sampler_config("tpe", TpeSampler)
register_sampler_config("nsga2", Nsga2Sampler)

# Quantities a multi-objective search may minimise side by side (see tuning.cost).
OBJECTIVE_NAMES = ("cost", "path_ratio", "collision", "timeout", "smoothness", "clearance")


# --- sections ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class SplitConfig:
    """One set of scenarios: how many, and the seed they are drawn from."""

    count: int = spec(16, ge=1, le=100_000)  # S, scenarios per evaluation
    seed: int = spec(0, ge=0)  # root seed of this split's scenarios
    resample: bool = False  # draw fresh scenarios every generation (train split only)


@dataclass(frozen=True)
class ScenariosConfig:
    """Where the robot drives: a registered generator and the train/validation/test splits."""

    # Each entry's `type:` names a registered generator (a family), the rest fills its Params;
    # scenario j of a split comes from generator j mod len(generators) (of those it draws from).
    generators: tuple[Named, ...] = spec(variants=_GENERATORS)
    train: SplitConfig = SplitConfig(count=16, seed=0, resample=True)  # seen by the search
    validation: SplitConfig = SplitConfig(count=32, seed=1_000_000)  # selects what is exported
    test: SplitConfig = SplitConfig(count=64, seed=2_000_000)  # reported, never seen in tuning
    # Families (generator types) the train split leaves out entirely: never seen in tuning,
    # in validation and test like every other family. () for none.
    held_out: tuple[str, ...] = ()

    @property
    def families(self) -> tuple[str, ...]:
        """The name of each generator: its type, with its index where a type repeats."""
        types = [g.type for g in self.generators]
        return tuple(t if types.count(t) == 1 else f"{t}#{i}" for i, t in enumerate(types))

    def kinds(self, split: str, count: int) -> np.ndarray:
        """(count,) the generator index of each scenario of a split: the generators it draws
        from (every one but the held-out families for train), in turn."""
        pool = [i for i, g in enumerate(self.generators)
                if split != "train" or g.type not in self.held_out]
        return np.asarray(pool, dtype=int)[np.arange(count) % len(pool)]

    def __post_init__(self) -> None:
        types = {g.type for g in self.generators}
        for name in self.held_out:
            if name not in types:
                raise ValueError(f"scenarios.held_out: {name!r} is not the type of any of "
                                 f"scenarios.generators ({', '.join(sorted(types))})")
        if types and types <= set(self.held_out):
            raise ValueError("scenarios.held_out leaves the train split no generator")
        seeds = [self.train.seed, self.validation.seed, self.test.seed]
        if len(set(seeds)) != 3:
            raise ValueError("scenarios: train, validation and test need different seeds")
        if self.validation.resample or self.test.resample:
            raise ValueError("scenarios.validation and scenarios.test must not resample")


@dataclass(frozen=True)
class ControllerConfig:
    """The controller the search starts from."""

    start: str = "paper"  # "paper" (the paper's baseline) or a path to a controller JSON file
    # a registered baseline (e.g. dwa) whose wheel speeds the start controller's consequents are
    # fitted to by constrained least squares before the search; null: no fitting
    imitate: str | None = None
    imitate_scenarios: int = spec(8, ge=1)  # scenarios the demonstration drives
    # [low, high] searched for each tuned navigator scalar, by its field name; the fields,
    # defaults, units and limits are declared once in fuzzynav.params.NavigatorScalars
    ranges: SearchRanges = SearchRanges()

    def __post_init__(self) -> None:
        if self.start != "paper" and not self.start.endswith(".json"):
            raise ValueError(
                f"controller.start must be 'paper' or a path to a .json file, got {self.start!r}"
            )


@dataclass(frozen=True)
class CostConfig:
    """Cost = path_ratio * mean path-length ratio + collision * rate + timeout * rate + ..."""

    path_ratio: float = spec(1.0, ge=0.0)  # weight of the mean path length / straight line [-]
    collision: float = spec(10.0, ge=0.0)  # weight of the fraction of episodes that collide
    timeout: float = spec(5.0, ge=0.0)  # weight of the fraction of episodes that time out
    smoothness: float = spec(0.0, ge=0.0)  # weight of mean |wheel acceleration| [s^2/m]; 0: off
    wiggle: float = spec(0.0, ge=0.0)  # weight of mean turn reversals per metre [m]; 0: off
    near_miss: float = spec(0.0, ge=0.0)  # weight of the mean near-miss shortfall; 0: off
    near_miss_m: float = spec(0.1, gt=0.0)  # clearance below this counts as a near miss [m]


@dataclass(frozen=True)
class SearchConfig:
    """The optimiser: which sampler, how long, how wide."""

    sampler: Any = spec(default_factory=CmaesSampler, variants=_SAMPLERS)  # `type:` cmaes, ...
    generations: int = spec(20, ge=1, le=100_000)  # populations evaluated after the warm start
    population: int = spec(16, ge=4, le=10_000)  # P, candidates evaluated together in one batch
    seed: int = spec(0, ge=0)  # this worker's seed (sampler and training scenarios)
    objectives: tuple[str, ...] = ("cost",)  # minimised; several only with nsga2 (or tpe)
    n_validate: int = spec(5, ge=0, le=1000)  # best trials by training cost re-run on validation
    # Also re-run on validation: the recombined mean of the last N generations for each N here
    # (single objective; tuning/export.py). () for none.
    mean_windows: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not self.objectives:
            raise ValueError("search.objectives must name at least one objective")
        for name in self.objectives:
            if name not in OBJECTIVE_NAMES:
                raise ValueError(
                    f"search.objectives: {name!r} is not one of {', '.join(OBJECTIVE_NAMES)}"
                )
        if len(set(self.objectives)) != len(self.objectives):
            raise ValueError("search.objectives must not repeat a name")
        many = len(self.objectives) > 1
        if isinstance(self.sampler, CmaesSampler) and many:
            raise ValueError("search.objectives: CMA-ES minimises one objective; use nsga2")
        if isinstance(self.sampler, Nsga2Sampler) and not many:
            raise ValueError("search.objectives: nsga2 needs at least two objectives")
        for window in self.mean_windows:
            if not 1 <= window <= self.generations:
                raise ValueError(f"search.mean_windows: {window} must lie in [1, generations = "
                                 f"{self.generations}]")
        if not many and self.n_validate == 0 and not self.mean_windows:
            raise ValueError("search.n_validate must be >= 1 when search.mean_windows is empty "
                             "(validation needs a candidate)")

    @property
    def budget(self) -> int:
        """Trials in a finished study: the warm start plus every generation."""
        return 1 + self.generations * self.population


@dataclass(frozen=True)
class StorageConfig:
    """Where the study lives; its state there is what lets any process resume it."""

    url: str | None = None  # null: journal file results/<name>/journal.log; or postgresql://...
    study: str | None = None  # study name shared by every worker; null: the run's name
    # Database storages: each worker records a heartbeat of its running trials this often [s];
    # a trial whose heartbeat is older than grace_s is failed and queued again for any worker.
    heartbeat_s: int = spec(30, ge=1, le=3600)
    grace_s: int | None = spec(None, ge=1)  # [s]; null: 4 x heartbeat_s

    def __post_init__(self) -> None:
        if self.url is not None and "://" in self.url:
            scheme = self.url.split("://", 1)[0]
            if not scheme.startswith(("postgresql", "sqlite", "mysql")):
                raise ValueError(
                    f"storage.url must be a file path or a postgresql://, sqlite:// "
                    f"or mysql:// URL, got scheme {scheme[:40]!r}"
                )
        if self.grace_s is not None and self.grace_s <= self.heartbeat_s:
            raise ValueError(f"storage.grace_s ({self.grace_s}) must exceed storage.heartbeat_s "
                             f"({self.heartbeat_s})")


@dataclass(frozen=True)
class SimulationConfig:
    """How each episode is simulated; the route-following settings go into the controller."""

    max_time_s: float = spec(90.0, gt=0.0)  # an episode still running then is a timeout [s]
    reach_m: float = spec(0.3, gt=0.0)  # an intermediate waypoint counts as passed within [m]
    goal_tolerance_m: float = spec(0.15, gt=0.0)  # the goal counts as reached within [m]
    sensor_noise: bool = True  # lidar range noise and dropouts (the lidar section's levels)
    wheel_slip_std: float = spec(0.0, ge=0.0)  # relative std of ground travel per wheel [-]
    perception: PerceptionParams = PerceptionParams()  # scan -> obstacle tracks
    # when progress stalls, a detour on the scan (fuzzynav/controllers/recovery.py); it goes
    # into the controller file: stall_time_s 0 turns it off
    recovery: RecoveryParams = RecoveryParams()
    # Domain randomisation: ranges [low, high] from which each scenario draws its robot, from
    # its own seed (the same for every candidate and process); null (or a range left out): the
    # nominal value. Fields (declared, bounded and commented in fuzzynav/sim/randomize.py):
    #   range_noise_std_m  lidar range noise std [m], replaces lidar.range_noise_std_m; >= 0
    #   dropout_prob       lidar no-return probability [-], replaces lidar.dropout_prob; < 1
    #   mount_offset_deg   lidar yaw on the robot [deg]: cast at nominal + offset, reported at
    #                      the nominal angles; within +-10
    #   wheel_slip_std     relative ground-travel std per wheel and period [-], replaces
    #                      wheel_slip_std above; <= 0.5
    #   encoder_jitter_ticks  std of each wheel's miscount per period [pulses], rounded; <= 100
    #   wheel_accel_factor factor on robot.max_wheel_accel_mps2 [-]; in [0.01, 10]
    #   command_latency_s  scan to command acting [s]; at most robot.control_period_s
    #   n_beams            lidar beams per revolution, whole numbers; replaces lidar.n_beams
    randomize: RandomizeParams | None = None
    # The Social Force Model of the reactive pedestrians (pysocialforce 1.1.2's defaults; each
    # field declared and commented in fuzzynav/sim/social.py), the same for every scenario.
    social: SocialForceParams = SocialForceParams()


_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")
MAX_BEAMS = 20_000  # lidar.n_beams; scanners give a few thousand returns a turn
MAX_SLOTS = 256  # simulation.perception.n_slots, obstacle tracks per robot
# Bytes per simulated episode, a rough lower estimate of the rollout's arrays: per beam (ranges,
# angles, hit points, noise, masks), per track slot, and a fixed part (pose, encoders, metrics).
_BYTES_PER_BEAM, _BYTES_PER_SLOT, _BYTES_PER_EPISODE = 64, 192, 2048


def batch_memory_bytes(config: TuneConfig) -> int:
    """A rough lower estimate [bytes] of the largest batch one process simulates: the most
    candidates evaluated together (a generation, or the validation candidates) times the most
    scenarios of a split, shared out over ``n_jobs`` processes."""
    search, splits = config.search, config.scenarios
    candidates = max(search.population, search.n_validate + len(search.mean_windows) + 2)
    scenarios = max(splits.train.count, splits.validation.count, splits.test.count)
    episodes = candidates * -(-scenarios // config.n_jobs)
    per = (_BYTES_PER_BEAM * _most_beams(config)
           + _BYTES_PER_SLOT * config.simulation.perception.n_slots + _BYTES_PER_EPISODE)
    return episodes * per


def _most_beams(config: TuneConfig) -> int:
    """The most beams a scan of the config has: lidar.n_beams, or the drawn counts' high."""
    drawn = getattr(config.simulation.randomize, "n_beams", None)
    return config.lidar.n_beams if drawn is None else drawn[1]


def _physical_memory_bytes() -> int | None:
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


@dataclass(frozen=True)
class TuneConfig:
    """Everything ``fuzzynav tune`` needs; saved resolved beside each run's results."""

    name: str  # the run; outputs go to <results_dir>/<name>/
    scenarios: ScenariosConfig  # what the robot drives through
    robot: RobotParams = RobotParams()  # geometry and limits of the robot
    lidar: LidarParams = LidarParams()  # the scanner
    controller: ControllerConfig = ControllerConfig()  # where the search starts
    cost: CostConfig = CostConfig()  # weights of the scalar cost
    search: SearchConfig = SearchConfig()  # sampler, budget and seed
    storage: StorageConfig = StorageConfig()  # journal file or database
    simulation: SimulationConfig = SimulationConfig()  # episode length, noise, perception
    n_jobs: int = spec(1, ge=1, le=1024)  # processes that share each generation's batch
    # parent of the run directory; runs/ is git-ignored, results/ holds the shipped reference
    results_dir: str = "runs"

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise ValueError(f"name must be letters, digits, '_', '-' or '.' (at most 100), "
                             f"got {_short(self.name)}")
        for i, generator in enumerate(self.scenarios.generators):
            # a generator lays its scenarios out (start clear of obstacles, room to pass) for
            # a robot: the one that drives them
            radius = getattr(generator.params, "robot_radius_m", None)
            if radius is not None and radius != self.robot.radius_m:
                raise ValueError(
                    f"scenarios.generators[{i}].robot_radius_m is {radius} but robot.radius_m "
                    f"is {self.robot.radius_m}: scenarios must be laid out for the robot that "
                    "drives them (give the generator the robot's radius)")
        if self.lidar.n_beams > MAX_BEAMS:
            raise ValueError(f"lidar.n_beams must be <= {MAX_BEAMS}, got {self.lidar.n_beams}")
        latency = getattr(self.simulation.randomize, "command_latency_s", None)
        if latency is not None and latency[1] > self.robot.control_period_s:
            raise ValueError(f"simulation.randomize.command_latency_s must be at most "
                             f"robot.control_period_s ({self.robot.control_period_s} s), got "
                             f"high {latency[1]:g}")
        slots = self.simulation.perception.n_slots
        if slots > MAX_SLOTS:
            raise ValueError(f"simulation.perception.n_slots must be <= {MAX_SLOTS}, got {slots}")
        need, have = batch_memory_bytes(self), _physical_memory_bytes()
        if have is not None and need > have:
            raise ValueError(
                f"the largest batch needs about {need / 2**30:.1f} GiB per process, more than "
                f"this machine's {have / 2**30:.1f} GiB: lower search.population, "
                "scenarios.*.count or lidar.n_beams, or raise n_jobs")

    @property
    def run_dir(self) -> Path:
        """``<results_dir>/<name>``: the run's outputs and, by default, its journal."""
        return Path(self.results_dir) / self.name

    @property
    def study_name(self) -> str:
        return self.storage.study or self.name

    def out_overrides(self, out: str | Path) -> dict[str, Any]:
        """The overrides that put this config's run in the folder ``out`` (``--out DIR``); the
        study keeps this config's name."""
        out = Path(out)
        if not out.name or out.name in (".", ".."):
            out = out.resolve()
        if not _NAME.match(out.name):
            raise ConfigError(f"--out {_short(str(out))}: the folder's name must be letters, "
                              "digits, '_', '-' or '.' (it names the run)")
        return {"results_dir": str(out.parent), "name": out.name, "storage.study": self.study_name}


def config_from_data(data: Any, base_dir: Path | None = None) -> TuneConfig:
    """Validate plain data (a parsed YAML document) into a :class:`TuneConfig`.

    A relative ``controller.start`` path, and a generator's relative ``map`` path (the ``map``
    generator's map_server YAML), are taken relative to ``base_dir`` (the config's folder).
    """
    config = from_data(TuneConfig, _maps_relative_to(data, base_dir), "")
    start = config.controller.start
    if start != "paper":
        path = Path(start)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            raise ConfigError(f"controller.start: no such file {str(path)!r}")
        config = dataclasses.replace(config, controller=dataclasses.replace(
            config.controller, start=str(path)))
    return config


def _maps_relative_to(data: Any, base_dir: Path | None) -> Any:
    """``data`` with each generator's relative ``map`` path made relative to ``base_dir``."""
    generators = (data.get("scenarios") or {}).get("generators") if isinstance(data, dict) else None
    if base_dir is None or not isinstance(generators, list):
        return data
    fixed = []
    for g in generators:
        if isinstance(g, dict) and isinstance(g.get("map"), str) and not Path(
                g["map"]).is_absolute():
            g = {**g, "map": str(base_dir / g["map"])}
        fixed.append(g)
    return {**data, "scenarios": {**data["scenarios"], "generators": fixed}}


def load_config(path: str | Path, overrides: dict[str, Any] | None = None) -> TuneConfig:
    """Read and validate a YAML config; ``overrides`` maps dotted fields to values.

    For example ``{"search.seed": 3, "storage.url": "postgresql://..."}``.

    Overrides are applied to the data before validation, so they are checked like the file.
    """
    path = Path(path)
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the config must be a mapping at the top level")
    for dotted, value in (overrides or {}).items():
        _set_dotted(data, dotted, value)
    return config_from_data(data, base_dir=path.parent)


def config_record(config: TuneConfig) -> dict[str, Any]:
    """The resolved config as plain data for the records of a run (``config.yaml``, the
    controller's provenance): every default written out, the storage password left out."""
    data = to_data(config)
    data["storage"]["url"] = redact_url(config.storage.url)
    return data


# --- reading YAML -----------------------------------------------------------------------------

# A document may use anchors and aliases, but not to grow past this many nodes once every alias
# is expanded ("billion laughs": nine nested aliases of ten make 10^9 list items from 1 kB).
MAX_YAML_NODES = 100_000
MAX_MESSAGE_CHARS = 400  # an error message echoes at most this much of a value


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses duplicate keys and documents that expand too far."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:  # an unhashable key; the base class says so
                break
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    "while reading a mapping", node.start_mark,
                    f"found the key {_short(key)} twice", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _expanded_size(node: yaml.Node, memo: dict[int, int]) -> int:
    """Nodes in ``node`` once every alias is expanded (shared nodes counted per use)."""
    known = memo.get(id(node))
    if known is not None:
        return known
    memo[id(node)] = MAX_YAML_NODES + 1  # a recursive alias expands without end
    if isinstance(node, yaml.SequenceNode):
        size = 1 + sum(_expanded_size(child, memo) for child in node.value)
    elif isinstance(node, yaml.MappingNode):
        size = 1 + sum(_expanded_size(k, memo) + _expanded_size(v, memo) for k, v in node.value)
    else:
        size = 1
    memo[id(node)] = size = min(size, MAX_YAML_NODES + 1)
    return size


def read_yaml(path: str | Path) -> Any:
    """The YAML document in ``path``, read safely; errors are :class:`ConfigError` as
    ``file:line: message`` (bad syntax, not UTF-8, a duplicate key, too large an expansion)."""
    path = Path(path)
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise ConfigError(f"{path}:{line}: not UTF-8 text (byte 0x{raw[err.start]:02x})") from None
    loader = _StrictLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if _expanded_size(node, {}) > MAX_YAML_NODES:
            raise ConfigError(f"{path}:{node.start_mark.line + 1}: the document expands to more "
                              f"than {MAX_YAML_NODES} values through its aliases (&/*)")
        return loader.construct_document(node)
    except yaml.YAMLError as err:
        raise ConfigError(_yaml_message(path, err)) from None
    except RecursionError:
        raise ConfigError(f"{path}: the document is nested too deeply") from None
    finally:
        loader.dispose()


def _yaml_message(path: Path, err: yaml.YAMLError) -> str:
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    line = f"{mark.line + 1}:" if mark is not None else ""
    problem = getattr(err, "problem", None) or str(err).splitlines()[0]
    context = getattr(err, "context", None)
    text = f"{problem} ({context})" if context and context not in problem else problem
    return f"{path}:{line} {text[:200]}"


def _short(value: Any) -> str:
    return short_repr(value)


def dump_config(config: TuneConfig, path: str | Path | None = None) -> str:
    """The resolved config as YAML (:func:`config_record`); written to ``path`` if given."""
    text = yaml.safe_dump(config_record(config), sort_keys=False, default_flow_style=False)
    if path is not None:  # through a temporary file: a kill leaves the old file or the new
        path = Path(path)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    return text


def _set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = data
    for key in keys[:-1]:
        child = node.get(key)
        if child is None:
            child = node[key] = {}
        elif isinstance(child, str):  # ``sampler: tpe`` shorthand
            child = node[key] = {"type": child}
        elif not isinstance(child, dict):
            raise ConfigError(f"{dotted}: {key} is not a mapping")
        node = child
    node[keys[-1]] = value
