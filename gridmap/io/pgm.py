"""PGM images with 100 levels (the report's percentages): P5 binary or P2 ASCII."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError

MAXVAL = 100


def to_levels(values: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` values in [0, 1] -> uint8 levels ``round(100 v)``, top row first."""
    levels = np.clip(np.rint(np.asarray(values, dtype=np.float64) * MAXVAL), 0, MAXVAL).astype(np.uint8)
    return levels[::-1]


def encode_pgm(values: np.ndarray, *, ascii: bool = False, comment: str = "gridmap") -> bytes:
    """PGM bytes of a layer whose row 0 is the bottom of the map."""
    levels = to_levels(values)
    rows, cols = levels.shape
    header = f"{'P2' if ascii else 'P5'}\n# {comment}\n{cols} {rows}\n{MAXVAL}\n".encode()
    if not ascii:
        return header + levels.tobytes()
    lines = [" ".join(map(str, row)) for row in levels.tolist()]
    return header + ("\n".join(lines) + "\n").encode()


_TOKEN = re.compile(rb"(?:#[^\n]*\n|\s)*([^\s#]+)")


def decode_pgm(data: bytes, source: str = "PGM") -> tuple[np.ndarray, int]:
    """Levels ``(rows, cols)`` as stored (top row first) and the maxval."""
    pos = 0
    tokens = []
    for _ in range(4):
        m = _TOKEN.match(data, pos)
        if m is None:
            raise InputError(f"{source}: not a PGM image")
        tokens.append(m.group(1))
        pos = m.end()
    magic = tokens[0]
    if magic not in (b"P2", b"P5"):
        raise InputError(f"{source}: not a PGM image (magic {magic!r})")
    try:
        cols, rows, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise InputError(f"{source}: malformed PGM header") from None
    if magic == b"P5":
        pos += 1  # the single whitespace byte after maxval
        dtype = np.uint8 if maxval < 256 else np.dtype(">u2")
        count = rows * cols
        levels = (
            np.frombuffer(data, dtype=dtype, count=count, offset=pos)
            if len(data) - pos >= count * np.dtype(dtype).itemsize
            else None
        )
        if levels is None:
            raise InputError(f"{source}: PGM image is truncated")
    else:
        levels = np.array(data[pos:].split(), dtype=np.int64)
        if levels.size != rows * cols:
            raise InputError(f"{source}: PGM image has {levels.size} values, expected {rows * cols}")
    return levels.reshape(rows, cols).astype(np.int64), maxval


def read_pgm(path: str | Path) -> tuple[np.ndarray, int]:
    path = Path(path)
    try:
        return decode_pgm(path.read_bytes(), str(path))
    except FileNotFoundError:
        raise InputError(f"map image not found: {path}") from None
