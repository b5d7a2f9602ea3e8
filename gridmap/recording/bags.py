"""ROS 1 bags and rosbag2 folders (sqlite3 or mcap storage), read through rosbags; no ROS needed.

rosbags reads the containers; messages come out raw, only the selected
connections, in batches, and are decoded by the same decoders as MCAP files,
from the definitions the bag carries (or the standard ones when a rosbag2
bag stores none).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .schema import normalise
from .source import BATCH_BYTES, Batch, Channel, SourceInfo

BATCH = 4096  # messages decoded together at most (and at most BATCH_BYTES of them)


def standard_definition(typename: str) -> str:
    """The ROS 2 Humble definition of a standard type, for bags that store none."""
    from rosbags.typesys import Stores, get_typestore

    try:
        text, _ = get_typestore(Stores.ROS2_HUMBLE).generate_msgdef(typename, ros_version=2)
    except Exception:  # an unknown type: the caller says what is missing
        return ""
    return str(text)


def is_rosbag2(path: Path) -> bool:
    return path.is_dir() and (path / "metadata.yaml").is_file()


class BagSource(SourceInfo):
    kind = "bag"

    def __init__(self, path: Path) -> None:
        from rosbags.highlevel import AnyReader

        self.path = path
        self.kind = "ROS 1 bag" if path.suffix.lower() == ".bag" else "rosbag2 folder"
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachments: dict[str, bytes] = {}
        self.warnings: list[str] = []
        self.channels: dict[int, Channel] = {}
        try:
            self._reader = AnyReader([path])
            self._reader.open()
        except Exception as exc:  # rosbags raises many kinds on a broken bag; one line names it
            detail = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
            if self.kind == "ROS 1 bag" and "index" in detail.lower():
                detail += "; a bag cut before its index is rebuilt by `rosbag reindex`"
            raise InputError(f"cannot read {path} as a {self.kind}: {detail}") from None
        self._connections: dict[int, Any] = {}
        for cid, connection in enumerate(self._reader.connections):
            encoding = "cdr" if self._reader.is2 else "ros1"
            text = connection.msgdef.data if hasattr(connection.msgdef, "data") else str(connection.msgdef or "")
            self.channels[cid] = Channel(
                cid,
                connection.topic,
                normalise(connection.msgtype),
                encoding,
                text,
                count=int(getattr(connection, "msgcount", -1) or 0),
            )
            self._connections[cid] = connection

    complete = True
    channels_known = True

    def close(self) -> None:
        self._reader.close()

    def batches(
        self, select: Callable[[Channel], bool], *, between: tuple[int, int, frozenset[int]] | None = None
    ) -> Iterator[Batch]:
        """See :class:`Source`; ``between`` is only a hint, which bags do not use (every message is read)."""
        for channel in self.channels.values():
            channel.count, channel.first_ns, channel.last_ns = 0, None, None
        self.first_ns = self.last_ns = None
        wanted = [self._connections[cid] for cid, ch in self.channels.items() if select(ch)]
        by_connection = {id(conn): cid for cid, conn in self._connections.items()}
        pending: dict[int, list[tuple[int, bytes]]] = {}
        held_bytes: dict[int, int] = {}
        try:
            for connection, timestamp, data in self._reader.messages(connections=wanted):
                cid = by_connection[id(connection)]
                held = pending.setdefault(cid, [])
                held.append((timestamp, bytes(data)))
                held_bytes[cid] = held_bytes.get(cid, 0) + len(data)
                if len(held) >= BATCH or held_bytes[cid] >= BATCH_BYTES:
                    yield self._batch(cid, held)
                    pending[cid], held_bytes[cid] = [], 0
        except Exception as exc:  # a damaged bag part: what was read stands
            detail = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
            self.warnings.append(f"{self.path}: reading stopped early: {detail}")
        for cid, held in pending.items():
            if held:
                yield self._batch(cid, held)
        # Channels that were not selected are counted from the bag's index.
        for cid, ch in self.channels.items():
            if not ch.count:
                ch.count = int(getattr(self._connections[cid], "msgcount", 0) or 0)

    def _batch(self, cid: int, held: list[tuple[int, bytes]]) -> Batch:
        lengths = np.array([len(d) for _, d in held], dtype=np.int64)
        end = np.cumsum(lengths)
        data = np.frombuffer(b"".join(d for _, d in held), dtype=np.uint8)
        log_ns = np.array([t for t, _ in held], dtype=np.int64)
        channel = self.channels[cid]
        channel.seen(log_ns)
        return Batch(channel, data, end - lengths, end, log_ns)
