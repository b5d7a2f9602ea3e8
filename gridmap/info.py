"""`gridmap info`: what a recording holds and what gridmap can do with it."""

from __future__ import annotations

import math

from .constants import POSE_TOPICS, TYPE_JOINT_STATE, TYPE_ODOMETRY, TYPE_RANGE
from .errors import GridmapError
from .extract import mount_in_base, tf_mounts
from .recording import Recording
from .world import parse_world


def describe(recording: Recording) -> list[str]:
    lines = [f"recording: {recording.path}"]
    stamps = [ns for topic in recording.topics.values() for ns, _ in topic.raw[:1] + topic.raw[-1:]]
    if stamps:
        t0, t1 = min(stamps) * 1e-9, max(stamps) * 1e-9
        lines.append(f"duration: {t1 - t0:.3f} s (from t = {t0:.3f} s to {t1:.3f} s)")
    info = recording.info
    sonar_topics = recording.by_type(TYPE_RANGE)
    echoes = sum(len(t) for t in sonar_topics)
    if "steps" in info:
        lines.append(f"steps: {info['steps']} planned, period {info.get('period', '?')} s, seed {info.get('seed', '?')}, motion {info.get('motion', '?')}")
    lines.append("messages:")
    for topic in sorted(recording.topics.values(), key=lambda t: t.name):
        lines.append(f"  {topic.name:32s} {topic.typename:28s} {len(topic):7d}")
    frames = sorted({m.header.frame_id for topic in sonar_topics for m in topic.decode()})
    if frames:
        edges = tf_mounts(recording)
        mounts = [(f, mount_in_base(f.lstrip("/"), edges, "base_footprint")) for f in frames]
        known = [m for m in mounts if m[1] is not None]
        lines.append(f"sonar rig: {len(frames)} sonars, {echoes} echoes; {len(known)} mounted via TF")
        for frame, mount in mounts:
            where = f"x {mount[0]:+.3f} y {mount[1]:+.3f} yaw {math.degrees(mount[2]):+7.1f} deg" if mount else "no transform (give --rig)"
            lines.append(f"  {frame}: {where}")
    else:
        lines.append("sonar rig: no sensor_msgs/Range messages")
    present = []
    for source, topic in POSE_TOPICS.items():
        expected = TYPE_JOINT_STATE if source == "encoders" else TYPE_ODOMETRY
        t = recording.topics.get(topic)
        if t is not None and len(t) and t.typename == expected:
            present.append(f"{source} ({topic}, {len(t)} messages)")
    lines.append(f"pose sources: {', '.join(present) if present else 'none'}")
    world = recording.world_text
    if world is not None:
        try:
            name = parse_world(world, "attached world").name
            lines.append(f"ground truth: world '{name}' attached")
        except GridmapError:  # a damaged attachment must not stop the report
            lines.append("ground truth: world attached but unreadable")
    else:
        lines.append("ground truth: none attached")
    if "wheel_radius" in info:
        lines.append(f"robot: wheel radius {info['wheel_radius']} m, wheel separation {info.get('wheel_separation', '?')} m")
    for warning in recording.warnings:
        lines.append(f"warning: {warning}")
    return lines
