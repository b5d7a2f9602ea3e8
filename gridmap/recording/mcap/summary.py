"""The summary section: channels, schemas, message counts and the chunk index, read when the file has a
sound one (its footer, and a checksum that matches)."""

from __future__ import annotations

import struct
import zlib
from typing import TYPE_CHECKING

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
    Cursor,
)

if TYPE_CHECKING:
    from .source import McapSource


CHUNK_INDEX_HEAD = struct.Struct("<QQQQI")  # first and last log time, offset, length, the index map's bytes
INDEX_ENTRY = struct.Struct("<HQ")  # channel id, offset of its message index record


def _chunk_index(source: McapSource, at: int, n: int) -> None:
    """One chunk index record: the chunk's offset, time span and channels with their message indexes.
    A log recorded step by step holds one per few kilobytes, so this is read with plain unpacking,
    not a cursor per field."""
    if n < CHUNK_INDEX_HEAD.size:
        raise ValueError("a short chunk index")
    first, last, offset, _length, map_bytes = CHUNK_INDEX_HEAD.unpack_from(source._map, at)
    if not len(MAGIC) <= offset < source.size:
        return
    start = at + CHUNK_INDEX_HEAD.size
    usable = min(map_bytes, n - CHUNK_INDEX_HEAD.size)
    entries = memoryview(source._map)[start : start + usable - usable % INDEX_ENTRY.size]
    indexes = dict(INDEX_ENTRY.iter_unpack(entries))
    entries.release()
    source.chunk_offsets.append(offset)
    source.chunk_spans[offset] = (first, last, frozenset(indexes))
    source.message_indexes[offset] = indexes


def read_summary(source: McapSource) -> None:
    """Channels and chunk offsets from ``source``'s summary section, when the file has a sound one."""
    footer_at = source.size - len(MAGIC) - 29
    if footer_at < len(MAGIC) or bytes(source._map[source.size - len(MAGIC) :]) != MAGIC:
        return
    if source._map[footer_at] != OP_FOOTER or struct.unpack_from("<Q", source._map, footer_at + 1)[0] != 20:
        return
    summary_start, _offsets, crc = struct.unpack_from("<QQI", source._map, footer_at + 9)
    source.footer = True
    source.data_end = footer_at
    if summary_start == 0 or not len(MAGIC) <= summary_start <= footer_at:
        return
    if crc and zlib.crc32(source._map[summary_start : footer_at + 9 + 16]) != crc:
        source.warnings.append(f"{source.path}: the summary's checksum does not match; reading without it")
        return
    source.data_end = summary_start
    records = list(index_records(source.buf, summary_start, footer_at))
    for ops, body, length, _channel, _log, _stop, _status in records:
        for op, at, n in zip(ops.tolist(), body.tolist(), length.tolist(), strict=True):
            try:
                if op == OP_SCHEMA:
                    source._schema(Cursor(source._map, at, at + n))
                elif op == OP_CHANNEL:
                    source._channel(Cursor(source._map, at, at + n))
                elif op == OP_STATISTICS:
                    cur = Cursor(source._map, at, at + n)
                    cur.u64(), cur.u16(), cur.u32(), cur.u32(), cur.u32(), cur.u32(), cur.u64(), cur.u64()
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
                elif op == OP_CHUNK_INDEX:
                    _chunk_index(source, at, n)
            except (struct.error, UnicodeDecodeError, ValueError):
                continue
    source.chunk_offsets.sort()
    for cid, channel in source.channels.items():
        channel.count = source.summary_counts.get(cid, -1)  # -1: not counted yet
    # A summary without the channels (written with repeat_channels off) does not say what
    # the file holds: the channel records are then found on a pass through the data.
    source.summary = bool(source.channels)
