from __future__ import annotations

import json

from sphere import sphere_objective

from tuning.run import run_tuning


def test_run_json_records_the_machine_and_numerical_libraries(make_config) -> None:
    config = make_config(search={"generations": 2})
    out = run_tuning(config, sphere_objective(config), progress=False).run_dir
    prov = json.loads((out / "run.json").read_text())["provenance"]
    assert {"cpu", "packages", "numpy_cpu", "blas", "numba_cpu", "environment"} <= set(prov)
    assert prov["packages"]["numpy"] and "llvmlite" in prov["packages"]
    assert prov["numpy_cpu"]["enabled"] and "openblas" in prov["blas"]
