"""``fuzzynav bench --quick --json``: the keys, at tiny sizes (no timing assertions)."""

from __future__ import annotations

import json

import tuning.bench as bench
from fuzzynav.cli import main

KEYS = ("fis_evals_per_s", "skfuzzy_evals_per_s", "closed_loop_steps_per_s",
        "reference_steps_per_s", "generation_s_1job", "generation_s_2jobs", "runtime_step_ms")

TINY = bench.BenchSizes(fis_n=500, fis_repeats=1, skfuzzy_n=20, loop_n=20, batch_sizes=(2, 4),
                        sim_steps=2, loop_episodes=1, n_beams=32, n_moving=2, population=4,
                        scenarios=2, max_time_s=0.3, generation_repeats=1, runtime_steps=3,
                        map_size_m=8.0, map_batch=2, irsim_steps=2)


def test_bench_quick_json_has_the_keys(monkeypatch, capsys) -> None:
    monkeypatch.setattr(bench, "QUICK", TINY)  # the quick path, at test size
    assert main(["bench", "--quick", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in KEYS:
        assert isinstance(result[key], float) and result[key] > 0, key
    assert result["sizes"]["n_beams"] == 32
    assert "threads_env" in result["machine"]
    assert bench.format_bench(result).count("\n") >= 4
    cast = result["floor_map"]["cast"]
    assert cast["grid_march_us_per_scan"] > 0 and cast["segments_us_per_scan"] > 0
    assert result["floor_map"]["closed_loop"]["map_over_warehouse"] > 0
    assert "grid march" in bench.format_bench(result)
    if result["irsim"] is not None:  # the reference row, side by side
        assert result["irsim"]["world_steps"] == TINY.irsim_steps
        assert result["irsim_world_steps_per_s"] > 0
        assert result["closed_loop_vs_irsim"] == (result["closed_loop_steps_per_s"]
                                                  / result["irsim_world_steps_per_s"])
        assert "ir-sim" in bench.format_bench(result)
