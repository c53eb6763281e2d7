"""The vectorised engine against slow, obvious references (issue 2, §6).

- Weighted-average mode against a plain per-sample, per-rule Python loop written here, with
  memberships by the textbook trapezoid formula, for random general systems.
- Centroid mode against scikit-fuzzy's ``ControlSystemSimulation`` (min AND, min implication,
  max aggregation, centroid) on a TFLC-shaped and an OAFLC-shaped system.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fuzzynav.fis import FuzzySystem, OutputVariable, Variable, evaluate, take_rows

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# -- the loop reference --------------------------------------------------------------------------


def _textbook_trapezoid(x: float, a: float, b: float, c: float, d: float) -> float:
    """0 outside [a, d], 1 on [b, c], linear in between; a = b = -inf and c = d = inf are
    shoulders."""
    if b <= x <= c:
        return 1.0
    if x < a or x > d:
        return 0.0
    if x < b:
        return (x - a) / (b - a)
    return (d - x) / (d - c)


def _ref_membership(v: Variable, x: float, mfs: np.ndarray) -> list[float]:
    low, high = v.universe
    if v.circular:
        period = high - low
        x = low + (x - low) % period
        shifts = (x - period, x, x + period)
        return [max(_textbook_trapezoid(s, *mf) for s in shifts) for mf in mfs]
    x = min(max(x, low), high)
    return [_textbook_trapezoid(x, *mf) for mf in mfs]


def _ref_evaluate(system: FuzzySystem, x: np.ndarray) -> np.ndarray:
    """The weighted average, one sample and one rule at a time."""
    consequents = np.asarray(system.consequents, dtype=float)
    batched_c = consequents.ndim == len(system.inputs) + 2
    out = np.zeros((x.shape[0], len(system.outputs)))
    for b in range(x.shape[0]):
        mus = []
        for k, v in enumerate(system.inputs):
            mfs = np.asarray(v.mfs)
            mus.append(_ref_membership(v, float(x[b, k]), mfs[b] if mfs.ndim == 3 else mfs))
        table = consequents[b] if batched_c else consequents
        num = [0.0] * len(system.outputs)
        den = 0.0
        for combo in itertools.product(*(range(len(v.labels)) for v in system.inputs)):
            degrees = [mus[k][i] for k, i in enumerate(combo)]
            w = 1.0
            if system.and_operator == "product":
                for g in degrees:
                    w *= g
            else:
                w = min(degrees)
            den += w
            for o in range(len(system.outputs)):
                num[o] += w * table[(o, *combo)]
        for o in range(len(system.outputs)):
            if den > system.eps:
                out[b, o] = num[o] / den
            else:
                out[b, o] = system.fallback_values()[o]
    return out


# -- random general systems ----------------------------------------------------------------------


def _linear_labels(rng: np.random.Generator, m: int, low: float, high: float) -> np.ndarray:
    """(m, 4) labels with increasing plateaus: triangles, trapezoids, vertical edges, gaps, and
    shoulders at the ends (sometimes)."""
    span = high - low
    centres = np.sort(rng.uniform(low + 0.05 * span, high - 0.05 * span, m))
    centres += np.arange(m) * 1e-6 * span  # strictly increasing peaks
    mfs = np.empty((m, 4))
    for i, ctr in enumerate(centres):
        half_top = 0.0 if rng.random() < 0.4 else rng.uniform(0, 0.08 * span)  # 0: triangle
        left = 0.0 if rng.random() < 0.1 else rng.uniform(0.01, 0.4) * span  # 0: vertical edge
        right = 0.0 if rng.random() < 0.1 else rng.uniform(0.01, 0.4) * span
        mfs[i] = (ctr - half_top - left, ctr - half_top, ctr + half_top, ctr + half_top + right)
    if rng.random() < 0.6:
        mfs[0, :2] = -np.inf  # left shoulder
    if rng.random() < 0.6:
        mfs[-1, 2:] = np.inf  # right shoulder
    return mfs


def _circular_labels(rng: np.random.Generator, m: int, low: float, period: float) -> np.ndarray:
    """(m, 4) labels anywhere on the circle, some extending past the upper end."""
    start = rng.uniform(low, low + period, m)
    widths = np.sort(rng.uniform(0, 0.45 * period, (m, 3)), axis=1)
    return np.concatenate([start[:, None], start[:, None] + widths], axis=1)


def _random_system(
    rng: np.random.Generator, batch: int, and_operator: str, batched_params: bool
) -> FuzzySystem:
    n_inputs = int(rng.integers(1, 4))
    inputs = []
    for k in range(n_inputs):
        m = int(rng.integers(2, 6))
        circular = rng.random() < 0.4
        low = float(rng.uniform(-5, 0))
        high = low + float(rng.uniform(1, 8))
        labels = tuple(f"L{i}" for i in range(m))

        def one(circular: bool = circular, m: int = m, low: float = low, high: float = high):
            if circular:
                return _circular_labels(rng, m, low, high - low)
            return _linear_labels(rng, m, low, high)

        mfs = np.stack([one() for _ in range(batch)]) if batched_params else one()
        inputs.append(Variable(f"x{k}", (low, high), labels, mfs, circular=circular))
    n_out = int(rng.integers(1, 3))
    outputs = tuple(OutputVariable(f"y{o}", (-1.0, 1.0), ("lo", "hi")) for o in range(n_out))
    shape = (n_out, *(len(v.labels) for v in inputs))
    consequents = rng.uniform(-1, 1, (batch, *shape) if batched_params else shape)
    return FuzzySystem(
        "random",
        tuple(inputs),
        outputs,
        consequents,
        and_operator=and_operator,
        fallback=tuple(rng.uniform(-1, 1, n_out)),
    )


def _random_inputs(rng: np.random.Generator, system: FuzzySystem, batch: int) -> np.ndarray:
    cols = []
    for v in system.inputs:
        low, high = v.universe
        span = high - low
        cols.append(rng.uniform(low - 0.3 * span, high + 0.3 * span, batch))  # some outside
    x = np.stack(cols, axis=1)
    # Some inputs exactly on breakpoints (vertical edges, plateau ends).
    for k, v in enumerate(system.inputs):
        pts = np.asarray(v.mfs).ravel()
        pts = pts[np.isfinite(pts)]
        x[: batch // 4, k] = rng.choice(pts, batch // 4)
    return x


@SETTINGS
@given(
    seed=st.integers(0, 2**32 - 1),
    and_operator=st.sampled_from(["product", "min"]),
    batched_params=st.booleans(),
)
def test_weighted_average_equals_the_per_sample_per_rule_loop(
    seed: int, and_operator: str, batched_params: bool
) -> None:
    """Triangles, trapezoids, vertical edges, shoulders, circular variables, per-element
    parameters and consequents: the engine and the loop agree."""
    rng = np.random.default_rng(seed)
    batch = 12
    system = _random_system(rng, batch, and_operator, batched_params)
    x = _random_inputs(rng, system, batch)
    out = evaluate(system, x)
    assert np.isfinite(out).all()
    np.testing.assert_allclose(out, _ref_evaluate(system, x), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("batched_params", [True, False])
def test_take_rows_evaluates_each_input_with_its_rows_parameters(batched_params: bool) -> None:
    """Inputs drawn from rows (repeated, out of order) of a batched system equal each row's
    own evaluation; a shared system is left as it is."""
    rng = np.random.default_rng(3)
    system = _random_system(rng, 6, "product", batched_params)
    rows = np.array([4, 0, 4, 2, 5, 5, 1])
    x = _random_inputs(rng, system, len(rows))
    taken = take_rows(system, rows)
    if not batched_params:
        assert taken is system
    out = evaluate(taken, x)
    for i, r in enumerate(rows):
        one = system if not batched_params else take_rows(system, np.array([r]))
        np.testing.assert_array_equal(out[i], evaluate(one, x[i : i + 1])[0])


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1))
def test_memberships_equal_the_textbook_formula(seed: int) -> None:
    rng = np.random.default_rng(seed)
    system = _random_system(rng, 16, "product", bool(rng.random() < 0.5))
    x = _random_inputs(rng, system, 16)
    for k, v in enumerate(system.inputs):
        mfs = np.asarray(v.mfs)
        ref = [_ref_membership(v, x[b, k], mfs[b] if mfs.ndim == 3 else mfs) for b in range(16)]
        np.testing.assert_allclose(v.membership(x[:, k]), ref, atol=1e-12, err_msg=v.name)


def _gappy_system(defuzzifier: str) -> FuzzySystem:
    """One input with a gap between its two labels, on (0, 5): nothing fires in (2, 3)."""
    mfs = np.array([[0.0, 1.0, 1.0, 2.0], [3.0, 4.0, 4.0, 5.0]])
    out_mfs = np.array([[-1.0, -1.0, -0.5, 0.0], [0.0, 0.5, 1.0, 1.0]])
    return FuzzySystem(
        "gappy",
        (Variable("x", (0.0, 5.0), ("A", "B"), mfs),),
        (
            OutputVariable("y", (-1.0, 1.0), ("neg", "pos"), out_mfs, resolution=101),
            OutputVariable("z", (-1.0, 1.0), ("neg", "pos"), out_mfs, resolution=101),
        ),
        np.array([[0.8, -0.3], [-0.6, 0.9]])
        if defuzzifier == "weighted_average"
        else np.array([[0, 1], [1, 0]]),
        defuzzifier=defuzzifier,
        fallback=(0.25, -0.75),
    )


@pytest.mark.parametrize("defuzzifier", ["weighted_average", "centroid"])
@pytest.mark.parametrize("and_operator", ["product", "min"])
def test_no_rule_fires_returns_the_fallback_never_nan(defuzzifier: str, and_operator: str) -> None:
    base = _gappy_system(defuzzifier)
    system = FuzzySystem(
        base.name,
        base.inputs,
        base.outputs,
        base.consequents,
        and_operator=and_operator,
        defuzzifier=defuzzifier,
        fallback=base.fallback,
    )
    x = np.array([[2.0], [2.5], [2.999], [0.0], [5.0], [1.0], [4.0]])
    out = evaluate(system, x)
    assert np.isfinite(out).all()
    np.testing.assert_array_equal(out[:5], np.tile([0.25, -0.75], (5, 1)))  # gaps and the ends
    if defuzzifier == "weighted_average":
        np.testing.assert_allclose(out[5:], [[0.8, -0.6], [-0.3, 0.9]])
    else:
        assert (out[5, 0] < 0 < out[5, 1]) and (out[6, 0] > 0 > out[6, 1])
    # Without a fallback given, the fallback is 0.
    bare = FuzzySystem(base.name, base.inputs, base.outputs, base.consequents, and_operator)
    if defuzzifier == "weighted_average":
        np.testing.assert_array_equal(evaluate(bare, x[:3]), 0.0)


# -- scikit-fuzzy --------------------------------------------------------------------------------

skfuzzy = pytest.importorskip("skfuzzy")
ctrl = pytest.importorskip("skfuzzy.control")

TAU = 2 * np.pi

# scikit-fuzzy 0.5 calls np.maximum(a, b, out) positionally, which numpy deprecates.
pytestmark_sk = pytest.mark.filterwarnings("ignore:Passing more than 2 positional arguments")


def _grid_partition(
    rng: np.random.Generator, grid: np.ndarray, m: int, circular: bool
) -> np.ndarray:
    """(m, 4) labels forming a strong partition, every breakpoint a point of ``grid``.

    Linear: shoulders at both ends, m - 1 transitions. Circular: m transitions on one turn,
    label j rising in transition j and falling in j + 1, the last one past the upper end.
    Consecutive transitions may touch (a triangle) but never collapse (no vertical edge: the
    reference interpolates memberships linearly between grid points).
    """
    n_trans = m if circular else m - 1
    while True:
        idx = np.sort(rng.choice(np.arange(1, grid.size - 1), 2 * n_trans, replace=True))
        if (idx[1::2] > idx[::2]).all():
            break
    p = grid[idx]
    if circular:
        period = grid[-1] - grid[0]
        padded = np.concatenate([p, p[:2] + period])
        return np.stack([padded[2 * j : 2 * j + 4] for j in range(m)])
    padded = np.concatenate([[-np.inf, -np.inf], p, [np.inf, np.inf]])
    return np.stack([padded[2 * i : 2 * i + 4] for i in range(m)])


def _grid_output_labels(rng: np.random.Generator, grid: np.ndarray, m: int) -> np.ndarray:
    """(m, 4) output labels on grid points: triangles, trapezoids, steps, overlaps and gaps.

    Both sides sample output labels on the same grid, so any shape on grid points is exact.
    """
    idx = np.sort(rng.choice(grid.size, (m, 4), replace=True), axis=1)
    triangle = rng.random(m) < 0.5
    idx[triangle, 2] = idx[triangle, 1]
    return grid[idx]


def _sk_term(grid: np.ndarray, abcd: np.ndarray, circular: bool) -> np.ndarray:
    """scikit-fuzzy's trapmf of a label on its universe; shoulders end at the universe and a
    label that wraps is the fmax of its shifts by one period."""
    low, high = grid[0], grid[-1]
    a, b, c, d = abcd
    abcd = np.array(
        [
            low if a == -np.inf else a,
            low if b == -np.inf else b,
            high if c == np.inf else c,
            high if d == np.inf else d,
        ]
    )
    if not circular:
        return skfuzzy.trapmf(grid, abcd)
    period = high - low
    return np.fmax.reduce([skfuzzy.trapmf(grid, abcd + s) for s in (-period, 0.0, period)])


def _both_ways(
    rng: np.random.Generator,
    input_specs: list[tuple[str, float, float, int, bool]],
    n_out_labels: int,
    n_samples: int,
) -> tuple[np.ndarray, np.ndarray]:
    """A random centroid-mode system, evaluated by the engine and by scikit-fuzzy."""
    inputs, sk_inputs = [], []
    for name, low, high, m, circular in input_specs:
        grid = np.linspace(low, high, 121)  # the scikit-fuzzy universe
        mfs = _grid_partition(rng, grid, m, circular)
        labels = tuple(f"{name}{i}" for i in range(m))
        inputs.append(Variable(name, (low, high), labels, mfs, circular=circular))
        ant = ctrl.Antecedent(grid, name)
        for lab, mf in zip(labels, mfs, strict=True):
            ant[lab] = _sk_term(grid, mf, circular)
        sk_inputs.append(ant)
    out_labels = tuple(f"o{i}" for i in range(n_out_labels))
    outputs, sk_outputs = [], []
    for name in ("LV", "RV"):
        var = OutputVariable(name, (0.0, 0.6), out_labels, None, resolution=201)
        y = var.grid()  # the same grid in both
        mfs = _grid_output_labels(rng, y, n_out_labels)
        outputs.append(OutputVariable(name, var.universe, out_labels, mfs, var.resolution))
        con = ctrl.Consequent(y, name, defuzzify_method="centroid")
        for lab, mf in zip(out_labels, mfs, strict=True):
            con[lab] = skfuzzy.trapmf(y, mf)
        sk_outputs.append(con)
    shape = (2, *(len(v.labels) for v in inputs))
    table = rng.integers(0, n_out_labels, shape)
    system = FuzzySystem(
        "centroid",
        tuple(inputs),
        tuple(outputs),
        table,
        and_operator="min",
        defuzzifier="centroid",
    )
    rules = []
    for combo in itertools.product(*(range(len(v.labels)) for v in inputs)):
        antecedent = sk_inputs[0][inputs[0].labels[combo[0]]]
        for k in range(1, len(inputs)):
            antecedent = antecedent & sk_inputs[k][inputs[k].labels[combo[k]]]
        rules.append(
            ctrl.Rule(
                antecedent,
                [sk_outputs[o][out_labels[table[(o, *combo)]]] for o in range(2)],
            )
        )
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))

    x = np.stack([rng.uniform(low, high, n_samples) for _, low, high, _, _ in input_specs], axis=1)
    sk_x = x.copy()
    for k, (_, low, high, _, circular) in enumerate(input_specs):
        # The engine wraps circular inputs itself: feed it a turn away on a third of them.
        if circular:
            x[::3, k] += TAU
            x[1::3, k] -= TAU
        else:  # outside the universe: both clip
            x[:20, k] = low - 1.0
            x[20:40, k] = high + 1.0
            sk_x[:20, k], sk_x[20:40, k] = low, high
    for k, spec in enumerate(input_specs):
        sim.input[spec[0]] = sk_x[:, k].copy()
    sim.compute()
    reference = np.stack([sim.output["LV"], sim.output["RV"]], axis=1)
    return evaluate(system, x), reference


@pytestmark_sk
@pytest.mark.parametrize("seed", [0, 1])
def test_centroid_matches_scikit_fuzzy_tflc_shaped(seed: int) -> None:
    """2 inputs x 7 labels, 2 outputs x 7 labels, 1000 inputs: agreement to 1e-6."""
    rng = np.random.default_rng(seed)
    specs = [("error_angle", -np.pi, np.pi, 7, False), ("distance", 0.0, 6.0, 7, False)]
    ours, ref = _both_ways(rng, specs, 7, 1000)
    assert np.isfinite(ours).all()
    np.testing.assert_allclose(ours, ref, atol=1e-6, rtol=0)


@pytestmark_sk
@pytest.mark.parametrize("seed", [0, 1])
def test_centroid_matches_scikit_fuzzy_oaflc_shaped(seed: int) -> None:
    """2 x 3 x 8 labels, circular position and deflection, 1000 inputs: agreement to 1e-6."""
    rng = np.random.default_rng(seed)
    specs = [
        ("obstacle_speed", 0.0, 0.3, 2, False),
        ("relative_position", -np.pi, np.pi, 3, True),
        ("deflection", -np.pi, np.pi, 8, True),
    ]
    ours, ref = _both_ways(rng, specs, 7, 1000)
    assert np.isfinite(ours).all()
    np.testing.assert_allclose(ours, ref, atol=1e-6, rtol=0)
