"""From a recording to the readings table: echoes joined with the chosen pose source.

The same :class:`ReadingsBuilder` serves a whole recording read from a file and
a run that maps online, message batch by message batch, so that both give the
same readings.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .constants import (
    FRAME_BASE, POSE_TOPICS, TOPIC_GROUND_TRUTH, TYPE_JOINT_STATE, TYPE_ODOMETRY, TYPE_RANGE, TYPE_TF,
    WHEEL_LEFT_JOINT, WHEEL_RADIUS, WHEEL_RIGHT_JOINT, WHEEL_SEPARATION,
)
from .errors import RecordingError
from .poses import PoseTrack, integrate_wheels, wrap
from .readings import Readings
from .recording import Recording
from .rig import SonarRig
from .rosmsg import stamp_of, yaw_of

Mount = tuple[float, float, float]  # x, y (m), yaw (rad) in the robot base frame
Edges = dict[str, tuple[str, Mount]]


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


def add_tf_edges(edges: Edges, message: Any) -> None:
    """Record each transform of a TFMessage as child -> (parent, planar pose); the first of each wins."""
    for tf in message.transforms:
        tr = tf.transform.translation
        edges.setdefault(tf.child_frame_id.lstrip("/"), (tf.header.frame_id.lstrip("/"), (tr.x, tr.y, yaw_of(tf.transform.rotation))))


def tf_mounts(recording: Recording) -> Edges:
    edges: Edges = {}
    for topic in recording.by_type(TYPE_TF):
        for message in topic.decode():
            add_tf_edges(edges, message)
    return edges


def mount_in_base(frame: str, edges: Edges, base: str) -> Mount | None:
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


def mount_lookup(edges: Edges, base: str, rig: SonarRig | None, source: str) -> Callable[[str], Mount]:
    """The mount of a sonar frame, from ``rig`` when given, else from the TF edges."""
    if rig is not None:
        by_name = rig.index()

        def from_rig(frame: str) -> Mount:
            if frame not in by_name:
                raise RecordingError(f"--rig has no sonar named {frame} (it has {', '.join(rig.names)})")
            i = by_name[frame]
            return float(rig.x[i]), float(rig.y[i]), float(rig.yaw[i])

        return from_rig

    def from_tf(frame: str) -> Mount:
        mount = mount_in_base(frame, edges, base)
        if mount is None:
            raise RecordingError(f"{source}: no transform from {frame} to {base} on /tf_static or /tf; give the mounts with --rig")
        return mount

    return from_tf


class ReadingsBuilder:
    """Echoes and pose samples in, readings out; call :meth:`take` whenever new messages arrived.

    ``pose`` is ``"odometry"`` (fed Odometry messages) or ``"encoders"`` (fed
    JointState messages, integrated with the wheel parameters from ``start``).
    """

    def __init__(self, pose: str, mount_of: Callable[[str], Mount], *, wheel_radius: float = WHEEL_RADIUS,
                 wheel_separation: float = WHEEL_SEPARATION, start: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.pose, self.mount_of = pose, mount_of
        self.wheel_radius, self.wheel_separation, self.start = wheel_radius, wheel_separation, start
        self.samples: list[tuple[float, float, float, float]] = []
        self.echoes: list[tuple[float, str, float, float, float]] = []
        self.mounts: dict[str, Mount] = {}
        self.outside = 0
        self._track: PoseTrack | None = None

    def add_pose(self, message: Any) -> None:
        if self.pose == "encoders":
            names = list(message.name)
            if WHEEL_LEFT_JOINT in names and WHEEL_RIGHT_JOINT in names:
                self.samples.append((stamp_of(message.header), message.position[names.index(WHEEL_LEFT_JOINT)],
                                     message.position[names.index(WHEEL_RIGHT_JOINT)], 0.0))
        else:
            p = message.pose.pose
            self.samples.append((stamp_of(message.header), p.position.x, p.position.y, yaw_of(p.orientation)))
        self._track = None

    def add_echo(self, message: Any) -> None:
        self.echoes.append((stamp_of(message.header), message.header.frame_id.lstrip("/"), message.range,
                            message.field_of_view, message.max_range))

    def track(self) -> PoseTrack | None:
        if self._track is None and len(self.samples) >= (2 if self.pose == "encoders" else 1):
            t, a, b, c = (np.array(col, dtype=np.float64) for col in zip(*self.samples))
            if self.pose == "encoders":
                order = np.argsort(t, kind="stable")
                self._track = integrate_wheels(t[order], a[order], b[order], wheel_radius=self.wheel_radius,
                                               wheel_separation=self.wheel_separation, start=self.start)
            else:
                self._track = PoseTrack.from_samples(t, a, b, c)
        return self._track

    def take(self, *, final: bool = False) -> Readings:
        """Readings of the echoes the pose track covers; with ``final``, drop (and count) the rest."""
        track = self.track()
        if not self.echoes:
            return Readings.empty()
        t = np.array([e[0] for e in self.echoes], dtype=np.float64)
        if track is None:
            ready = np.full(len(t), final)
        else:
            ready = (t <= track.t[-1]) | final
        if not ready.any():
            return Readings.empty()
        batch = [e for e, r in zip(self.echoes, ready) if r]
        self.echoes = [e for e, r in zip(self.echoes, ready) if not r]
        t = t[ready]
        order = np.argsort(t, kind="stable")
        t = t[order]
        inside = track.covers(t) if track is not None else np.zeros(len(t), dtype=bool)
        self.outside += int((~inside).sum())
        rows = [batch[i] for i in order[inside]]
        if not rows:
            return Readings.empty()
        frames = [row[1] for row in rows]
        for frame in set(frames) - set(self.mounts):
            self.mounts[frame] = self.mount_of(frame)
        mount = np.array([self.mounts[f] for f in frames], dtype=np.float64).reshape(-1, 3)
        assert track is not None
        t_in = t[inside]
        rx, ry, rth = track.at(t_in)
        c, s = np.cos(rth), np.sin(rth)
        return Readings(
            t=t_in,
            x=rx + c * mount[:, 0] - s * mount[:, 1],
            y=ry + s * mount[:, 0] + c * mount[:, 1],
            theta=wrap(rth + mount[:, 2]),
            range=np.array([row[2] for row in rows], dtype=np.float64),
            fov=np.array([row[3] for row in rows], dtype=np.float64),
            max_range=np.array([row[4] for row in rows], dtype=np.float64),
        )


def wheel_parameters(recording: Recording) -> tuple[float, float, tuple[float, float, float]]:
    """Wheel radius, separation and start pose for re-integrating a recording's encoders."""
    info = recording.info
    if "start_pose" in info:
        start = tuple(json.loads(info["start_pose"]))
    elif TOPIC_GROUND_TRUTH in recording.topics and len(recording.topics[TOPIC_GROUND_TRUTH]):
        first = next(recording.topics[TOPIC_GROUND_TRUTH].decode()).pose.pose
        start = (first.position.x, first.position.y, yaw_of(first.orientation))
    else:
        start = (0.0, 0.0, 0.0)
    return (float(info.get("wheel_radius", WHEEL_RADIUS)), float(info.get("wheel_separation", WHEEL_SEPARATION)),
            start)  # type: ignore[return-value]


