"""DEFAULT mode: the simulated robot drives and the map grows step by step.

The online mapper reads the very messages a recording of the run would hold
(serialised and decoded again), through the same readings builder as
`gridmap compute`, so a run and the compute of its recording give one map.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import rosmsg
from .compute import ComputeOptions, Mapped, grid_for
from .constants import BASE_FRAMES, POSE_TOPICS, TOPIC_SONAR, TYPE_JOINT_STATE, TYPE_ODOMETRY, TYPE_RANGE, TYPE_TF
from .engine import MapAccumulator, MapResult
from .extract import Edges, Extraction, ReadingsBuilder, add_tf_edges, mount_lookup
from .grid import GridSpec
from .readings import Readings
from .recorder import (
    EncodedMessage,
    RecordingWriter,
    encode_step,
    mounts_message,
    recording_metadata,
    stop_on_signals,
)
from .sim.simulator import Simulator, Step

# The online grid must hold every cell a fitted grid could have: the world,
# plus the sonars' reach, plus room in case the robot leaves an open world.
ONLINE_MARGIN = 10.0


@dataclass
class RunSummary:
    steps: int
    duration: float
    interrupted: bool
    recording: Path | None


class OnlineMapper:
    def __init__(self, sim: Simulator, options: ComputeOptions) -> None:
        self.options = options
        self.world_text = sim.world.source_text
        self.model = options.sensor_model()
        self.pose = options.pose or "ground-truth"
        self.pose_topic = POSE_TOPICS[self.pose]
        self.pose_type = TYPE_JOINT_STATE if self.pose == "encoders" else TYPE_ODOMETRY
        edges: Edges = {}
        tf = rosmsg.typestore().deserialize_cdr(rosmsg.serialize(mounts_message(sim.rig), TYPE_TF), TYPE_TF)
        add_tf_edges(edges, tf)
        robot = sim.robot
        self.builder = ReadingsBuilder(
            "encoders" if self.pose == "encoders" else "odometry",
            mount_lookup(edges, BASE_FRAMES, options.rig, "run"),
            wheel_radius=robot.wheel_radius,
            wheel_separation=robot.wheel_separation,
            start=tuple(sim.pose),  # type: ignore[arg-type]
        )
        fixed = options.grid.fixed()
        self.fixed = fixed is not None
        if fixed is not None:
            grid = fixed
        else:
            reach = float(np.max(sim.rig.max_range)) + ONLINE_MARGIN
            xmin, ymin, xmax, ymax = sim.world.bounds()
            grid = GridSpec.around(xmin - reach, ymin - reach, xmax + reach, ymax + reach, options.grid.resolution)
        self.accumulator = MapAccumulator(grid, self.model)
        self.parts: list[Readings] = []

    def feed(self, messages: list[EncodedMessage]) -> None:
        store = rosmsg.typestore()
        for topic, _, data in messages:
            if topic == self.pose_topic:
                self.builder.add_pose(store.deserialize_cdr(data, self.pose_type))
            elif topic == TOPIC_SONAR:
                self.builder.add_echo(store.deserialize_cdr(data, TYPE_RANGE))
        self._fold(self.builder.take())

    def finish(self) -> None:
        self._fold(self.builder.take(final=True))

    def _fold(self, readings: Readings) -> None:
        if len(readings):
            self.accumulator.add(readings)
            self.parts.append(readings)

    def readings(self) -> Readings:
        return Readings.concatenate(self.parts)

    def window(self) -> GridSpec:
        """The grid `gridmap compute` would fit to the readings so far, as a block of the online grid."""
        readings = self.readings()
        grid = self.accumulator.grid
        if self.fixed or not len(readings):
            return grid
        fitted = grid_for(readings, self.options.grid)
        return fitted if fitted.offset_in(grid) is not None else grid

    def result(self) -> MapResult:
        return self.accumulator.result(self.window())

    def mapped(self, label: Path) -> Mapped:
        extraction = Extraction(
            self.readings(), self.pose, self.pose_topic, [TOPIC_SONAR], dict(self.builder.mounts), self.builder.outside
        )
        if self.builder.outside:
            extraction.warnings.append(
                f"{self.builder.outside} echoes stamped outside the {self.pose_topic} time span were dropped"
            )
        return Mapped(label, self.model, extraction, self.result(), 0.0, self.world_text)


def run_online(
    sim: Simulator,
    steps: int,
    mapper: OnlineMapper,
    *,
    record_path: Path | None = None,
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
    interrupted = False
    # The writer closes inside the signal guard, so a second Ctrl-C cannot cut its index in half.
    with stop_on_signals() as stop:
        writer = None
        if record_path is not None:
            metadata = recording_metadata(sim, world_name=world_name, motion=motion, steps=steps)
            writer = RecordingWriter(record_path, sim.rig, metadata, sim.world.source_text)
        try:
            for step in sim.steps(steps):
                messages = writer.write_step(step) if writer is not None else encode_step(step, sim.rig)
                mapper.feed(messages)
                done += 1
                if on_step is not None:
                    on_step(step)
                if snapshot is not None and snapshot_every and done % snapshot_every == 0:
                    snapshot(mapper, done)
                if stop.requested:
                    interrupted = True
                    break
        except KeyboardInterrupt:  # raised by a caller's callback, not by a signal
            interrupted = True
        finally:
            if writer is not None:
                writer.close()
    mapper.finish()
    return RunSummary(done, sim.t, interrupted, record_path)
