"""From a recording to the readings table: echoes joined with the chosen pose source.

Inputs are found by message type, not by topic name: every ``sensor_msgs/Range``
topic is a sonar, every ``sensor_msgs/LaserScan`` beam a narrow reading, and
the poses come from ``nav_msgs/Odometry``, ``PoseWithCovarianceStamped`` or
``PoseStamped`` topics, or from the wheel encoders in ``/joint_states``.

The same :class:`ReadingsBuilder` serves a whole recording read from a file and
a run that maps online, batch by batch, so that both give the same readings.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .constants import (
    BASE_FRAMES,
    POSE_TOPICS,
    POSE_TYPES,
    TOPIC_GROUND_TRUTH,
    TOPIC_JOINT_STATES,
    TOPIC_ODOM,
    TRUTH_WORDS,
    TYPE_JOINT_STATE,
    TYPE_LASER_SCAN,
    TYPE_ODOMETRY,
    TYPE_RANGE,
    TYPE_TF,
    WHEEL_LEFT_JOINT,
    WHEEL_RADIUS,
    WHEEL_RIGHT_JOINT,
    WHEEL_SEPARATION,
)
from .errors import RecordingError
from .poses import PoseTrack, integrate_wheels, wrap
from .readings import Readings
from .recording import Recording, Topic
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


# ---- sensor mounts ---------------------------------------------------------------


def _compose(a: Mount, b: Mount) -> Mount:
    """Pose ``b`` given in frame ``a``, expressed in ``a``'s parent."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]


def add_tf_edges(edges: Edges, message: Any) -> None:
    """Record each transform of a TFMessage as child -> (parent, planar pose); the first of each wins."""
    for tf in message.transforms:
        tr = tf.transform.translation
        edges.setdefault(
            tf.child_frame_id.lstrip("/"), (tf.header.frame_id.lstrip("/"), (tr.x, tr.y, yaw_of(tf.transform.rotation)))
        )


def tf_mounts(recording: Recording) -> Edges:
    """Transforms from every TF topic (``/tf_static`` and ``/tf`` alike)."""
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


def mount_lookup(edges: Edges, bases: tuple[str, ...], rig: SonarRig | None, source: str) -> Callable[[str], Mount]:
    """The mount of a sensor frame: from ``rig`` when given, else chained through TF to the first of ``bases``."""
    if rig is not None:
        by_name = rig.index()

        def from_rig(frame: str) -> Mount:
            if frame not in by_name:
                raise RecordingError(f"--rig has no sonar named {frame} (it has {', '.join(rig.names)})")
            i = by_name[frame]
            return float(rig.x[i]), float(rig.y[i]), float(rig.yaw[i])

        return from_rig

    def from_tf(frame: str) -> Mount:
        if frame in bases:
            return (0.0, 0.0, 0.0)
        for base in bases:
            mount = mount_in_base(frame, edges, base)
            if mount is not None:
                return mount
        raise RecordingError(
            f"{source}: no transform from {frame} to {bases[0]} on /tf_static or /tf; give the mounts with --rig"
        )

    return from_tf


# ---- the builder ------------------------------------------------------------------


