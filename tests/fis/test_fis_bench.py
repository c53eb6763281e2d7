"""The engine benchmark runs at a tiny size and its three implementations agree (not timed)."""

from __future__ import annotations

import pytest

from fuzzynav.fis_bench import bench_fis, format_bench


@pytest.mark.filterwarnings("ignore:Passing more than 2 positional arguments")
def test_bench_fis_runs_and_its_implementations_agree() -> None:
    out = bench_fis(n=2000, repeats=1, n_skfuzzy=40, n_loop=40, verbose=False)
    for key in ("engine_evals_per_s", "skfuzzy_evals_per_s", "loop_evals_per_s"):
        assert out[key] > 0
    assert out["engine_vs_loop_max_abs_diff"] < 1e-12
    assert out["engine_centroid_vs_skfuzzy_max_abs_diff"] < 1e-9
    assert "scikit-fuzzy" in format_bench(out)
