"""MCAP's record framing: the magic, the opcodes (from the mcap library) and a bounds-checked reader of a
record's fields."""

from __future__ import annotations

import struct
from typing import Any

from mcap.opcode import Opcode

MAGIC = b"\x89MCAP0\r\n"
# The opcodes as plain ints: they are compared with numpy arrays of opcode bytes.
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = (
    int(op) for op in (Opcode.HEADER, Opcode.FOOTER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.CHUNK)
)
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_STATISTICS, OP_METADATA, OP_DATA_END = (
    int(op)
    for op in (
        Opcode.MESSAGE_INDEX,
        Opcode.CHUNK_INDEX,
        Opcode.ATTACHMENT,
        Opcode.STATISTICS,
        Opcode.METADATA,
        Opcode.DATA_END,
    )
)
OP_ATTACHMENT_INDEX, OP_METADATA_INDEX = int(Opcode.ATTACHMENT_INDEX), int(Opcode.METADATA_INDEX)
OP_SUMMARY_OFFSET = int(Opcode.SUMMARY_OFFSET)
MAX_CHUNK_BYTES = 1 << 30  # uncompressed: larger chunks are damage (writers use a few MB)
COMPRESSIONS = (b"", b"zstd", b"lz4")


class Cursor:
    """Reads the fields of one record body; every read is bounds-checked (struct.error when short)."""

    def __init__(self, data: Any, pos: int, end: int) -> None:
        self.data, self.pos, self.end = data, pos, end

    def _take(self, n: int) -> int:
        if n < 0 or self.pos + n > self.end:
            raise struct.error("record too short")
        at = self.pos
        self.pos += n
        return at

    def u16(self) -> int:
        return struct.unpack_from("<H", self.data, self._take(2))[0]

    def u32(self) -> int:
        return struct.unpack_from("<I", self.data, self._take(4))[0]

    def u64(self) -> int:
        return struct.unpack_from("<Q", self.data, self._take(8))[0]

    def raw(self, n: int) -> bytes:
        at = self._take(n)
        return bytes(self.data[at : at + n])

    def string(self) -> str:
        return self.raw(self.u32()).decode("utf-8")

    def map_end(self) -> int:
        """Reads a map's byte length; returns where the map ends (its entries follow)."""
        size = self.u32()
        return self.pos + size

    def mapping(self) -> dict[str, str]:
        end = self.map_end()
        if end > self.end:
            raise struct.error("map runs past its record")
        out = {}
        while self.pos < end:
            key = self.string()
            out[key] = self.string()
        return out
