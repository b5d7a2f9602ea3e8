"""Long recordings made fast: the messages of the standard types, serialised once and stamped by
patching their bytes, so a 20 000-step log takes seconds instead of a long simulation."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np

from gridmap.constants import (
    FRAME_BASE,
    FRAME_ODOM,
    TOPIC_GROUND_TRUTH,
    TOPIC_SONAR,
    TOPIC_TF_STATIC,
    TYPE_ODOMETRY,
    TYPE_RANGE,
    TYPE_TF,
    sonar_frame,
)
from gridmap.recording import rosmsg
from gridmap.recording.writer import RecordingWriter
from gridmap.rig import default_rig

MARK = 1234.5  # a value no template field has otherwise: where it lands is the field's offset


def _offsets(data: bytes, count: int, fmt: str, value: float) -> list[int]:
    needle = struct.pack(fmt, value)
    found, at = [], data.find(needle)
    while at >= 0:
        found.append(at)
        at = data.find(needle, at + 1)
    assert len(found) == count, (found, fmt)
    return found


def long_recording(path: Path, steps: int, *, seed: int = 0) -> Path:
    """A robot circling an 8 m room, 12 sonars a step (one scan), 2 poses a step, 1 s a step."""
    rig = default_rig()
    rng = np.random.default_rng(seed)
    topics = {TOPIC_SONAR: TYPE_RANGE, TOPIC_GROUND_TRUTH: TYPE_ODOMETRY, TOPIC_TF_STATIC: TYPE_TF}
    range_template = rosmsg.serialize(rosmsg.range_msg(MARK, sonar_frame(0), 0.44, 0.02, 3.0, MARK), TYPE_RANGE)
    odom_template = rosmsg.serialize(
        rosmsg.odometry_msg(MARK, FRAME_ODOM, FRAME_BASE, (MARK, MARK, 0.0), (0.0, 0.0)), TYPE_ODOMETRY
    )
    # header.stamp follows the 4-byte CDR header; the range is the message's last field.
    range_at = len(range_template) - 4
    xy = _offsets(odom_template, 2, "<d", MARK)
    qz = xy[1] + 32  # orientation z (then w): after position z and orientation x, y
    frame_at = range_template.index(sonar_frame(0).encode())
    with RecordingWriter(path, topics, {"steps": str(steps), "period": "1.0", "motion": "synthetic"}, force=True) as w:
        mounts = [
            rosmsg.transform_stamped(0.0, FRAME_BASE, sonar_frame(i), rig.x[i], rig.y[i], rig.yaw[i])
            for i in range(len(rig.x))
        ]
        w.write(TOPIC_TF_STATIC, 0.0, rosmsg.tf_msg(mounts))
        radius = 2.5
        for step in range(steps):
            batch = []
            for half in range(2):
                t = step + 0.5 * half
                a = 2 * math.pi * t / 60.0
                x, y, yaw = 4 + radius * math.cos(a), 4 + radius * math.sin(a), a + math.pi / 2
                msg = bytearray(odom_template)
                struct.pack_into("<iI", msg, 4, int(t), int(round((t % 1) * 1e9)))
                struct.pack_into("<d", msg, xy[0], x)
                struct.pack_into("<d", msg, xy[1], y)
                struct.pack_into("<dd", msg, qz, math.sin(yaw / 2), math.cos(yaw / 2))
                batch.append((TOPIC_GROUND_TRUTH, t, bytes(msg)))
            for i in range(len(rig.x)):
                t = step + 0.04 * (i + 1)
                msg = bytearray(range_template)
                struct.pack_into("<iI", msg, 4, int(t), int(round((t % 1) * 1e9)))
                msg[frame_at : frame_at + len(sonar_frame(i))] = sonar_frame(i).encode()
                struct.pack_into("<f", msg, range_at, float(rng.uniform(0.5, 3.2)))
                batch.append((TOPIC_SONAR, t, bytes(msg)))
            batch.sort(key=lambda m: m[1])
            w.write_encoded(batch)
            if step % 50 == 49:
                w.flush()
    return path
