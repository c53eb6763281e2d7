"""Side-by-side evaluation: controller files and baselines on the same scenario seeds.

``fuzzynav evaluate`` (:mod:`tuning.evaluate_cli`) runs :func:`evaluate_contenders`, turns
its per-episode metrics into :func:`rows` (rates with 95 % Wilson intervals, path ratio, time to
goal, clearance, jerk, compute time, success by difficulty) and draws the report
(``fuzzynav.plots.evaluation``). Shape letter: E evaluated episodes.
"""

from fuzzynav.evaluation.report import PATH_RATIO_SLACK, format_table, rows, versus
from fuzzynav.evaluation.run import (
    Contender,
    EvaluationRun,
    baseline_contender,
    controller_contender,
    evaluate_contenders,
    pick_failures,
    split_root_seed,
    split_scenarios,
)
from fuzzynav.evaluation.stats import (
    Z_95,
    difficulty,
    difficulty_groups,
    group_labels,
    summarise_episodes,
    wilson_interval,
)

__all__ = [
    "PATH_RATIO_SLACK",
    "Z_95",
    "Contender",
    "EvaluationRun",
    "baseline_contender",
    "controller_contender",
    "difficulty",
    "difficulty_groups",
    "evaluate_contenders",
    "format_table",
    "group_labels",
    "pick_failures",
    "rows",
    "split_root_seed",
    "split_scenarios",
    "summarise_episodes",
    "versus",
    "wilson_interval",
]
