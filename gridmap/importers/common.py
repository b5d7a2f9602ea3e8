"""What every importer shares: a bad-row policy, stamp checks, and the writer of the converted recording."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import InputError
from ..recording import rosmsg
from ..recording.writer import RecordingWriter

MAX_LINE = 1 << 20  # characters: a longer "line" is binary or damage


@dataclass
class RowPolicy:
    """Malformed rows stop the import with their line number, or are skipped and counted."""

    skip_bad_rows: bool = False
    skipped: list[str] = field(default_factory=list)

    def bad(self, source: Path, line: int, why: str) -> None:
        message = f"{source}:{line}: {why}"
        if not self.skip_bad_rows:
            raise InputError(f"{message} (give --skip-bad-rows to skip such rows)")
        self.skipped.append(message)


@dataclass
class Converted:
    """Messages to write: (topic, t, message) and the topics' types."""

    topics: dict[str, str]
    messages: list[tuple[str, float, Any]]
    metadata: dict[str, str]
    notes: list[str] = field(default_factory=list)


def shown(text: str) -> str:
    """A field as an error message shows it: short, printable."""
    text = text if len(text) <= 24 else text[:21] + "..."
    return repr(text)


def float_fields(parts: list[str], source: Path, line: int, policy: RowPolicy) -> list[float] | None:
    values = []
    for part in parts:
        try:
            values.append(float(part))
        except ValueError:
            policy.bad(source, line, f"{shown(part)} is not a number")
            return None
    return values


def is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def stamp_field(value: float, source: Path, line: int, policy: RowPolicy) -> float | None:
    """A stamp as it can go into a recording (finite, within +-2^31 s); negative ones are shifted later."""
    if not math.isfinite(value) or abs(value) > rosmsg.MAX_STAMP:
        policy.bad(source, line, f"time stamp {value} is not a finite number of seconds within 2^31")
        return None
    return value


def settle_stamps(converted: Converted) -> None:
    """Order the messages by time; shift every stamp when some are negative (a recording cannot hold them)."""
    stamps = [t for topic, t, _ in converted.messages if t != 0.0 or not topic.endswith("tf_static")]
    earliest = min(stamps, default=0.0)
    if earliest < 0:
        shift = -earliest
        if max(stamps) + shift > rosmsg.MAX_STAMP:
            raise InputError("the log's stamps span more than 2^31 s")
        converted.messages = [
            (topic, t if topic.endswith("tf_static") else t + shift, restamped(m, t + shift))
            for topic, t, m in converted.messages
        ]
        converted.notes.append(f"stamps shifted by +{shift:.3f} s: the log has negative stamps")
    # Within each topic, in the log's own order: importers list one topic's messages after another's.
    last: dict[str, float] = {}
    backwards = 0
    for topic, t, _ in converted.messages:
        if topic.endswith("tf_static"):
            continue
        backwards += topic in last and t < last[topic]
        last[topic] = t
    if backwards:
        converted.notes.append(f"{backwards} stamps went backwards; messages are written in time order")
    converted.messages.sort(key=lambda m: m[1])


def restamped(message: Any, t: float) -> Any:
    header = getattr(message, "header", None)
    if header is not None:
        ns = rosmsg.stamp_ns(t)
        header.stamp.sec, header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    return message


def write_converted(converted: Converted, out: Path, *, force: bool = False) -> dict[str, int]:
    """Write ``converted`` as a recording at ``out`` (as ``out.part``, renamed when complete)."""
    settle_stamps(converted)
    metadata = {"generator": f"gridmap {__version__} import", **converted.metadata}
    writer = RecordingWriter(out, converted.topics, metadata, None, force=force)
    try:
        for topic, t, message in converted.messages:
            writer.write(topic, t, message)
    except BaseException:
        writer.abandon()
        raise
    writer.close()
    return dict(writer.counts)
