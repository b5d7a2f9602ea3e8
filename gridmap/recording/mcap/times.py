"""Each channel's first and last log time, read from an MCAP file's message index records alone."""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING

import numpy as np

from .records import MAGIC, OP_MESSAGE_INDEX

if TYPE_CHECKING:
    from .source import McapSource


class _UnsoundIndex(Exception):
    """A message index record the summary points to is not one."""


def indexed_times(source: McapSource) -> dict[int, tuple[int, int]] | None:
    """Each channel's first and last log time from the message index records the summary's
    chunk index points to, without reading a chunk; None when the file does not index every
    chunk it holds (then only a pass through the data can tell). Of the chunks that hold a
    channel, those are tried in order of their first (last) message, so a channel's first (last)
    time costs a record or two."""
    if not source.summary or not len(source.chunks):
        return None
    index = source.chunks
    times: dict[int, tuple[int, int]] = {}
    try:
        for cid in index.channel_ids():
            rows = np.flatnonzero(index.holding(cid))
            lo, hi = _extreme(source, cid, rows, 0), _extreme(source, cid, rows, 1)
            if lo is not None and hi is not None:
                times[cid] = (lo, hi)
    except _UnsoundIndex:
        return None
    return times


def _extreme(source: McapSource, cid: int, rows: np.ndarray, end: int) -> int | None:
    """Channel ``cid``'s first (``end`` 0) or last (1) log time, from the chunk index's ``rows``: the
    chunk that begins first (ends last) is read, then, in order, only those that begin before the
    first time found (end after the last), which alone could hold an earlier (later) one."""
    if not len(rows):
        return None
    index = source.chunks
    sign = 1 if end == 0 else -1
    key = sign * (index.first if end == 0 else index.last)[rows]  # the smaller, the sooner tried
    lead = int(np.argmin(key))
    best = _better(source, int(index.offset[rows[lead]]), cid, end, None)
    rest = np.flatnonzero(key < sign * best) if best is not None else np.delete(np.arange(len(rows)), lead)
    for j in rest[np.argsort(key[rest], kind="stable")].tolist():
        if best is not None and int(key[j]) > sign * best:
            break
        best = _better(source, int(index.offset[rows[j]]), cid, end, best)
    return best


def _better(source: McapSource, offset: int, cid: int, end: int, best: int | None) -> int | None:
    """The chunk at ``offset``'s first (last) time of ``cid`` where it is earlier (later) than
    ``best``; else ``best``."""
    span = _channel_span(source, offset, cid)
    sign = 1 if end == 0 else -1
    return span[end] if span is not None and (best is None or sign * span[end] < sign * best) else best


def _channel_span(source: McapSource, offset: int, cid: int) -> tuple[int, int] | None:
    """The first and last log time of channel ``cid`` in the chunk at ``offset`` (None: it holds
    none of it)."""
    at = source.chunks.message_index(source.buf, offset, cid)
    if at is None:
        return None
    span = _indexed_span(source, at, cid)
    if span is None:
        raise _UnsoundIndex
    return None if span[0] > span[1] else span


def _indexed_span(source: McapSource, at: int, cid: int) -> tuple[int, int] | None:
    """First and last log time a message index record lists ((1, 0) when it lists none)."""
    if not len(MAGIC) <= at <= source.data_end - 15 or source.buf[at] != OP_MESSAGE_INDEX:
        return None
    length, channel, entries = struct.unpack_from("<QHI", source.buf.data, at + 1)
    if channel != cid or 2 + 4 + entries > length or at + 9 + length > source.data_end or entries % 16:
        return None
    if not entries:
        return (1, 0)
    listed = source.buf[at + 15 : at + 15 + entries].view("<u8")[::2]
    return int(listed.min()), int(listed.max())
