"""Which topics a job reads besides its poses: the sensors, the transforms (the poses: ``poses.sources``)."""

from __future__ import annotations

from ..constants import TF_TYPES
from ..recording.source import Channel
from .messages import SENSOR_TYPES


def sensor_channels(channels: list[Channel]) -> list[Channel]:
    return [c for c in channels if c.count != 0 and c.typename in SENSOR_TYPES]


def tf_channels(channels: list[Channel]) -> list[Channel]:
    return [c for c in channels if c.typename in TF_TYPES]
