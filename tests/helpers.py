"""Small helpers the tests share: map readings under a policy, with the engine or the reference, and
simulate a recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gridmap.app.record import record
from gridmap.engine import ReadingPolicy, build_map, prepare
from gridmap.grid import GridSpec
from gridmap.models.base import maps_whole_log
from gridmap.models.registry import THEORIES
from gridmap.readings import Readings
from gridmap.reference import reference_map
from gridmap.rig import default_rig
from gridmap.sim.motion import Tour
from gridmap.sim.simulator import BODY_RADIUS, SimConfig, Simulator, world_start
from gridmap.world import load_world

# Every registered theory under every fusion it takes: the engine tests cover each one.
# Every theory and fusion the engine folds reading by reading (the naive reference's kind).
PAIRS = [
    (name, fuse) for name, spec in THEORIES.items() for fuse in spec.fusions if not maps_whole_log(spec.make(fuse))
]


def engine(readings: Readings, grid: GridSpec | None, theory, policy: str = "use", **kw):
    prepared, counts = prepare(readings, ReadingPolicy(policy, kw.pop("clear_range", None), kw.pop("range_cap", None)))
    return build_map(prepared, grid, theory, counts=counts, **kw)


def reference(readings: Readings, grid: GridSpec, theory, policy: str = "use", **kw):
    prepared, _ = prepare(readings, ReadingPolicy(policy, kw.pop("clear_range", None), kw.pop("range_cap", None)))
    return reference_map(prepared, grid, theory)


def readings(**columns) -> Readings:
    n = len(next(iter(columns.values())))
    defaults = dict(t=np.arange(n, dtype=float), fov=np.full(n, 0.4), max_range=np.full(n, 3.0))
    return Readings(
        **{**defaults, **{k: np.asarray(v, dtype=float if k != "scan" else int) for k, v in columns.items()}}
    )


class ReadBack:
    """Everything a recording holds, read with gridmap's own reader: raw payloads per topic, in file order."""

    def __init__(self, path) -> None:
        from gridmap.recording import open_recording

        source = open_recording(path)
        self.raw: dict[str, list[tuple[int, bytes]]] = {}
        self.types: dict[str, str] = {}
        try:
            for batch in source.batches(lambda _c: True):
                held = self.raw.setdefault(batch.channel.topic, [])
                self.types[batch.channel.topic] = batch.channel.typename
                for k in range(len(batch)):
                    held.append((int(batch.log_ns[k]), bytes(batch.data[batch.start[k] : batch.end[k]])))
            for held in self.raw.values():
                held.sort(key=lambda item: item[0])
            self.complete = source.complete
            self.warnings = list(source.warnings)
            self.info = dict(source.info)
            self.world_text = source.world_text
            self.counts = {c.topic: c.count for c in source.channels.values()}
        finally:
            source.close()

    def messages(self, topic: str) -> list:
        from gridmap.recording import rosmsg

        return [rosmsg.typestore().deserialize_cdr(data, self.types[topic]) for _, data in self.raw.get(topic, [])]


def rewrite_recording(source, path, *, info=None, attachments=(), payload=None, **writer_options):
    """``source``'s messages written again, in time order, by mcap's own writer: with other metadata
    (``info``), ``attachments`` (name, bytes), payloads (``payload(k, typename, data)``) or writer settings."""
    from mcap.writer import Writer

    from gridmap.recording import rosmsg

    recording = ReadBack(source)
    with open(path, "wb") as f:
        w = Writer(f, **writer_options)
        w.start(profile="ros2")
        channels = {}
        for topic, typename in recording.types.items():
            sid = w.register_schema(typename, "ros2msg", rosmsg.msgdef(typename).encode())
            channels[topic] = w.register_channel(topic, "cdr", sid)
        w.add_metadata("gridmap", recording.info if info is None else info)
        for name, data in attachments:
            w.add_attachment(0, 0, name, "application/yaml", data)
        messages = sorted((ns, t, d) for t, held in recording.raw.items() for ns, d in held)
        for k, (ns, topic, data) in enumerate(messages):
            if payload is not None:
                data = payload(k, recording.types[topic], data)
            w.add_message(channels[topic], ns, data, ns)
        w.finish()
    return path


def simulate(steps: int, path: Path, seed: int = 0) -> Path:
    """A recording of ``steps`` steps of the default tour."""
    world = load_world("default")
    start = world_start(world, BODY_RADIUS)
    sim = Simulator(world, default_rig(), Tour(world, start[:2], BODY_RADIUS + 0.13), SimConfig(seed=seed), start=start)
    record(path, sim, steps, world_name="default", motion="tour")
    return path
