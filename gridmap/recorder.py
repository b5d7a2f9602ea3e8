"""Simulated runs written as ROS 2 MCAP recordings (DESIGN section 3)."""

from __future__ import annotations

import json
import os
import signal
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer

from . import __version__, rosmsg
from .constants import (
    FRAME_BASE,
    FRAME_ODOM,
    FRAME_WORLD,
    METADATA_NAME,
    TOPIC_GROUND_TRUTH,
    TOPIC_JOINT_STATES,
    TOPIC_ODOM,
    TOPIC_SONAR,
    TOPIC_TF_STATIC,
    TYPE_JOINT_STATE,
    TYPE_ODOMETRY,
    TYPE_RANGE,
    TYPE_TF,
    WHEEL_LEFT_JOINT,
    WHEEL_RIGHT_JOINT,
    WORLD_ATTACHMENT,
    WORLD_MEDIA_TYPE,
)
from .errors import InputError
from .rig import SonarRig
from .sim.simulator import Simulator, Step

# Small chunks, each closed at the end of a step: a crash loses at most the step in progress.
CHUNK_SIZE = 64 * 1024
TOPIC_TYPES = {
    TOPIC_TF_STATIC: TYPE_TF,
    TOPIC_SONAR: TYPE_RANGE,
    TOPIC_GROUND_TRUTH: TYPE_ODOMETRY,
    TOPIC_ODOM: TYPE_ODOMETRY,
    TOPIC_JOINT_STATES: TYPE_JOINT_STATE,
}


def _f32(values: tuple[float, ...]) -> tuple[float, ...]:
    """Values rounded to float32 precision (micrometres, microradians).

    Far below any sensor's noise, and it halves the size of a recording:
    the spare mantissa bits of a double are what compresses worst.
    """
    return tuple(float(v) for v in np.asarray(values, dtype=np.float32))


EncodedMessage = tuple[str, float, bytes]  # topic, stamp (s), CDR bytes


def mounts_message(rig: SonarRig) -> Any:
    """The /tf_static message with every sonar's mount on the robot base."""
    return rosmsg.tf_msg(
        [
            rosmsg.transform_stamped(0.0, FRAME_BASE, name, float(x), float(y), float(yaw))
            for name, x, y, yaw in zip(rig.names, rig.x, rig.y, rig.yaw, strict=True)
        ]
    )


def encode_step(step: Step, rig: SonarRig) -> list[EncodedMessage]:
    """Every message of one simulated step, serialised, in the order they are written."""
    out: list[EncodedMessage] = []
    for sample in step.samples:
        t = sample.t
        out.append(
            (
                TOPIC_GROUND_TRUTH,
                t,
                rosmsg.serialize(
                    rosmsg.odometry_msg(t, FRAME_WORLD, FRAME_BASE, _f32(sample.true_pose), _f32(sample.true_twist)),
                    TYPE_ODOMETRY,
                ),
            )
        )
        out.append(
            (
                TOPIC_ODOM,
                t,
                rosmsg.serialize(
                    rosmsg.odometry_msg(t, FRAME_ODOM, FRAME_BASE, _f32(sample.odom_pose), _f32(sample.odom_twist)),
                    TYPE_ODOMETRY,
                ),
            )
        )
        out.append(
            (
                TOPIC_JOINT_STATES,
                t,
                rosmsg.serialize(
                    rosmsg.joint_state_msg(
                        t, [WHEEL_LEFT_JOINT, WHEEL_RIGHT_JOINT], list(_f32(sample.wheels)), [0.0, 0.0]
                    ),
                    TYPE_JOINT_STATE,
                ),
            )
        )
    for echo in step.echoes:
        i = echo.sonar
        out.append(
            (
                TOPIC_SONAR,
                echo.t,
                rosmsg.serialize(
                    rosmsg.range_msg(
                        echo.t,
                        rig.names[i],
                        float(rig.aperture[i]),
                        float(rig.min_range[i]),
                        float(rig.max_range[i]),
                        echo.range,
                    ),
                    TYPE_RANGE,
                ),
            )
        )
    return out


