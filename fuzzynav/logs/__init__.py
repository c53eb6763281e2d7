"""Logs robotics tools open: MCAP files of ROS 2 messages for drives and simulated episodes,
their conversion to ROS 1 and ROS 2 bags, and the replay of a controller over a recorded log.

Needs the ``logs`` extra (``mcap``, ``mcap-ros2-support``, ``rosbags``); nothing here is imported
by the simulator or the runtime.
"""

from fuzzynav.logs.bag import mcap_to_bag
from fuzzynav.logs.mcap_log import (
           DriveRecorder,
           McapLog,
           StepRecord,
           ZoneGeometry,
           write_simulated_episode,
)
from fuzzynav.logs.replay import LoggedStep, ReplayReport, Topics, read_log, replay

__all__ = ["DriveRecorder", "LoggedStep", "McapLog", "ReplayReport", "StepRecord", "Topics",
           "ZoneGeometry", "mcap_to_bag", "read_log", "replay", "write_simulated_episode"]
