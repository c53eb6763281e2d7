"""The FLL and .fis exports, read back by a real reader, compute what fuzzynav computes.

FLL is read by pyfuzzylite's ``FllImporter``. pyfuzzylite 8 has no .fis importer, so the .fis
text is read by the strict parser below, which evaluates it the way MATLAB's ``evalfis`` does
for a Sugeno system (``trapmf``/``trimf``/``constant``, ``prod`` or ``min`` AND, ``wtaver``).

Tolerance: floats are written with repr precision, so every breakpoint and consequent is read
back bit for bit; what remains is the readers' arithmetic ((x - a) / (b - a) where fuzzynav
multiplies by a reciprocal, and a different summation order), a few ulps of outputs below 1 m/s.
1e-12 leaves three orders of magnitude of room.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from fuzzynav.cli import main
from fuzzynav.controller_file import ControllerFile, save_controller
from fuzzynav.controllers import build_oaflc, build_tflc, paper_baseline
from fuzzynav.export import to_fis, to_fll
from fuzzynav.fis import FuzzySystem, evaluate
from fuzzynav.params import ControllerLimits, ParamCodec

TOL = 1e-12  # [m/s], see the module docstring
N_INPUTS = 600
LIMITS = ControllerLimits()


def _systems() -> list[tuple[str, FuzzySystem]]:
    codec = ParamCodec(LIMITS)
    out = []
    candidates = [("baseline", paper_baseline())]
    for seed in (1, 2, 3):
        candidates.append(
            (f"random{seed}", codec.decode(np.random.default_rng(seed).random(codec.dim)))
        )
    for tag, params in candidates:
        for system in (build_tflc(params, LIMITS), build_oaflc(params, LIMITS)):
            out.append((f"{tag}-{system.name}", system))
    base_oaflc = build_oaflc(paper_baseline(), LIMITS)
    out.append(("baseline-oaflc-min", dataclasses.replace(base_oaflc, and_operator="min")))
    base_tflc = build_tflc(paper_baseline(), LIMITS)
    out.append(("baseline-tflc-min", dataclasses.replace(base_tflc, and_operator="min")))
    return out


SYSTEMS = _systems()


def _inputs(system: FuzzySystem, seed: int, inside: bool) -> np.ndarray:
    """(N_INPUTS, n_inputs): uniform over each universe, crowded at the ends of circular ones.

    Circular inputs lie in [-pi, pi) (wrapped, as the docs require); linear ones reach 10 %
    beyond their universe unless ``inside``.
    """
    rng = np.random.default_rng(seed)
    cols = []
    for v in system.inputs:
        low, high = v.universe
        if v.circular:
            x = rng.uniform(low, high, N_INPUTS)
            near = rng.uniform(0.0, 0.05, N_INPUTS // 4)  # within 3 degrees of the wrap
            x[: N_INPUTS // 4] = np.where(rng.random(N_INPUTS // 4) < 0.5, low + near, high - near)
            x[0] = low
            x[1] = np.nextafter(high, low)
        else:
            margin = 0.0 if inside else 0.1 * (high - low)
            x = rng.uniform(low - margin, high + margin, N_INPUTS)
            x[:2] = low, high
        cols.append(rng.permutation(x))
    return np.stack(cols, axis=1)


# -- fuzzylite -------------------------------------------------------------------------------


@pytest.mark.parametrize(("tag", "system"), SYSTEMS, ids=[t for t, _ in SYSTEMS])
def test_fuzzylite_reads_the_fll_and_agrees(tag, system):
    fl = pytest.importorskip("fuzzylite", reason="pyfuzzylite is in the test extra")
    engine = fl.FllImporter().from_string(to_fll(system))
    assert [v.name for v in engine.input_variables] == [v.name for v in system.inputs]
    assert [v.name for v in engine.output_variables] == [o.name for o in system.outputs]
    x = _inputs(system, seed=len(tag), inside=False)
    for k, var in enumerate(engine.input_variables):
        var.value = x[:, k]
    engine.process()
    got = np.stack([np.asarray(o.value) for o in engine.output_variables], axis=1)
    np.testing.assert_allclose(got, evaluate(system, x), rtol=0, atol=TOL)


def test_fll_splits_the_labels_that_straddle_the_wrap():
    fl = pytest.importorskip("fuzzylite", reason="pyfuzzylite is in the test extra")
    system = build_oaflc(paper_baseline(), LIMITS)
    engine = fl.FllImporter().from_string(to_fll(system))
    position, deflection = engine.input_variables[1:]
    assert [t.name for t in position.terms] == ["L", "B_lo", "B_hi", "R"]
    assert [t.name for t in deflection.terms][3:5] == ["_180_lo", "_180_hi"]
    # Of the 48 rules, 28 use neither B nor 180, 14 only B and 4 only 180 (written twice), and
    # 2 use both (written four times).
    assert len(engine.rule_blocks[0].rules) == 28 + 2 * 14 + 2 * 4 + 4 * 2
    assert len(engine.output_variables[0].terms) == 48


# -- a strict .fis reader with MATLAB's semantics -----------------------------------------------

_SECTION = re.compile(r"^\[(System|Input\d+|Output\d+|Rules)\]$")
_KEY = re.compile(r"^(\w+)=(.*)$")
_STRING = re.compile(r"^'([^']*)'$")
_MF = re.compile(r"^'([^']+)':'(trapmf|trimf|constant)',\[([^\]]*)\]$")
_RULE = re.compile(r"^((?:\d+ )*\d+), ((?:\d+ )*\d+) \(1\) : 1$")
_MF_POINTS = {"trapmf": 4, "trimf": 3, "constant": 1}


class FisFormatError(ValueError):
    pass


def _numbers(text: str, n: int, where: str) -> list[float]:
    parts = text.split(" ")
    if len(parts) != n:
        raise FisFormatError(f"{where}: expected {n} numbers, got {text!r}")
    values = [float(p) for p in parts]
    if not all(np.isfinite(values)):
        raise FisFormatError(f"{where}: numbers must be finite, got {text!r}")
    if values != sorted(values):
        raise FisFormatError(f"{where}: points must be ordered, got {text!r}")
    return values


def parse_fis(text: str) -> dict:
    """Parse a Sugeno .fis strictly: every key known and present, counts consistent."""
    sections: dict[str, list[str]] = {}
    current = None
    for line in text.splitlines():
        if not line.strip():
            continue
        m = _SECTION.match(line)
        if m:
            current = m.group(1)
            if current in sections:
                raise FisFormatError(f"duplicate section [{current}]")
            sections[current] = []
        elif current is None:
            raise FisFormatError(f"text before [System]: {line!r}")
        else:
            sections[current].append(line)

    def keys(name: str, expected: set[str]) -> dict[str, str]:
        out = {}
        for line in sections[name]:
            m = _KEY.match(line)
            if not m:
                raise FisFormatError(f"[{name}]: not key=value: {line!r}")
            out[m.group(1)] = m.group(2)
        fixed = {k for k in out if not re.fullmatch(r"MF\d+", k)}
        if fixed != expected:
            raise FisFormatError(f"[{name}]: keys {sorted(fixed)}, expected {sorted(expected)}")
        return out

    def string(value: str, where: str) -> str:
        m = _STRING.match(value)
        if not m:
            raise FisFormatError(f"{where}: expected a quoted string, got {value!r}")
        return m.group(1)

    system = keys(
        "System",
        {"Name", "Type", "Version", "NumInputs", "NumOutputs", "NumRules", "AndMethod",
         "OrMethod", "ImpMethod", "AggMethod", "DefuzzMethod"},
    )  # fmt: skip
    if string(system["Type"], "Type") != "sugeno":
        raise FisFormatError("Type must be 'sugeno'")
    if string(system["DefuzzMethod"], "DefuzzMethod") != "wtaver":
        raise FisFormatError("DefuzzMethod must be 'wtaver'")
    and_method = string(system["AndMethod"], "AndMethod")
    if and_method not in ("prod", "min"):
        raise FisFormatError(f"AndMethod {and_method!r}")

    def variables(prefix: str, count: int) -> list[dict]:
        out = []
        for i in range(1, count + 1):
            name = f"{prefix}{i}"
            if name not in sections:
                raise FisFormatError(f"missing [{name}]")
            kv = keys(name, {"Name", "Range", "NumMFs"})
            m = re.fullmatch(r"\[(.*)\]", kv["Range"])
            low, high = _numbers(m.group(1) if m else "", 2, f"{name}.Range")
            mfs = []
            for j in range(1, int(kv["NumMFs"]) + 1):
                mm = _MF.match(kv.get(f"MF{j}", ""))
                if not mm:
                    raise FisFormatError(f"{name}.MF{j}: malformed {kv.get(f'MF{j}')!r}")
                kind = mm.group(2)
                pts = _numbers(mm.group(3), _MF_POINTS[kind], f"{name}.MF{j}")
                mfs.append((mm.group(1), kind, pts))
            if len([k for k in kv if k.startswith("MF")]) != len(mfs):
                raise FisFormatError(f"{name}: NumMFs does not match the MF lines")
            out.append({"name": string(kv["Name"], f"{name}.Name"), "range": (low, high),
                        "mfs": mfs})  # fmt: skip
        return out

    inputs = variables("Input", int(system["NumInputs"]))
    outputs = variables("Output", int(system["NumOutputs"]))
    if set(sections) != {"System", "Rules"} | {f"Input{i + 1}" for i in range(len(inputs))} | {
        f"Output{i + 1}" for i in range(len(outputs))
    }:
        raise FisFormatError(f"unexpected sections {sorted(sections)}")
    for o in outputs:
        if any(kind != "constant" for _, kind, _ in o["mfs"]):
            raise FisFormatError(f"{o['name']}: outputs must be constant MFs")
    for i in inputs:
        if any(kind == "constant" for _, kind, _ in i["mfs"]):
            raise FisFormatError(f"{i['name']}: inputs cannot have constant MFs")
    rules = []
    for line in sections["Rules"]:
        m = _RULE.match(line)
        if not m:
            raise FisFormatError(f"[Rules]: malformed rule {line!r}")
        ante = [int(t) for t in m.group(1).split(" ")]
        cons = [int(t) for t in m.group(2).split(" ")]
        if len(ante) != len(inputs) or len(cons) != len(outputs):
            raise FisFormatError(f"[Rules]: wrong number of indices in {line!r}")
        for idx, var in zip(ante + cons, inputs + outputs, strict=True):
            if not 1 <= idx <= len(var["mfs"]):
                raise FisFormatError(f"[Rules]: MF index {idx} out of range in {line!r}")
        rules.append((ante, cons))
    if len(rules) != int(system["NumRules"]):
        raise FisFormatError("NumRules does not match the rules")
    return {"and": and_method, "inputs": inputs, "outputs": outputs, "rules": rules}


def _trapmf(x: np.ndarray, a: float, b: float, c: float, d: float) -> np.ndarray:
    """MATLAB's trapmf, element by element as its documentation defines it."""
    y1 = np.where(x >= b, 1.0, 0.0)
    if a != b:
        y1 = np.where((a <= x) & (x < b), (x - a) / (b - a), y1)
    y2 = np.where(x <= c, 1.0, 0.0)
    if c != d:
        y2 = np.where((c < x) & (x <= d), (d - x) / (d - c), y2)
    return np.minimum(y1, y2)


