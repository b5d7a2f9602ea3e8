"""PGM images with 100 levels (the report's percentages): P5 binary or P2 ASCII, written and read back."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..grid import MAX_CELLS

MAXVAL = 100
MAX_PGM_BYTES = 1 << 30


def to_levels(values: np.ndarray, maxval: int = MAXVAL) -> np.ndarray:
    """``(rows, cols)`` values in [0, 1] -> uint8 levels ``round(maxval v)``, top row first."""
    levels = np.clip(np.rint(np.asarray(values, dtype=np.float64) * maxval), 0, maxval).astype(np.uint8)
    return levels[::-1]


def encode_levels(levels: np.ndarray, *, maxval: int, ascii: bool = False, comment: str) -> bytes:
    """PGM bytes of uint8 levels stored top row first."""
    rows, cols = levels.shape
    header = f"{'P2' if ascii else 'P5'}\n# {comment}\n{cols} {rows}\n{maxval}\n".encode()
    if not ascii:
        return header + np.ascontiguousarray(levels, dtype=np.uint8).tobytes()
    lines = [" ".join(map(str, row)) for row in levels.tolist()]
    return header + ("\n".join(lines) + "\n").encode()


def encode_pgm(values: np.ndarray, *, ascii: bool = False, comment: str = "gridmap") -> bytes:
    """PGM bytes of a layer whose row 0 is the bottom of the map."""
    return encode_levels(to_levels(values), maxval=MAXVAL, ascii=ascii, comment=comment)


_TOKEN = re.compile(rb"(?:#[^\n]*\n|\s)*([^\s#]+)")


def decode_pgm(data: bytes, source: str = "PGM") -> tuple[np.ndarray, int]:
    """Levels ``(rows, cols)`` as stored (top row first) and the maxval, checked."""
    pos = 0
    tokens = []
    for _ in range(4):
        m = _TOKEN.match(data, pos)
        if m is None or len(m.group(1)) > 20:
            raise InputError(f"{source}: not a PGM image")
        tokens.append(m.group(1))
        pos = m.end()
    magic = tokens[0]
    if magic not in (b"P2", b"P5"):
        raise InputError(f"{source}: not a PGM image (P2 or P5)")
    try:
        cols, rows, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise InputError(f"{source}: malformed PGM header") from None
    if not (0 < maxval < 65536):
        raise InputError(f"{source}: PGM maxval must be 1..65535, got {maxval}")
    if rows <= 0 or cols <= 0 or rows * cols > MAX_CELLS:
        raise InputError(f"{source}: PGM size {cols} x {rows} is empty or too large")
    if magic == b"P5":
        pos += 1  # the single whitespace byte after maxval
        dtype = np.uint8 if maxval < 256 else np.dtype(">u2")
        count = rows * cols
        if len(data) - pos < count * np.dtype(dtype).itemsize:
            raise InputError(f"{source}: PGM image is truncated")
        levels = np.frombuffer(data, dtype=dtype, count=count, offset=pos).astype(np.int64)
    else:
        fields = data[pos:].split()
        if len(fields) != rows * cols:
            raise InputError(f"{source}: PGM image has {len(fields)} values, expected {rows * cols}")
        try:
            levels = np.array(fields, dtype=np.int64)
        except (ValueError, OverflowError):
            raise InputError(f"{source}: PGM image has values that are not whole numbers") from None
    if levels.min() < 0 or levels.max() > maxval:
        raise InputError(f"{source}: PGM values outside 0..{maxval}")
    return levels.reshape(rows, cols), maxval


def read_pgm(path: str | Path) -> tuple[np.ndarray, int]:
    path = Path(path)
    try:
        if path.stat().st_size > MAX_PGM_BYTES:
            raise InputError(f"{path}: over 1 GB, not a map image")
        return decode_pgm(path.read_bytes(), str(path))
    except FileNotFoundError:
        raise InputError(f"map image not found: {path}") from None
    except IsADirectoryError:
        raise InputError(f"map image {path} is a folder") from None
    except OSError as exc:
        raise InputError(f"cannot read map image {path}: {exc.strerror or exc}") from None
