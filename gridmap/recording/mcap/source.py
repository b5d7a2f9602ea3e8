"""An MCAP file opened for reading: the walk through its records and chunks (see the package's description)."""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from collections.abc import Callable, Generator, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import InputError
from ..schema import normalise
from ..source import BATCH_BYTES, MAX_WORLD_BYTES, Batch, Channel, SourceInfo
from .codecs import Codecs
from .index import RecordIndex, index_records, segment_index
from .records import (
    MAGIC,
    MAX_CHUNK_BYTES,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_SCHEMA,
    Cursor,
)
from .recovery import next_chunk
from .summary import ChunkIndex, read_summary
from .times import indexed_times

BATCH_MESSAGES = 16384  # messages held before they are decoded together: enough for numpy to pay off
HELD_BYTES = 4 << 20  # ... or this many bytes of decompressed chunks
RELEASE_BYTES = 2 << 20  # file bytes walked between letting their pages go
MAX_KEPT_ATTACHMENT = 256 << 20


class McapSource(SourceInfo):
    """An MCAP file opened for reading (see the module's description)."""

    kind = "MCAP"

    def __init__(self, path: Path, *, keep_attachments: bool = False) -> None:
        self.path = path
        self.keep_attachments = keep_attachments
        self.raw_schemas: dict[int, tuple[str, str, bytes]] = {}
        self.all_attachments: list[tuple[int, int, str, str, bytes]] = []
        try:
            self._file = open(path, "rb")
        except FileNotFoundError:
            raise InputError(f"recording not found: {path}") from None
        except OSError as exc:
            raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
        try:
            self.size = os.fstat(self._file.fileno()).st_size
            if self._file.read(len(MAGIC)) != MAGIC:
                raise InputError(f"{path} is not an MCAP recording (its first bytes are not the MCAP magic)")
            self._map = mmap.mmap(self._file.fileno(), 0, access=mmap.ACCESS_READ)
        except OSError as exc:
            self._file.close()
            raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
        except InputError:
            self._file.close()
            raise
        self.buf = np.frombuffer(self._map, dtype=np.uint8)
        self.channels: dict[int, Channel] = {}
        self.schemas: dict[int, tuple[str, str, str]] = {}  # id: name, encoding, text
        self.metadata: dict[str, dict[str, str]] = {}
        self._records_read: set[int] = set()  # body offsets of the attachments and metadata read
        self.attachments: dict[str, bytes] = {}
        self.attachment_names: list[str] = []
        self.warnings: list[str] = []
        # The summary's chunk index records (body offsets, lengths), parsed when a read needs them.
        self.chunk_records: tuple[np.ndarray, np.ndarray] | None = None
        self._chunk_index: ChunkIndex | None = None
        self.summary_counts: dict[int, int] = {}
        self.summary_chunks = -1  # the chunks the summary's statistics count (-1: none said)
        self.summary = False
        self.footer = False
        self.damaged = False
        self.data_end = self.size
        self.library = ""
        self._codecs = Codecs()
        read_summary(self)

    @property
    def chunks(self) -> ChunkIndex:
        """The summary's chunk index (empty when the file has none): parsed on first use, as a plain
        read of the whole file needs none of it."""
        if self._chunk_index is None:
            at_n = self.chunk_records
            self._chunk_index = ChunkIndex.empty() if at_n is None else ChunkIndex.parse(self.buf, self.size, *at_n)
            self.chunk_records = None
        return self._chunk_index

    def indexed_span(self) -> tuple[int, int] | None:
        """The first and last log time (ns) the summary's chunk index gives the file's chunks, without
        parsing the rest of the index (None: it has none)."""
        if self._chunk_index is not None or self.chunk_records is None:
            return self.chunks.time_range()
        return ChunkIndex.span_of(self.buf, self.size, *self.chunk_records)

    @property
    def complete(self) -> bool:
        return self.footer and not self.damaged

    @property
    def channels_known(self) -> bool:
        return self.summary

    def indexed_times(self) -> dict[int, tuple[int, int]] | None:
        """Each channel's first and last log time from the summary's message indexes (see
        ``times.indexed_times``)."""
        return indexed_times(self)

    def close(self) -> None:
        del self.buf
        self._map.close()
        self._file.close()

    # ---- records ------------------------------------------------------------------------

    def _schema(self, cur: Cursor) -> None:
        sid = cur.u16()
        name, encoding = cur.string(), cur.string()
        data = cur.raw(cur.u32())
        self.schemas.setdefault(sid, (name, encoding, data.decode("utf-8", "replace")))
        self.raw_schemas.setdefault(sid, (name, encoding, data))

    def _channel(self, cur: Cursor) -> None:
        cid, sid = cur.u16(), cur.u16()
        topic, encoding = cur.string(), cur.string()
        if cid in self.channels:
            return
        try:
            metadata = cur.mapping()
        except (struct.error, UnicodeDecodeError):  # the channel is readable without it
            metadata = {}
        name, schema_encoding, text = self.schemas.get(sid, ("", "", ""))
        kind = {"cdr": "cdr", "ros1": "ros1"}.get(encoding, encoding)
        if kind == "cdr" and schema_encoding not in ("ros2msg", ""):
            text = ""  # an IDL or other schema: decoders fall back to the standard definitions
        self.channels[cid] = Channel(
            cid,
            topic,
            normalise(name) if name else "",
            kind,
            text,
            schema_id=sid,
            message_encoding=encoding,
            metadata=metadata,
        )

    def _attachment(self, cur: Cursor) -> None:
        log_time, create_time = cur.u64(), cur.u64()
        name, media = cur.string(), cur.string()
        size = cur.u64()
        self.attachment_names.append(name)
        if self.keep_attachments and size <= MAX_KEPT_ATTACHMENT:
            self.all_attachments.append((log_time, create_time, name, media, cur.raw(size)))
        elif name not in self.attachments and size <= MAX_WORLD_BYTES:
            self.attachments[name] = cur.raw(size)

    def _metadata(self, cur: Cursor) -> None:
        name = cur.string()
        values = cur.mapping()
        self.metadata.setdefault(name, values)

    def _small_record(self, data: Any, op: int, at: int, n: int, where: str) -> None:
        if op in (OP_ATTACHMENT, OP_METADATA) and data is self._map:
            if at in self._records_read:  # read already through the summary's index
                return
            self._records_read.add(at)
        try:
            cur = Cursor(data, at, at + n)
            if op == OP_SCHEMA:
                self._schema(cur)
            elif op == OP_CHANNEL:
                self._channel(cur)
            elif op == OP_ATTACHMENT:
                self._attachment(cur)
            elif op == OP_METADATA:
                self._metadata(cur)
            elif op == OP_HEADER:
                cur.string()
                self.library = cur.string()
        except (struct.error, UnicodeDecodeError, ValueError):
            self.warnings.append(f"{self.path}: a damaged record ({where}, opcode 0x{op:02x}) was skipped")

    # ---- the walk -----------------------------------------------------------------------

    def batches(
        self, select: Callable[[Channel], bool], *, between: tuple[int, int, frozenset[int]] | None = None
    ) -> Iterator[Batch]:
        """See :class:`Source`. ``between`` (first ns, last ns, channel ids): chunks whose messages
        all lie outside that span are not read, unless they hold one of the channels (the
        summary's chunk index says; a chunk it does not list is read)."""
        self.warnings = [w for w in self.warnings if "summary" in w]
        self.damaged = False
        selected: dict[int, bool] = {}
        self._raw: list[tuple[np.ndarray, ...]] = []
        self._chunks: list[tuple[int, int, Callable[[], int | None]]] = []  # (end in _fill, offset, listed)
        self._fill: np.ndarray | None = None
        self._fill_at = 0
        self._held = 0
        self._released = 0  # the file's bytes before this are out of memory again (see _release_behind)
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        for channel in self.channels.values():
            channel.count, channel.first_ns, channel.last_ns = 0, None, None
        skipped: frozenset[int] = frozenset()
        spans = [(len(MAGIC), self.data_end)]
        # A read of the whole file needs no chunk index: parsing one of 100 000 chunks costs 20 MB.
        if between is not None:
            away = self.chunks.away(*between)
            skipped = frozenset(self.chunks.offset[away].tolist())
            # Jumping from chunk to chunk is safe only when the index lists every chunk the file holds.
            if skipped and self.summary_chunks == len(self.chunks):
                spans = self._spans(~away)
        pos, lost_after = len(MAGIC), None
        for start, end in spans:
            pos, lost_after = yield from self._walk(start, end, skipped, select, selected)
            if lost_after is not None:
                break
        yield from self._flush(select, selected)
        if lost_after is None and not self.footer:
            lost_after = pos  # cut at a record's end: no damage to see, but no summary and footer either
        if lost_after is not None:
            read = sum(c.count for c in self.channels.values())
            if not self.footer or lost_after < self.data_end:
                self.warnings.append(
                    f"{self.path} ends early at offset {lost_after} (cut off, e.g. by a crash): "
                    f"read the {read} messages before it"
                )

    def _spans(self, wanted: np.ndarray) -> list[tuple[int, int]]:
        """The byte spans of the data that hold the ``wanted`` chunks (a mask over the chunk index),
        each run of them up to the next chunk (so their message indexes too): a read of a time window
        walks no headers of the chunks between, which on a long log are most of its pages."""
        offsets = self.chunks.offset
        needed = np.flatnonzero(wanted)
        if not len(needed):
            return []
        breaks = np.flatnonzero(np.diff(needed) > 1)
        firsts = needed[np.r_[0, breaks + 1]]
        lasts = needed[np.r_[breaks, len(needed) - 1]]
        spans = []
        for k0, k1 in zip(firsts.tolist(), lasts.tolist(), strict=True):
            end = int(offsets[k1 + 1]) if k1 + 1 < len(offsets) else self.data_end
            spans.append((int(offsets[k0]), min(end, self.data_end)))
        return spans

    def _walk(
        self,
        start: int,
        end: int,
        skipped: frozenset[int],
        select: Callable[[Channel], bool],
        selected: dict[int, bool],
    ) -> Generator[Batch, None, tuple[int, int | None]]:
        """Walk the records of ``start``..``end``, yielding the batches of the chunks not ``skipped``;
        returns where the walk stopped and, if the data were lost from some offset on, that offset."""
        pos = start
        lost_after: int | None = None
        while pos < end:
            stop_walk = False
            for ops, body, length, channel_ids, log_times, stop, _status in index_records(self.buf, pos, end):
                ends = np.flatnonzero((ops == OP_FOOTER) | (ops == OP_DATA_END))
                last = int(ends[0]) if len(ends) else len(ops)
                loose = np.flatnonzero(ops[:last] == OP_MESSAGE)
                if len(loose):  # messages outside chunks (an unchunked file)
                    yield from self._messages(
                        self.buf, body[loose], length[loose], channel_ids[loose], log_times[loose], select, selected
                    )
                for k in np.flatnonzero((ops[:last] != OP_MESSAGE) & (ops[:last] != OP_MESSAGE_INDEX)).tolist():
                    op, at, n = int(ops[k]), int(body[k]), int(length[k])
                    if op == OP_CHUNK:
                        if at - 9 not in skipped:  # a skipped chunk's header was still walked over
                            yield from self._chunk(at, n, select, selected, self._lister(ops, length, k))
                        self._release_behind(at + n)
                    else:
                        self._small_record(self._map, op, at, n, f"offset {at - 9}")
                pos = stop
                if len(ends):
                    stop_walk = True
                    break
            if stop_walk or pos >= end:
                break
            # The walk stopped on a record that does not fit, or on zeros: find the next chunk.
            self.damaged = True
            after = self._resync(pos)
            if after is None:
                lost_after = pos
                break
            self.warnings.append(
                f"{self.path}: damaged data at offset {pos} (bytes {pos}-{after}); reading resumes at the next chunk"
            )
            pos = after
        return pos, lost_after

    def _release_behind(self, pos: int) -> None:
        """Let the pages of the file already walked leave this process's memory (they stay in the
        page cache; a later read faults them in again): a long log must not fill RSS as it is read."""
        if pos - self._released < RELEASE_BYTES:
            return
        if self.release(self._released, pos):
            self._released = (pos // mmap.PAGESIZE) * mmap.PAGESIZE

    def release(self, start: int, stop: int) -> bool:
        """Let the whole pages of the file's bytes ``start``..``stop`` leave this process's memory (see
        ``_release_behind``); whether the system took the advice."""
        if not hasattr(mmap, "MADV_DONTNEED"):
            return False
        page = mmap.PAGESIZE
        first, end = (start // page) * page, (stop // page) * page
        if end <= first:
            return False
        try:
            self._map.madvise(mmap.MADV_DONTNEED, first, end - first)
        except (OSError, ValueError):  # advice only: a system that refuses it reads the same
            return False
        return True

    def _lister(self, ops: np.ndarray, length: np.ndarray, k: int) -> Callable[[], int | None]:
        return lambda: self._listed(ops, length, k)

    def _listed(self, ops: np.ndarray, length: np.ndarray, k: int) -> int | None:
        """Messages that the message-index records right after chunk ``k`` list (None: no index there)."""
        total, j = 0, k + 1
        while j < len(ops) and ops[j] == OP_MESSAGE_INDEX:
            total += max(0, int(length[j]) - 6) // 16
            j += 1
        return total if j > k + 1 else None

    def _resync(self, pos: int) -> int | None:
        return next_chunk(self._map, pos, self.data_end, self.chunks.offset)

    def _chunk(
        self,
        at: int,
        n: int,
        select: Callable[[Channel], bool],
        selected: dict[int, bool],
        listed: Callable[[], int | None],
    ) -> Iterator[Batch]:
        try:
            _start, _end, usize, crc, clen = struct.unpack_from("<QQQII", self._map, at)
            if clen > 8 or at + 32 + clen + 8 > at + n:
                raise struct.error("bad compression field")
            compression = bytes(self._map[at + 32 : at + 32 + clen])
            (size,) = struct.unpack_from("<Q", self._map, at + 32 + clen)
            start = at + 32 + clen + 8
            if start + size > at + n:
                raise struct.error("records run past the chunk")
        except struct.error:
            self._lost_chunk(at, listed, "its header is damaged")
            return
        if usize > MAX_CHUNK_BYTES:
            self._lost_chunk(at, listed, f"it claims {usize} bytes uncompressed")
            return
        if self._fill is not None and self._fill_at + usize > len(self._fill):
            yield from self._flush(select, selected)
        if self._fill is None:
            self._fill, self._fill_at = np.empty(max(HELD_BYTES, usize), dtype=np.uint8), 0
        # Chunks are decompressed one after another into one buffer, then indexed together.
        into = self._fill[self._fill_at : self._fill_at + usize]
        failure = self._codecs.decompress(compression, self.buf[start : start + size], into)
        if failure is not None:
            self._lost_chunk(at, listed, failure)
            return
        if crc and zlib.crc32(into.data) != crc:
            self._lost_chunk(at, listed, "it fails its checksum")
            return
        self._fill_at += usize
        self._chunks.append((self._fill_at, at, listed))
        if self._fill_at >= HELD_BYTES:
            yield from self._flush(select, selected)

    def _index_chunks(self) -> None:
        """Index the held chunks' records; their messages join the held ones."""
        chunks, self._chunks = self._chunks, []
        fill, used, self._fill, self._fill_at = self._fill, self._fill_at, None, 0
        if not chunks or fill is None:
            return
        buf = fill[:used]
        ends = np.array([c[0] for c in chunks], dtype=np.int64)
        # Room for the records if they are messages (at least 31 bytes each) and a few others; a chunk
        # of tiny records gets a second walk with room for the worst case (9 bytes each).
        room, count = used // 31 + 64 * len(chunks), -1
        while count < 0:
            index = RecordIndex(room)
            status = np.zeros(len(chunks), dtype=np.uint8)
            count = segment_index(buf, ends=ends, out=index, status=status)
            ops, body, length, ids, log_ns = index.arrays()
            room = used // 9 + 1
        for k in np.flatnonzero(status).tolist():
            self._lost_chunk(chunks[k][1], chunks[k][2], "its records do not add up")
        # Copies: the index arrays were sized for the worst case.
        ops = ops[:count].copy()
        body, length, ids, log_ns = (a[:count].copy() for a in (body, length, ids, log_ns))
        is_message = ops == OP_MESSAGE
        if not is_message.all():
            owner = np.searchsorted(ends, body, side="right")
            for k in np.flatnonzero(~is_message).tolist():
                where = f"chunk at offset {chunks[int(owner[k])][1] - 9}"
                self._small_record(buf, int(ops[k]), int(body[k]), int(length[k]), where)
            body, length, ids, log_ns = body[is_message], length[is_message], ids[is_message], log_ns[is_message]
        if len(body):
            self._raw.append((buf, body, length, ids, log_ns))

    def _lost_chunk(self, at: int, listed: Callable[[], int | None], why: str) -> None:
        self.damaged = True
        count = listed()
        held = f"its {count} messages" if count is not None else "its messages"
        self.warnings.append(f"{self.path}: the chunk at offset {at - 9} is damaged ({why}); skipped {held}")

    def _messages(
        self,
        buf: np.ndarray,
        body: np.ndarray,
        length: np.ndarray,
        ids: np.ndarray,
        log_ns: np.ndarray,
        select: Callable[[Channel], bool],
        selected: dict[int, bool],
    ) -> Iterator[Batch]:
        """Hold message records outside chunks; every so often decode the held ones together."""
        if len(body):
            self._index_chunks()  # messages keep the file's order
            self._raw.append((buf, body, length, ids, log_ns))
            self._held += len(body)
        if self._held >= BATCH_MESSAGES:
            yield from self._flush(select, selected)

    def _flush(self, select: Callable[[Channel], bool], selected: dict[int, bool]) -> Iterator[Batch]:
        self._index_chunks()
        if not self._raw:
            return
        raw, self._raw, self._held = self._raw, [], 0
        if len(raw) == 1:
            data, body, length, ids, log_ns = raw[0]
        else:
            shift = np.cumsum([0] + [len(b) for b, *_ in raw[:-1]])
            data = np.concatenate([b for b, *_ in raw])
            body = np.concatenate([r[1] + k for r, k in zip(raw, shift, strict=True)])
            length, ids, log_ns = (np.concatenate([r[i] for r in raw]) for i in (2, 3, 4))
        short = ids < 0
        if short.any():
            self.warnings.append(f"{self.path}: {int(short.sum())} message records too short to hold a message")
            body, length, ids, log_ns = body[~short], length[~short], ids[~short], log_ns[~short]
        if not len(body):
            return
        self.first_ns = min(self.first_ns, int(log_ns.min())) if self.first_ns is not None else int(log_ns.min())
        self.last_ns = max(self.last_ns, int(log_ns.max())) if self.last_ns is not None else int(log_ns.max())
        order = np.argsort(ids, kind="stable")
        present, first, counts = np.unique(ids[order], return_index=True, return_counts=True)
        bounds = np.append(first, len(order))
        sorted_log = log_ns[order]
        lows = np.minimum.reduceat(sorted_log, first)
        highs = np.maximum.reduceat(sorted_log, first)
        parts: list[tuple[int, int, Batch]] = []
        for j, cid in enumerate(present.tolist()):
            channel = self.channels.get(cid)
            if channel is None:
                continue  # messages before (or without) their channel record
            channel.count += int(counts[j])
            lo, hi = int(lows[j]), int(highs[j])
            channel.first_ns = lo if channel.first_ns is None else min(channel.first_ns, lo)
            channel.last_ns = hi if channel.last_ns is None else max(channel.last_ns, hi)
            if cid not in selected:
                selected[cid] = bool(select(channel))
            if selected[cid]:
                rows = order[bounds[j] : bounds[j + 1]]
                ends = np.cumsum(length[rows])
                cuts = np.searchsorted(ends, np.arange(BATCH_BYTES, int(ends[-1]), BATCH_BYTES), side="right")
                for part in np.split(rows, cuts):
                    if len(part):
                        batch = Batch(channel, data, body[part] + 22, body[part] + length[part], log_ns[part])
                        parts.append((int(log_ns[part[0]]), len(parts), batch))
        # The channels' parts interleaved in time, so that a consumer waiting for every stream to
        # pass a time (poses for the scans) holds a part's worth of messages, not the whole flush.
        for _, _, batch in sorted(parts, key=lambda p: p[:2]):
            yield batch
