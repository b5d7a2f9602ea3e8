"""Hand-made MCAP files with chosen topics and messages, for reader tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import Writer

from gridmap import rosmsg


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
