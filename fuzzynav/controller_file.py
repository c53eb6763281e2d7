"""The deployable controller file: a versioned JSON of both fuzzy systems and what they expect.

The format is documented in ``docs/controller-format.md``. Loading validates the schema and every
rule-table invariant (coverage, ordering, completeness, limits, and, where the file declares them,
mirror symmetry and the TFLC's steering sense, stop at zero distance and monotonicity in the
distance); any violation is a :class:`ControllerFileError` naming the field. Plain JSON only: no
pickle, no eval. Imports numpy alone, so the runtime on the robot can use it.
"""

from __future__ import annotations

import itertools
import json
import math
import reprlib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from fuzzynav.controllers.navigator import FuzzyNavigator
from fuzzynav.controllers.recovery import RecoveryParams
from fuzzynav.fis import FuzzySystem, OutputVariable, Variable, evaluate, mf_kind
from fuzzynav.params import (
    NAVIGATOR_PARAMS,
    ControllerLimits,
    ControllerParams,
    NavigatorScalars,
    ParamCodec,
)
from fuzzynav.robot import LidarParams, RobotParams
from fuzzynav.sim.perception import PerceptionParams
from fuzzynav.sim.rollout import RolloutConfig
from fuzzynav.validate import spec

__all__ = [
    "FORMAT",
    "VERSION",
    "ControllerFile",
    "ControllerFileError",
    "NavigationParams",
    "bounded_repr",
    "load_controller",
    "perception_params",
    "save_controller",
]

FORMAT = "fuzzynav-controller"
VERSION = 3
_OLDER = {  # why a file of an older version cannot drive as it was tuned to
    1: "version 1 files fed the OAFLC a fixed P_o bias",
    2: "version 2 files braked for obstacles beside the path as well",
}
_POINTS_OF_KIND = {"triangle": 3, "trapezoid": 4, "left_shoulder": 2, "right_shoulder": 2}
_TOL = 1e-9  # slack of the numerical invariant checks [m/s]
_MAX_DEPTH = 32  # deepest nesting of objects and lists a controller file may have
_MAY_BE_ZERO = tuple(p.name for p in NAVIGATOR_PARAMS if p.may_be_zero)  # may be 0, not < 0


class ControllerFileError(ValueError):
    """A controller file that cannot be used; the message names the field."""


@dataclass(frozen=True)
class NavigationParams(NavigatorScalars):
    """Route following, V_omax and the tuned scalars of the zones, the passing side and the
    brake (``fuzzynav.params.NavigatorScalars``, floats here; defaults: the paper's)."""

    waypoint_reach_m: float = spec(0.3, gt=0.0)  # an intermediate waypoint is passed within [m]
    goal_tolerance_m: float = spec(0.15, gt=0.0)  # the goal counts as reached within this [m]
    # V_omax, Eq. (12) [m/s]
    obstacle_speed_max_mps: float = spec(ControllerLimits.obstacle_speed_max_mps, gt=0.0)


