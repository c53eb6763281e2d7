"""The paper's two fuzzy controllers, the safe and avoiding zones, the switch between them, and
route following with its detours when progress stalls."""

from fuzzynav.controllers.baseline import paper_baseline
from fuzzynav.controllers.navigator import (
    MODE_ARRIVED,
    MODE_EVADE,
    MODE_NAMES,
    MODE_OAFLC,
    MODE_RECOVER,
    MODE_STOP,
    MODE_TFLC,
    FuzzyNavigator,
    NavigatorOutput,
)
from fuzzynav.controllers.oaflc import build_oaflc, oaflc_inputs
from fuzzynav.controllers.obstacles import ObstacleEstimates
from fuzzynav.controllers.recovery import RecoveryParams, RecoveryState, recover
from fuzzynav.controllers.tflc import build_tflc, tflc_inputs
from fuzzynav.controllers.waypoints import advance_waypoints
from fuzzynav.controllers.zones import hull_area, hull_contains, zone_radii

__all__ = [
    "MODE_ARRIVED",
    "MODE_EVADE",
    "MODE_NAMES",
    "MODE_OAFLC",
    "MODE_RECOVER",
    "MODE_STOP",
    "MODE_TFLC",
    "FuzzyNavigator",
    "NavigatorOutput",
    "ObstacleEstimates",
    "RecoveryParams",
    "RecoveryState",
    "advance_waypoints",
    "build_oaflc",
    "build_tflc",
    "hull_area",
    "hull_contains",
    "oaflc_inputs",
    "paper_baseline",
    "recover",
    "tflc_inputs",
    "zone_radii",
]
