"""The simulator's messages serialised from templates: the same CDR bytes as rosbags writes, a
tenth of the work.

A recorded step is some seventy messages of three kinds whose layout never changes for a given
frame: only the stamp and a few numbers differ. Each kind is serialised once by rosbags with
marker values, the markers' places are found in its bytes, and every later message is that
template with its own values packed in.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np

from ..constants import TYPE_JOINT_STATE, TYPE_ODOMETRY, TYPE_RANGE
from ..recording import rosmsg

STAMP_AT = 4  # header.stamp (sec int32, nanosec uint32) right after the 4-byte CDR encapsulation header
# Marker values: doubles (and a float32) whose bytes occur nowhere else in a template.
MARKS = (1234.5678901, 2345.6789012, 0.9876543219, 3456.7890123, 4567.8901234, 5678.9012345)
RANGE_MARK = 7.125


def _at(template: bytes, value: float, fmt: str = "<d") -> int:
    packed = struct.pack(fmt, value)
    at = template.find(packed)
    if at < 0 or template.find(packed, at + 1) >= 0:
        raise AssertionError(f"marker {value!r} not found once in a template")
    return at


def _stamp(buffer: bytearray, t: float) -> None:
    ns = rosmsg.stamp_ns(t)
    struct.pack_into("<iI", buffer, STAMP_AT, ns // 1_000_000_000, ns % 1_000_000_000)


class Templates:
    """Serialisers of the simulator's odometry, joint state and range messages, by frame."""

    def __init__(self) -> None:
        self._odometry: dict[tuple[str, str], tuple[bytes, tuple[int, ...]]] = {}
        self._joints: dict[tuple[str, ...], tuple[bytes, tuple[int, int]]] = {}
        self._ranges: dict[tuple[str, float, float, float], tuple[bytes, int]] = {}

    def odometry(self, t: float, frame_id: str, child: str, pose: Sequence[float], twist: Sequence[float]) -> bytes:
        """``rosmsg.serialize(rosmsg.odometry_msg(...), TYPE_ODOMETRY)``."""
        key = (frame_id, child)
        if key not in self._odometry:
            x, y, yaw, v, w = MARKS[0], MARKS[1], 2 * MARKS[2], MARKS[3], MARKS[4]
            template = rosmsg.serialize(rosmsg.odometry_msg(0.0, frame_id, child, (x, y, yaw), (v, w)), TYPE_ODOMETRY)
            places = (
                _at(template, x),
                _at(template, y),
                _at(template, math.sin(yaw / 2)),
                _at(template, math.cos(yaw / 2)),
                _at(template, v),
                _at(template, w),
            )
            self._odometry[key] = (template, places)
        template, (px, py, pz, pw, pv, pa) = self._odometry[key]
        out = bytearray(template)
        _stamp(out, t)
        half = pose[2] / 2
        values = (pose[0], pose[1], math.sin(half), math.cos(half), twist[0], twist[1])
        for at, value in zip((px, py, pz, pw, pv, pa), values, strict=True):
            struct.pack_into("<d", out, at, value)
        return bytes(out)

    def joint_state(self, t: float, names: Sequence[str], positions: Sequence[float]) -> bytes:
        """``rosmsg.serialize(rosmsg.joint_state_msg(t, names, positions, [0.0, 0.0]), TYPE_JOINT_STATE)``
        for two joints."""
        key = tuple(names)
        if key not in self._joints:
            marks = [MARKS[0], MARKS[5]]
            template = rosmsg.serialize(rosmsg.joint_state_msg(0.0, list(names), marks, [0.0, 0.0]), TYPE_JOINT_STATE)
            self._joints[key] = (template, (_at(template, marks[0]), _at(template, marks[1])))
        template, (first, second) = self._joints[key]
        out = bytearray(template)
        _stamp(out, t)
        struct.pack_into("<d", out, first, positions[0])
        struct.pack_into("<d", out, second, positions[1])
        return bytes(out)

    def range(self, t: float, frame_id: str, fov: float, min_range: float, max_range: float, value: float) -> bytes:
        """``rosmsg.serialize(rosmsg.range_msg(...), TYPE_RANGE)``."""
        key = (frame_id, fov, min_range, max_range)
        if key not in self._ranges:
            template = rosmsg.serialize(
                rosmsg.range_msg(0.0, frame_id, fov, min_range, max_range, RANGE_MARK), TYPE_RANGE
            )
            self._ranges[key] = (template, len(template) - 4)  # the range is the message's last field
            if template[-4:] != struct.pack("<f", RANGE_MARK):
                raise AssertionError("the range is not a Range message's last field")
        template, at = self._ranges[key]
        out = bytearray(template)
        _stamp(out, t)
        out[at:] = np.array(value, dtype="<f4").tobytes()
        return bytes(out)
