"""GridSpec: only the geometry of a grid (origin, resolution, shape)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterError

# A float64 layer per cell, several layers plus scratch: past this many cells a
# map would not fit comfortably in memory on a laptop (and cell indices stay int32).
MAX_CELLS = 40_000_000
MAX_COORDINATE = 1e7  # metres: a grid corner farther out than this is a unit or data error


def check_cells(rows: float, cols: float, resolution: float) -> None:
    """Refuse a grid too large for memory before anything is allocated."""
    if not (rows * cols <= MAX_CELLS):
        megabytes = rows * cols * 8 * 4 / 2**20 if math.isfinite(rows * cols) else math.inf
        raise ParameterError(
            f"grid of {rows:.0f} x {cols:.0f} cells needs about {megabytes:.0f} MB, over the limit of "
            f"{MAX_CELLS} cells; use a coarser --resolution (now {resolution:g} m) or give --origin and --size"
        )


@dataclass(frozen=True)
class GridSpec:
    """A grid of ``rows x cols`` square cells of ``resolution`` metres.

    ``origin_x, origin_y`` is the lower-left corner of cell (0, 0); row 0 is the
    bottom row, so ``y`` grows with the row index. When the origin lies on the
    lattice of whole multiples of the resolution (every fitted grid does), cell
    centres are computed from their lattice index, so that two grids sharing
    the lattice give a shared cell the very same centre.
    """

    origin_x: float
    origin_y: float
    resolution: float
    rows: int
    cols: int

    def __post_init__(self) -> None:
        if not (isinstance(self.resolution, (int, float)) and math.isfinite(self.resolution) and self.resolution > 0):
            raise ParameterError(f"--resolution must be a positive number of metres, got {self.resolution}")
        if self.resolution < 1e-4:
            raise ParameterError(f"--resolution {self.resolution:g} m is below the 0.1 mm this tool supports")
        for name, value in (("x", self.origin_x), ("y", self.origin_y)):
            if not (math.isfinite(value) and abs(value) <= MAX_COORDINATE):
                raise ParameterError(f"grid origin {name} must be a finite number of metres within 1e7, got {value}")
        if self.rows <= 0 or self.cols <= 0:
            raise ParameterError(f"grid size must be positive, got {self.rows} x {self.cols}")
        check_cells(self.rows, self.cols, self.resolution)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    @property
    def size(self) -> int:
        return self.rows * self.cols

    @property
    def lattice(self) -> tuple[int, int]:
        """Lattice index of cell (0, 0) (meaningful when :attr:`aligned`)."""
        return round(self.origin_x / self.resolution), round(self.origin_y / self.resolution)

    @property
    def aligned(self) -> bool:
        kx, ky = self.lattice
        res = self.resolution
        return abs(self.origin_x / res - kx) < 1e-9 and abs(self.origin_y / res - ky) < 1e-9

    def centre_x(self, col: ArrayLike) -> np.ndarray:
        col = np.asarray(col, dtype=np.float64)
        if self.aligned:
            return (self.lattice[0] + col + 0.5) * self.resolution
        return self.origin_x + (col + 0.5) * self.resolution

    def centre_y(self, row: ArrayLike) -> np.ndarray:
        row = np.asarray(row, dtype=np.float64)
        if self.aligned:
            return (self.lattice[1] + row + 0.5) * self.resolution
        return self.origin_y + (row + 0.5) * self.resolution

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """``(rows, cols)`` float64 arrays of cell-centre x and y, metres."""
        return np.meshgrid(self.centre_x(np.arange(self.cols)), self.centre_y(np.arange(self.rows)))

    def world_to_cell(self, x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices (int64) of the cells holding points ``x, y``; may be outside."""
        col = np.floor((np.asarray(x) - self.origin_x) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y) - self.origin_y) / self.resolution).astype(np.int64)
        return row, col

    def cell_to_world(self, row: ArrayLike, col: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Centre ``x, y`` (metres) of cells ``row, col``."""
        return self.centre_x(col), self.centre_y(row)

    def offset_in(self, outer: GridSpec) -> tuple[int, int] | None:
        """Row and column of this grid's first cell in ``outer``, if this grid is a block of its cells."""
        col = (self.origin_x - outer.origin_x) / outer.resolution
        row = (self.origin_y - outer.origin_y) / outer.resolution
        rc, cc = round(row), round(col)
        if (
            abs(row - rc) > 1e-6
            or abs(col - cc) > 1e-6
            or self.resolution != outer.resolution
            or self.aligned != outer.aligned
            or rc < 0
            or cc < 0
            or rc + self.rows > outer.rows
            or cc + self.cols > outer.cols
        ):
            return None
        return rc, cc

    def contains(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        return (row >= 0) & (row < self.rows) & (col >= 0) & (col < self.cols)

    def extent(self) -> tuple[float, float, float, float]:
        res = self.resolution
        return self.origin_x, self.origin_y, self.origin_x + self.cols * res, self.origin_y + self.rows * res

    @classmethod
    def around(cls, xmin: float, ymin: float, xmax: float, ymax: float, resolution: float) -> GridSpec:
        """The smallest grid of whole cells on the ``resolution`` lattice covering the box."""
        if not (isinstance(resolution, (int, float)) and math.isfinite(resolution) and resolution > 0):
            raise ParameterError(f"--resolution must be a positive number of metres, got {resolution}")
        for value in (xmin, ymin, xmax, ymax):
            if not (math.isfinite(value) and abs(value) <= MAX_COORDINATE):
                raise ParameterError(f"the readings reach {value} m: outside the 1e7 m this tool maps")
        kx, ky = math.floor(xmin / resolution), math.floor(ymin / resolution)
        cols = max(1, math.ceil((xmax - kx * resolution) / resolution - 1e-9))
        rows = max(1, math.ceil((ymax - ky * resolution) / resolution - 1e-9))
        check_cells(rows, cols, resolution)
        return cls(kx * resolution, ky * resolution, resolution, rows, cols)

    def union(self, box: tuple[float, float, float, float]) -> GridSpec:
        """The grid on the same lattice covering this grid and ``box`` (xmin, ymin, xmax, ymax)."""
        x0, y0, x1, y1 = self.extent()
        return GridSpec.around(
            min(x0, box[0]), min(y0, box[1]), max(x1, box[2]), max(y1, box[3]), self.resolution
        ).snapped_to(self)

    def snapped_to(self, other: GridSpec) -> GridSpec:
        """This grid with its origin written as ``other``'s origin plus whole cells (no rounding drift)."""
        res = self.resolution
        dc = round((self.origin_x - other.origin_x) / res)
        dr = round((self.origin_y - other.origin_y) / res)
        if other.aligned:
            kx, ky = other.lattice
            return GridSpec((kx + dc) * res, (ky + dr) * res, res, self.rows, self.cols)
        return GridSpec(other.origin_x + dc * res, other.origin_y + dr * res, res, self.rows, self.cols)
