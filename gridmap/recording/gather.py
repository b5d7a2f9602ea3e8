"""Gathering message bytes at many offsets at once (the decoders' reads), compiled (numba) when there
are enough of them."""

from __future__ import annotations

import numpy as np

from ..loops import chosen, loop

AS_PYTHON = 1 << 16  # bytes a process gathers as Python before the loop is compiled: about 50 ms


@loop(cache=True, nogil=True)
def _gather(data, pos, lengths, width, out):
    size = data.shape[0]
    at = 0
    for i in range(pos.shape[0]):
        p = pos[i]
        length = lengths[i]
        have = 0
        if 0 <= p < size:
            have = min(length, size - p)
        for k in range(have):
            out[at + k] = data[p + k]
        span = width if width > 0 else length
        for k in range(max(have, 0), span):
            out[at + k] = 0
        at += span


def _bytes(data: np.ndarray) -> None:
    if not isinstance(data, np.ndarray) or data.dtype != np.uint8 or data.ndim != 1 or not data.flags.c_contiguous:
        raise TypeError("data: expected a contiguous 1-D uint8 array")


def gather_bytes(data: np.ndarray, pos: np.ndarray, lengths: np.ndarray, *, width: int, out: np.ndarray) -> None:
    """Copy ``data[pos[i] : pos[i] + lengths[i]]`` for every i into ``out``: as rows of ``width``
    bytes, zero-padded (width > 0), or packed one after another (width 0). Bytes past the end of
    ``data`` read as zero."""
    _bytes(data)
    pos = np.ascontiguousarray(pos, dtype=np.int64)
    lengths = np.ascontiguousarray(lengths, dtype=np.int64)
    if not isinstance(out, np.ndarray) or out.dtype != np.uint8 or not out.flags.c_contiguous:
        raise TypeError("out: expected a contiguous uint8 array")
    flat = out.reshape(-1)
    if len(lengths) != len(pos) or width < 0 or (len(lengths) and lengths.min() < 0):
        raise ValueError("gather_bytes: bad lengths")
    if width > 0 and len(lengths) and lengths.max() > width:
        raise ValueError(f"gather_bytes: a run longer than the rows' {width} bytes")
    need = width * len(pos) if width > 0 else int(lengths.sum())
    if need > len(flat):
        raise ValueError(f"gather_bytes: {need} bytes do not fit in {len(flat)}")
    chosen(_gather, need, AS_PYTHON)(data, pos, lengths, width, flat)
