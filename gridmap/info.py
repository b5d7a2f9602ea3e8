"""`gridmap info`: what a recording holds, which topics gridmap will use for what and why, what is missing."""

from __future__ import annotations

import math

from .constants import BASE_FRAMES, POSE_SOURCES, TYPE_TF
from .errors import GridmapError, RecordingError
from .extract import base_frames, choose_pose, mount_lookup, sensor_topics, tf_mounts
from .recording import Recording, is_rosbag2
from .world import parse_world


def _format(recording: Recording) -> str:
    path = recording.path
    if is_rosbag2(path):
        return "rosbag2 folder"
    if path.suffix.lower() == ".bag":
        return "ROS 1 bag"
    return "MCAP, gridmap recording" if recording.info else "MCAP"


def describe(recording: Recording) -> list[str]:
    lines = [f"recording: {recording.path} ({_format(recording)})"]
    stamps = [ns for topic in recording.topics.values() for ns, _ in topic.raw[:1] + topic.raw[-1:]]
    if stamps:
        t0, t1 = min(stamps) * 1e-9, max(stamps) * 1e-9
        lines.append(f"duration: {t1 - t0:.3f} s (from t = {t0:.3f} s to {t1:.3f} s)")
    info = recording.info
    if "steps" in info:
        lines.append(
            f"steps: {info['steps']} planned, period {info.get('period', '?')} s, "
            f"seed {info.get('seed', '?')}, motion {info.get('motion', '?')}"
        )
    lines.append("messages:")
    for topic in sorted(recording.topics.values(), key=lambda t: t.name):
        lines.append(f"  {topic.name:32s} {topic.typename:40s} {len(topic):7d}")

    missing: list[str] = []
    lines.append("will use:")
    ranges, scans = sensor_topics(recording)
    if ranges:
        echoes = sum(len(t) for t in ranges)
        names = ", ".join(t.name for t in ranges)
        lines.append(
            f"  sonars: {len(ranges)} sonar topic{'s' if len(ranges) > 1 else ''} (sensor_msgs/msg/Range, "
            f"{echoes} echoes): {names}"
        )
    if scans:
        lines.append(
            f"  scans: {', '.join(t.name for t in scans)} (sensor_msgs/msg/LaserScan): every beam is a reading"
        )
    if not ranges and not scans:
        missing.append("range data: no sensor_msgs/Range or LaserScan topic")
    choice = None
    try:
        choice = choose_pose(recording, None)
        lines.append(
            f"  poses: {choice.topic.name} ({choice.topic.typename}, {len(choice.topic)} messages) "
            f"as {choice.source}: {choice.reason}"
        )
    except RecordingError:
        missing.append("poses: no nav_msgs/Odometry, PoseStamped, PoseWithCovarianceStamped or wheel joint states")
    others = []
    for source in POSE_SOURCES:
        try:
            other = choose_pose(recording, source)
        except RecordingError:
            continue
        if choice is None or other.topic.name != choice.topic.name:
            others.append(f"--pose {source} ({other.topic.name})")
    if others:
        lines.append(f"  also possible: {', '.join(others)}")

    frames = sorted({m.header.frame_id.lstrip("/") for topic in ranges + scans for m in topic.decode()})
    if frames:
        edges = tf_mounts(recording)
        tf_topics = ", ".join(t.name for t in recording.by_type(TYPE_TF)) or "no TF topic"
        bases = base_frames(choice) if choice is not None else BASE_FRAMES
        lookup = mount_lookup(edges, bases, None, str(recording.path))
        mounts: dict[str, tuple[float, float, float] | None] = {}
        for frame in frames:
            try:
                mounts[frame] = lookup(frame)
            except GridmapError:
                mounts[frame] = None
        known = sum(m is not None for m in mounts.values())
        lines.append(f"  mounts: {known} of {len(frames)} sensor frames from TF ({tf_topics}), chained to {bases[0]}")
        if known < len(frames):
            missing.append(
                f"mounts: {len(frames) - known} sensor frames have no transform to the robot base; give --rig"
            )
        lines.append(f"sensor rig: {len(frames)} frames")
        for frame, mount in mounts.items():
            where = (
                f"x {mount[0]:+.3f} y {mount[1]:+.3f} yaw {math.degrees(mount[2]):+7.1f} deg"
                if mount
                else "no transform (give --rig)"
            )
            lines.append(f"  {frame}: {where}")
    if missing:
        lines.append("missing:")
        lines.extend(f"  {m}" for m in missing)
    world = recording.world_text
    if world is not None:
        try:
            lines.append(f"ground truth: world '{parse_world(world, 'attached world').name}' attached")
        except GridmapError:  # a damaged attachment must not stop the report
            lines.append("ground truth: world attached but unreadable")
    else:
        lines.append("ground truth: none attached (give --world or --truth to evaluate)")
    if "wheel_radius" in info:
        lines.append(
            f"robot: wheel radius {info['wheel_radius']} m, wheel separation {info.get('wheel_separation', '?')} m"
        )
    return lines
