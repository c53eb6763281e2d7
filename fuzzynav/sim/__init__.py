"""The batched simulator: world, kinematics and encoders, lidar, obstacle motion, perception,
the closed-loop rollout, metrics and scenario generators (``fuzzynav.sim.scenarios``).

Pure numpy; nothing here imports matplotlib (pictures live in ``fuzzynav.plots``).
"""

from fuzzynav.sim.kinematics import (
    EncoderState,
    arc_step,
    dead_reckon,
    encoder_step,
    euler_step,
    limit_wheel_speeds,
)
from fuzzynav.sim.lidar import beam_angles, cast_rays, scan, sense
from fuzzynav.sim.metrics import EpisodeMetrics, clearance, route_length
from fuzzynav.sim.obstacles import ObstacleState, obstacle_state
from fuzzynav.sim.perception import PerceptionParams, TrackState, perceive
from fuzzynav.sim.rollout import (
    Action,
    Observation,
    Policy,
    RolloutConfig,
    RolloutResult,
    SimState,
    Trajectory,
    init_state,
    rollout,
    step,
)
from fuzzynav.sim.world import (
    KIND_CONSTANT_VELOCITY,
    KIND_PATROL,
    KIND_STATIC,
    Obstacles,
    World,
    rectangles_to_segments,
    stack_worlds,
    take_episodes,
    tile_world,
)

__all__ = [
    "KIND_CONSTANT_VELOCITY",
    "KIND_PATROL",
    "KIND_STATIC",
    "Action",
    "EncoderState",
    "EpisodeMetrics",
    "ObstacleState",
    "Obstacles",
    "Observation",
    "PerceptionParams",
    "Policy",
    "RolloutConfig",
    "RolloutResult",
    "SimState",
    "TrackState",
    "Trajectory",
    "World",
    "arc_step",
    "beam_angles",
    "cast_rays",
    "clearance",
    "dead_reckon",
    "encoder_step",
    "euler_step",
    "init_state",
    "limit_wheel_speeds",
    "obstacle_state",
    "perceive",
    "rectangles_to_segments",
    "rollout",
    "route_length",
    "scan",
    "sense",
    "stack_worlds",
    "step",
    "take_episodes",
    "tile_world",
]