def check_pose_source(recording: Recording, pose: str) -> str:
    """The topic of pose source ``pose``, or a clear error naming what the recording has."""
    if pose not in POSE_TOPICS:
        raise RecordingError(f"unknown pose source {pose!r}; choose one of {', '.join(POSE_TOPICS)}")
    topic = POSE_TOPICS[pose]
    expected = TYPE_JOINT_STATE if pose == "encoders" else TYPE_ODOMETRY
    present = topic in recording.topics and len(recording.topics[topic]) > 0 and recording.topics[topic].typename == expected
    if not present:
        available = [name for name, t in POSE_TOPICS.items() if t in recording.topics and len(recording.topics[t])]
        raise RecordingError(f"{recording.path}: no {topic} for --pose {pose}; pose sources present: {', '.join(available) or 'none'}")
    return topic


def _first_child_frame(messages: Iterable[Any]) -> str:
    for m in messages:
        return str(m.child_frame_id).lstrip("/")
    return ""


def extract_readings(recording: Recording, *, pose: str = "ground-truth", rig: SonarRig | None = None) -> Extraction:
    """The readings table of ``recording`` with poses from ``pose`` (DESIGN section 3).

    Each echo gets the pose interpolated at its own stamp, composed with its
    sonar's mount (from TF, or from ``rig`` when given). Echoes stamped outside
    the pose track are dropped and counted.
    """
    sonar_topics = recording.by_type(TYPE_RANGE)
    if pose in POSE_TOPICS and not sonar_topics:
        seen = ", ".join(f"{t.name} ({t.typename})" for t in recording.topics.values() if len(t)) or "none"
        raise RecordingError(f"{recording.path}: no sensor_msgs/Range messages; topics seen: {seen}")
    pose_topic = check_pose_source(recording, pose)
    pose_messages = recording.topics[pose_topic]
    if pose == "encoders":
        radius, separation, start = wheel_parameters(recording)
        base = FRAME_BASE
    else:
        radius, separation, start = WHEEL_RADIUS, WHEEL_SEPARATION, (0.0, 0.0, 0.0)
        base = _first_child_frame(pose_messages.decode()) or FRAME_BASE
    builder = ReadingsBuilder("encoders" if pose == "encoders" else "odometry",
                              mount_lookup(tf_mounts(recording) if rig is None else {}, base, rig, str(recording.path)),
                              wheel_radius=radius, wheel_separation=separation, start=start)
    for message in pose_messages.decode():
        builder.add_pose(message)
    if pose == "encoders" and len(builder.samples) < 2:
        raise RecordingError(f"{recording.path}: /joint_states has no {WHEEL_LEFT_JOINT}/{WHEEL_RIGHT_JOINT} positions to integrate")
    for topic in sonar_topics:
        for message in topic.decode():
            builder.add_echo(message)
    readings = builder.take(final=True)
    warnings = list(recording.warnings)
    if builder.outside:
        warnings.append(f"{builder.outside} echoes stamped outside the {pose_topic} time span were dropped")
    return Extraction(readings, pose, pose_topic, [t.name for t in sonar_topics], dict(builder.mounts), builder.outside, warnings)
