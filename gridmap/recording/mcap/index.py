"""Walking MCAP records, compiled (numba) behind checked wrappers when the range is large.

A record is an opcode byte, a little-endian uint64 body length and the body (the MCAP spec's
framing); a message's body starts with its channel id (uint16), sequence (uint32) and log time
(uint64). The loops trust their arguments; the wrappers check ranges and output sizes first.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from typing import Any

import numpy as np

from ...loops import chosen, loop
from .records import OP_MESSAGE

RECORD_HEADER = 9  # opcode and body length
INDEX_BATCH = 1 << 10  # top-level records indexed at a time: walking their headers reads their pages in
MESSAGE_HEAD = 22  # channel id, sequence, log time and publish time: what a message body starts with
# What a process walks as Python before the loops are compiled, about 0.1 s of each: records (a
# summary of 100 000 chunks), and bytes of chunks (the first 30 s of a log, and more).
AS_PYTHON = 1 << 17
AS_PYTHON_SEGMENTS = 1 << 21
WALKED, CUT, ZEROS = 0, 1, 2  # how a walk ended: at the range's end, at a record running past it, at opcode 0


@loop(cache=True, inline="always")
def _u64(data: np.ndarray, p: int) -> np.uint64:
    # MCAP is little-endian, as every machine numba compiles for: the eight bytes read as one
    return data[p : p + 8].view(np.uint64)[0]


@loop(cache=True, inline="always")
def _index_record(data, pos, length, at, ops, body, lengths, channel, log_time) -> None:
    op = data[pos]
    ops[at] = op
    body[at] = pos + RECORD_HEADER
    lengths[at] = length
    channel[at] = -1
    log_time[at] = 0
    if op == OP_MESSAGE and length >= MESSAGE_HEAD:
        m = pos + RECORD_HEADER
        channel[at] = np.int64(data[m]) | (np.int64(data[m + 1]) << 8)
        log_time[at] = np.int64(_u64(data, m + 6))


@loop(cache=True, nogil=True)
def _walk(data, start, end, ops, body, lengths, channel, log_time):
    pos = start
    count = 0
    status = WALKED
    cap = ops.shape[0]
    while pos < end and count < cap:
        if end - pos < RECORD_HEADER:
            status = CUT
            break
        length = _u64(data, pos + 1)
        if data[pos] == 0:
            status = ZEROS
            break
        if length > np.uint64(end - pos - RECORD_HEADER):
            status = CUT
            break
        _index_record(data, pos, np.int64(length), count, ops, body, lengths, channel, log_time)
        count += 1
        pos += RECORD_HEADER + np.int64(length)
    return count, pos, status


@loop(cache=True, nogil=True)
def _segments(data, ends, ops, body, lengths, channel, log_time, status):
    count = 0
    cap = ops.shape[0]
    pos = 0
    for s in range(ends.shape[0]):
        end = ends[s]
        first = count
        status[s] = 0
        while pos < end:
            if end - pos < RECORD_HEADER or data[pos] == 0:
                break
            length = _u64(data, pos + 1)
            if length > np.uint64(end - pos - RECORD_HEADER):
                break
            if count == cap:
                return -1
            _index_record(data, pos, np.int64(length), count, ops, body, lengths, channel, log_time)
            count += 1
            pos += RECORD_HEADER + np.int64(length)
        if pos != end:
            status[s] = 1
            count = first
            pos = end
    return count


_HEAD = struct.Struct("<BQ")  # opcode, body length
_MESSAGE = struct.Struct("<H4xq")  # channel id, (sequence), log time: as _index_record reads them


def _walk_python(data: np.ndarray, start: int, end: int, *out: np.ndarray) -> tuple[int, int, int]:
    """``_walk`` as plain Python, a record header at a time through struct: numba's start-up costs
    more than this does on a summary or the first seconds of a log."""
    pos, status, cap = start, WALKED, out[0].shape[0]
    raw = memoryview(data.data)
    head, message = _HEAD.unpack_from, _MESSAGE.unpack_from
    found: list[tuple[int, int, int, int, int]] = []
    add = found.append
    while pos < end and cap:
        if end - pos < RECORD_HEADER:
            status = CUT
            break
        op, length = head(raw, pos)
        if op == 0:
            status = ZEROS
            break
        if length > end - pos - RECORD_HEADER:
            status = CUT
            break
        m = pos + RECORD_HEADER
        cid, stamp = message(raw, m) if op == OP_MESSAGE and length >= MESSAGE_HEAD else (-1, 0)
        add((op, m, length, cid, stamp))
        pos = m + length
        cap -= 1
    if found:
        for column, values in zip(out, np.array(found, dtype=np.int64).T, strict=True):
            column[: len(found)] = values
    return len(found), pos, status


class RecordIndex:
    """Output arrays for ``room`` records: opcode, body start and length; a message's channel id and
    log time (-1 and 0 for other records)."""

    def __init__(self, room: int) -> None:
        self.ops = np.empty(room, dtype=np.uint8)
        self.body = np.empty(room, dtype=np.int64)
        self.length = np.empty(room, dtype=np.int64)
        self.channel = np.empty(room, dtype=np.int64)
        self.log_time = np.empty(room, dtype=np.int64)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self.ops, self.body, self.length, self.channel, self.log_time


def _bytes(data: np.ndarray) -> None:
    if not isinstance(data, np.ndarray) or data.dtype != np.uint8 or data.ndim != 1 or not data.flags.c_contiguous:
        raise TypeError("data: expected a contiguous 1-D uint8 array")


def record_index(data: np.ndarray, *, start: int, end: int, out: RecordIndex) -> tuple[int, int, int]:
    """Index the records of ``data[start:end]`` one after another into ``out`` until it is full.
    Returns (count, stop position, status): WALKED, CUT (a record would run past ``end``: cut or
    damaged) or ZEROS (opcode 0, which no writer emits)."""
    _bytes(data)
    if not 0 <= start <= end <= len(data):
        raise ValueError(f"record_index: range {start}..{end} is not inside {len(data)} bytes")
    walk = chosen(_walk, out.ops.shape[0], AS_PYTHON, python=_walk_python)
    count, stop, status = walk(data, start, end, *out.arrays())
    return int(count), int(stop), int(status)


def segment_index(data: np.ndarray, *, ends: np.ndarray, out: RecordIndex, status: np.ndarray) -> int:
    """Index the records of decompressed chunks laid end to end in ``data`` (chunk k ends at
    ``ends[k]``). A chunk whose records do not add up to its length gets status 1 and contributes
    none. Returns the number of records, or -1 when ``out`` cannot hold them all."""
    _bytes(data)
    ends = np.ascontiguousarray(ends, dtype=np.int64)
    if len(ends) and (np.any(np.diff(ends) < 0) or ends[0] < 0 or ends[-1] > len(data)):
        raise ValueError("segment_index: chunk ends out of order or past the data")
    if status.dtype != np.uint8 or len(status) < len(ends):
        raise ValueError("segment_index: a uint8 status per chunk is needed")
    segments = chosen(_segments, len(data), AS_PYTHON_SEGMENTS)
    return int(segments(data, ends, *out.arrays(), status))


Records = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, int]


def index_records(data: Any, start: int, end: int) -> Iterator[Records]:
    """Batches of (opcodes, body starts, body lengths, message channel ids, message log times),
    with the stop position and status of the walk."""
    buf = data if isinstance(data, np.ndarray) else np.frombuffer(data, dtype=np.uint8)
    pos = start
    while True:
        room = min(INDEX_BATCH, (end - pos) // 9 + 1)
        index = RecordIndex(room)
        count, stop, status = record_index(buf, start=pos, end=end, out=index)
        ops, body, length, channel, log_ns = index.arrays()
        yield ops[:count], body[:count], length[:count], channel[:count], log_ns[:count], stop, status
        if count < room or stop >= end:
            return
        pos = stop
