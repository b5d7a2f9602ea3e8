"""Hand-made MCAP files with chosen topics and messages, for reader tests."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import Writer

from gridmap.constants import TYPE_ODOMETRY, TYPE_RANGE, TYPE_TF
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


# ---- recordings the tests build their cases on ------------------------------------

MOUNT = (0.2, 0.1, math.pi / 2)


def straight_line_messages(stamps, vx=0.5, vy=-0.25, theta=0.3, topics=("/sonar_base",)):
    """Ground truth along x = 1 + vx t, y = 2 + vy t at 10 Hz; an echo at each stamp."""
    msgs = [
        (
            "/tf_static",
            TYPE_TF,
            0.0,
            rosmsg.tf_msg(
                [rosmsg.transform_stamped(0.0, "base_footprint", f"sonar_{i}", *MOUNT) for i in range(len(topics))]
            ),
        )
    ]
    for k in range(101):
        t = k * 0.1
        msgs.append(
            (
                "/ground_truth_odom",
                TYPE_ODOMETRY,
                t,
                rosmsg.odometry_msg(t, "map", "base_footprint", (1 + vx * t, 2 + vy * t, theta), (0.0, 0.0)),
            )
        )
    for j, t in enumerate(stamps):
        topic = topics[j % len(topics)]
        i = topics.index(topic)
        msgs.append((topic, TYPE_RANGE, t, rosmsg.range_msg(t, f"sonar_{i}", 0.4, 0.05, 3.0, 1.0 + j * 0.01)))
    return msgs


def tf_only_messages(stamps, localiser=(0.5, -0.5, 0.2)):
    """The straight line of ``straight_line_messages`` told only by /tf: map -> odom (a localiser's
    correction, published at 2 Hz) above odom -> base_footprint (the base controller's, at 10 Hz)."""
    from gridmap.poses import compose, inverse

    msgs = [m for m in straight_line_messages(stamps) if m[0] != "/ground_truth_odom"]
    for k in range(101):
        t = k * 0.1
        truth = (1 + 0.5 * t, 2 - 0.25 * t, 0.3)
        odom = tuple(float(v) for v in compose(inverse(localiser), truth))
        transforms = [rosmsg.transform_stamped(t, "odom", "base_footprint", *odom)]
        if k % 5 == 0:
            transforms.insert(0, rosmsg.transform_stamped(t, "map", "odom", *localiser))
        msgs.append(("/tf", TYPE_TF, t, rosmsg.tf_msg(transforms)))
    return sorted(msgs, key=lambda m: m[2])


def sonar_messages(n_steps=20, tf_topic="/tf"):
    """12 sonars on their own topics, mounts on /tf only (republished), odometry on /odom."""
    msgs = []
    for k in range(n_steps * 10 + 1):
        t = k * 0.1
        msgs.append(
            (
                "/odom",
                TYPE_ODOMETRY,
                t,
                rosmsg.odometry_msg(t, "odom", "base_link", (1.0 + 0.05 * t, 2.0, 0.0), (0.05, 0.0)),
            )
        )
        if k % 10 == 0:
            transforms = [
                rosmsg.transform_stamped(
                    t,
                    "base_link",
                    f"sonar_{i:02d}",
                    0.25 * math.cos(i * math.pi / 6),
                    0.25 * math.sin(i * math.pi / 6),
                    i * math.pi / 6,
                )
                for i in range(12)
            ]
            transforms.append(rosmsg.transform_stamped(t, "odom", "base_link", 1.0 + 0.05 * t, 2.0, 0.0))
            msgs.append((tf_topic, TYPE_TF, t, rosmsg.tf_msg(transforms)))
    for step in range(n_steps):
        for i in range(12):
            t = step + i / 12
            msgs.append((f"/sonar/{i:02d}", TYPE_RANGE, t, rosmsg.range_msg(t, f"sonar_{i:02d}", 0.43, 0.05, 3.0, 1.5)))
    return sorted(msgs, key=lambda m: m[2])


def bad_metadata(tmp: Path, small: Path, key: str, value: str, *, bad_world: bool = False) -> Path:
    from tests.helpers import ReadBack, rewrite_recording

    path = tmp / f"meta-{key}-{len(list(tmp.glob('meta-*')))}.mcap"  # one file per case
    world = [("world.yaml", b"\xff\xfe\x00not utf-8")] if bad_world else []
    return rewrite_recording(small, path, info={**ReadBack(small).info, key: value}, attachments=world)
