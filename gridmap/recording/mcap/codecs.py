"""Decompressing a chunk's records with the codecs the MCAP spec names ("", zstd, lz4)."""

from __future__ import annotations

from typing import Any

import numpy as np


class Codecs:
    """Each codec's decompressor, made on first use (a file of uncompressed chunks imports none)."""

    def __init__(self) -> None:
        self._zstd: Any = None

    def decompress(self, compression: bytes, data: np.ndarray, into: np.ndarray) -> str | None:
        """Decompress ``data`` into ``into``, which has exactly the chunk's uncompressed size; why it
        cannot be done, or None when it is done."""
        try:
            if compression == b"":
                if len(data) != len(into):
                    raise ValueError("sizes disagree")
                into[:] = data
            elif compression == b"zstd":
                self._zstd_into(data, into)
            elif compression == b"lz4":
                import lz4.frame

                out = lz4.frame.decompress(data.tobytes())
                if len(out) != len(into):
                    raise ValueError("sizes disagree")
                into[:] = np.frombuffer(out, dtype=np.uint8)
            else:
                return f"it uses unknown compression {compression[:16]!r}"
        except Exception as exc:  # any codec's error on bad bytes: this chunk is lost, the rest is not
            return f"it cannot be decompressed ({type(exc).__name__})"
        return None

    def _zstd_into(self, data: np.ndarray, into: np.ndarray) -> None:
        if self._zstd is None:
            import zstandard

            self._zstd = zstandard.ZstdDecompressor()
        reader = self._zstd.stream_reader(data)
        got = 0
        while got < len(into):
            step = reader.readinto(into[got:])
            if not step:
                break
            got += step
        if got != len(into) or reader.read(1):
            raise ValueError("sizes disagree")
