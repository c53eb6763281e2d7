"""Benchmark of the fuzzy engine: TFLC rule-base evaluations per second on one core (issue 2, §7).

Three implementations of the paper-baseline TFLC, timed in the same run:

- the engine: weighted average, product AND, one batch of ``n`` inputs;
- scikit-fuzzy's ``ControlSystemSimulation`` with array inputs. scikit-fuzzy has no
  weighted-average (singleton) defuzzifier, so its best match is Mamdani: the same input
  membership functions, each rule concluding the output label nearest to its singleton, min AND,
  min implication, max aggregation and centroid over a grid of ``sk_resolution`` points. It loops
  in Python per input, so it runs on ``n_skfuzzy`` inputs and the rate is per evaluation;
- a plain per-sample, per-rule Python loop (the tests' reference), on ``n_loop`` inputs.

For reference the engine's own centroid mode on the scikit-fuzzy system is timed too, and both
pairs of results are compared. Thread pools should be pinned to one thread before numpy loads
(``scripts/bench_fis.py`` sets ``OMP_NUM_THREADS=1`` and ``OPENBLAS_NUM_THREADS=1``).
"""

from __future__ import annotations

import itertools
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from fuzzynav.fis.system import FuzzySystem, OutputVariable, evaluate

__all__ = ["bench_fis", "format_bench"]

_SPEED_LABEL_CENTRES = np.linspace(0.0, 1.0, 7)  # Z..VH, as fractions of the top speed