def _mf(x: np.ndarray, kind: str, pts: list[float]) -> np.ndarray:
    if kind == "trimf":
        a, b, c = pts
        return _trapmf(x, a, b, b, c)
    return _trapmf(x, *pts)


def evalfis(fis: dict, x: np.ndarray) -> np.ndarray:
    """(B, n_inputs) -> (B, n_outputs), a rule at a time (the plain loop of a Sugeno FIS)."""
    combine = np.multiply if fis["and"] == "prod" else np.minimum
    num = np.zeros((x.shape[0], len(fis["outputs"])))
    den = np.zeros(x.shape[0])
    for ante, cons in fis["rules"]:
        w = np.ones(x.shape[0])
        for k, idx in enumerate(ante):
            _, kind, pts = fis["inputs"][k]["mfs"][idx - 1]
            w = combine(w, _mf(x[:, k], kind, pts))
        for o, idx in enumerate(cons):
            num[:, o] += w * fis["outputs"][o]["mfs"][idx - 1][2][0]
        den += w
    return num / den[:, None]


@pytest.mark.parametrize(("tag", "system"), SYSTEMS, ids=[t for t, _ in SYSTEMS])
def test_fis_parses_strictly_and_agrees(tag, system):
    fis = parse_fis(to_fis(system))
    assert [v["name"] for v in fis["inputs"]] == [v.name for v in system.inputs]
    for v, var in zip(fis["inputs"], system.inputs, strict=True):
        assert v["range"] == tuple(var.universe)
    x = _inputs(system, seed=len(tag), inside=True)  # .fis shoulders hold on the range only
    np.testing.assert_allclose(evalfis(fis, x), evaluate(system, x), rtol=0, atol=TOL)


