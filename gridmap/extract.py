"""From a recording to the readings table: echoes joined with the chosen pose source."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from .constants import (
    FRAME_BASE, POSE_TOPICS, TOPIC_GROUND_TRUTH, TOPIC_JOINT_STATES, TOPIC_ODOM, TYPE_JOINT_STATE,
    TYPE_ODOMETRY, TYPE_RANGE, TYPE_TF, WHEEL_LEFT_JOINT, WHEEL_RADIUS, WHEEL_RIGHT_JOINT, WHEEL_SEPARATION,
)
from .errors import RecordingError
from .poses import PoseTrack, integrate_wheels, wrap
from .readings import Readings
from .recording import Recording
from .rig import SonarRig
from .rosmsg import stamp_of, yaw_of

Mount = tuple[float, float, float]  # x, y (m), yaw (rad) in the robot base frame


@dataclass
class Extraction:
    readings: Readings
    pose_source: str
    pose_topic: str
    sonar_topics: list[str]
    mounts: dict[str, Mount]
    outside_pose_span: int = 0
    warnings: list[str] = field(default_factory=list)


def _compose(a: Mount, b: Mount) -> Mount:
    """Pose ``b`` given in frame ``a``, expressed in ``a``'s parent."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]


def tf_mounts(recording: Recording) -> dict[str, tuple[str, Mount]]:
    """Every transform seen on TF topics, as child -> (parent, planar pose); the first one of each wins."""
    edges: dict[str, tuple[str, Mount]] = {}
    for topic in recording.by_type(TYPE_TF):
        for message in topic.decode():
            for tf in message.transforms:
                tr = tf.transform.translation
                edges.setdefault(tf.child_frame_id.lstrip("/"), (tf.header.frame_id.lstrip("/"), (tr.x, tr.y, yaw_of(tf.transform.rotation))))
    return edges


def mount_in_base(frame: str, edges: dict[str, tuple[str, Mount]], base: str) -> Mount | None:
    """Chain transforms from ``frame`` up to ``base``; None when the chain never reaches it."""
    pose: Mount = (0.0, 0.0, 0.0)
    seen = set()
    while frame != base:
        if frame not in edges or frame in seen:
            return None
        seen.add(frame)
        parent, step = edges[frame]
        pose = _compose(step, pose)
        frame = parent
    return pose


def _odometry_track(recording: Recording, topic_name: str) -> tuple[PoseTrack, str]:
    topic = recording.topics[topic_name]
    t, x, y, th = [], [], [], []
    child = ""
    for m in topic.decode():
        t.append(stamp_of(m.header))
        p = m.pose.pose
        x.append(p.position.x)
        y.append(p.position.y)
        th.append(yaw_of(p.orientation))
        child = m.child_frame_id
    return PoseTrack.from_samples(np.array(t), np.array(x), np.array(y), np.array(th)), child.lstrip("/")


def _encoder_track(recording: Recording) -> PoseTrack:
    info = recording.info
    t, left, right = [], [], []
    for m in recording.topics[TOPIC_JOINT_STATES].decode():
        names = list(m.name)
        if WHEEL_LEFT_JOINT in names and WHEEL_RIGHT_JOINT in names:
            t.append(stamp_of(m.header))
            left.append(m.position[names.index(WHEEL_LEFT_JOINT)])
            right.append(m.position[names.index(WHEEL_RIGHT_JOINT)])
    if len(t) < 2:
        raise RecordingError(f"{recording.path}: /joint_states has no {WHEEL_LEFT_JOINT}/{WHEEL_RIGHT_JOINT} positions to integrate")
    if "start_pose" in info:
        start = tuple(json.loads(info["start_pose"]))
    elif TOPIC_GROUND_TRUTH in recording.topics and len(recording.topics[TOPIC_GROUND_TRUTH]):
        first = next(recording.topics[TOPIC_GROUND_TRUTH].decode()).pose.pose
        start = (first.position.x, first.position.y, yaw_of(first.orientation))
    else:
        start = (0.0, 0.0, 0.0)
    order = np.argsort(np.array(t), kind="stable")
    return integrate_wheels(
        np.array(t)[order], np.array(left)[order], np.array(right)[order],
        wheel_radius=float(info.get("wheel_radius", WHEEL_RADIUS)),
        wheel_separation=float(info.get("wheel_separation", WHEEL_SEPARATION)),
        start=start,  # type: ignore[arg-type]
    )


