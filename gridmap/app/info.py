"""`gridmap info`: what a recording holds, which topics gridmap will use for what and why, what is missing."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..constants import TF_TYPES
from ..errors import GridmapError
from ..inputs.choose import sensor_channels, tf_channels
from ..inputs.messages import decode_poses, decode_ranges, decode_scans, decode_transforms
from ..inputs.tf import Mount, Mounts
from ..poses.sources import PoseChoice, choose_pose
from ..recording import open_recording
from ..recording.source import Channel
from ..rig import SonarRig
from ..world import parse_world

STATIC_TF = "/tf_static"
# With an indexed summary, the counts and times come from it and only the messages of the first
# QUICK_SECONDS (and every /tf_static) are read, for the frames, mounts and odometry frames.
QUICK_SECONDS = 30.0


def _format(source: object) -> str:
    kind = str(getattr(source, "kind", "MCAP"))
    if kind == "MCAP":
        return "MCAP, gridmap recording" if getattr(source, "info", None) else "MCAP"
    return kind


def describe(
    path: str | Path, *, pose_topic: str | None = None, rig: SonarRig | None = None, full: bool = False
) -> tuple[list[str], list[str]]:
    """The report, line by line, and the reader's warnings; problems become 'missing' lines, not errors.
    ``full``: read every message even when the file's summary indexes them."""
    source = open_recording(path)
    try:
        return _describe(source, pose_topic, rig, full)
    finally:
        source.close()


def _quick(s: Any) -> tuple[tuple[int, int, frozenset[int]], dict[int, tuple[int, int]]] | None:
    """What a pass need not read, when the summary indexes every chunk: the span of chunks to read
    (the first QUICK_SECONDS, and whatever holds /tf_static) and each channel's indexed times."""
    times = s.indexed_times() if hasattr(s, "indexed_times") else None
    if not times:
        return None
    static = frozenset(cid for cid, c in s.channels.items() if c.topic == STATIC_TF)
    first = min(lo for lo, _hi in times.values())
    return (first, first + int(QUICK_SECONDS * 1e9), static), times


