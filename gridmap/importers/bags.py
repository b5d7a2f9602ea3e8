"""Bags, rosbag2 folders and foreign MCAP files into our layout, through the same readers as compute.

Sonar topics become ``/sonar_base`` and scans ``/scan`` (``/scan_1``, ...),
with the sensors' mounts on ``/tf_static``; every pose topic gridmap
understands keeps its name and type, and ``/joint_states`` keeps the wheels,
so that `gridmap compute` chooses, and ``--pose-topic`` finds, the same poses
in the imported file as in the bag.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..constants import (
    POSE_TYPES,
    TOPIC_JOINT_STATES,
    TOPIC_SONAR,
    TOPIC_TF_STATIC,
    TYPE_JOINT_STATE,
    TYPE_LASER_SCAN,
    TYPE_ODOMETRY,
    TYPE_POSE_COVARIANCE,
    TYPE_RANGE,
    TYPE_TF,
    WHEEL_LEFT_JOINT,
    WHEEL_RIGHT_JOINT,
)
from ..errors import RecordingError
from ..inputs.choose import sensor_channels, tf_channels
from ..inputs.messages import decode_poses, decode_ranges, decode_scans, decode_transforms, decode_wheels
from ..inputs.tf import Mounts
from ..poses.sources import choose_pose, topics_seen
from ..recording import open_recording, rosmsg
from ..recording.source import Channel
from ..rig import SonarRig
from .common import Converted


def read_bag(source: Path, *, rig: SonarRig | None = None, pose_topic: str | None = None) -> Converted:
    recording: Any = open_recording(source)
    try:
        if not recording.channels_known:
            for _ in recording.batches(lambda _c: False):
                pass
        channels = list(recording.channels.values())
        sensors = sensor_channels(channels)
        if not sensors:
            raise RecordingError(
                f"{source}: no sensor_msgs/Range or LaserScan messages to import; topics seen: {topics_seen(channels)}"
            )
        choice = choose_pose(channels, None, pose_topic, source=str(source))
        poses = [c for c in channels if c.typename in POSE_TYPES and c.count != 0]
        joints = [c for c in channels if c.topic == TOPIC_JOINT_STATES and c.typename == TYPE_JOINT_STATE]
        tf = tf_channels(channels) if rig is None else []
        wanted = {c.id for c in (*sensors, *poses, *joints, *tf)}
        scan_topics = {
            c.id: ("/scan" if k == 0 else f"/scan_{k}")
            for k, c in enumerate(s for s in sensors if s.typename == TYPE_LASER_SCAN)
        }
        mounts = Mounts(rig, source=str(source))
        messages: list[tuple[str, float, Any]] = []
        frames: set[str] = set()
        topics = {TOPIC_TF_STATIC: TYPE_TF}
        for batch in recording.batches(lambda c: c.id in wanted):
            channel: Channel = batch.channel
            kind = channel.typename
            if kind == TYPE_RANGE:
                r = decode_ranges(batch)
                topics[TOPIC_SONAR] = TYPE_RANGE
                for k in range(len(r.t)):
                    frame = r.frames[k].lstrip("/")
                    frames.add(frame)
                    messages.append(
                        (
                            TOPIC_SONAR,
                            float(r.t[k]),
                            rosmsg.range_msg(
                                float(r.t[k]),
                                frame,
                                float(r.fov[k]),
                                float(r.min_range[k]),
                                float(r.max_range[k]),
                                float(r.range[k]),
                            ),
                        )
                    )
            elif kind == TYPE_LASER_SCAN:
                s = decode_scans(batch)
                name = scan_topics[channel.id]
                topics[name] = TYPE_LASER_SCAN
                for k in range(len(s.t)):
                    frame = s.frames[k].lstrip("/")
                    frames.add(frame)
                    t = float(s.t[k])
                    messages.append(
                        (
                            name,
                            t,
                            rosmsg.laser_scan_msg(
                                t,
                                frame,
                                float(s.angle_min[k]),
                                float(s.angle_increment[k]),
                                float(s.range_min[k]),
                                float(s.range_max[k]),
                                s.ranges.of(k),
                                float(s.time_increment[k]),
                            ),
                        )
                    )
            elif kind in POSE_TYPES:
                p = decode_poses(batch)
                topics[channel.topic] = kind
                if channel is choice.channel and p.child is not None and len(p.t) and rig is None:
                    mounts.prefer_base(p.child[0])
                for k in range(len(p.t)):
                    t, pose = float(p.t[k]), (float(p.x[k]), float(p.y[k]), float(p.yaw[k]))
                    if kind == TYPE_ODOMETRY:
                        child = p.child[k] if p.child is not None else "base_footprint"
                        message = rosmsg.odometry_msg(t, "odom", child, pose, (0.0, 0.0))
                    elif kind == TYPE_POSE_COVARIANCE:
                        message = rosmsg.pose_covariance_msg(t, "map", pose)
                    else:
                        message = rosmsg.pose_stamped_msg(t, "map", pose)
                    messages.append((channel.topic, t, message))
            elif kind == TYPE_JOINT_STATE:
                w = decode_wheels(batch, WHEEL_LEFT_JOINT, WHEEL_RIGHT_JOINT)
                topics[TOPIC_JOINT_STATES] = TYPE_JOINT_STATE
                ok = np.isfinite(w.left) & np.isfinite(w.right)
                for k in np.flatnonzero(ok).tolist():
                    t = float(w.t[k])
                    messages.append(
                        (
                            TOPIC_JOINT_STATES,
                            t,
                            rosmsg.joint_state_msg(
                                t,
                                [WHEEL_LEFT_JOINT, WHEEL_RIGHT_JOINT],
                                [float(w.left[k]), float(w.right[k])],
                                [0.0, 0.0],
                            ),
                        )
                    )
            else:
                mounts.add(decode_transforms(batch))
        base = mounts.bases[0] if rig is None else "base_footprint"
        transforms = [rosmsg.transform_stamped(0.0, base, frame, *mounts.require(frame)) for frame in sorted(frames)]
        messages.append((TOPIC_TF_STATIC, 0.0, rosmsg.tf_msg(transforms)))
        written = sorted(({TOPIC_SONAR} & set(topics)) | set(scan_topics.values()))
        notes = [
            f"{len(sensors)} sensor topics -> {', '.join(written)}",
            f"pose topics kept: {', '.join(c.topic for c in poses) or 'none'}",
        ]
        for warning in recording.warnings:
            notes.append(f"warning: {warning}")
        return Converted(topics, messages, {"source": str(source), "source_format": "bag"}, notes)
    finally:
        recording.close()
