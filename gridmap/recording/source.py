"""What every recording reader gives: channels, metadata, attachments, and batches of raw messages."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from ..constants import METADATA_NAME, WORLD_ATTACHMENT
from ..errors import InputError
from .decode import BatchDecoder
from .schema import MsgType, parse_schema

MAX_WORLD_BYTES = 4 << 20  # an attached world larger than this is not a world file


@dataclass
class Channel:
    """A topic as the file declares it; ``encoding`` is ``cdr`` (ROS 2) or ``ros1``."""

    id: int
    topic: str
    typename: str  # normalised: pkg/msg/Type
    encoding: str
    schema: str = ""  # the message definition text, if the file has one
    count: int = 0  # messages seen so far
    first_ns: int | None = None  # log times of the first and last message seen
    last_ns: int | None = None
    schema_id: int = 0
    message_encoding: str = ""  # as the file spells it
    metadata: dict[str, str] = field(default_factory=dict)  # the channel's own (an MCAP's QoS profiles, say)
    _types: dict[str, MsgType] | None = field(default=None, repr=False)
    _decoders: dict[tuple[str, ...], BatchDecoder] = field(default_factory=dict, repr=False)

    @property
    def readable(self) -> bool:
        return self.encoding in ("cdr", "ros1")

    def decoder(self, paths: tuple[str, ...], fallback_schema: Callable[[str], str] | None = None) -> BatchDecoder:
        """A decoder of ``paths`` built from this channel's own schema (cached)."""
        if paths not in self._decoders:
            if not self.readable:
                raise InputError(
                    f"{self.topic}: messages encoded as {self.encoding!r}; gridmap reads ROS 2 (cdr) and ROS 1 messages"
                )
            if self._types is None:
                text = self.schema or (fallback_schema(self.typename) if fallback_schema else "")
                if not text:
                    raise InputError(f"{self.topic}: no message definition for {self.typename}")
                self._types = parse_schema(self.typename, text, ros1=self.encoding == "ros1")
            self._decoders[paths] = BatchDecoder(self._types, self.typename, list(paths), cdr=self.encoding == "cdr")
        return self._decoders[paths]

    def seen(self, log_ns: np.ndarray) -> None:
        if not len(log_ns):
            return
        self.count += len(log_ns)
        lo, hi = int(log_ns.min()), int(log_ns.max())
        self.first_ns = lo if self.first_ns is None else min(self.first_ns, lo)
        self.last_ns = hi if self.last_ns is None else max(self.last_ns, hi)


# Payload bytes decoded together at most: numpy's per-call costs are paid off well before, and
# a batch of laser scans stays a few hundred thousand beams, however long the log.
BATCH_BYTES = 1 << 20


@dataclass
class Batch:
    """Messages of one channel out of one chunk: payload ``i`` is ``data[start[i]:end[i]]``."""

    channel: Channel
    data: np.ndarray  # uint8
    start: np.ndarray  # int64
    end: np.ndarray  # int64
    log_ns: np.ndarray  # int64

    def __len__(self) -> int:
        return len(self.start)

    def __getitem__(self, rows: slice | np.ndarray) -> Batch:
        return Batch(self.channel, self.data, self.start[rows], self.end[rows], self.log_ns[rows])


class Source(Protocol):
    path: Path
    kind: str
    channels: dict[int, Channel]
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    warnings: list[str]

    @property
    def complete(self) -> bool: ...

    @property
    def info(self) -> dict[str, str]: ...

    @property
    def world_text(self) -> str | None: ...

    @property
    def channels_known(self) -> bool:
        """Whether every channel is known before the messages are read (a summary, a bag index)."""
        ...

    def batches(
        self, select: Callable[[Channel], bool], *, between: tuple[int, int, frozenset[int]] | None = None
    ) -> Iterator[Batch]:
        """Every message of the selected channels, batch by batch in file order; other channels
        are only counted. Can be called again for a second pass. ``between`` (first ns, last ns,
        channel ids) allows a reader to leave out parts of the file with no message in that span
        and none of those channels; the caller still filters by time."""
        ...

    def close(self) -> None: ...


class SourceInfo:
    """The parts of a source that are the same for every kind: gridmap metadata, the attached world."""

    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    path: Path

    @property
    def info(self) -> dict[str, str]:
        """The ``gridmap`` metadata record (robot parameters, seed), empty for foreign files."""
        return self.metadata.get(METADATA_NAME, {})

    @property
    def world_text(self) -> str | None:
        data = self.attachments.get(WORLD_ATTACHMENT)
        if data is None:
            return None
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError:
            raise InputError(f"{self.path}: the attached world.yaml is not UTF-8 text") from None