@dataclass(frozen=True)
class ControllerFile:
    """Everything the runtime needs, and where it came from."""

    robot: RobotParams
    lidar: LidarParams
    navigation: NavigationParams
    tflc: FuzzySystem
    oaflc: FuzzySystem
    perception: dict[str, Any] = field(default_factory=dict)  # fuzzynav.sim.perception params
    recovery: RecoveryParams = field(default_factory=RecoveryParams)  # detours when stalled
    symmetric: bool = True  # the file claims left/right mirror symmetry; loading checks it
    provenance: dict[str, Any] = field(default_factory=dict)  # config, seed, metrics, versions

    def navigator(self) -> FuzzyNavigator:
        """The batched navigator of this controller (shared by any batch size)."""
        nav = self.navigation
        return FuzzyNavigator(
            tflc=self.tflc,
            oaflc=self.oaflc,
            obstacle_speed_max_mps=nav.obstacle_speed_max_mps,
            robot_radius_m=self.robot.radius_m,
            track_width_m=self.robot.track_width_m,
            **{p.name: np.asarray(getattr(nav, p.name)) for p in NAVIGATOR_PARAMS},
        )

    def perception_params(self) -> PerceptionParams:
        """The perception settings of the file, its lidar's range limits included."""
        return perception_params(self.lidar, self.perception)

    def rollout_config(self, base: RolloutConfig | None = None) -> RolloutConfig:
        """The simulator settings this file implies (its robot, lidar, perception and route
        following), over ``base``'s time limit, noise and backend: a controller runs under
        the robot it was tuned for. The inverse of :meth:`settings_of`."""
        nav = self.navigation
        return replace(base or RolloutConfig(), robot=self.robot, lidar=self.lidar,
                       perception=self.perception_params(), reach_m=nav.waypoint_reach_m,
                       goal_tolerance_m=nav.goal_tolerance_m, recovery=self.recovery)

    @staticmethod
    def settings_of(config: RolloutConfig) -> dict[str, Any]:
        """What a file records of the simulator settings ``config`` (robot, lidar, perception
        without the lidar's range limits, which it takes at run time, and route following), as
        the keyword arguments of :meth:`from_params`; :meth:`rollout_config` reads them back."""
        perception = {k: v for k, v in asdict(config.perception).items()
                      if k not in ("range_min_m", "range_max_m")}
        return {"robot": config.robot, "lidar": config.lidar, "perception": perception,
                "navigation": NavigationParams(waypoint_reach_m=config.reach_m,
                                               goal_tolerance_m=config.goal_tolerance_m),
                "recovery": config.recovery}

    @staticmethod
    def from_params(
        params: ControllerParams,
        limits: ControllerLimits,
        robot: RobotParams | None = None,
        lidar: LidarParams | None = None,
        navigation: NavigationParams | None = None,
        perception: dict[str, Any] | None = None,
        provenance: dict[str, Any] | None = None,
        recovery: RecoveryParams | None = None,
    ) -> ControllerFile:
        """A file for one decoded controller (no batch axis); its unit vector goes in provenance."""
        from fuzzynav.controllers.oaflc import build_oaflc
        from fuzzynav.controllers.tflc import build_tflc

        codec = ParamCodec(limits)
        nav = navigation or NavigationParams()
        nav = NavigationParams(
            **{
                **asdict(nav),
                **{p.name: float(getattr(params, p.name)) for p in NAVIGATOR_PARAMS},
                "obstacle_speed_max_mps": limits.obstacle_speed_max_mps,
            }
        )
        prov = dict(provenance or {})
        prov["parameters"] = {
            "limits": _jsonable(asdict(limits)),
            "names": list(codec.names),
            "unit_vector": codec.encode(params).tolist(),
        }
        return ControllerFile(
            robot or RobotParams(),
            lidar or LidarParams(),
            nav,
            build_tflc(params, limits),
            build_oaflc(params, limits),
            dict(perception or {}),
            recovery or RecoveryParams(),
            True,
            prov,
        )


# -- writing ---------------------------------------------------------------------------------


def save_controller(path: str | Path, ctrl: ControllerFile) -> None:
    """Write ``ctrl`` as JSON (after checking that it would load)."""
    doc = to_document(ctrl)
    from_document(doc)  # refuse to write what could not be read back
    Path(path).write_text(json.dumps(doc, indent=1) + "\n")


def to_document(ctrl: ControllerFile) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "version": VERSION,
        "robot": asdict(ctrl.robot),
        "lidar": asdict(ctrl.lidar),
        "perception": _jsonable(ctrl.perception),
        "navigation": asdict(ctrl.navigation),
        "recovery": asdict(ctrl.recovery),
        "symmetric": ctrl.symmetric,
        "tflc": _system_document(ctrl.tflc),
        "oaflc": _system_document(ctrl.oaflc),
        "provenance": _jsonable(ctrl.provenance),
    }


def _system_document(system: FuzzySystem) -> dict[str, Any]:
    inputs = []
    for v in system.inputs:
        labels = []
        for name, abcd in zip(v.labels, np.asarray(v.mfs), strict=True):
            kind = mf_kind(abcd)
            a, b, c, d = (float(x) for x in abcd)
            points = {
                "triangle": [a, b, d],
                "trapezoid": [a, b, c, d],
                "left_shoulder": [c, d],
                "right_shoulder": [a, b],
            }[kind]
            labels.append({"name": name, "kind": kind, "points": points})
        inputs.append(
            {"name": v.name, "universe": list(v.universe), "circular": v.circular, "labels": labels}
        )
    outputs = [
        {"name": o.name, "universe": list(o.universe), "labels": list(o.labels)}
        for o in system.outputs
    ]
    table = np.asarray(system.consequents, dtype=float).reshape(len(system.outputs), -1)
    combos = np.array(
        np.unravel_index(np.arange(system.n_rules), [len(v.labels) for v in system.inputs])
    ).T
    rules = []
    for n, combo in enumerate(combos):
        then = {o.name: float(table[k, n]) for k, o in enumerate(system.outputs)}
        rules.append(
            {
                "if": {v.name: v.labels[i] for v, i in zip(system.inputs, combo, strict=True)},
                "then": then,
                "labels": {o.name: str(o.nearest_label(then[o.name])) for o in system.outputs},
            }
        )
    return {
        "name": system.name,
        "and": system.and_operator,
        "defuzzifier": system.defuzzifier,
        "inputs": inputs,
        "outputs": outputs,
        "rules": rules,
    }


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