def test_fis_reader_is_strict():
    text = to_fis(build_tflc(paper_baseline(), LIMITS))
    for bad in (
        text.replace("Type='sugeno'", "Type='mamdani'"),
        text.replace("NumRules=49", "NumRules=48"),
        text.replace("'trapmf'", "'gaussmf'", 1),
        text.replace("(1) : 1", "(1) : 2", 1),
    ):
        with pytest.raises(FisFormatError):
            parse_fis(bad)


def test_batched_and_centroid_systems_are_refused():
    codec = ParamCodec(LIMITS)
    batch = codec.decode(np.random.default_rng(0).random((2, codec.dim)))
    with pytest.raises(ValueError, match="one controller at a time"):
        to_fll(build_tflc(batch, LIMITS))


# -- the command -----------------------------------------------------------------------------


@pytest.fixture
def controller_path(tmp_path):
    path = tmp_path / "controller.json"
    save_controller(path, ControllerFile.from_params(paper_baseline(), LIMITS))
    return path


@pytest.mark.parametrize("fmt", ["fll", "fis"])
def test_cli_writes_both_systems(controller_path, tmp_path, capsys, fmt):
    out = tmp_path / "exported"
    assert main(["export", str(controller_path), "--format", fmt, "--out", f"{out}/"]) == 0
    written = sorted(p.name for p in out.iterdir())
    assert written == [f"controller.oaflc.{fmt}", f"controller.tflc.{fmt}"]
    assert str(out / f"controller.tflc.{fmt}") in capsys.readouterr().out
    text = (out / f"controller.oaflc.{fmt}").read_text()
    ctrl = ControllerFile.from_params(paper_baseline(), LIMITS)
    assert text == (to_fll if fmt == "fll" else to_fis)(ctrl.oaflc)


def test_cli_out_file_and_default_place(controller_path, tmp_path):
    assert main(["export", str(controller_path), "--format", "fis"]) == 0
    assert (tmp_path / "controller.tflc.fis").exists()
    assert (
        main(
            [
                "export",
                str(controller_path),
                "--format",
                "fll",
                "--out",
                str(tmp_path / "robot.fll"),
            ]
        )
        == 0
    )
    assert (tmp_path / "robot.oaflc.fll").exists() and (tmp_path / "robot.tflc.fll").exists()


def test_cli_bad_controller_path_is_a_clear_error(tmp_path, capsys):
    missing = tmp_path / "nope.json"
    assert main(["export", str(missing), "--format", "fll"]) == 2
    err = capsys.readouterr().err
    assert "cannot read controller file" in err and "nope.json" in err
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something-else"}')
    assert main(["export", str(bad), "--format", "fis"]) == 2
    assert "format" in capsys.readouterr().err
