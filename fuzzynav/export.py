"""Write a fuzzy system as fuzzylite FLL or as a MATLAB Fuzzy Logic Toolbox ``.fis`` file.

Both are zero-order Takagi-Sugeno systems: one constant output term per rule and output, the
rule's AND (product or min) as the conjunction, and the weighted average as the defuzzifier, so
they compute what :func:`fuzzynav.fis.evaluate` computes. The mapping is documented in
``docs/export-formats.md``.

Neither format wraps a circular universe, so a circular input is written on its universe
``[low, high]`` and the label whose support straddles an end is split into two terms,
``<label>_lo`` (the part near ``low``) and ``<label>_hi``; each rule that uses the label is
written once per part. This is exact: on the universe at most one part is non-zero at any input
and the two parts' memberships sum to the label's, so each part's rule fires with the original
rule's strength (product or min alike) where the other part's fires with 0, and the weighted
average is unchanged. Inputs must then be wrapped into ``[low, high)`` before evaluation.

Floats are written with ``repr`` precision, so a reader parses the very numbers fuzzynav holds.
Numpy only.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from fuzzynav.fis import FuzzySystem, Variable, mf_kind

__all__ = ["to_fis", "to_fll"]

_SHOULDER_MARGIN = 0.01  # finite .fis shoulders reach this fraction of the universe beyond it


@dataclass(frozen=True)
class _Term:
    name: str
    kind: str  # one of fuzzynav.fis.KINDS
    abcd: tuple[float, float, float, float]  # as in fuzzynav.fis.membership (±inf shoulders)


@dataclass(frozen=True)
class _Input:
    name: str
    universe: tuple[float, float]
    terms: tuple[_Term, ...]
    parts: tuple[tuple[int, ...], ...]  # label -> indices of the terms it is written as


@dataclass(frozen=True)
class _Rule:
    index: int  # the rule of the fuzzy system (C order of its label combination)
    terms: tuple[int, ...]  # per input, the term index
    then: tuple[float, ...]  # per output, the crisp consequent


@dataclass(frozen=True)
class _Flat:
    """A fuzzy system with no circular universes: what both formats can express."""

    name: str
    and_operator: str
    inputs: tuple[_Input, ...]
    outputs: tuple[tuple[str, tuple[float, float]], ...]
    rules: tuple[_Rule, ...]
    n_rules: int  # rules of the original system; each output has one constant term per rule


def _flatten(system: FuzzySystem) -> _Flat:
    if system.defuzzifier != "weighted_average":
        raise ValueError(
            f"{system.name}: only weighted-average (Takagi-Sugeno) systems can be exported, "
            f"got defuzzifier {system.defuzzifier!r}"
        )
    consequents = np.asarray(system.consequents, dtype=float)
    if consequents.ndim != len(system.inputs) + 1 or any(
        np.ndim(v.mfs) != 2 for v in system.inputs
    ):
        raise ValueError(f"{system.name}: export one controller at a time (no batch axis)")
    inputs = tuple(_flat_input(system.name, v) for v in system.inputs)
    table = consequents.reshape(len(system.outputs), -1)  # (O, N)
    rules = []
    for n, combo in enumerate(itertools.product(*(range(len(v.labels)) for v in system.inputs))):
        then = tuple(float(t) for t in table[:, n])
        parts = (inp.parts[i] for inp, i in zip(inputs, combo, strict=True))
        for terms in itertools.product(*parts):
            rules.append(_Rule(n, terms, then))
    return _Flat(
        name=system.name,
        and_operator=system.and_operator,
        inputs=inputs,
        outputs=tuple((o.name, tuple(map(float, o.universe))) for o in system.outputs),
        rules=tuple(rules),
        n_rules=system.n_rules,
    )


def _flat_input(system_name: str, v: Variable) -> _Input:
    low, high = (float(u) for u in v.universe)
    terms: list[_Term] = []
    parts = []
    for label, abcd in zip(v.labels, np.asarray(v.mfs, dtype=float), strict=True):
        kind = mf_kind(abcd)
        a, b, c, d = (float(p) for p in abcd)
        if not v.circular:
            parts.append((len(terms),))
            terms.append(_Term(label, kind, (a, b, c, d)))
            continue
        where = f"{system_name}.{v.name}.{label}"
        if kind in ("left_shoulder", "right_shoulder"):
            raise ValueError(f"{where}: a shoulder on a circular universe cannot be exported")
        period = high - low
        if d - a > period:
            raise ValueError(f"{where}: a support wider than the period cannot be exported")
        # The label's copies one period apart that reach into the universe (at most two, since
        # the support is no wider than the period); on the universe their sum is the label.
        shifts = [k for k in (-1, 0, 1) if a + k * period < high and d + k * period > low]
        names = [label] if len(shifts) == 1 else [f"{label}_lo", f"{label}_hi"]
        parts.append(tuple(range(len(terms), len(terms) + len(shifts))))
        for name, k in zip(names, shifts, strict=True):
            shifted = (a + k * period, b + k * period, c + k * period, d + k * period)
            terms.append(_Term(name, kind, shifted))
    return _Input(v.name, (low, high), tuple(terms), tuple(parts))


def _num(x: float) -> str:
    """A float at full (repr) precision."""
    return repr(float(x))


def _identifier(name: str) -> str:
    """``name`` as fuzzylite spells it: alphanumerics and ``_``, ``_`` before a leading digit."""
    ident = "".join(ch for ch in name if ch.isalnum() or ch == "_") or "_"
    return f"_{ident}" if ident[0].isdigit() else ident


def _rule_term(index: int) -> str:
    return f"r{index}"


# -- fuzzylite -------------------------------------------------------------------------------


def to_fll(system: FuzzySystem) -> str:
    """The system in the FuzzyLite Language (fuzzylite 6 and later, pyfuzzylite 8).

    Shoulders are Ramp terms, the other labels Triangle or Trapezoid; every input is
    range-locked (clipped into its universe, as fuzzynav clips a linear input); each output has a
    Constant term ``r<n>`` per rule ``n``, default 0 when no rule fires.
    """
    flat = _flatten(system)
    conjunction = {"product": "AlgebraicProduct", "min": "Minimum"}[flat.and_operator]
    lines = [
        f"# fuzzynav {flat.name}: zero-order Takagi-Sugeno, angles in radians.",
        "# Circular inputs must be wrapped into [-pi, pi) before evaluation.",
        f"Engine: {_identifier(flat.name)}",
    ]
    for inp in flat.inputs:
        lines += [
            f"InputVariable: {_identifier(inp.name)}",
            "  enabled: true",
            f"  range: {_num(inp.universe[0])} {_num(inp.universe[1])}",
            "  lock-range: true",
        ]
        lines += [f"  term: {_identifier(t.name)} {_fll_term(t)}" for t in inp.terms]
    for o, (name, (low, high)) in enumerate(flat.outputs):
        lines += [
            f"OutputVariable: {_identifier(name)}",
            "  enabled: true",
            f"  range: {_num(low)} {_num(high)}",
            "  lock-range: false",
            "  aggregation: UnboundedSum",
            "  defuzzifier: WeightedAverage TakagiSugeno",
            "  default: 0.0",
            "  lock-previous: false",
        ]
        values = {r.index: r.then[o] for r in flat.rules}
        lines += [
            f"  term: {_rule_term(n)} Constant {_num(values[n])}" for n in range(flat.n_rules)
        ]
    lines += [
        "RuleBlock: rules",
        "  enabled: true",
        f"  conjunction: {conjunction}",
        "  disjunction: none",
        "  implication: none",
        "  activation: General",
    ]
    for r in flat.rules:
        antecedent = " and ".join(
            f"{_identifier(inp.name)} is {_identifier(inp.terms[t].name)}"
            for inp, t in zip(flat.inputs, r.terms, strict=True)
        )
        consequent = " and ".join(
            f"{_identifier(name)} is {_rule_term(r.index)}" for name, _ in flat.outputs
        )
        lines.append(f"  rule: if {antecedent} then {consequent}")
    return "\n".join(lines) + "\n"


def _fll_term(t: _Term) -> str:
    a, b, c, d = t.abcd
    if t.kind == "left_shoulder" and c < d:
        return f"Ramp {_num(d)} {_num(c)}"  # falling: 1 up to c, 0 from d
    if t.kind == "right_shoulder" and a < b:
        return f"Ramp {_num(a)} {_num(b)}"  # rising: 0 up to a, 1 from b
    if t.kind in ("left_shoulder", "right_shoulder"):  # a vertical edge: a Ramp cannot step
        return "Trapezoid " + " ".join(_num(p) for p in _shoulder_points(t, None))
    if t.kind == "triangle":
        return f"Triangle {_num(a)} {_num(b)} {_num(d)}"
    return f"Trapezoid {_num(a)} {_num(b)} {_num(c)} {_num(d)}"


def _shoulder_points(t: _Term, universe: tuple[float, float] | None) -> tuple[float, ...]:
    """Finite trapezoid points equal to the shoulder on the universe (or everywhere if None)."""
    a, b, c, d = t.abcd
    if universe is None:
        return (a, b, c, d)  # fuzzylite's Trapezoid takes -inf and inf
    low, high = universe
    margin = _SHOULDER_MARGIN * (high - low)
    if t.kind == "left_shoulder":
        b = min(low, c) - margin
        a = b - margin
    else:
        c = max(high, b) + margin
        d = c + margin
    return (a, b, c, d)


# -- MATLAB ----------------------------------------------------------------------------------


def to_fis(system: FuzzySystem) -> str:
    """The system as a MATLAB Fuzzy Logic Toolbox ``.fis`` file (``readfis``), Type 'sugeno'.

    Shoulders are ``trapmf`` with finite points just beyond the range (equal to the shoulder on
    the range, so linear inputs must be clipped into their Range, as fuzzynav does), the other
    labels ``trimf`` or ``trapmf``; each output has a ``constant`` MF ``r<n>`` per rule ``n``.
    """
    flat = _flatten(system)
    and_method = {"product": "prod", "min": "min"}[flat.and_operator]
    lines = [
        "[System]",
        f"Name='{flat.name}'",
        "Type='sugeno'",
        "Version=2.0",
        f"NumInputs={len(flat.inputs)}",
        f"NumOutputs={len(flat.outputs)}",
        f"NumRules={len(flat.rules)}",
        f"AndMethod='{and_method}'",
        "OrMethod='probor'",
        "ImpMethod='prod'",
        "AggMethod='sum'",
        "DefuzzMethod='wtaver'",
    ]
    for i, inp in enumerate(flat.inputs, start=1):
        lines += [
            "",
            f"[Input{i}]",
            f"Name='{inp.name}'",
            f"Range=[{_num(inp.universe[0])} {_num(inp.universe[1])}]",
            f"NumMFs={len(inp.terms)}",
        ]
        for j, t in enumerate(inp.terms, start=1):
            if t.kind in ("left_shoulder", "right_shoulder"):
                mf, points = "trapmf", _shoulder_points(t, inp.universe)
            elif t.kind == "triangle":
                mf, points = "trimf", (t.abcd[0], t.abcd[1], t.abcd[3])
            else:
                mf, points = "trapmf", t.abcd
            lines.append(f"MF{j}='{t.name}':'{mf}',[{' '.join(_num(p) for p in points)}]")
    for o, (name, (low, high)) in enumerate(flat.outputs, start=1):
        lines += [
            "",
            f"[Output{o}]",
            f"Name='{name}'",
            f"Range=[{_num(low)} {_num(high)}]",
            f"NumMFs={flat.n_rules}",
        ]
        values = {r.index: r.then[o - 1] for r in flat.rules}
        lines += [
            f"MF{n + 1}='{_rule_term(n)}':'constant',[{_num(values[n])}]"
            for n in range(flat.n_rules)
        ]
    lines += ["", "[Rules]"]
    for r in flat.rules:
        antecedent = " ".join(str(t + 1) for t in r.terms)
        consequent = " ".join(str(r.index + 1) for _ in flat.outputs)
        lines.append(f"{antecedent}, {consequent} (1) : 1")
    return "\n".join(lines) + "\n"
