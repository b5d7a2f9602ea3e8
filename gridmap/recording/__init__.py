"""Reading recordings: MCAP files (streamed, chunk by chunk), ROS 1 bags and rosbag2 folders.

:func:`open_recording` opens any of them as a source of raw messages; the
:mod:`gridmap.inputs` package turns the messages a job needs into readings.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .bags import BagSource, is_rosbag2
from .mcap import McapSource
from .source import Batch, Channel, Source

RECORDING_SUFFIXES = (".mcap", ".bag")


def open_recording(path: str | Path) -> McapSource | BagSource:
    """An MCAP file (ours or a foreign one), a ROS 1 ``.bag`` or a rosbag2 folder."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"recording not found: {path}")
    if path.is_dir():
        if is_rosbag2(path):
            return BagSource(path)
        raise InputError(f"{path} is a folder but not a rosbag2 (no metadata.yaml)")
    if path.suffix.lower() == ".bag":
        return BagSource(path)
    return McapSource(path)


def attached_world(path: str | Path) -> str | None:
    """The world file attached to a recording, if any (read from the summary, else on a pass)."""
    source = open_recording(path)
    try:
        if not source.attachments:
            for _ in source.batches(lambda _c: False):
                pass
        return source.world_text
    finally:
        source.close()


__all__ = [
    "RECORDING_SUFFIXES",
    "Batch",
    "BagSource",
    "Channel",
    "McapSource",
    "Source",
    "attached_world",
    "is_rosbag2",
    "open_recording",
]
