"""A vectorised fuzzy inference engine: trapezoid memberships, complete rule tables,
weighted-average and centroid defuzzification, with optional per-element parameters."""

from fuzzynav.fis.membership import KINDS, mf_kind, trapezoid_membership
from fuzzynav.fis.system import (
    FuzzySystem,
    OutputVariable,
    Variable,
    centroid,
    evaluate,
    firing_strengths,
    take_rows,
)

__all__ = [
    "KINDS",
    "FuzzySystem",
    "OutputVariable",
    "Variable",
    "centroid",
    "evaluate",
    "firing_strengths",
    "mf_kind",
    "take_rows",
    "trapezoid_membership",
]