def _describe(s: Any, pose_topic: str | None, rig: SonarRig | None, full: bool) -> tuple[list[str], list[str]]:
    path = s.path
    lines = [f"recording: {path}"]
    channels: list[Channel] = list(s.channels.values())
    frames: set[str] = set()
    tf = Mounts(rig, source=str(path))
    child: str | None = None
    choice: PoseChoice | None = None
    missing: list[str] = []
    problems: list[str] = []

    children: dict[str, str] = {}  # each odometry topic's child frame, from its first message

    def wanted(c: Channel) -> bool:
        return (
            c.typename in ("sensor_msgs/msg/Range", "sensor_msgs/msg/LaserScan", "nav_msgs/msg/Odometry")
            or c.typename in TF_TYPES
        )

    quick = None if full else _quick(s)
    try:
        for batch in s.batches(wanted, between=quick[0]) if quick else s.batches(wanted):
            kind = batch.channel.typename
            if kind == "nav_msgs/msg/Odometry":
                if batch.channel.topic not in children and len(batch):
                    first = decode_poses(batch[:1])
                    if first.child is not None and len(first.t):
                        children[batch.channel.topic] = first.child[0]
            elif kind in TF_TYPES:
                tf.add(decode_transforms(batch))
            elif kind == "sensor_msgs/msg/Range":
                ranges = decode_ranges(batch)
                frames.update(ranges.frames.values[c] for c in set(ranges.frames.codes.tolist()))
            else:
                scans = decode_scans(batch)
                frames.update(scans.frames.values[c] for c in set(scans.frames.codes.tolist()))
    except GridmapError as exc:
        problems.append(str(exc))
    warnings = list(s.warnings)  # the full pass's: a later, shorter pass would not see a cut at the end
    complete = s.complete
    if quick:
        for cid, c in s.channels.items():
            c.count = s.summary_counts.get(cid, c.count)
            c.first_ns, c.last_ns = quick[1].get(cid, (None, None))
    channels = list(s.channels.values())
    lines[0] += f" ({_format(s)})"
    firsts = [c.first_ns for c in channels if c.topic != STATIC_TF and c.first_ns is not None]
    lasts = [c.last_ns for c in channels if c.topic != STATIC_TF and c.last_ns is not None]
    if firsts and lasts:
        t0, t1 = min(firsts) * 1e-9, max(lasts) * 1e-9
        lines.append(f"duration: {t1 - t0:.3f} s (first message at t = {t0:.3f} s, last at {t1:.3f} s)")
    info = s.info
    if "steps" in info:
        lines.append(
            f"steps: {info['steps'][:12]} planned, period {info.get('period', '?')[:12]} s, "
            f"seed {info.get('seed', '?')[:20]}, motion {info.get('motion', '?')[:20]}"
        )
    lines.append("messages:")
    for c in sorted(channels, key=lambda c: c.topic):
        lines.append(f"  {c.topic[:60]:32s} {c.typename[:60]:40s} {max(c.count, 0):7d}")
    lines.append("will use:")
    sensors = sensor_channels(channels)
    sonar_topics = [c for c in sensors if c.typename == "sensor_msgs/msg/Range"]
    scan_topics = [c for c in sensors if c.typename == "sensor_msgs/msg/LaserScan"]
    if sonar_topics:
        echoes = sum(c.count for c in sonar_topics)
        plural = "s" if len(sonar_topics) > 1 else ""
        lines.append(
            f"  sonars: {len(sonar_topics)} sonar topic{plural} (sensor_msgs/msg/Range, "
            f"{echoes} echoes): {', '.join(c.topic for c in sonar_topics)}"
        )
    if scan_topics:
        names = ", ".join(c.topic for c in scan_topics)
        lines.append(f"  scans: {names} (sensor_msgs/msg/LaserScan): every beam is a reading")
    if not sensors:
        missing.append("range data: no sensor_msgs/Range or LaserScan topic")
    try:
        choice = choose_pose(channels, None, pose_topic, has_wheel_parameters="wheel_radius" in info, source=str(path))
        lines.append(f"  poses: {choice.topic} ({choice.channel.typename}) as {choice.source}: {choice.reason}")
        child = children.get(choice.topic)
    except GridmapError as exc:
        missing.append(f"poses: {exc}")
    if choice is not None and choice.candidates:
        lines.append("pose candidates:")
        for name, verdict in choice.candidates:
            lines.append(f"  {name}: {verdict}")
    if frames:
        if child and rig is None:
            tf.prefer_base(child)
        tf_names = ", ".join(c.topic for c in tf_channels(channels)) or "no TF topic"
        mounts: dict[str, Mount | None] = {frame: tf.lookup(frame) for frame in sorted(frames)}
        known = sum(m is not None for m in mounts.values())
        origin = "the --rig file" if rig is not None else f"TF ({tf_names}), chained to {tf.bases[0]}"
        lines.append(f"  mounts: {known} of {len(frames)} sensor frames from {origin}")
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
            lines.append(f"  {frame[:60]}: {where}")
    if missing or problems:
        lines.append("missing:")
        lines.extend(f"  {m}" for m in missing + problems)
    try:
        world = s.world_text
    except GridmapError:
        world = None
        lines.append("ground truth: world attached but not UTF-8 text")
    if world is not None:
        try:
            lines.append(f"ground truth: world '{parse_world(world, 'attached world').name[:60]}' attached")
        except GridmapError:  # a damaged attachment must not stop the report
            lines.append("ground truth: world attached but unreadable")
    elif not any(line.startswith("ground truth") for line in lines):
        lines.append("ground truth: none attached (give --world or --truth to evaluate)")
    if "wheel_radius" in info:
        lines.append(
            f"robot: wheel radius {info['wheel_radius'][:20]} m, "
            f"wheel separation {info.get('wheel_separation', '?')[:20]} m"
        )
    if quick:
        lines.append(
            f"read: counts and times from the file's summary, frames and mounts from the first {QUICK_SECONDS:g} s "
            "of messages and /tf_static (--full reads every message and checks every chunk)"
        )
    if not complete:
        lines.append(
            f"cut or damaged: gridmap repair {path} -o FIXED.mcap writes every complete message to a proper file"
        )
    return lines, warnings
