"""SAVE_DATA: the simulated robot driven and every message written to a recording."""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..recording.writer import RecordingWriter
from ..sim.messages import TOPIC_TYPES, encode_step, mounts_encoded, recording_metadata
from ..sim.simulator import Simulator, Step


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
    """Set by Ctrl-C or SIGTERM; the simulation stops within a tick and the file is finished."""

    requested: bool = False


@contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    """Turn Ctrl-C and SIGTERM into a request to stop.

    Raising from the signal handler could cut a chunk in half inside the MCAP
    writer; a flag the simulator checks every tick always leaves a whole file.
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


def record(
    path: str | Path,
    sim: Simulator,
    steps: int,
    *,
    world_name: str,
    motion: str,
    force: bool = False,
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
    with stop_on_signals() as stop:
        writer = RecordingWriter(path, TOPIC_TYPES, metadata, sim.world.source_text, force=force)
        with writer:
            writer.write_encoded([mounts_encoded(sim.rig)])
            try:
                for step in sim.steps(steps, stop=lambda: stop.requested):
                    writer.write_encoded(encode_step(step, sim.rig))
                    writer.flush()
                    done += 1
                    if on_step is not None:
                        on_step(step)
                    if stop.requested:
                        break
            except KeyboardInterrupt:  # raised by a caller's callback, not by a signal
                pass
            interrupted = stop.requested or done < steps and not sim.motion.finished
    return RecordSummary(
        path=path,
        steps=done,
        duration=sim.t,
        messages=dict(writer.counts),
        size=writer.size,
        interrupted=interrupted,
        distance=sim.distance,
    )
