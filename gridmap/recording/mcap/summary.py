"""The summary section: channels, schemas, message counts and the chunk index, read when the file has a
sound one (its footer, and a checksum that matches)."""

from __future__ import annotations

import mmap
import struct
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .index import index_records
from .records import (
    MAGIC,
    OP_ATTACHMENT,
    OP_ATTACHMENT_INDEX,
    OP_CHANNEL,
    OP_CHUNK_INDEX,
    OP_FOOTER,
    OP_METADATA,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    OP_SUMMARY_OFFSET,
    Cursor,
)

if TYPE_CHECKING:
    from .source import McapSource


CHUNK_INDEX_HEAD = np.dtype(
    [("first", "<u8"), ("last", "<u8"), ("offset", "<u8"), ("length", "<u8"), ("map_bytes", "<u4")]
)  # first and last log time, the chunk's offset and length, the bytes of its map of message indexes
INDEX_ENTRY = 10  # bytes of one entry of that map: channel id (u16), offset of its message index (u64)
GATHER_BLOCK = 8192  # chunks gathered at once: a block's byte positions take 8 bytes per byte read


def _gathered(buf: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """``(len(starts), width)`` uint8: the bytes at each of ``starts``, a block at a time."""
    out = np.empty((len(starts), width), dtype=np.uint8)
    steps = np.arange(width)
    for lo in range(0, len(starts), GATHER_BLOCK):
        out[lo : lo + GATHER_BLOCK] = buf[starts[lo : lo + GATHER_BLOCK, None] + steps]
    return out


class ChunkIndex:
    """The summary's chunk index as arrays, by chunk offset: each chunk's message time span (ns) and
    channels. Where each channel's message index record lies stays in the file (``message_index``
    reads it). A log recorded step by step holds a chunk per step; as Python objects 100 000 of them
    held 75 MB, as these arrays 4 MB."""

    def __init__(
        self,
        offset: np.ndarray,
        first: np.ndarray,
        last: np.ndarray,
        ptr: np.ndarray,
        cid: np.ndarray,
        entries_at: np.ndarray,
    ) -> None:
        self.offset, self.first, self.last = offset, first, last  # (chunks,), by offset
        self.ptr, self.cid = ptr, cid  # chunk k's channels: cid[ptr[k]:ptr[k + 1]]
        self.entries_at = entries_at  # (chunks,): where in the file chunk k's entries begin

    @classmethod
    def empty(cls) -> ChunkIndex:
        none = np.zeros(0, dtype=np.int64)
        return cls(none, none, none, np.zeros(1, dtype=np.int64), none.astype(np.uint16), none)

    def __len__(self) -> int:
        return len(self.offset)

    def _row(self, offset: int) -> int | None:
        k = int(np.searchsorted(self.offset, offset))
        return k if k < len(self.offset) and int(self.offset[k]) == offset else None

    def span(self, offset: int) -> tuple[int, int, frozenset[int]] | None:
        """The chunk at ``offset``: its first and last log time and its channels (None: not indexed)."""
        k = self._row(offset)
        if k is None:
            return None
        ids = frozenset(self.cid[self.ptr[k] : self.ptr[k + 1]].tolist())
        return int(self.first[k]), int(self.last[k]), ids

    def message_index(self, buf: np.ndarray, offset: int, cid: int) -> int | None:
        """Where the chunk at ``offset`` has channel ``cid``'s message index record (None: it has none),
        read from the file ``buf``."""
        k = self._row(offset)
        if k is None:
            return None
        lo, hi = int(self.ptr[k]), int(self.ptr[k + 1])
        ids = self.cid[lo:hi].tolist()
        if cid not in ids:
            return None
        entry = int(self.entries_at[k]) + INDEX_ENTRY * (len(ids) - 1 - ids[::-1].index(cid))  # listed twice: the last
        return int.from_bytes(buf[entry + 2 : entry + INDEX_ENTRY].tobytes(), "little")

    def away(self, first: int, last: int, ids: frozenset[int]) -> np.ndarray:
        """``(chunks,)`` bool: the chunks whose messages all lie outside ``first``..``last`` (ns) and that
        hold none of the channels ``ids``: what a read of that span can pass by."""
        listed = np.isin(self.cid, np.fromiter(ids, dtype=np.int64, count=len(ids)))
        held = np.r_[0, np.cumsum(listed)]
        holds = held[self.ptr[1:]] > held[self.ptr[:-1]]
        return ((self.last < first) | (self.first > last)) & ~holds

    def holding(self, cid: int) -> np.ndarray:
        """``(chunks,)`` bool: the chunks that list channel ``cid``."""
        listed = np.r_[0, np.cumsum(self.cid == cid)]
        return listed[self.ptr[1:]] > listed[self.ptr[:-1]]

    def channel_ids(self) -> set[int]:
        return set(np.unique(self.cid).tolist())

    def time_range(self) -> tuple[int, int] | None:
        return (int(self.first.min()), int(self.last.max())) if len(self) else None

    @staticmethod
    def span_of(buf: np.ndarray, size: int, at: np.ndarray, n: np.ndarray) -> tuple[int, int] | None:
        """``parse(...).time_range()`` without the index: only each record's times and offset are read."""
        at = at[n >= CHUNK_INDEX_HEAD.itemsize]
        if not len(at):
            return None
        head = _gathered(buf, at, 24).view("<u8").reshape(-1, 3).astype(np.int64)  # first, last, offset
        keep = (head[:, 2] >= len(MAGIC)) & (head[:, 2] < size)
        return (int(head[keep, 0].min()), int(head[keep, 1].max())) if keep.any() else None

    @classmethod
    def parse(cls, buf: np.ndarray, size: int, at: np.ndarray, n: np.ndarray) -> ChunkIndex:
        """The chunk index records whose bodies lie at ``at`` (``n`` bytes each), all at once. A record too
        short for its head, or naming a chunk outside the file, is left out; of two for one chunk the
        later counts."""
        at, n = at[n >= CHUNK_INDEX_HEAD.itemsize], n[n >= CHUNK_INDEX_HEAD.itemsize]
        if not len(at):
            return cls.empty()
        head = _gathered(buf, at, CHUNK_INDEX_HEAD.itemsize).view(CHUNK_INDEX_HEAD).ravel()
        offset = head["offset"].astype(np.int64)  # a chunk past 2^63 is past the file, and left out
        first, last, map_bytes = head["first"].astype(np.int64), head["last"].astype(np.int64), head["map_bytes"]
        del head
        keep = (offset >= len(MAGIC)) & (offset < size)
        # The last record of each chunk offset, in order of offset.
        order = np.flatnonzero(keep)
        order = order[np.argsort(offset[order], kind="stable")]
        if len(order):
            order = order[np.r_[offset[order][1:] != offset[order][:-1], True]]
        offset, first, last, at, n = offset[order], first[order], last[order], at[order], n[order]
        count = np.minimum(map_bytes[order].astype(np.int64), n - CHUNK_INDEX_HEAD.itemsize) // INDEX_ENTRY
        ptr = np.zeros(len(order) + 1, dtype=np.int64)
        np.cumsum(count, out=ptr[1:])
        entries_at = at + CHUNK_INDEX_HEAD.itemsize
        cid = np.empty(int(ptr[-1]), dtype=np.uint16)
        for lo in range(0, len(order), GATHER_BLOCK):
            hi = min(lo + GATHER_BLOCK, len(order))
            block = count[lo:hi]
            within = np.arange(int(ptr[hi] - ptr[lo])) - np.repeat(ptr[lo:hi] - ptr[lo], block)
            start = np.repeat(entries_at[lo:hi], block) + INDEX_ENTRY * within
            cid[ptr[lo] : ptr[hi]] = buf[start] | (buf[start + 1].astype(np.uint16) << 8)
        return cls(offset, first, last, ptr, cid, entries_at)


# Statistics: message, schema, channel, attachment, metadata and chunk counts, then the first and last
# message log time.
STATISTICS_TIMES = struct.Struct("<QHIIIIQQ")


def statistics_span(path: Path) -> tuple[int, int] | None:
    """The first and last log time (ns) of an MCAP file's messages from its Statistics record, found
    through the summary offsets: a few small reads, no walk of the summary and no compiled loops (None
    when the file has no sound summary, no offsets or no statistics)."""
    try:
        with path.open("rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            return _statistics_span(data)
    except (OSError, ValueError, struct.error):
        return None


class Footer(NamedTuple):
    at: int  # where the footer record begins
    summary_start: int
    offsets_start: int  # the summary offset section (0: none)
    crc: int  # of the summary section (0: not taken)


def footer_of(data: Any, size: int) -> Footer | None:
    """The file's footer, when it ends with one (the closing magic after a footer record of its length)."""
    at = size - len(MAGIC) - 29
    if at < len(MAGIC) or bytes(data[size - len(MAGIC) :]) != MAGIC:
        return None
    if data[at] != OP_FOOTER or struct.unpack_from("<Q", data, at + 1)[0] != 20:
        return None
    return Footer(at, *struct.unpack_from("<QQI", data, at + 9))


def summary_sound(data: Any, footer: Footer) -> bool:
    """Whether the summary section's checksum holds (or none was taken); over a view of the file, so a
    long summary is not copied."""
    if not footer.crc:
        return True
    with memoryview(data) as whole, whole[footer.summary_start : footer.at + 9 + 16] as summary:
        return zlib.crc32(summary) == footer.crc


def _statistics_span(data: mmap.mmap) -> tuple[int, int] | None:
    footer = footer_of(data, len(data))
    if footer is None or not len(MAGIC) <= footer.summary_start <= footer.offsets_start < footer.at:
        return None
    if not summary_sound(data, footer):
        return None
    at = footer.offsets_start
    while at + 9 + 17 <= footer.at:
        op, length = struct.unpack_from("<BQ", data, at)
        if op == OP_SUMMARY_OFFSET and length >= 17:
            group, start, _group_length = struct.unpack_from("<BQQ", data, at + 9)
            fits = footer.summary_start <= start and start + 9 + STATISTICS_TIMES.size <= footer.at
            if group == OP_STATISTICS and fits and data[start] == OP_STATISTICS:
                messages, *_counts, first, last = STATISTICS_TIMES.unpack_from(data, start + 9)
                return (int(first), int(last)) if messages else None
        at += 9 + length
    return None


def read_summary(source: McapSource) -> None:
    """Channels and chunk offsets from ``source``'s summary section, when the file has a sound one."""
    footer = footer_of(source._map, source.size)
    if footer is None:
        return
    footer_at, summary_start = footer.at, footer.summary_start
    source.footer = True
    source.data_end = footer_at
    if summary_start == 0 or not len(MAGIC) <= summary_start <= footer_at:
        return
    if not summary_sound(source._map, footer):
        source.warnings.append(f"{source.path}: the summary's checksum does not match; reading without it")
        return
    source.data_end = summary_start
    chunk_at, chunk_n = [], []
    for ops, body, length, _channel, _log, _stop, _status in index_records(source.buf, summary_start, footer_at):
        indexes = ops == OP_CHUNK_INDEX
        chunk_at.append(body[indexes])
        chunk_n.append(length[indexes])
        others = ~indexes
        for op, at, n in zip(ops[others].tolist(), body[others].tolist(), length[others].tolist(), strict=True):
            try:
                if op == OP_SCHEMA:
                    source._schema(Cursor(source._map, at, at + n))
                elif op == OP_CHANNEL:
                    source._channel(Cursor(source._map, at, at + n))
                elif op == OP_STATISTICS:
                    source.summary_chunks = STATISTICS_TIMES.unpack_from(source._map, at)[5]
                    cur = Cursor(source._map, at + STATISTICS_TIMES.size, at + n)
                    end = cur.map_end()
                    while cur.pos + 10 <= end:
                        cid, count = cur.u16(), cur.u64()
                        source.summary_counts[cid] = count
                elif op in (OP_METADATA_INDEX, OP_ATTACHMENT_INDEX):
                    # The records themselves lie in the data section: read them now, so that the
                    # robot's parameters and the attached world are known before any pass.
                    cur = Cursor(source._map, at, at + n)
                    offset, record_length = cur.u64(), cur.u64()
                    wanted = OP_METADATA if op == OP_METADATA_INDEX else OP_ATTACHMENT
                    fits = len(MAGIC) <= offset and offset + record_length <= source.data_end
                    if fits and record_length >= 9 and source._map[offset] == wanted:
                        body_length = struct.unpack_from("<Q", source._map, offset + 1)[0]
                        if 9 + body_length <= record_length:
                            source._small_record(source._map, wanted, offset + 9, body_length, "summary")
            except (struct.error, UnicodeDecodeError, ValueError):
                continue
    if chunk_at:
        at, n = np.concatenate(chunk_at), np.concatenate(chunk_n)
        del chunk_at, chunk_n
        source.chunk_records = (at.astype(np.int64), n.astype(np.int64))
    for cid, channel in source.channels.items():
        channel.count = source.summary_counts.get(cid, -1)  # -1: not counted yet
    # A summary without the channels (written with repeat_channels off) does not say what
    # the file holds: the channel records are then found on a pass through the data.
    source.summary = bool(source.channels)
    # A step-by-step log's summary runs to megabytes, read once: its pages need not stay resident.
    source.release(summary_start, source.size)