# -- reading ---------------------------------------------------------------------------------


def load_controller(path: str | Path) -> ControllerFile:
    """Read and validate a controller file.

    Every failure is a one-line :class:`ControllerFileError`: a file that is not UTF-8, not
    JSON, nested deeper than ``_MAX_DEPTH`` or holding integers too large for a float as well
    as a field that fails validation.
    """
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ControllerFileError(f"cannot read controller file {path}: {exc}") from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ControllerFileError(
            f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    try:
        doc = json.loads(text, parse_constant=_refuse_constant)
    except RecursionError:
        raise ControllerFileError(
            f"{path}: nested deeper than {_MAX_DEPTH} levels of objects and lists") from None
    except json.JSONDecodeError as exc:
        raise ControllerFileError(f"{path}: not valid JSON: {exc}") from exc
    except ValueError as exc:  # an integer literal beyond Python's digit limit
        raise ControllerFileError(f"{path}: not valid JSON: {bounded_repr(str(exc))}") from None
    _expect(_depth(doc) <= _MAX_DEPTH, "",
            f"{path}: nested deeper than {_MAX_DEPTH} levels of objects and lists")
    return from_document(doc)


def _depth(doc: Any) -> int:
    """Nesting depth of a parsed document, walked without recursion."""
    deepest, stack = 0, [(doc, 1)]
    while stack:
        node, level = stack.pop()
        if isinstance(node, dict | list):
            deepest = max(deepest, level)
            if level > _MAX_DEPTH:
                return level
            children = node.values() if isinstance(node, dict) else node
            stack.extend((child, level + 1) for child in children)
    return deepest


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxdict, _REPR.maxlist, _REPR.maxtuple = 2, 4, 4, 4
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = 40, 40, 24


def bounded_repr(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to at most ``limit`` characters, for error messages that echo input."""
    try:
        text = _REPR.repr(value)
    except Exception:  # noqa: BLE001 - a repr that fails is not worth an error of its own
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _refuse_constant(name: str) -> None:
    raise ControllerFileError(f"{name} is not allowed in a controller file (values must be finite)")


def from_document(doc: Any) -> ControllerFile:
    """Validate a parsed document and build the controller."""
    _expect(isinstance(doc, dict), "", "the document must be a JSON object")
    _expect(doc.get("format") == FORMAT, "format", f"must be {FORMAT!r}, got {doc.get('format')!r}")
    _expect(
        doc.get("version") == VERSION,
        "version",
        f"unknown version {doc.get('version')!r}; this fuzzynav reads version {VERSION}"
        + (f" ({_OLDER[doc['version']]}; export the controller again)"
           if isinstance(doc.get("version"), int) and doc["version"] in _OLDER else ""),
    )
    known = {
        "format",
        "version",
        "robot",
        "lidar",
        "perception",
        "navigation",
        "recovery",
        "symmetric",
        "tflc",
        "oaflc",
        "provenance",
    }
    _no_unknown(doc, known, "")
    for key in ("robot", "lidar", "navigation", "tflc", "oaflc"):
        _expect(key in doc, key, "is missing")
    robot = _dataclass_from(RobotParams, doc["robot"], "robot")
    lidar = _dataclass_from(LidarParams, doc["lidar"], "lidar")
    navigation = _dataclass_from(NavigationParams, doc["navigation"], "navigation")
    for f in fields(NavigationParams):
        value = getattr(navigation, f.name)
        if f.name in _MAY_BE_ZERO:
            _expect(value >= 0, f"navigation.{f.name}", "must be >= 0")
        else:
            _expect(value > 0, f"navigation.{f.name}", "must be > 0")
    perception = doc.get("perception", {})
    _expect(isinstance(perception, dict), "perception", "must be an object")
    perception_params(lidar, perception)  # the runtime's validator, so both accept the same
    recovery = _dataclass_from(RecoveryParams, doc.get("recovery", {}), "recovery")
    symmetric = doc.get("symmetric", True)
    _expect(isinstance(symmetric, bool), "symmetric", "must be true or false")
    provenance = doc.get("provenance", {})
    _expect(isinstance(provenance, dict), "provenance", "must be an object")
    tflc = _system_from(doc["tflc"], "tflc", ("error_angle", "distance"))
    oaflc = _system_from(
        doc["oaflc"], "oaflc", ("obstacle_speed", "relative_position", "deflection")
    )
    ctrl = ControllerFile(robot, lidar, navigation, tflc, oaflc, perception, recovery, symmetric,
                          provenance)
    check_invariants(ctrl)
    return ctrl


def _expect(ok: bool, where: str, message: str) -> None:
    if not ok:
        raise ControllerFileError(f"{where}: {message}" if where else message)


def _no_unknown(obj: dict, known: set[str], where: str) -> None:
    unknown = sorted(set(obj) - known)
    _expect(
        not unknown,
        where + unknown[0] if unknown else where,
        f"unknown key (allowed: {', '.join(sorted(known))})",
    )


def perception_params(lidar: LidarParams, perception: dict[str, Any]) -> PerceptionParams:
    """The perception settings of a file (its ``perception`` over the lidar's range limits).

    The one validator of a file's ``perception``: loading (and so saving) a file and the
    runtime both use it, so a file that saves is a file the runtime accepts.
    """
    known = {f.name for f in fields(PerceptionParams)}
    unknown = sorted(set(perception) - known)
    if unknown:
        raise ControllerFileError(
            f"perception.{unknown[0][:40]}: unknown key (allowed: "
            f"{', '.join(sorted(known))})"
        )
    for key, value in perception.items():
        _number(value, f"perception.{key}")
    values = {"range_min_m": lidar.range_min_m, "range_max_m": lidar.range_max_m, **perception}
    try:
        return PerceptionParams(**values)
    except (TypeError, ValueError) as exc:
        raise ControllerFileError(f"perception: {exc}") from exc


def _number(value: Any, where: str) -> float:
    _expect(
        isinstance(value, int | float) and not isinstance(value, bool),
        where,
        f"must be a number, got {bounded_repr(value)}",
    )
    try:
        x = float(value)
    except OverflowError:
        raise ControllerFileError(
            f"{where}: must be a finite number, got an integer of {len(str(abs(value)))} digits"
        ) from None
    _expect(math.isfinite(x), where, f"must be finite, got {bounded_repr(value)}")
    return x


def _dataclass_from(cls: type, obj: Any, where: str) -> Any:
    _expect(isinstance(obj, dict), where, "must be an object")
    names = {f.name for f in fields(cls)}
    _no_unknown(obj, names, where + ".")
    values = {}
    for f in fields(cls):
        if f.name in obj:
            v = obj[f.name]
            values[f.name] = (
                int(_number(v, f"{where}.{f.name}"))
                if f.type in ("int", int)
                else _number(v, f"{where}.{f.name}")
            )
    try:
        return cls(**values)
    except ValueError as exc:
        raise ControllerFileError(str(exc)) from exc


def _system_from(obj: Any, where: str, input_names: tuple[str, ...]) -> FuzzySystem:
    _expect(isinstance(obj, dict), where, "must be an object")
    _no_unknown(obj, {"name", "and", "defuzzifier", "inputs", "outputs", "rules"}, where + ".")
    _expect(
        obj.get("and", "product") in ("product", "min"),
        f"{where}.and",
        "must be 'product' or 'min'",
    )
    _expect(
        obj.get("defuzzifier", "weighted_average") == "weighted_average",
        f"{where}.defuzzifier",
        "the runtime evaluates 'weighted_average' controllers",
    )
    raw_inputs = obj.get("inputs")
    _expect(
        isinstance(raw_inputs, list)
        and [i.get("name") if isinstance(i, dict) else None for i in raw_inputs]
        == list(input_names),
        f"{where}.inputs",
        f"must be a list of the variables {list(input_names)} in this order",
    )
    inputs = tuple(_variable_from(v, f"{where}.inputs.{v['name']}") for v in raw_inputs)
    raw_outputs = obj.get("outputs")
    _expect(
        isinstance(raw_outputs, list)
        and [o.get("name") if isinstance(o, dict) else None for o in raw_outputs] == ["LV", "RV"],
        f"{where}.outputs",
        "must be the list of the variables LV, RV",
    )
    outputs = []
    for o in raw_outputs:
        w = f"{where}.outputs.{o['name']}"
        _no_unknown(o, {"name", "universe", "labels"}, w + ".")
        uni = o.get("universe")
        _expect(isinstance(uni, list) and len(uni) == 2, f"{w}.universe", "must be [low, high]")
        labels = o.get("labels")
        _expect(
            isinstance(labels, list) and labels and all(isinstance(x, str) for x in labels),
            f"{w}.labels",
            "must be a list of label names",
        )
        outputs.append(
            OutputVariable(
                o["name"],
                (_number(uni[0], f"{w}.universe"), _number(uni[1], f"{w}.universe")),
                tuple(labels),
            )
        )
    table = _rule_table(obj.get("rules"), f"{where}.rules", inputs, outputs)
    try:
        return FuzzySystem(
            obj.get("name", where),
            inputs,
            tuple(outputs),
            table,
            and_operator=obj.get("and", "product"),
            fallback=(0.0, 0.0),
        )
    except ValueError as exc:
        raise ControllerFileError(f"{where}: {exc}") from exc


def _variable_from(obj: dict, where: str) -> Variable:
    _no_unknown(obj, {"name", "universe", "circular", "labels"}, where + ".")
    uni = obj.get("universe")
    _expect(isinstance(uni, list) and len(uni) == 2, f"{where}.universe", "must be [low, high]")
    universe = (_number(uni[0], f"{where}.universe"), _number(uni[1], f"{where}.universe"))
    circular = obj.get("circular", False)
    _expect(isinstance(circular, bool), f"{where}.circular", "must be true or false")
    labels = obj.get("labels")
    _expect(isinstance(labels, list) and labels, f"{where}.labels", "must be a non-empty list")
    names, mfs = [], []
    for lab in labels:
        _expect(
            isinstance(lab, dict) and isinstance(lab.get("name"), str),
            f"{where}.labels",
            "each label needs a name",
        )
        w = f"{where}.labels.{lab['name']}"
        _no_unknown(lab, {"name", "kind", "points"}, w + ".")
        kind = lab.get("kind")
        _expect(kind in _POINTS_OF_KIND, f"{w}.kind", f"must be one of {sorted(_POINTS_OF_KIND)}")
        pts = lab.get("points")
        _expect(
            isinstance(pts, list) and len(pts) == _POINTS_OF_KIND[kind],
            f"{w}.points",
            f"a {kind} has {_POINTS_OF_KIND[kind]} points",
        )
        p = [_number(x, f"{w}.points") for x in pts]
        _expect(all(x <= y for x, y in itertools.pairwise(p)), f"{w}.points", "must be ordered")
        abcd = _trapezoid_of(kind, p)
        names.append(lab["name"])
        mfs.append(abcd)
    try:
        return Variable(obj["name"], universe, tuple(names), np.array(mfs), circular=circular)
    except ValueError as exc:
        raise ControllerFileError(f"{where}: {exc}") from exc


def _trapezoid_of(kind: str, p: list[float]) -> list[float]:
    """The (a, b, c, d) of a label from its kind and points."""
    inf = math.inf
    if kind == "triangle":
        return [p[0], p[1], p[1], p[2]]
    if kind == "left_shoulder":
        return [-inf, -inf, p[0], p[1]]
    if kind == "right_shoulder":
        return [p[0], p[1], inf, inf]
    return list(p)


def _rule_table(
    rules: Any, where: str, inputs: tuple[Variable, ...], outputs: list[OutputVariable]
) -> np.ndarray:
    grid = tuple(len(v.labels) for v in inputs)
    _expect(isinstance(rules, list), where, "must be a list of rules")
    table = np.full((len(outputs), *grid), np.nan)
    seen: dict[tuple[int, ...], int] = {}
    for n, rule in enumerate(rules):
        w = f"{where}[{n}]"
        _expect(isinstance(rule, dict), w, "must be an object")
        _no_unknown(rule, {"if", "then", "labels"}, w + ".")
        cond, then = rule.get("if"), rule.get("then")
        _expect(
            isinstance(cond, dict) and set(cond) == {v.name for v in inputs},
            f"{w}.if",
            f"must name one label of each input {[v.name for v in inputs]}",
        )
        idx = []
        for v in inputs:
            _expect(
                cond[v.name] in v.labels,
                f"{w}.if.{v.name}",
                f"unknown label {cond[v.name]!r} (labels: {list(v.labels)})",
            )
            idx.append(v.labels.index(cond[v.name]))
        key = tuple(idx)
        _expect(
            key not in seen,
            f"{w}.if",
            f"duplicates rule {seen.get(key)}: each combination "
            "of input labels has exactly one rule",
        )
        seen[key] = n
        _expect(
            isinstance(then, dict) and set(then) == {o.name for o in outputs},
            f"{w}.then",
            "must give a value for LV and RV",
        )
        for k, o in enumerate(outputs):
            table[(k, *key)] = _number(then[o.name], f"{w}.then.{o.name}")
    missing = np.argwhere(np.isnan(table[0]))
    if len(missing):
        combo = {v.name: v.labels[i] for v, i in zip(inputs, missing[0], strict=True)}
        raise ControllerFileError(
            f"{where}: no rule for {combo} ({len(missing)} combinations "
            "missing; the table must be complete)"
        )
    return table


# -- invariants -------------------------------------------------------------------------------


def check_invariants(ctrl: ControllerFile) -> None:
    """Coverage, limits and (declared) symmetry and steering sense, checked on dense grids."""
    vmax = ctrl.robot.max_wheel_speed_mps
    for system in (ctrl.tflc, ctrl.oaflc):
        table = np.asarray(system.consequents)
        for k, o in enumerate(system.outputs):
            low, high = o.universe
            _expect(
                -vmax <= low and high <= vmax,
                f"{system.name}.outputs.{o.name}.universe",
                f"must lie within +-robot.max_wheel_speed_mps = {vmax}",
            )
            _expect(
                bool(np.all((table[k] >= low) & (table[k] <= high))),
                f"{system.name}.rules",
                f"{o.name} speeds must lie in its universe [{low}, {high}]",
            )
        for v in system.inputs:
            grid = np.linspace(v.universe[0], v.universe[1], 2001)
            low = v.membership(grid).max(axis=1)
            _expect(
                bool(np.all(low >= 1e-3)),
                f"{system.name}.inputs.{v.name}",
                f"no label covers {grid[np.argmin(low)]:.6g}: every input must fire a label",
            )
    e = np.linspace(-np.pi, np.pi, 181)
    d = np.linspace(0.0, ctrl.tflc.inputs[1].universe[1], 121)
    ee, dd = np.meshgrid(e, d, indexing="ij")
    out = evaluate(ctrl.tflc, np.stack([ee.ravel(), dd.ravel()], axis=1)).reshape(181, 121, 2)
    _expect(
        bool(np.all(np.abs(out[:, 0]) <= _TOL)),
        "tflc.rules",
        "the robot must stop at zero distance (both wheels 0 at distance 0)",
    )
    forward = out.mean(axis=2)  # (LV + RV) / 2: 0 at distance 0, so never negative either
    _expect(
        bool(np.all(np.diff(forward, axis=1) >= -_TOL)),
        "tflc.rules",
        "the forward speed (LV + RV) / 2 must not decrease with the distance to the target",
    )
    left, right = e > 0, e < 0  # steering sense, claimed symmetry or not
    _expect(
        bool(np.all(out[left, :, 0] <= out[left, :, 1] + _TOL)),
        "tflc.rules",
        "with the target on the left the left wheel must not be faster (steering sense)",
    )
    _expect(
        bool(np.all(out[right, :, 1] <= out[right, :, 0] + _TOL)),
        "tflc.rules",
        "with the target on the right the right wheel must not be faster (steering sense)",
    )
    if not ctrl.symmetric:
        return
    _expect(
        bool(np.allclose(out[::-1], out[..., ::-1], atol=1e-7)),
        "tflc",
        "not mirror symmetric: TFLC(-e, d) must equal TFLC(e, d) with the wheels swapped",
    )
    rng = np.random.default_rng(0)
    x = np.stack(
        [
            rng.uniform(0, ctrl.oaflc.inputs[0].universe[1], 4000),
            rng.uniform(-np.pi, np.pi, 4000),
            rng.uniform(-np.pi, np.pi, 4000),
        ],
        axis=1,
    )
    mirrored = x * np.array([1.0, -1.0, -1.0])
    a, b = evaluate(ctrl.oaflc, x), evaluate(ctrl.oaflc, mirrored)
    _expect(
        bool(np.allclose(a, b[:, ::-1], atol=1e-7)),
        "oaflc",
        "not mirror symmetric: the obstacle mirrored left/right must give swapped wheels",
    )
