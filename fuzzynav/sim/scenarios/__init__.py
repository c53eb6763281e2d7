"""Scenario generators, registered by name.

A generator is ``generate(params, n_episodes, rng) -> World``: ``params`` is an instance of its
frozen ``Params`` dataclass (validated on construction, errors name the field), ``rng`` a
``numpy.random.Generator`` or a seed; a seed gives the same batch bit for bit, and episode i does
not depend on ``n_episodes``. Generators refuse impossible requests with a ValueError.

Registered: ``paper_a``, ``paper_b``, ``paper_c`` (Section V of the paper), ``warehouse`` (the
fixed warehouse the first results were measured on), ``library``, and the procedural families
whose sizes and counts are ranges drawn per scenario: ``aisles`` (a warehouse of rack rows,
aisles, cross aisles and pillars), ``hall`` (an open hall), ``corridor`` (doors, head-on
traffic) and ``clutter`` (boxes and cylinders). Their movers' behaviours are in
``fuzzynav.sim.scenarios._movers``.
``map`` reads a ROS map_server map of the user's floor (``floor_map``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from fuzzynav.sim.scenarios._build import ObstacleSpec, episode, validate_episode
from fuzzynav.sim.scenarios._movers import BEHAVIOURS, NON_YIELDING, MoverMix
from fuzzynav.sim.scenarios.aisles import AislesParams, generate_aisles
from fuzzynav.sim.scenarios.batch import scenario_batch, scenario_seeds
from fuzzynav.sim.scenarios.corridor import CorridorParams, generate_corridor
from fuzzynav.sim.scenarios.floor_map import MapParams, generate_map
from fuzzynav.sim.scenarios.hall import ClutterParams, HallParams, generate_clutter, generate_hall
from fuzzynav.sim.scenarios.library import LibraryParams, generate_library
from fuzzynav.sim.scenarios.paper import (
    PaperParams,
    generate_paper_a,
    generate_paper_b,
    generate_paper_c,
)
from fuzzynav.sim.scenarios.warehouse import WarehouseParams, generate_warehouse
from fuzzynav.sim.world import World

__all__ = [
    "BEHAVIOURS",
    "NON_YIELDING",
    "SCENARIOS",
    "AislesParams",
    "ClutterParams",
    "CorridorParams",
    "HallParams",
    "MoverMix",
    "LibraryParams",
    "MapParams",
    "ObstacleSpec",
    "PaperParams",
    "Scenario",
    "WarehouseParams",
    "episode",
    "get_scenario",
    "register_scenario",
    "scenario_batch",
    "scenario_seeds",
    "validate_episode",
]


@dataclass(frozen=True)
class Scenario:
    """A registered generator and the type of its parameters."""

    name: str
    params_type: type
    generate: Callable[[Any, int, np.random.Generator | int | None], World]

    def __call__(self, n_episodes: int, rng: np.random.Generator | int | None = 0,
                 params: Any = None) -> World:
        """Generate with ``params`` (default: the Params type's defaults)."""
        return self.generate(params if params is not None else self.params_type(), n_episodes,
                             rng)


SCENARIOS: dict[str, Scenario] = {}


def register_scenario(name: str, params_type: type,
                      generate: Callable[[Any, int, Any], World]) -> Scenario:
    """Add a generator under ``name``; names are unique."""
    if name in SCENARIOS:
        raise ValueError(f"scenario {name!r} is already registered")
    SCENARIOS[name] = Scenario(name, params_type, generate)
    return SCENARIOS[name]


def get_scenario(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        raise KeyError(f"unknown scenario {name!r}; known: {sorted(SCENARIOS)}") from None


register_scenario("paper_a", PaperParams, generate_paper_a)
register_scenario("paper_b", PaperParams, generate_paper_b)
register_scenario("paper_c", PaperParams, generate_paper_c)
register_scenario("warehouse", WarehouseParams, generate_warehouse)
register_scenario("library", LibraryParams, generate_library)
register_scenario("aisles", AislesParams, generate_aisles)
register_scenario("hall", HallParams, generate_hall)
register_scenario("corridor", CorridorParams, generate_corridor)
register_scenario("clutter", ClutterParams, generate_clutter)
register_scenario("map", MapParams, generate_map)
