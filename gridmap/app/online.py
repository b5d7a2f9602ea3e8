"""DEFAULT mode: the simulated robot drives and the map grows step by step.

The online mapper decodes the very messages a recording of the run holds,
with the decoders and the readings builder `gridmap compute` uses, so a run
and the compute of its recording give one map.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..constants import POSE_TOPICS, TOPIC_SONAR, TOPIC_TF_STATIC, WHEEL_LEFT_JOINT, WHEEL_RIGHT_JOINT
from ..engine import MapAccumulator, MapResult, prepare
from ..engine.policy import Counts, Prepared
from ..errors import ParameterError
from ..inputs.builder import ReadingsBuilder
from ..inputs.extract import Extraction
from ..inputs.messages import decode_poses, decode_ranges, decode_transforms, decode_wheels
from ..inputs.tf import Mounts
from ..models.base import Theory, UpdateRule
from ..poses.sources import PoseChoice
from ..recording import rosmsg
from ..recording.source import Batch, Channel
from ..recording.writer import EncodedMessage, RecordingWriter
from ..sim.messages import TOPIC_TYPES, encode_step, mounts_encoded, recording_metadata
from ..sim.simulator import Simulator, Step
from .compute import Mapped, map_whole
from .options import ComputeOptions
from .record import stop_on_signals


class HeldReadings:
    """The readings so far, for a theory that maps them whole but in time order, as they came (rsl's
    costmap layer): each map is the one its readings up to then make, as `gridmap compute` of the
    run's recording up to then would."""

    def __init__(self, theory: Theory, options: ComputeOptions, pose_topic: str) -> None:
        self.theory, self.options, self.pose_topic = theory, options, pose_topic
        self.parts: list[Prepared] = []
        self.counts = Counts()

    def add(self, prepared: Prepared, counts: Counts) -> None:
        self.parts.append(prepared)
        self.counts += counts

    @property
    def ready(self) -> bool:
        return any(len(part) for part in self.parts)

    def result(self) -> MapResult:
        prepared = Prepared.concatenate(self.parts)
        return map_whole(prepared, self.counts, self.theory, self.options, "run", self.pose_topic)


@dataclass
class RunSummary:
    steps: int
    duration: float
    interrupted: bool
    recording: Path | None


def _channel(cid: int, topic: str) -> Channel:
    typename = TOPIC_TYPES[topic]
    return Channel(cid, topic, typename, "cdr", rosmsg.msgdef(typename))


