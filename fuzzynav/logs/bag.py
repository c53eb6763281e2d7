"""A project MCAP log as a ROS 1 bag or a ROS 2 bag (``rosbags``), for tools that read bags.

The messages are copied as they are for ROS 2 (CDR). For ROS 1 each is rebuilt as the ROS 1
message of the same name (ROS Noetic's definitions: a Header has a ``seq``, a Marker has no
texture), field by field, and written in the ROS 1 wire format; topics and time stamps are kept.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fuzzynav.logs.messages import build

__all__ = ["mcap_to_bag"]


def mcap_to_bag(mcap_path: str | Path, out: str | Path, ros_version: int = 2) -> Path:
    """Write the messages of ``mcap_path`` to a bag at ``out``: a ``.bag`` file (ROS 1) or a
    ROS 2 bag directory (sqlite3 storage). ``out`` must not exist."""
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_typestore

    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists")
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    store1 = get_typestore(Stores.ROS1_NOETIC)
    if ros_version == 1:
        from rosbags.rosbag1 import Writer as Writer1

        writer = Writer1(out)
    elif ros_version == 2:
        from rosbags.rosbag2 import Writer as Writer2

        writer = Writer2(out, version=9)
    else:
        raise ValueError(f"ros_version must be 1 or 2, got {ros_version}")
    connections = {}
    with Path(mcap_path).open("rb") as f, writer:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            typename = schema.name
            if channel.id not in connections:
                if ros_version == 1:
                    _ensure_ros1_type(typename, typestore, store1)
                connections[channel.id] = writer.add_connection(
                    channel.topic, typename, typestore=store1 if ros_version == 1 else typestore)
            data = message.data
            if ros_version == 1:
                ros2 = typestore.deserialize_cdr(data, typename)
                data = store1.serialize_ros1(build(ros2, typename, store1), typename)
            writer.write(connections[channel.id], message.log_time, data)
    return out


def _ensure_ros1_type(typename: str, store2: Any, store1: Any) -> None:
    """Register a type Noetic's store lacks (tf2_msgs/TFMessage) from its ROS 2 definition;
    the types it refers to are Noetic's own."""
    if typename in store1.fielddefs:
        return
    from rosbags.typesys import get_types_from_msg

    text = store2.generate_msgdef(typename, ros_version=1)[0].split("=" * 80)[0]
    store1.register(get_types_from_msg(text, typename))