class RecordingWriter:
    """Writes one recording; use as a context manager so the file is always finished.

    ``topics`` maps topic names to ROS 2 type names (default: the simulator's
    layout); the mounts of ``rig`` go to /tf_static at once.
    """

    def __init__(
        self,
        path: Path,
        rig: SonarRig | None,
        metadata: dict[str, str],
        world_text: str | None,
        topics: dict[str, str] | None = None,
    ) -> None:
        try:
            self._file: BinaryIO = open(path, "wb")
        except OSError as exc:
            raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
        self.path = path
        self.rig = rig
        self.topics = dict(topics or TOPIC_TYPES)
        self.counts: Counter[str] = Counter()
        self._writer = Writer(self._file, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=f"gridmap {__version__}")
        self._channels: dict[str, int] = {}
        schemas: dict[str, int] = {}
        for topic, typename in self.topics.items():
            if typename not in schemas:
                schemas[typename] = self._writer.register_schema(
                    typename, SchemaEncoding.ROS2, rosmsg.msgdef(typename).encode()
                )
            self._channels[topic] = self._writer.register_channel(topic, MessageEncoding.CDR, schemas[typename])
        self._writer.add_metadata(METADATA_NAME, metadata)
        if world_text is not None:
            self._writer.add_attachment(0, 0, WORLD_ATTACHMENT, WORLD_MEDIA_TYPE, world_text.encode())
        if rig is not None:
            self.write(TOPIC_TF_STATIC, 0.0, mounts_message(rig))
        self.flush()
        self._finished = False

    def write(self, topic: str, t: float, message: Any) -> None:
        self.write_encoded([(topic, t, rosmsg.serialize(message, self.topics[topic]))])

    def write_encoded(self, messages: list[EncodedMessage]) -> None:
        for topic, t, data in messages:
            ns = rosmsg.stamp_ns(t)
            self._writer.add_message(self._channels[topic], ns, data, ns)
            self.counts[topic] += 1

    def write_step(self, step: Step) -> list[EncodedMessage]:
        """Write one step, closing its chunk; returns the step's messages for other consumers."""
        assert self.rig is not None
        messages = encode_step(step, self.rig)
        self.write_encoded(messages)
        self.flush()
        return messages

    def flush(self) -> None:
        self._writer.flush()
        self._file.flush()

    def close(self) -> None:
        if not self._finished:
            self._finished = True
            self._writer.finish()
            self._file.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class RecordSummary:
    path: Path
    steps: int
    duration: float
    messages: dict[str, int]
    size: int
    interrupted: bool = False
    distance: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class StopRequest:
    """Set by Ctrl-C or SIGTERM; the loop stops at the next step boundary."""

    requested: bool = False


@contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    """Turn Ctrl-C and SIGTERM into a request to stop after the step being written.

    Raising from the signal handler could cut a chunk in half inside the MCAP
    writer; a flag checked between steps always leaves a whole file.
    """
    stop = StopRequest()

    def handler(signum: int, frame: object) -> None:
        stop.requested = True

    previous = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, handler)
    except ValueError:  # not the main thread: leave signals alone
        pass
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def recording_metadata(sim: Simulator, *, world_name: str, motion: str, steps: int) -> dict[str, str]:
    cfg, robot = sim.config, sim.robot
    return {
        "generator": "gridmap",
        "version": __version__,
        "wheel_radius": repr(robot.wheel_radius),
        "wheel_separation": repr(robot.wheel_separation),
        "seed": str(cfg.seed),
        "period": repr(cfg.period),
        "steps": str(steps),
        "world": world_name,
        "motion": motion,
        "start_pose": json.dumps(list(map(float, sim.pose))),
    }


def record(
    path: str | Path,
    sim: Simulator,
    steps: int,
    *,
    world_name: str,
    motion: str,
    on_step: Callable[[Step], None] | None = None,
) -> RecordSummary:
    """Run ``sim`` for ``steps`` steps and write every message to ``path``.

    Ctrl-C (or SIGTERM) stops early and still closes the file with its index.
    """
    path = Path(path)
    metadata = recording_metadata(sim, world_name=world_name, motion=motion, steps=steps)
    done = 0
    interrupted = False
    # The writer closes inside the signal guard, so a second Ctrl-C cannot cut its index in half.
    with stop_on_signals() as stop, RecordingWriter(path, sim.rig, metadata, sim.world.source_text) as writer:
        try:
            for step in sim.steps(steps):
                writer.write_step(step)
                done += 1
                if on_step is not None:
                    on_step(step)
                if stop.requested:
                    interrupted = True
                    break
        except KeyboardInterrupt:  # raised by code of ours (or a caller's callback), not by a signal
            interrupted = True
    return RecordSummary(
        path=path,
        steps=done,
        duration=sim.t,
        messages=dict(writer.counts),
        size=os.path.getsize(path),
        interrupted=interrupted,
        distance=sim.distance,
    )
