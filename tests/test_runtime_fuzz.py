"""Controller.step under fuzzed inputs (the properties are in ``runtime_fuzz``): a few hundred
examples here; ``scripts/fuzz_runtime.py`` runs >= 100k."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from runtime_fuzz import episodes, make_controller, run_episode

_CTRL = make_controller()


@settings(max_examples=60, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(episodes)
def test_step_never_escapes_the_documented_errors_nor_the_limits(steps):
    run_episode(_CTRL, steps)