def _best_time(fn: Callable[[], Any], repeats: int) -> float:
    """Fastest of ``repeats`` calls [s]."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _loop_evaluate(system: FuzzySystem, x: np.ndarray) -> np.ndarray:
    """Weighted average under the product AND, one sample and one rule at a time."""
    table = np.asarray(system.consequents, dtype=float)
    out = np.zeros((x.shape[0], len(system.outputs)))
    for b in range(x.shape[0]):
        mus = []
        for k, v in enumerate(system.inputs):
            low, high = v.universe
            xk = min(max(float(x[b, k]), low), high)
            row = []
            for a_, b_, c_, d_ in np.asarray(v.mfs, dtype=float):
                if b_ <= xk <= c_:
                    row.append(1.0)
                elif xk <= a_ or xk >= d_:
                    row.append(0.0)
                elif xk < b_:
                    row.append((xk - a_) / (b_ - a_))
                else:
                    row.append((d_ - xk) / (d_ - c_))
            mus.append(row)
        num = [0.0] * len(system.outputs)
        den = 0.0
        for combo in itertools.product(*(range(len(v.labels)) for v in system.inputs)):
            w = 1.0
            for k, i in enumerate(combo):
                w *= mus[k][i]
            den += w
            for o in range(len(system.outputs)):
                num[o] += w * table[(o, *combo)]
        for o in range(len(system.outputs)):
            out[b, o] = num[o] / den if den > system.eps else system.fallback_values()[o]
    return out


def _label_system(system: FuzzySystem, resolution: int) -> FuzzySystem:
    """The Mamdani twin of a singleton system: each rule concludes the nearest output label,
    labels are triangles Z..VH evenly over the output universe."""
    outputs = []
    for o in system.outputs:
        low, high = o.universe
        peaks = low + (high - low) * _SPEED_LABEL_CENTRES
        step = peaks[1] - peaks[0]
        mfs = np.stack([peaks - step, peaks, peaks, peaks + step], axis=1)
        mfs[0, :2] = low  # Z and VH end at the universe (vertical edges at its ends)
        mfs[-1, 2:] = high
        outputs.append(OutputVariable(o.name, o.universe, o.labels, mfs, resolution))
    table = np.asarray(system.consequents, dtype=float)
    scale = np.array([o.universe[1] - o.universe[0] for o in system.outputs])
    low = np.array([o.universe[0] for o in system.outputs])
    shape = (-1, *(1,) * (table.ndim - 1))
    frac = (table - low.reshape(shape)) / scale.reshape(shape)
    labels = np.abs(frac[..., None] - _SPEED_LABEL_CENTRES).argmin(axis=-1)
    return FuzzySystem(
        system.name,
        system.inputs,
        tuple(outputs),
        labels,
        and_operator="min",
        defuzzifier="centroid",
        fallback=system.fallback,
    )


def _skfuzzy_simulation(system: FuzzySystem, input_points: int = 601) -> Any:
    """The centroid system ``system`` as a scikit-fuzzy ControlSystemSimulation."""
    import skfuzzy
    from skfuzzy import control as ctrl

    antecedents = []
    for v in system.inputs:
        low, high = v.universe
        # Every finite breakpoint is a point of the universe, so that scikit-fuzzy's linear
        # interpolation of the memberships is exact.
        mfs = np.asarray(v.mfs, dtype=float)
        pts = mfs[np.isfinite(mfs) & (mfs > low) & (mfs < high)]
        grid = np.union1d(np.linspace(low, high, input_points), pts)
        ant = ctrl.Antecedent(grid, v.name)
        for label, (a, b, c, d) in zip(v.labels, np.asarray(v.mfs), strict=True):
            abcd = [max(a, low), max(b, low), min(c, high), min(d, high)]
            ant[label] = skfuzzy.trapmf(grid, abcd)
        antecedents.append(ant)
    consequents = []
    for o in system.outputs:
        con = ctrl.Consequent(o.grid(), o.name, defuzzify_method="centroid")
        for label, abcd in zip(o.labels, np.asarray(o.mfs), strict=True):
            con[label] = skfuzzy.trapmf(o.grid(), abcd)
        consequents.append(con)
    table = np.asarray(system.consequents)
    rules = []
    for combo in itertools.product(*(range(len(v.labels)) for v in system.inputs)):
        antecedent = antecedents[0][system.inputs[0].labels[combo[0]]]
        for k in range(1, len(system.inputs)):
            antecedent = antecedent & antecedents[k][system.inputs[k].labels[combo[k]]]
        then = [
            consequents[o][system.outputs[o].labels[int(table[(o, *combo)])]]
            for o in range(len(system.outputs))
        ]
        rules.append(ctrl.Rule(antecedent, then))
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


def bench_fis(
    n: int = 100_000,
    repeats: int = 5,
    n_skfuzzy: int = 2_000,
    n_loop: int = 2_000,
    sk_resolution: int = 101,
    seed: int = 0,
    verbose: bool = True,
) -> dict[str, Any]:
    """Time the paper-baseline TFLC three ways; rates are evaluations per second.

    Args:
        n: batch size of the engine [inputs].
        repeats: timed calls of each implementation; the fastest counts.
        n_skfuzzy: inputs given to scikit-fuzzy as one array (it loops over them itself).
        n_loop: inputs of the per-sample loop reference.
        sk_resolution: points of the output grid in the scikit-fuzzy comparison.
        verbose: print the ratios.

    Returns:
        A dict of rates, sample sizes, ratios and agreement checks.
    """
    import warnings

    from fuzzynav.controllers import build_tflc, paper_baseline
    from fuzzynav.params import ControllerLimits

    # The paper's wheels only go forward: its outputs span [0, max], the seven labels over it.
    limits = ControllerLimits(min_turn_ratio=0.0)
    tflc = build_tflc(paper_baseline(), limits)
    rng = np.random.default_rng(seed)
    x = np.stack(
        [rng.uniform(-np.pi, np.pi, n), rng.uniform(0.0, limits.distance_max_m, n)], axis=1
    )  # (n, 2) error angle [rad], distance [m]

    evaluate(tflc, x)  # warm up
    t_engine = _best_time(lambda: evaluate(tflc, x), repeats)

    x_loop = x[:n_loop]
    t_loop = _best_time(lambda: _loop_evaluate(tflc, x_loop), max(1, min(repeats, 2)))
    loop_diff = float(np.abs(_loop_evaluate(tflc, x_loop) - evaluate(tflc, x_loop)).max())

    mamdani = _label_system(tflc, sk_resolution)
    x_sk = x[:n_skfuzzy]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # np.maximum(a, b, out) inside
        sim = _skfuzzy_simulation(mamdani)

        def run_skfuzzy() -> np.ndarray:
            for k, v in enumerate(mamdani.inputs):
                sim.input[v.name] = x_sk[:, k].copy()
            sim.compute()
            return np.stack([sim.output[o.name] for o in mamdani.outputs], axis=1)

        t_sk = _best_time(run_skfuzzy, max(1, min(repeats, 2)))
        sk_out = run_skfuzzy()
    t_centroid = _best_time(lambda: evaluate(mamdani, x_sk), repeats)
    sk_diff = float(np.abs(evaluate(mamdani, x_sk) - sk_out).max())

    engine_rate = n / t_engine
    result = {
        "n": n,
        "repeats": repeats,
        "threads_env": {
            k: os.environ.get(k, "") for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
        },
        "engine_seconds": t_engine,
        "engine_evals_per_s": engine_rate,
        "skfuzzy_n": len(x_sk),
        "skfuzzy_seconds": t_sk,
        "skfuzzy_evals_per_s": len(x_sk) / t_sk,
        "skfuzzy_setting": (
            f"Mamdani twin: nearest-label consequents, min AND, min implication, max "
            f"aggregation, centroid on {sk_resolution} output points, array inputs"
        ),
        "engine_centroid_evals_per_s": len(x_sk) / t_centroid,
        "engine_centroid_vs_skfuzzy_max_abs_diff": sk_diff,
        "loop_n": len(x_loop),
        "loop_seconds": t_loop,
        "loop_evals_per_s": len(x_loop) / t_loop,
        "engine_vs_loop_max_abs_diff": loop_diff,
    }
    result["ratio_engine_vs_skfuzzy"] = engine_rate / result["skfuzzy_evals_per_s"]
    result["ratio_engine_vs_loop"] = engine_rate / result["loop_evals_per_s"]
    result["ratio_engine_centroid_vs_skfuzzy"] = (
        result["engine_centroid_evals_per_s"] / result["skfuzzy_evals_per_s"]
    )
    if verbose:
        print(
            f"engine {engine_rate:,.0f} evals/s; "
            f"{result['ratio_engine_vs_skfuzzy']:,.0f}x scikit-fuzzy, "
            f"{result['ratio_engine_vs_loop']:,.0f}x the loop reference"
        )
    return result


def format_bench(result: dict[str, Any]) -> str:
    """A plain-text table of :func:`bench_fis`'s result."""
    rows = [
        ("engine (weighted average, product)", result["n"], result["engine_evals_per_s"], 1.0),
        (
            "engine (centroid, Mamdani twin)",
            result["skfuzzy_n"],
            result["engine_centroid_evals_per_s"],
            result["engine_evals_per_s"] / result["engine_centroid_evals_per_s"],
        ),
        (
            "scikit-fuzzy ControlSystemSimulation",
            result["skfuzzy_n"],
            result["skfuzzy_evals_per_s"],
            result["ratio_engine_vs_skfuzzy"],
        ),
        (
            "per-sample loop reference",
            result["loop_n"],
            result["loop_evals_per_s"],
            result["ratio_engine_vs_loop"],
        ),
    ]
    lines = [f"{'implementation':<38} {'inputs':>8} {'evals/s':>14} {'engine is x faster':>19}"]
    for name, count, rate, ratio in rows:
        lines.append(f"{name:<38} {count:>8,} {rate:>14,.0f} {ratio:>19,.1f}")
    lines.append(f"scikit-fuzzy setting: {result['skfuzzy_setting']}")
    lines.append(
        f"agreement: engine vs loop {result['engine_vs_loop_max_abs_diff']:.1e} m/s, "
        f"engine centroid vs scikit-fuzzy {result['engine_centroid_vs_skfuzzy_max_abs_diff']:.1e}"
        " m/s"
    )
    lines.append(f"threads: {result['threads_env']}")
    return "\n".join(lines)
