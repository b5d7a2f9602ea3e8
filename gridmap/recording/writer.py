"""Writing recordings: ROS 2 MCAP files with zstd chunks, written as ``NAME.part`` and renamed when complete.

The writer knows only messages (topic, stamp, CDR bytes); whoever makes them
(the simulator, the importers) hands them over. While a recording is being
written it is ``OUT.mcap.part``, locked against a second writer; a finished
recording is renamed to ``OUT.mcap``, so a failed or concurrent run never
replaces a good file. Every flush closes a chunk, so a crash loses at most
what was written since; the ``.part`` file reads as it is and
``gridmap repair`` turns it into a proper recording.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections import Counter
from pathlib import Path
from typing import Any, BinaryIO

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer

from .. import __version__
from ..constants import LATCHED_TOPICS, METADATA_NAME, WORLD_ATTACHMENT, WORLD_MEDIA_TYPE
from ..errors import InputError
from . import rosmsg

CHUNK_SIZE = 64 * 1024
EncodedMessage = tuple[str, float, bytes]  # topic, stamp (s), CDR bytes


def part_path(path: Path) -> Path:
    return path.with_name(path.name + ".part")


def check_output(path: Path, *, force: bool, inputs: tuple[Path, ...] = ()) -> None:
    """Refuse an output that exists (without ``force``), that is a folder, or that is or lies inside an input."""
    if path.is_dir():
        raise InputError(f"{path} is a folder; give a file name ending in .mcap")
    resolved = path.resolve()
    for source in inputs:
        source = source.resolve()
        if resolved == source or source in resolved.parents:
            raise InputError(f"the output {path} is, or lies inside, the input {source}; choose another -o")
    if path.exists() and not force:
        raise InputError(f"{path} already exists; give --force to replace it, or choose another -o")


class RecordingWriter:
    """Writes one recording; use as a context manager so the file is always finished.

    ``topics`` maps topic names to ROS 2 type names; their schemas are the
    standard (Humble) definitions.
    """

    def __init__(
        self,
        path: Path,
        topics: dict[str, str],
        metadata: dict[str, str],
        world_text: str | None = None,
        *,
        force: bool = False,
    ) -> None:
        self.path = Path(path)
        self.part = part_path(self.path)
        self.force = force
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the folder of {path}: {exc.strerror or exc}") from None
        self._file: BinaryIO = self._open_part()
        self.topics = dict(topics)
        self.counts: Counter[str] = Counter()
        self._finished = False
        try:
            self._writer = Writer(self._file, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
            self._writer.start(profile="ros2", library=f"gridmap {__version__}")
            self._channels: dict[str, int] = {}
            schemas: dict[str, int] = {}
            for topic, typename in self.topics.items():
                if typename not in schemas:
                    schemas[typename] = self._writer.register_schema(
                        typename, SchemaEncoding.ROS2, rosmsg.msgdef(typename).encode()
                    )
                self._channels[topic] = self._writer.register_channel(
                    topic,
                    MessageEncoding.CDR,
                    schemas[typename],
                    {"offered_qos_profiles": rosmsg.offered_qos(latched=topic in LATCHED_TOPICS)},
                )
            self._writer.add_metadata(METADATA_NAME, metadata)
            if world_text is not None:
                self._writer.add_attachment(0, 0, WORLD_ATTACHMENT, WORLD_MEDIA_TYPE, world_text.encode())
            self._writer.flush()
            self._file.flush()
        except OSError as exc:  # nothing recorded yet: no part file is left behind
            self.abandon()
            raise InputError(f"cannot write {self.part}: {exc.strerror or exc}") from None

    def _open_part(self) -> BinaryIO:
        try:
            fd = os.open(self.part, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            try:
                probe = open(self.part, "ab")
            except OSError as exc:
                raise InputError(f"cannot write {self.part}: {exc.strerror or exc}") from None
            try:
                fcntl.flock(probe.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                probe.close()
                raise InputError(f"{self.path} is being recorded by another process ({self.part} is locked)") from None
            if not self.force:
                probe.close()
                raise InputError(
                    f"{self.part} holds an unfinished recording (gridmap repair {self.part} -o FIXED.mcap keeps it); "
                    "give --force to start over"
                ) from None
            probe.truncate(0)
            probe.seek(0)
            return probe
        except OSError as exc:
            raise InputError(f"cannot write {self.part}: {exc.strerror or exc}") from None
        stream = os.fdopen(fd, "wb")
        fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        return stream

    def write(self, topic: str, t: float, message: Any) -> None:
        self.write_encoded([(topic, t, rosmsg.serialize(message, self.topics[topic]))])

    def write_encoded(self, messages: list[EncodedMessage]) -> None:
        try:
            for topic, t, data in messages:
                ns = rosmsg.stamp_ns(t)
                self._writer.add_message(self._channels[topic], ns, data, ns)
                self.counts[topic] += 1
        except OSError as exc:
            raise InputError(
                f"cannot write {self.part}: {exc.strerror or exc}; what was written so far is kept"
            ) from None

    def flush(self) -> None:
        """Close the current chunk: what is written now survives a crash."""
        try:
            self._writer.flush()
            self._file.flush()
        except OSError as exc:
            raise InputError(
                f"cannot write {self.part}: {exc.strerror or exc}; what was written so far is kept"
            ) from None

    def close(self) -> None:
        """Finish the file (summary, footer) and give it its name."""
        if self._finished:
            return
        self._finished = True
        try:
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        except OSError as exc:
            with contextlib.suppress(OSError):  # closing flushes the same buffer, and fails the same way
                self._file.close()
            raise InputError(f"cannot finish {self.part}: {exc.strerror or exc}; it is kept as it is") from None
        try:
            if self.force:
                os.replace(self.part, self.path)
            else:
                os.link(self.part, self.path)  # fails if another run made the file meanwhile
                os.unlink(self.part)
        except FileExistsError:
            raise InputError(f"{self.path} appeared while recording; the recording is kept as {self.part}") from None
        except OSError as exc:
            raise InputError(f"cannot rename {self.part}: {exc.strerror or exc}") from None
        finally:
            self._file.close()

    def abandon(self) -> None:
        """Remove the part file (nothing worth keeping was written)."""
        self._finished = True
        with contextlib.suppress(OSError):
            self._file.close()
        self.part.unlink(missing_ok=True)

    @property
    def size(self) -> int:
        target = self.path if self._finished and self.path.exists() else self.part
        return target.stat().st_size if target.exists() else 0

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._finished:
            self.close()
