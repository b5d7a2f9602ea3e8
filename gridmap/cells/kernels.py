"""Typed wrappers of the compiled cell loops (``_loops``), and the image kernels the metrics use.

The loops trust their arguments, so every wrapper checks what they would otherwise read or write out
of bounds first: dtypes, contiguity, lengths, where to resume, the cell indices of the folds, and
that every cell of the grid has an int32 index.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..grid import GridSpec

if TYPE_CHECKING:
    from types import ModuleType

f8 = np.float64
i4 = np.int32
MAX_CELLS = np.iinfo(np.int32).max  # cell lists hold int32 indices

GridTuple = tuple[float, float, float, bool, float, float, int, int, int, int]  # as _loops takes it


def _compiled() -> ModuleType:
    """The compiled loops, imported on the first call: numba's start-up (about a second) is paid by
    the commands that map, not by --help or the theory registry."""
    from . import _loops

    return _loops


def grid_tuple(grid: GridSpec, rows: tuple[int, int] | None = None) -> GridTuple:
    """The grid as the loops take it: origin, resolution, lattice, size and the band of rows to fill."""
    lo, hi = rows if rows is not None else (0, grid.rows)
    ax, ay = grid.lattice
    return (
        float(grid.origin_x),
        float(grid.origin_y),
        float(grid.resolution),
        bool(grid.aligned),
        float(ax),
        float(ay),
        int(grid.rows),
        int(grid.cols),
        int(lo),
        int(hi),
    )


def _check_grid(grid: GridTuple) -> None:
    _, _, res, _, _, _, rows, cols, lo, hi = grid
    if not res > 0 or rows <= 0 or cols <= 0 or not 0 <= lo <= hi <= rows:
        raise ValueError(f"bad grid: resolution {res}, {rows} x {cols} cells, rows {lo}..{hi}")
    if rows * cols > MAX_CELLS:
        raise ValueError(f"grid of {rows} x {cols} cells: more than {MAX_CELLS} cells cannot be indexed")


def _column(name: str, a: np.ndarray, dtype: type, n: int | None = None, *, writable: bool = False) -> None:
    if not isinstance(a, np.ndarray) or a.dtype != dtype or a.ndim != 1 or not a.flags.c_contiguous:
        raise TypeError(f"{name}: expected a contiguous 1-D {np.dtype(dtype).name} array")
    if writable and not a.flags.writeable:
        raise ValueError(f"{name}: the array is read-only")
    if n is not None and len(a) != n:
        raise ValueError(f"{name}: {len(a)} values where {n} are expected")


def _indices(name: str, a: np.ndarray, size: int) -> None:
    if len(a) and (int(a.min()) < 0 or int(a.max()) >= size):
        raise IndexError(f"{name}: index outside 0..{size - 1}")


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
    *,
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    half: np.ndarray,
    r: np.ndarray,
    d: np.ndarray,
    reach: np.ndarray,
    band_ok: np.ndarray,
    start: tuple[int, int, int],
    grid: GridTuple,
    out: Buffers,
) -> tuple[int, int, tuple[int, int, int]]:
    """Free and band cells of readings from ``start`` (reading, row, column; row -1: from the
    reading's first row); returns the counts and where to resume (reading ``len(x)`` when done)."""
    n = len(x)
    for name, column in (("x", x), ("y", y), ("theta", theta), ("half", half), ("r", r), ("d", d), ("reach", reach)):
        _column(name, column, f8, n)
    _column("band_ok", band_ok, np.uint8, n)
    _check_grid(grid)
    reading, row, col = start
    if not 0 <= reading <= n or row < -1 or row >= grid[6] or (row >= 0 and not 0 <= col < grid[7]):
        raise ValueError(f"cone_cells: cannot resume at reading {reading}, row {row}, column {col}")
    _column("cell", out.cell, i4, writable=True)
    _column("reading", out.reading, i4, len(out.cell), writable=True)
    if out.geometry:
        _column("rho", out.rho, f8, len(out.cell), writable=True)
        _column("phi", out.phi, f8, len(out.cell), writable=True)
    if n > MAX_CELLS:
        raise ValueError(f"cone_cells: {n} readings in one call; the lists index them as int32")
    nf, nb, i, resume_row, resume_col = _compiled().cone_cells(
        x, y, theta, half, r, d, reach, band_ok, reading, row, col, grid, out.geometry, out.cell, out.reading, out.rho,
        out.phi,
    )  # fmt: skip
    return nf, nb, (i, resume_row, resume_col)


def ray_cells(
    *,
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    r: np.ndarray,
    hit: np.ndarray,
    start: int,
    grid: GridTuple,
    out: Buffers,
) -> tuple[int, int, int]:
    """Miss and hit cells of readings from ``start``; returns the counts and the next reading."""
    n = len(x)
    for name, column in (("x", x), ("y", y), ("theta", theta), ("r", r)):
        _column(name, column, f8, n)
    _column("hit", hit, np.uint8, n)
    _check_grid(grid)
    if not 0 <= start <= n:
        raise ValueError(f"ray_cells: cannot resume at reading {start} of {n}")
    _column("cell", out.cell, i4, writable=True)
    _column("reading", out.reading, i4, len(out.cell), writable=True)
    nm, nh, i = _compiled().ray_cells(x, y, theta, r, hit, start, grid, out.cell, out.reading)
    if i == start < n:  # not even one ray fits: the caller would ask again forever
        raise ValueError("ray_cells: the buffer cannot hold one reading's cells")
    return nm, nh, i


def fold(
    layer: np.ndarray,
    *,
    free_cells: np.ndarray,
    free_readings: np.ndarray,
    free_terms: np.ndarray,
    free_constant: float,
    band_cells: np.ndarray,
    band_readings: np.ndarray,
    band_terms: np.ndarray,
    band_constant: float,
    minimum: bool,
    observed: np.ndarray,
) -> None:
    """Fold free and band updates into ``layer`` (flat, encoded) in reading order: summed, or the
    minimum kept; an empty term array means its constant for every update."""
    _column("layer", layer, f8, writable=True)
    _column("observed", observed, np.uint8, len(layer), writable=True)
    for prefix, cells, readings, terms in (
        ("free", free_cells, free_readings, free_terms),
        ("band", band_cells, band_readings, band_terms),
    ):
        _column(f"{prefix}_cells", cells, i4)
        _column(f"{prefix}_readings", readings, i4, len(cells))
        _column(f"{prefix}_terms", terms, f8, len(cells) if len(terms) else 0)
        _indices(f"{prefix}_cells", cells, len(layer))
    _compiled().fold2(
        layer, free_cells, free_readings, free_terms, float(free_constant), band_cells, band_readings, band_terms,
        float(band_constant), bool(minimum), observed,
    )  # fmt: skip


def mark(flags: np.ndarray, cells: np.ndarray) -> None:
    """``flags[cells] = 1`` for flat ``flags``."""
    _column("flags", flags, np.uint8, writable=True)
    _column("cells", cells, i4)
    _indices("cells", cells, len(flags))
    _compiled().mark(flags, cells)


def scan_winners(
    free_cells: np.ndarray,
    free_reading: np.ndarray,
    band_cells: np.ndarray,
    band_reading: np.ndarray,
    scan: np.ndarray,
    stamp: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the band and free updates that win their (scan, cell)."""
    free_cells, free_reading, band_cells, band_reading = (
        np.ascontiguousarray(a, dtype=i4) for a in (free_cells, free_reading, band_cells, band_reading)
    )
    _column("scan", scan, np.int64)
    _column("stamp", stamp, np.int64, writable=True)
    for name, a, size in (
        ("free_cells", free_cells, len(stamp)),
        ("free_reading", free_reading, len(scan)),
        ("band_cells", band_cells, len(stamp)),
        ("band_reading", band_reading, len(scan)),
    ):
        _indices(name, a, size)
    if len(free_cells) != len(free_reading) or len(band_cells) != len(band_reading):
        raise ValueError("scan_winners: cells and readings differ in length")
    keep = np.empty(len(band_cells) + len(free_cells), dtype=np.uint8)
    _compiled().scan_winners(free_cells, free_reading, band_cells, band_reading, scan, stamp, keep)
    flags = keep.view(bool)
    return flags[: len(band_cells)], flags[len(band_cells) :]


def distance_to(mask: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` float64: Euclidean distance in cells from each cell to the nearest True cell (inf if none)."""
    from scipy import ndimage  # a fifth of a second to import: only maps that are scored need it

    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return np.full(mask.shape, np.inf)
    return np.asarray(ndimage.distance_transform_edt(~mask), dtype=f8)


EIGHT_NEIGHBOURS = np.ones((3, 3), dtype=bool)


def components(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected components: labels ``(rows, cols)`` int64 (-1 off the mask, then 0, 1, ... in the
    order of each component's first cell, row by row) and their number."""
    from scipy import ndimage

    labels, count = ndimage.label(np.asarray(mask, dtype=bool), structure=EIGHT_NEIGHBOURS)
    return labels.astype(np.int64) - 1, int(count)