class ReadingsBuilder:
    """Echoes and pose samples in, readings out; call :meth:`take` whenever new messages arrived.

    ``pose`` is ``"odometry"`` (fed Odometry, PoseStamped or
    PoseWithCovarianceStamped messages) or ``"encoders"`` (fed JointState
    messages, integrated with the wheel parameters from ``start``).
    """

    def __init__(
        self,
        pose: str,
        mount_of: Callable[[str], Mount],
        *,
        wheel_radius: float = WHEEL_RADIUS,
        wheel_separation: float = WHEEL_SEPARATION,
        start: tuple[float, float, float] = (0.0, 0.0, 0.0),
        beam_fov: float | None = None,
    ) -> None:
        self.pose, self.mount_of, self.beam_fov = pose, mount_of, beam_fov
        self.wheel_radius, self.wheel_separation, self.start = wheel_radius, wheel_separation, start
        self.samples: list[tuple[float, float, float, float]] = []
        self.frames: list[str] = []
        self._frame_ids: dict[str, int] = {}
        self._echoes: list[tuple[float, int, float, float, float, float]] = []
        self._chunks: list[np.ndarray] = []  # (6, K): t, frame id, range, fov, max range, yaw offset
        self.mounts: dict[str, Mount] = {}
        self.outside = 0
        self._track: PoseTrack | None = None
        self._table = np.empty((0, 4))  # the samples converted so far, so each take() converts only new ones

    def add_pose(self, message: Any) -> None:
        if self.pose == "encoders":
            names = list(message.name)
            if WHEEL_LEFT_JOINT in names and WHEEL_RIGHT_JOINT in names:
                self.samples.append(
                    (
                        stamp_of(message.header),
                        message.position[names.index(WHEEL_LEFT_JOINT)],
                        message.position[names.index(WHEEL_RIGHT_JOINT)],
                        0.0,
                    )
                )
        else:
            pose = message.pose
            p = pose.pose if hasattr(pose, "pose") else pose  # Odometry / WithCovariance wrap a Pose
            self.samples.append((stamp_of(message.header), p.position.x, p.position.y, yaw_of(p.orientation)))
        self._track = None

    def _frame(self, name: str) -> int:
        name = name.lstrip("/")
        if name not in self._frame_ids:
            self._frame_ids[name] = len(self.frames)
            self.frames.append(name)
        return self._frame_ids[name]

    def add_echo(self, message: Any) -> None:
        self._echoes.append(
            (
                stamp_of(message.header),
                self._frame(message.header.frame_id),
                message.range,
                message.field_of_view,
                message.max_range,
                0.0,
            )
        )

    def add_scan(self, message: Any) -> None:
        """Every beam of a LaserScan as a reading: the beam spacing (or ``beam_fov``) is its aperture."""
        ranges = np.asarray(message.ranges, dtype=np.float64)
        n = ranges.size
        if n == 0:
            return
        i = np.arange(n)
        r = np.where(np.isinf(ranges) & (ranges > 0), message.range_max, ranges)  # +inf: no return
        r = np.where(r < message.range_min, np.nan, np.minimum(r, message.range_max))
        fov = self.beam_fov if self.beam_fov is not None else abs(message.angle_increment)
        chunk = np.empty((6, n))
        chunk[0] = stamp_of(message.header) + i * message.time_increment
        chunk[1] = self._frame(message.header.frame_id)
        chunk[2] = r
        chunk[3] = fov
        chunk[4] = message.range_max
        chunk[5] = message.angle_min + i * message.angle_increment
        self._chunks.append(chunk)

    def track(self) -> PoseTrack | None:
        if self._track is None and len(self.samples) >= (2 if self.pose == "encoders" else 1):
            if len(self._table) < len(self.samples):
                fresh = np.array(self.samples[len(self._table) :], dtype=np.float64).reshape(-1, 4)
                self._table = np.concatenate([self._table, fresh])
            t, a, b, c = self._table.T
            if self.pose == "encoders":
                order = np.argsort(t, kind="stable")
                self._track = integrate_wheels(
                    t[order],
                    a[order],
                    b[order],
                    wheel_radius=self.wheel_radius,
                    wheel_separation=self.wheel_separation,
                    start=self.start,
                )
            else:
                self._track = PoseTrack.from_samples(t, a, b, c)
        return self._track

    def _pending(self) -> np.ndarray:
        if self._echoes:
            self._chunks.append(np.array(self._echoes, dtype=np.float64).T)
            self._echoes = []
        if not self._chunks:
            return np.empty((6, 0))
        pending = np.concatenate(self._chunks, axis=1) if len(self._chunks) > 1 else self._chunks[0]
        self._chunks = []
        return pending

    def take(self, *, final: bool = False) -> Readings:
        """Readings of the echoes the pose track covers; with ``final``, drop (and count) the rest."""
        track = self.track()
        pending = self._pending()
        t = pending[0]
        ready = np.full(t.shape, final) if track is None else (t <= track.t[-1]) | final
        if not ready.all():
            self._chunks.append(pending[:, ~ready])
        batch = pending[:, ready]
        order = np.argsort(batch[0], kind="stable")
        batch = batch[:, order]
        inside = track.covers(batch[0]) if track is not None else np.zeros(batch.shape[1], dtype=bool)
        self.outside += int((~inside).sum())
        batch = batch[:, inside]
        if batch.shape[1] == 0:
            return Readings.empty()
        assert track is not None
        ids = batch[1].astype(np.int64)
        for frame_id in np.unique(ids).tolist():
            name = self.frames[frame_id]
            if name not in self.mounts:
                self.mounts[name] = self.mount_of(name)
        # Every frame in this batch has its mount now; frames seen only in later echoes are not looked up yet.
        table = np.array(
            [self.mounts.get(name, (math.nan, math.nan, math.nan)) for name in self.frames], dtype=np.float64
        )
        mount = table.reshape(-1, 3)[ids]
        rx, ry, rth = track.at(batch[0])
        c, s = np.cos(rth), np.sin(rth)
        return Readings(
            t=batch[0],
            x=rx + c * mount[:, 0] - s * mount[:, 1],
            y=ry + s * mount[:, 0] + c * mount[:, 1],
            theta=wrap(rth + mount[:, 2] + batch[5]),
            range=batch[2],
            fov=batch[3],
            max_range=batch[4],
        )


