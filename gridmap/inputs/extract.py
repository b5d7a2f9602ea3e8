"""A recording read as a stream of readings.

:class:`InputStream` decides what to read (sensor topics, the pose source,
TF), then walks the recording once, decoding only those channels, batch by
batch, and yields readings as the builder releases them. Memory is bounded
by a batch of messages and the pose history the builder keeps.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..constants import (
    BASE_FRAMES,
    TF_TYPES,
    TOPIC_GROUND_TRUTH,
    TYPE_JOINT_STATE,
    TYPE_LASER_SCAN,
    TYPE_ODOMETRY,
    TYPE_RANGE,
    WHEEL_LEFT_JOINT,
    WHEEL_RADIUS,
    WHEEL_RIGHT_JOINT,
    WHEEL_SEPARATION,
)
from ..errors import InputError, ParameterError, RecordingError
from ..poses import PoseTrack
from ..poses.sources import Catalog, PoseChoice, choose_pose, topics_seen
from ..readings import Readings
from ..recording import open_recording
from ..recording.source import Batch, Channel, Source
from ..rig import SonarRig
from ..slam.options import SlamOptions
from .builder import PATH_STEP, ReadingsBuilder, thinned
from .choose import sensor_channels, tf_channels
from .messages import decode_poses, decode_ranges, decode_scans, decode_transforms, decode_wheels
from .tf import Mount, Mounts
from .tftrack import TfTrack

if TYPE_CHECKING:
    from ..slam.correction import Correction


@dataclass
class Extraction:
    """What was read, for summaries and manifests; ``readings`` when they were collected."""

    path: Path
    pose: PoseChoice
    sensor_topics: list[str]
    mounts: dict[str, Mount]
    outside_pose_span: int = 0
    warnings: list[str] = field(default_factory=list)
    readings: Readings | None = None
    robot_path: np.ndarray | None = None  # (M, 4) t, x, y, theta of the robot, every 0.1 s, when asked for
    correction: dict[str, Any] | None = None  # what the pose corrector did, when the poses were corrected
    odometry_path: np.ndarray | None = None  # (M, 4) the odometry the corrector started from
    truth_path: np.ndarray | None = None  # (M, 4) a topic named like ground truth, beside a corrected path

    @property
    def pose_source(self) -> str:
        return self.pose.source

    @property
    def pose_topic(self) -> str:
        return self.pose.topic


def _positive(info: dict[str, str], key: str, default: float, source: str) -> float:
    if key not in info:
        return default
    try:
        value = float(info[key])
    except (TypeError, ValueError):
        raise InputError(f"{source}: gridmap metadata {key} must be a number, got {str(info[key])[:40]!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{source}: gridmap metadata {key} must be a positive number, got {value}")
    return value


def start_pose(info: dict[str, str], source: str) -> tuple[float, float, float] | None:
    if "start_pose" not in info:
        return None
    try:
        value = json.loads(info["start_pose"])
        ok = isinstance(value, list) and len(value) == 3 and all(isinstance(v, (int, float)) for v in value)
    except (ValueError, TypeError, RecursionError):
        ok = False
    if not ok or not all(math.isfinite(v) for v in value):
        raise InputError(
            f"{source}: gridmap metadata start_pose must be [x, y, theta], got {info['start_pose'][:40]!r}"
        )
    return float(value[0]), float(value[1]), float(value[2])


class InputStream:
    """The readings of one recording, streamed; iterate once, then read :meth:`extraction`."""

    def __init__(
        self,
        source: Source | str | Path,
        *,
        pose: str | None = None,
        pose_topic: str | None = None,
        rig: SonarRig | None = None,
        beam_fov: float | None = None,
        keep_path: bool = False,
        window: tuple[float, float] | None = None,
        slam: SlamOptions | None = None,
    ) -> None:
        self.source: Any = open_recording(source) if isinstance(source, (str, Path)) else source
        self.path = Path(self.source.path)
        name = str(self.path)
        if not self.source.channels_known:
            for _ in self.source.batches(lambda _c: False):  # a pass that only lists channels (a cut file)
                pass
        channels = list(self.source.channels.values())
        self.sensors = sensor_channels(channels)
        if not self.sensors:
            raise RecordingError(
                f"{name}: no sensor_msgs/Range or LaserScan messages; topics seen: {topics_seen(channels)}"
            )
        self.choice = choose_pose(
            channels, pose, pose_topic, has_wheel_parameters="wheel_radius" in self.source.info, source=name
        )
        self.tf = tf_channels(channels) if rig is None else []
        self.slam = slam or SlamOptions()
        self.correction: Correction | None = None
        self.odometry_path: np.ndarray | None = None
        self.truth_path: np.ndarray | None = None
        info = self.source.info
        encoders = self.choice.wheels
        radius = _positive(info, "wheel_radius", WHEEL_RADIUS, name) if encoders else WHEEL_RADIUS
        separation = _positive(info, "wheel_separation", WHEEL_SEPARATION, name) if encoders else WHEEL_SEPARATION
        start = (start_pose(info, name) or self._first_truth()) if encoders else (0.0, 0.0, 0.0)
        self.mounts = Mounts(rig, source=name)
        self.tf_track = TfTrack() if self.choice.tf else None
        self._handlers: dict[int, Callable[[Batch], int]] = {}  # by channel id
        self.builder = ReadingsBuilder(
            "encoders" if encoders else "odometry",
            self.mounts,
            wheel_radius=radius,
            wheel_separation=separation,
            start=start,
            beam_fov=beam_fov,
            keep_path=keep_path or self.choice.corrected,
        )
        self.builder.expect([c.id for c in self.sensors])
        self.window = window
        if window is not None:
            if encoders:
                raise ParameterError(
                    f"{name}: wheel encoders are integrated from the start of a recording, so a time slice of it "
                    "cannot be mapped with --pose encoders; use odometry or ground-truth poses"
                )
            if self.choice.corrected:
                raise ParameterError(
                    f"{name}: the pose corrector needs the whole log, so a time slice of it cannot be mapped "
                    "with --pose slam; correct it in one process"
                )
            self.builder.window = window
        self.bad_messages: dict[str, int] = {}
        self.warnings: list[str] = []
        self.sensor_messages = 0  # sensor messages decoded so far, over every pass, for progress
        self.progress: Callable[[], None] | None = None  # told after each batch of sensor messages
        # Passes over the file: a corrector reads it once or twice before the readings are made.
        self.passes = 3 if self.choice.corrected else 1

    def _first_truth(self) -> tuple[float, float, float]:
        """Where the wheels start when the recording does not say: the first ground-truth pose, else 0."""
        truth = [
            c for c in self.source.channels.values() if c.topic == TOPIC_GROUND_TRUTH and c.typename == TYPE_ODOMETRY
        ]
        if not truth:
            return (0.0, 0.0, 0.0)
        for batch in self.source.batches(lambda c: c is truth[0]):
            poses = decode_poses(batch)
            if len(poses.t):
                return float(poses.x[0]), float(poses.y[0]), float(poses.yaw[0])
        return (0.0, 0.0, 0.0)

    def _wanted(self, channel: Channel) -> bool:
        return channel in self.sensors or channel is self.choice.channel or channel in self.tf

    def _feed(self, batch: Batch) -> None:
        channel = batch.channel
        handler = self._handlers.get(channel.id)
        if handler is None:
            handler = self._handlers[channel.id] = self._handler_for(channel)
        bad = handler(batch)
        if bad:
            self.bad_messages[channel.topic] = self.bad_messages.get(channel.topic, 0) + bad

    def _handler_for(self, channel: Channel) -> Callable[[Batch], int]:
        """How a channel's messages are read, looked up once per channel by its role and message type;
        each handler returns how many messages it could not decode."""
        if channel is self.choice.channel:
            if self.choice.wheels:
                return self._wheels
            if self.choice.tf:
                return self._tf_poses
            return self._poses
        return {TYPE_RANGE: self._ranges, TYPE_LASER_SCAN: self._scans}.get(
            channel.typename, self._transforms if channel.typename in TF_TYPES else self._nothing
        )

    def _wheels(self, batch: Batch) -> int:
        wheels = decode_wheels(batch, WHEEL_LEFT_JOINT, WHEEL_RIGHT_JOINT)
        self.builder.add_wheels(wheels.t, wheels.left, wheels.right)
        return wheels.bad

    def _poses(self, batch: Batch) -> int:
        poses = decode_poses(batch)
        if poses.child is not None and len(poses.t) and self.mounts.rig is None:
            self.mounts.prefer_base(poses.child[0])
        self.builder.add_poses(poses.t, poses.x, poses.y, poses.yaw)
        return poses.bad

    def _tf_poses(self, batch: Batch) -> int:
        transforms = decode_transforms(batch)
        self.mounts.add(transforms)
        assert self.tf_track is not None
        self.builder.add_poses(*self.tf_track.add(transforms))
        return transforms.bad

    def _ranges(self, batch: Batch) -> int:
        self._count(len(batch))
        ranges = decode_ranges(batch)
        self.builder.add_ranges(ranges, batch.channel.id)
        return ranges.bad

    def _scans(self, batch: Batch) -> int:
        self._count(len(batch))
        scans = decode_scans(batch)
        self.builder.add_scans(scans, batch.channel.id)
        return scans.bad

    def _transforms(self, batch: Batch) -> int:
        transforms = decode_transforms(batch)
        self.mounts.add(transforms)
        return transforms.bad

    def _nothing(self, batch: Batch) -> int:
        return 0

    def _count(self, messages: int) -> None:
        self.sensor_messages += messages
        if self.progress is not None:
            self.progress()

    def _between(self) -> tuple[int, int, frozenset[int]] | None:
        """The part of the file a time slice reads: its span widened by SLICE_MARGIN (poses before
        and after, log times that differ from stamps), and every chunk with transforms."""
        if self.window is None:
            return None
        lo, hi = self.window
        first = int(max(lo - SLICE_MARGIN, 0.0) * 1e9) if math.isfinite(lo) else 0
        last = int(min(hi + SLICE_MARGIN, 1e10) * 1e9) if math.isfinite(hi) else 1 << 62
        return first, last, frozenset(c.id for c in self.tf)

    def _correct(self) -> Correction:
        """Passes over the file with the uncorrected poses, through the corrector."""
        from ..slam import correct_log

        def run_pass(corrector: Any, transform: Callable[[PoseTrack], PoseTrack] | None) -> None:
            first = self.odometry_path is None
            stream = InputStream(
                self.source,
                pose=self.choice.base,
                pose_topic=self.choice.topic,
                rig=self.mounts.rig,
                beam_fov=self.builder.beam_fov,
                keep_path=first,
            )
            stream.builder.transform = transform
            stream.builder.observers.append(corrector.odometry)
            done = self.sensor_messages

            def progress() -> None:
                self.sensor_messages = done + stream.sensor_messages
                if self.progress is not None:
                    self.progress()

            stream.progress = progress
            for readings in stream:
                corrector.readings(readings)
            if first:
                self.odometry_path = stream.builder.path()
                self.warnings.extend(w for w in stream.extraction().warnings if w not in self.source.warnings)

        correction = correct_log(run_pass, self.slam)
        self.passes = 2 + ("first_pass" in correction.report)
        return correction

    def __iter__(self) -> Iterator[Readings]:
        if self.choice.corrected and self.correction is None:
            self.correction = self._correct()
            self.builder.transform = self.correction.transform()
        for batch in self.source.batches(self._wanted, between=self._between()):
            for piece in _pieces(batch):
                self._feed(piece)
                if self.builder.due():
                    readings = self.builder.take()
                    if len(readings):
                        yield readings
        if self.choice.wheels and self.builder.pose_samples < 2:
            raise RecordingError(
                f"{self.path}: {self.choice.topic} has no {WHEEL_LEFT_JOINT}/{WHEEL_RIGHT_JOINT} positions to integrate"
            )
        if self.tf_track is not None and not self.builder.pose_samples:
            channels = list(self.source.channels.values())
            raise RecordingError(
                f"{self.path}: no pose source: {self.choice.topic} moves no base frame ({', '.join(BASE_FRAMES)}) and "
                f"there is no pose topic; topics seen: {topics_seen(channels)}"
            )
        readings = self.builder.take(final=True)
        if self.correction is not None:
            self.truth_path = self._truth_path()
        if len(readings):
            yield readings

    def extraction(self, readings: Readings | None = None) -> Extraction:
        warnings = list(self.source.warnings) + self.warnings
        for topic, count in self.bad_messages.items():
            warnings.append(f"{count} messages of {topic} could not be decoded and were left out")
        if self.builder.bad_wheels:
            warnings.append(
                f"{self.builder.bad_wheels} wheel samples without both wheels or out of order were left out"
            )
        if self.builder.outside:
            warnings.append(
                f"{self.builder.outside} echoes stamped outside the {self.choice.topic} time span were dropped"
            )
        return Extraction(
            self.path,
            self.choice,
            [c.topic for c in self.sensors],
            dict(self.mounts.known),
            self.builder.outside,
            warnings,
            readings,
            self.builder.path(),
            self._correction_report(),
            self.odometry_path,
            self.truth_path,
        )

    def _correction_report(self) -> dict[str, Any] | None:
        """The corrector's figures and settings, and how far it moved the odometry's path."""
        if self.correction is None:
            return None
        shift = np.zeros(0)
        corrected, odometry = self.builder.path(), self.odometry_path
        if corrected is not None and odometry is not None and len(corrected) and len(odometry) > 1:
            x = np.interp(corrected[:, 0], odometry[:, 0], odometry[:, 1])
            y = np.interp(corrected[:, 0], odometry[:, 0], odometry[:, 2])
            shift = np.hypot(corrected[:, 1] - x, corrected[:, 2] - y)
        return {
            **self.correction.report,
            "heading_drift_removed": self.correction.calibration.heading_per_metre,
            "mean_correction": float(shift.mean()) if len(shift) else 0.0,
            "max_correction": float(shift.max()) if len(shift) else 0.0,
            "settings": self.slam.as_dict(),
        }

    def _truth_path(self) -> np.ndarray | None:
        """The poses of a topic named like ground truth, every PATH_STEP seconds, to draw beside the
        corrected path (and to score it)."""
        truth = Catalog.of(list(self.source.channels.values())).truth
        if not truth:
            return None
        # Thinned batch by batch while the batches come in time order, so that only the kept poses
        # are held (a 20 000-step log's ground truth is 13 MB as read, 5 MB thinned); out of order,
        # the topic is read again whole, sorted and thinned at once.
        kept: list[np.ndarray] = []
        last = latest = -np.inf
        for rows in self._truth_rows(truth[0]):
            if rows[0, 0] < latest:
                track = np.concatenate(list(self._truth_rows(truth[0])))
                track = track[np.argsort(track[:, 0], kind="stable")]
                return track[thinned(track[:, 0], PATH_STEP)]
            latest = float(rows[-1, 0])
            keep = thinned(rows[:, 0], PATH_STEP, last)
            if len(keep):
                kept.append(rows[keep])
                last = float(rows[keep[-1], 0])
        return np.concatenate(kept) if kept else None

    def _truth_rows(self, channel: Channel) -> Iterator[np.ndarray]:
        """Each batch of ``channel`` as rows of stamp, x, y, heading, sorted by stamp."""
        for batch in self.source.batches(lambda c: c is channel):
            poses = decode_poses(batch)
            rows = np.stack([poses.t, poses.x, poses.y, poses.yaw], axis=1)
            if len(rows):
                yield rows[np.argsort(rows[:, 0], kind="stable")]


SLICE_MARGIN = 60.0  # seconds of a recording read on each side of a time slice
SCAN_PIECE_BYTES = 1 << 17  # of laser scans: about 32 000 beams, released as readings together


def _pieces(batch: Batch) -> Iterator[Batch]:
    """Laser scans in pieces of about SCAN_PIECE_BYTES, so that each becomes readings before the
    next is expanded beam by beam; other batches whole."""
    if batch.channel.typename != TYPE_LASER_SCAN or int((batch.end - batch.start).sum()) <= SCAN_PIECE_BYTES:
        yield batch
        return
    ends = np.cumsum(batch.end - batch.start)
    cuts = np.searchsorted(ends, np.arange(SCAN_PIECE_BYTES, int(ends[-1]), SCAN_PIECE_BYTES), side="right")
    for rows in np.split(np.arange(len(batch)), cuts):
        if len(rows):
            yield batch[rows]


def extract_readings(
    source: Source | str | Path,
    *,
    pose: str | None = None,
    pose_topic: str | None = None,
    rig: SonarRig | None = None,
    beam_fov: float | None = None,
    slam: SlamOptions | None = None,
    keep_path: bool = False,
) -> Extraction:
    """Every reading of a recording, collected (for sweeps and tests); see :class:`InputStream`."""
    stream = InputStream(
        source, pose=pose, pose_topic=pose_topic, rig=rig, beam_fov=beam_fov, slam=slam, keep_path=keep_path
    )
    readings = Readings.concatenate(list(stream))
    return stream.extraction(readings)


__all__ = ["Extraction", "InputStream", "extract_readings", "TYPE_JOINT_STATE"]
