"""What perception hands to the controllers: estimated obstacles as fixed slots.

Perception (``fuzzynav.sim.perception``) turns a scan into these; the controllers
(``fuzzynav.controllers``) and the baselines read them. Everything is in the world frame and in
the same frame as the estimated pose the robot believes it has.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ObstacleEstimates"]


@dataclass(frozen=True)
class ObstacleEstimates:
    """K obstacle slots per episode; empty slots have ``valid`` False and zeros elsewhere.

    Walls and racks appear here too, as chains of bounded circles along what the lidar saw.
    """

    centre_xy: np.ndarray  # (B, K, 2) estimated centre, world frame [m]
    radius_m: np.ndarray  # (B, K) estimated radius [m]
    velocity_xy: np.ndarray  # (B, K, 2) estimated velocity, world frame [m/s]
    valid: np.ndarray  # (B, K) bool

    @staticmethod
    def empty(batch: int, slots: int) -> ObstacleEstimates:
        """No obstacle in any slot."""
        return ObstacleEstimates(
            centre_xy=np.zeros((batch, slots, 2)),
            radius_m=np.zeros((batch, slots)),
            velocity_xy=np.zeros((batch, slots, 2)),
            valid=np.zeros((batch, slots), dtype=bool),
        )