def extract_readings(recording: Recording, *, pose: str = "ground-truth", rig: SonarRig | None = None) -> Extraction:
    """The readings table of ``recording`` with poses from ``pose`` (DESIGN section 3).

    Each echo gets the pose interpolated at its own stamp, composed with its
    sonar's mount (from TF, or from ``rig`` when given). Echoes stamped outside
    the pose track are dropped and counted.
    """
    if pose not in POSE_TOPICS:
        raise RecordingError(f"unknown pose source {pose!r}; choose one of {', '.join(POSE_TOPICS)}")
    sonar_topics = recording.by_type(TYPE_RANGE)
    if not sonar_topics:
        seen = ", ".join(f"{t.name} ({t.typename})" for t in recording.topics.values() if len(t)) or "none"
        raise RecordingError(f"{recording.path}: no sensor_msgs/Range messages; topics seen: {seen}")
    pose_topic = POSE_TOPICS[pose]
    present = pose_topic in recording.topics and len(recording.topics[pose_topic]) > 0
    expected_type = TYPE_JOINT_STATE if pose == "encoders" else TYPE_ODOMETRY
    if not present or recording.topics[pose_topic].typename != expected_type:
        available = [name for name, topic in POSE_TOPICS.items() if topic in recording.topics and len(recording.topics[topic])]
        raise RecordingError(
            f"{recording.path}: no {pose_topic} for --pose {pose}; pose sources present: {', '.join(available) or 'none'}"
        )
    if pose == "encoders":
        track, base = _encoder_track(recording), FRAME_BASE
    else:
        track, base = _odometry_track(recording, pose_topic)
        base = base or FRAME_BASE

    frames, t, r, fov, max_range = [], [], [], [], []
    for topic in sonar_topics:
        for m in topic.decode():
            frames.append(m.header.frame_id.lstrip("/"))
            t.append(stamp_of(m.header))
            r.append(m.range)
            fov.append(m.field_of_view)
            max_range.append(m.max_range)
    names = sorted(set(frames))
    mounts: dict[str, Mount] = {}
    if rig is not None:
        by_name = rig.index()
        missing = [n for n in names if n not in by_name]
        if missing:
            raise RecordingError(f"--rig has no sonar named {', '.join(missing)} (it has {', '.join(rig.names)})")
        for n in names:
            i = by_name[n]
            mounts[n] = (float(rig.x[i]), float(rig.y[i]), float(rig.yaw[i]))
    else:
        edges = tf_mounts(recording)
        for n in names:
            mount = mount_in_base(n, edges, base)
            if mount is None:
                raise RecordingError(
                    f"{recording.path}: no transform from {n} to {base} on /tf_static or /tf; give the mounts with --rig"
                )
            mounts[n] = mount

    t_arr = np.array(t, dtype=np.float64)
    order = np.argsort(t_arr, kind="stable")
    t_arr = t_arr[order]
    frame_index = {n: i for i, n in enumerate(names)}
    which = np.array([frame_index[f] for f in frames], dtype=np.int64)[order]
    mount_arr = np.array([mounts[n] for n in names], dtype=np.float64)
    inside = track.covers(t_arr)
    rx, ry, rth = track.at(t_arr[inside])
    mx, my, myaw = (mount_arr[which[inside], k] for k in range(3))
    c, s = np.cos(rth), np.sin(rth)
    readings = Readings(
        t=t_arr[inside],
        x=rx + c * mx - s * my,
        y=ry + s * mx + c * my,
        theta=wrap(rth + myaw),
        range=np.array(r, dtype=np.float64)[order][inside],
        fov=np.array(fov, dtype=np.float64)[order][inside],
        max_range=np.array(max_range, dtype=np.float64)[order][inside],
    )
    outside = int((~inside).sum())
    warnings = list(recording.warnings)
    if outside:
        warnings.append(f"{outside} echoes stamped outside the {pose_topic} time span were dropped")
    return Extraction(readings, pose, pose_topic, [tp.name for tp in sonar_topics], mounts, outside, warnings)
