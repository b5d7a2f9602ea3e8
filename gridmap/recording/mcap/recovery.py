"""Finding where to read on after damage: the next record that parses as a chunk."""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

from .records import COMPRESSIONS, MAX_CHUNK_BYTES, OP_CHUNK


def next_chunk(data: Any, pos: int, data_end: int, chunk_offsets: np.ndarray) -> int | None:
    """Where reading can resume after damage at ``pos``: the next chunk the summary lists (``chunk_offsets``,
    sorted) that looks like one, else the next byte run that parses as a chunk record's header (None: no
    chunk follows)."""
    for offset in chunk_offsets[np.searchsorted(chunk_offsets, pos, side="right") :].tolist():
        if plausible_chunk(data, offset, data_end):
            return int(offset)
    find = data.find
    at = pos + 1
    while True:
        at = find(bytes([OP_CHUNK]), at, data_end)
        if at < 0:
            return None
        if plausible_chunk(data, at, data_end):
            return at
        at += 1


def plausible_chunk(data: Any, at: int, data_end: int) -> bool:
    """Whether the bytes at ``at`` read as a chunk record whose fields agree with each other."""
    try:
        if data[at] != OP_CHUNK:
            return False
        length, _s, _e, usize, _crc, clen = struct.unpack_from("<QQQQII", data, at + 1)
        if length > data_end - at - 9 or usize > MAX_CHUNK_BYTES or clen > 8:
            return False
        compression = bytes(data[at + 41 : at + 41 + clen])
        if compression not in COMPRESSIONS:
            return False
        (records,) = struct.unpack_from("<Q", data, at + 41 + clen)
        return records == length - (8 * 4 + 4 + 4 + clen)
    except (struct.error, IndexError):
        return False