# ---- choosing the inputs ------------------------------------------------------------


@dataclass(frozen=True)
class PoseChoice:
    source: str  # ground-truth, odom, pose or encoders
    topic: Topic
    reason: str


def looks_like_truth(name: str) -> bool:
    lowered = name.lower()
    return any(word in lowered for word in TRUTH_WORDS) or "/gt" in lowered or lowered.startswith("gt")


def _topics_seen(recording: Recording) -> str:
    return ", ".join(f"{t.name} ({t.typename})" for t in recording.topics.values() if len(t)) or "none"


def _wheel_topic(recording: Recording) -> Topic | None:
    candidates = recording.by_type(TYPE_JOINT_STATE)
    named = [t for t in candidates if t.name == TOPIC_JOINT_STATES]
    chosen = named or candidates
    return chosen[0] if chosen else None


def choose_pose(recording: Recording, pose: str | None, pose_topic: str | None = None) -> PoseChoice:
    """The pose source to use, and why; ``pose`` None picks: ground truth, else odometry, else any pose topic."""
    posed = [t for t in recording.topics.values() if t.typename in POSE_TYPES and len(t)]
    if pose_topic is not None:
        topic = recording.topics.get(pose_topic)
        if topic is None or not len(topic):
            raise RecordingError(
                f"{recording.path}: no topic {pose_topic} for --pose-topic; topics seen: {_topics_seen(recording)}"
            )
        if topic.typename == TYPE_JOINT_STATE:
            return PoseChoice("encoders", topic, "--pose-topic, wheel encoders")
        if topic.typename not in POSE_TYPES:
            raise RecordingError(
                f"{recording.path}: --pose-topic {pose_topic} is a {topic.typename}, not a pose "
                "(nav_msgs/Odometry, PoseStamped, PoseWithCovarianceStamped or JointState)"
            )
        return PoseChoice("ground-truth" if looks_like_truth(topic.name) else "odom", topic, "--pose-topic")
    truth = sorted((t for t in posed if looks_like_truth(t.name)), key=lambda t: (t.name != TOPIC_GROUND_TRUTH, t.name))
    odometry = sorted(
        (t for t in posed if t.typename == TYPE_ODOMETRY and not looks_like_truth(t.name)),
        key=lambda t: (t.name != TOPIC_ODOM, "odom" not in t.name.lower(), t.name),
    )
    others = sorted(
        (t for t in posed if t.typename != TYPE_ODOMETRY and not looks_like_truth(t.name)),
        key=lambda t: (t.typename != "geometry_msgs/msg/PoseWithCovarianceStamped", t.name),
    )
    wheels = _wheel_topic(recording)
    present = ", ".join(f"{t.name} ({t.typename})" for t in posed) or "none"
    if pose == "ground-truth" or (pose is None and truth):
        if not truth:
            raise RecordingError(
                f"{recording.path}: no ground-truth pose topic for --pose ground-truth "
                f"(none is named like ground truth); pose topics present: {present}"
            )
        return PoseChoice("ground-truth", truth[0], "named like ground truth")
    if pose == "odom" or (pose is None and odometry):
        if not odometry:
            raise RecordingError(f"{recording.path}: no odometry topic for --pose odom; pose topics present: {present}")
        return PoseChoice("odom", odometry[0], "odometry" + ("" if pose else ": no topic is named like ground truth"))
    if pose is None and others:
        return PoseChoice("pose", others[0], f"{others[0].typename}: no ground truth and no odometry")
    if pose == "encoders" or (pose is None and wheels is not None and "wheel_radius" in recording.info):
        if wheels is None:
            raise RecordingError(
                f"{recording.path}: no {TOPIC_JOINT_STATES} for --pose encoders; topics seen: {_topics_seen(recording)}"
            )
        return PoseChoice("encoders", wheels, "wheel encoders")
    raise RecordingError(
        f"{recording.path}: no pose source (nav_msgs/Odometry, PoseStamped, PoseWithCovarianceStamped "
        f"or wheel joint states); topics seen: {_topics_seen(recording)}"
    )


