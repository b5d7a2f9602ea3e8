"""What every importer shares: a bad-row policy and the writer of the converted recording."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import InputError
from ..recorder import RecordingWriter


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


def write_converted(converted: Converted, out: Path) -> dict[str, int]:
    """Write ``converted`` as a recording at ``out`` (a temporary file, renamed when complete)."""
    tmp = out.with_name(f".{out.name}.part")
    metadata = {"generator": f"gridmap {__version__} import", **converted.metadata}
    try:
        with RecordingWriter(tmp, None, metadata, None, topics=converted.topics) as writer:
            for topic, t, message in sorted(converted.messages, key=lambda m: m[1]):
                writer.write(topic, t, message)
            counts = dict(writer.counts)
        tmp.replace(out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return counts


def float_fields(parts: list[str], source: Path, line: int, policy: RowPolicy) -> list[float] | None:
    try:
        return [float(p) for p in parts]
    except ValueError:
        bad = next(p for p in parts if not is_number(p))
        policy.bad(source, line, f"{bad!r} is not a number")
        return None


def is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
