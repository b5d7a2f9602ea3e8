"""Bags, rosbag2 folders and foreign MCAP files into our layout, through the same readers as compute."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import rosmsg
from ..constants import (
    TOPIC_GROUND_TRUTH,
    TOPIC_JOINT_STATES,
    TOPIC_ODOM,
    TOPIC_SONAR,
    TOPIC_TF_STATIC,
    TYPE_JOINT_STATE,
    TYPE_LASER_SCAN,
    TYPE_ODOMETRY,
    TYPE_RANGE,
    TYPE_TF,
)
from ..errors import RecordingError
from ..extract import base_frames, choose_pose, mount_lookup, sensor_topics, tf_mounts
from ..recording import read_recording
from ..rig import SonarRig
from ..rosmsg import stamp_of, yaw_of
from .common import Converted


def _odometry(message: Any, child: str) -> Any:
    pose = message.pose
    p = pose.pose if hasattr(pose, "pose") else pose
    t = stamp_of(message.header)
    return t, rosmsg.odometry_msg(
        t, message.header.frame_id, child, (p.position.x, p.position.y, yaw_of(p.orientation)), (0.0, 0.0)
    )


def read_bag(source: Path, *, rig: SonarRig | None = None) -> Converted:
    recording = read_recording(source)
    ranges, scans = sensor_topics(recording)
    if not ranges and not scans:
        raise RecordingError(f"{source}: no sensor_msgs/Range or LaserScan messages to import")
    messages: list[tuple[str, float, Any]] = []
    topics = {TOPIC_TF_STATIC: TYPE_TF}
    notes = []
    chosen = []
    for pose, topic_name in (("ground-truth", TOPIC_GROUND_TRUTH), ("odom", TOPIC_ODOM)):
        try:
            choice = choose_pose(recording, pose)
        except RecordingError:
            continue
        chosen.append(choice)
        topics[topic_name] = TYPE_ODOMETRY
        for message in choice.topic.decode():
            messages.append((topic_name, *_odometry(message, "base_footprint")))
        notes.append(f"{choice.topic.name} -> {topic_name}")
    if not chosen:
        choice = choose_pose(recording, None)  # any pose topic, or a clear error
        chosen.append(choice)
        topics[TOPIC_ODOM] = TYPE_ODOMETRY
        for message in choice.topic.decode():
            messages.append((TOPIC_ODOM, *_odometry(message, "base_footprint")))
        notes.append(f"{choice.topic.name} -> {TOPIC_ODOM}")
    joints = recording.topics.get(TOPIC_JOINT_STATES)
    if joints is not None and joints.typename == TYPE_JOINT_STATE and len(joints):
        topics[TOPIC_JOINT_STATES] = TYPE_JOINT_STATE
        for message in joints.decode():
            t = stamp_of(message.header)
            messages.append(
                (
                    TOPIC_JOINT_STATES,
                    t,
                    rosmsg.joint_state_msg(t, list(message.name), list(message.position), list(message.velocity)),
                )
            )
    lookup = mount_lookup(tf_mounts(recording) if rig is None else {}, base_frames(chosen[0]), rig, str(source))
    frames: dict[str, tuple[float, float, float]] = {}

    def frame_of(message: Any) -> str:
        """The message's sensor frame, its mount looked up once."""
        frame = message.header.frame_id.lstrip("/")
        if frame not in frames:
            frames[frame] = lookup(frame)
        return frame

    if ranges:
        topics[TOPIC_SONAR] = TYPE_RANGE
    for topic in ranges:
        for m in topic.decode():
            frame, t = frame_of(m), stamp_of(m.header)
            messages.append(
                (TOPIC_SONAR, t, rosmsg.range_msg(t, frame, m.field_of_view, m.min_range, m.max_range, m.range))
            )
    for index, topic in enumerate(scans):
        name = "/scan" if index == 0 else f"/scan_{index}"
        topics[name] = TYPE_LASER_SCAN
        for m in topic.decode():
            frame, t = frame_of(m), stamp_of(m.header)
            messages.append(
                (
                    name,
                    t,
                    rosmsg.laser_scan_msg(
                        t, frame, m.angle_min, m.angle_increment, m.range_min, m.range_max, m.ranges, m.time_increment
                    ),
                )
            )
    messages.append(
        (
            TOPIC_TF_STATIC,
            0.0,
            rosmsg.tf_msg(
                [rosmsg.transform_stamped(0.0, "base_footprint", frame, *mount) for frame, mount in frames.items()]
            ),
        )
    )
    notes.append(f"{len(ranges)} range topics -> {TOPIC_SONAR}" + (f", {len(scans)} scan topics" if scans else ""))
    return Converted(topics, messages, {"source": str(source), "source_format": "bag"}, notes)