def sensor_topics(recording: Recording) -> tuple[list[Topic], list[Topic]]:
    return recording.by_type(TYPE_RANGE), recording.by_type(TYPE_LASER_SCAN)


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
    return (float(info.get("wheel_radius", WHEEL_RADIUS)), float(info.get("wheel_separation", WHEEL_SEPARATION)), start)


def base_frames(choice: PoseChoice) -> tuple[str, ...]:
    if choice.topic.typename == TYPE_ODOMETRY:
        for message in choice.topic.decode():
            child = str(message.child_frame_id).lstrip("/")
            if child:
                return (child, *[b for b in BASE_FRAMES if b != child])
            break
    return BASE_FRAMES


def extract_readings(
    recording: Recording,
    *,
    pose: str | None = "ground-truth",
    rig: SonarRig | None = None,
    pose_topic: str | None = None,
    beam_fov: float | None = None,
) -> Extraction:
    """The readings table of ``recording`` (DESIGN section 3).

    Each echo gets the pose interpolated at its own stamp, composed with its
    sensor's mount (from TF, or from ``rig`` when given). Echoes stamped outside
    the pose track are dropped and counted.
    """
    if pose is not None and pose not in POSE_TOPICS:
        raise RecordingError(f"unknown pose source {pose!r}; choose one of {', '.join(POSE_TOPICS)}")
    ranges, scans = sensor_topics(recording)
    if not ranges and not scans:
        raise RecordingError(
            f"{recording.path}: no sensor_msgs/Range or LaserScan messages; topics seen: {_topics_seen(recording)}"
        )
    choice = choose_pose(recording, pose, pose_topic)
    if choice.source == "encoders":
        radius, separation, start = wheel_parameters(recording)
    else:
        radius, separation, start = WHEEL_RADIUS, WHEEL_SEPARATION, (0.0, 0.0, 0.0)
    edges = tf_mounts(recording) if rig is None else {}
    builder = ReadingsBuilder(
        "encoders" if choice.source == "encoders" else "odometry",
        mount_lookup(edges, base_frames(choice), rig, str(recording.path)),
        wheel_radius=radius,
        wheel_separation=separation,
        start=start,
        beam_fov=beam_fov,
    )
    for message in choice.topic.decode():
        builder.add_pose(message)
    if choice.source == "encoders" and len(builder.samples) < 2:
        raise RecordingError(
            f"{recording.path}: {choice.topic.name} has no {WHEEL_LEFT_JOINT}/{WHEEL_RIGHT_JOINT} "
            "positions to integrate"
        )
    for topic in ranges:
        for message in topic.decode():
            builder.add_echo(message)
    for topic in scans:
        for message in topic.decode():
            builder.add_scan(message)
    readings = builder.take(final=True)
    warnings = list(recording.warnings)
    if builder.outside:
        warnings.append(f"{builder.outside} echoes stamped outside the {choice.topic.name} time span were dropped")
    return Extraction(
        readings,
        choice.source,
        choice.topic.name,
        [t.name for t in ranges + scans],
        dict(builder.mounts),
        builder.outside,
        warnings,
    )
