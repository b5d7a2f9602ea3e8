"""Hand-made MCAP files with chosen topics and messages, for reader tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import Writer

from gridmap.recording import rosmsg


def write_mcap(path: Path, messages: list[tuple[str, str, float, Any]]) -> Path:
    """``messages``: (topic, typename, t seconds, message object), written in the given order."""
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="tests")
        channels: dict[str, int] = {}
        for topic, typename, t, message in messages:
            if topic not in channels:
                schema = writer.register_schema(typename, SchemaEncoding.ROS2, rosmsg.msgdef(typename).encode())
                channels[topic] = writer.register_channel(topic, MessageEncoding.CDR, schema)
            ns = rosmsg.stamp_ns(t)
            writer.add_message(channels[topic], ns, rosmsg.serialize(message, typename), ns)
        writer.finish()
    return path


def convert(message: Any, store: Any) -> Any:
    """A rosbags message rebuilt with ``store``'s definition of its type (ROS 2 -> ROS 1: headers gain seq)."""
    import dataclasses

    import numpy as np

    typename = getattr(message, "__msgtype__", None)
    if typename is None:
        if isinstance(message, list):
            return [convert(item, store) for item in message]
        return message
    cls = store.types[typename]
    values = {}
    for f in dataclasses.fields(cls):
        if hasattr(message, f.name):
            values[f.name] = convert(getattr(message, f.name), store)
        elif f.name == "seq":
            values[f.name] = 0
        else:
            raise KeyError(f"{typename}.{f.name} has no counterpart")
    for key, value in values.items():
        if isinstance(value, np.ndarray):
            values[key] = value.copy()
    return cls(**values)


def copy_recording(source: Path, target: Path, kind: str, *, keep=lambda topic, t: True) -> Path:
    """Rewrite a recording's messages with rosbags as a ROS 1 bag ("bag") or rosbag2 ("sqlite3", "mcap")."""
    from rosbags.rosbag1 import Writer as Ros1Writer
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Ros2Writer
    from rosbags.typesys import Stores, get_typestore

    from tests.helpers import ReadBack

    recording = ReadBack(source)
    messages = sorted(
        (ns, name, recording.types[name], data)
        for name, held in recording.raw.items()
        for ns, data in held
        if keep(name, ns)
    )
    if kind == "bag":
        from rosbags.typesys import get_types_from_msg

        store = get_typestore(Stores.ROS1_NOETIC)
        if "tf2_msgs/msg/TFMessage" not in store.fielddefs:  # the noetic store ships without tf2_msgs
            store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
        writer: Any = Ros1Writer(target)
    else:
        store = rosmsg.typestore()
        plugin = StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP
        writer = Ros2Writer(target, version=9, storage_plugin=plugin)
    connections = {}
    with writer:
        for ns, name, typename, data in messages:
            if name not in connections:
                connections[name] = writer.add_connection(name, typename, typestore=store)
            message = rosmsg.typestore().deserialize_cdr(data, typename)
            if kind == "bag":
                raw = store.serialize_ros1(convert(message, store), typename)
            else:
                raw = store.serialize_cdr(message, typename)
            writer.write(connections[name], ns, raw)
    return target