class OnlineMapper:
    def __init__(self, sim: Simulator, options: ComputeOptions) -> None:
        self.options = options
        self.world_text = sim.world.source_text
        theory = options.theory()
        if not isinstance(theory, UpdateRule) and theory.fusion.order_free:
            name = theory.name if options.fuse is None else f"{theory.name} --fuse {options.fuse}"
            raise ParameterError(
                f"--model {name} maps a whole recording at once, not step by step: record with `gridmap record` "
                f"(or `gridmap run --record`) and map it with `gridmap compute --model {name}`"
            )
        # A corrected run is mapped from the odometry as it goes, and corrected from its recording at the
        # end (the corrector needs the whole log: see `run` in cli/simulate.py).
        self.pose = "odom" if options.pose == "slam" else (options.pose or "ground-truth")
        self.pose_topic = POSE_TOPICS[self.pose]
        self.channels = {topic: _channel(k, topic) for k, topic in enumerate(TOPIC_TYPES)}
        self.mounts = Mounts(options.rig, source="run")
        self.builder = ReadingsBuilder(
            "encoders" if self.pose == "encoders" else "odometry",
            self.mounts,
            wheel_radius=sim.robot.wheel_radius,
            wheel_separation=sim.robot.wheel_separation,
            start=tuple(sim.pose),  # type: ignore[arg-type]
            keep_path=options.mcap,
        )
        self.theory = theory
        self.accumulator: MapAccumulator | HeldReadings = (
            MapAccumulator(theory, options.grid.fixed(), resolution=options.grid.resolution)
            if isinstance(theory, UpdateRule)
            else HeldReadings(theory, options, self.pose_topic)
        )
        self.last_time = 0.0  # stamp of the latest reading mapped
        self.feed([mounts_encoded(sim.rig)])

    def _batch(self, topic: str, payloads: list[bytes], stamps: list[float]) -> Batch:
        lengths = np.array([len(p) for p in payloads], dtype=np.int64)
        end = np.cumsum(lengths)
        data = np.frombuffer(b"".join(payloads), dtype=np.uint8)
        return Batch(self.channels[topic], data, end - lengths, end, np.array(stamps) * 1e9)

    def feed(self, messages: list[EncodedMessage]) -> None:
        by_topic: dict[str, tuple[list[bytes], list[float]]] = {}
        for topic, t, data in messages:
            payloads, stamps = by_topic.setdefault(topic, ([], []))
            payloads.append(data)
            stamps.append(t)
        for topic, (payloads, stamps) in by_topic.items():
            batch = self._batch(topic, payloads, stamps)
            if topic == TOPIC_TF_STATIC:
                self.mounts.add(decode_transforms(batch))
            elif topic == TOPIC_SONAR:
                self.builder.add_ranges(decode_ranges(batch))
            elif topic == self.pose_topic:
                if self.pose == "encoders":
                    wheels = decode_wheels(batch, WHEEL_LEFT_JOINT, WHEEL_RIGHT_JOINT)
                    self.builder.add_wheels(wheels.t, wheels.left, wheels.right)
                else:
                    poses = decode_poses(batch)
                    if poses.child is not None and len(poses.t) and self.mounts.rig is None:
                        self.mounts.prefer_base(poses.child[0])
                    self.builder.add_poses(poses.t, poses.x, poses.y, poses.yaw)
        self._fold(final=False)

    def finish(self) -> None:
        self._fold(final=True)

    def _fold(self, *, final: bool) -> None:
        readings = self.builder.take(final=final)
        if len(readings):
            self.last_time = float(readings.t.max())
            prepared, counts = prepare(readings, self.options.policy)
            self.accumulator.add(prepared, counts)

    def ready(self) -> bool:
        if isinstance(self.accumulator, HeldReadings):
            return self.accumulator.ready
        return self.accumulator.grid is not None

    def result(self) -> MapResult:
        return self.accumulator.result()

    def mapped(self, label: Path) -> Mapped:
        channel = self.channels[self.pose_topic]
        extraction = Extraction(
            label,
            PoseChoice(self.pose, channel, "the simulator's"),
            [TOPIC_SONAR],
            dict(self.mounts.known),
            self.builder.outside,
            robot_path=self.builder.path(),
        )
        if self.builder.outside:
            extraction.warnings.append(
                f"{self.builder.outside} echoes stamped outside the {self.pose_topic} time span were dropped"
            )
        return Mapped(label, self.theory, self.options, extraction, self.result(), 0.0, self.world_text)


def run_online(
    sim: Simulator,
    steps: int,
    mapper: OnlineMapper,
    *,
    record_path: Path | None = None,
    force: bool = False,
    world_name: str = "default",
    motion: str = "tour",
    on_step: Callable[[Step], None] | None = None,
    snapshot: Callable[[OnlineMapper, int], None] | None = None,
    snapshot_every: int = 0,
) -> RunSummary:
    """Drive ``sim`` for ``steps`` steps, mapping each as it comes and optionally recording it.

    Ctrl-C (or SIGTERM) ends the run early; the recording is closed and the map
    holds every step driven.
    """
    done = 0
    with stop_on_signals() as stop:
        writer = None
        if record_path is not None:
            metadata = recording_metadata(sim, world_name=world_name, motion=motion, steps=steps)
            writer = RecordingWriter(record_path, TOPIC_TYPES, metadata, sim.world.source_text, force=force)
            writer.write_encoded([mounts_encoded(sim.rig)])
        try:
            for step in sim.steps(steps, stop=lambda: stop.requested):
                messages = encode_step(step, sim.rig)
                if writer is not None:
                    writer.write_encoded(messages)
                    writer.flush()
                mapper.feed(messages)
                done += 1
                if on_step is not None:
                    on_step(step)
                if snapshot is not None and snapshot_every and done % snapshot_every == 0 and mapper.ready():
                    snapshot(mapper, done)
                if stop.requested:
                    break
        except KeyboardInterrupt:  # raised by a caller's callback, not by a signal
            stop.requested = True
        finally:
            if writer is not None:
                writer.close()
    mapper.finish()
    return RunSummary(done, sim.t, stop.requested, record_path)
