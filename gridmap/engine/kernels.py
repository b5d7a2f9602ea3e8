"""Typed wrappers of the compiled kernels (``_kernels.c``): arrays in the dtypes they take."""

from __future__ import annotations

import numpy as np

from ..grid import GridSpec
from . import _kernels

f8 = np.float64
i4 = np.int32


def grid_tuple(grid: GridSpec, rows: tuple[int, int] | None = None) -> tuple:
    lo, hi = rows if rows is not None else (0, grid.rows)
    ax, ay = grid.lattice
    return (
        grid.origin_x,
        grid.origin_y,
        grid.resolution,
        grid.aligned,
        float(ax),
        float(ay),
        grid.rows,
        grid.cols,
        lo,
        hi,
    )


class Buffers:
    """Output arrays of the cell kernels, reused chunk after chunk."""

    def __init__(self, capacity: int, geometry: bool) -> None:
        self.capacity = capacity
        self.cell = np.empty(capacity, dtype=i4)
        self.reading = np.empty(capacity, dtype=i4)
        self.rho = np.empty(capacity if geometry else 1, dtype=f8)
        self.phi = np.empty(capacity if geometry else 1, dtype=f8)
        self.geometry = geometry


def cone_cells(
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    half: np.ndarray,
    r: np.ndarray,
    d: np.ndarray,
    reach: np.ndarray,
    band_ok: np.ndarray,
    start: tuple[int, int, int],
    grid: tuple,
    out: Buffers,
) -> tuple[int, int, tuple[int, int, int]]:
    """Free and band cells of readings from ``start`` (reading, row, column); returns the counts
    and where to resume (reading ``len(x)`` when done)."""
    nf, nb, i, row, col = _kernels.cone_cells(
        x,
        y,
        theta,
        half,
        r,
        d,
        reach,
        band_ok,
        start[0],
        start[1],
        start[2],
        grid,
        out.geometry,
        out.cell,
        out.reading,
        out.rho,
        out.phi,
    )
    return nf, nb, (i, row, col)


def ray_cells(
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    r: np.ndarray,
    hit: np.ndarray,
    start: int,
    grid: tuple,
    out: Buffers,
) -> tuple[int, int, int]:
    return _kernels.ray_cells(x, y, theta, r, hit, start, grid, out.cell, out.reading)


def mark(flags: np.ndarray, cells: np.ndarray) -> None:
    _kernels.mark(flags, cells)


def scan_winners(
    free_cells: np.ndarray,
    free_reading: np.ndarray,
    band_cells: np.ndarray,
    band_reading: np.ndarray,
    scan: np.ndarray,
    stamp: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the band and free updates that win their (scan, cell)."""
    keep = np.empty(len(band_cells) + len(free_cells), dtype=np.uint8)
    _kernels.scan_winners(
        np.ascontiguousarray(free_cells),
        np.ascontiguousarray(free_reading),
        np.ascontiguousarray(band_cells),
        np.ascontiguousarray(band_reading),
        scan,
        stamp,
        keep,
    )
    flags = keep.view(bool)
    return flags[: len(band_cells)], flags[len(band_cells) :]


def distance_to(mask: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` float64: Euclidean distance in cells from each cell to the nearest True cell (inf if none)."""
    rows, cols = mask.shape
    out = np.empty(mask.size, dtype=f8)
    _kernels.edt(np.ascontiguousarray(mask, dtype=np.uint8).ravel(), rows, cols, out)
    return out.reshape(mask.shape)


def components(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected components: labels ``(rows, cols)`` int64 (-1 off the mask) and their number."""
    rows, cols = mask.shape
    out = np.empty(mask.size, dtype=np.int64)
    count = _kernels.label8(np.ascontiguousarray(mask, dtype=np.uint8).ravel(), rows, cols, out)
    return out.reshape(mask.shape), int(count)
