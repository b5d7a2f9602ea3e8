"""GridSpec: only the geometry of a grid (origin, resolution, shape)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterError

DEFAULT_RESOLUTION = 0.10
# A float64 layer per cell, several layers plus scratch: past this many cells a
# map would not fit comfortably in memory on a laptop.
MAX_CELLS = 40_000_000


@dataclass(frozen=True)
class GridSpec:
    """A grid of ``rows x cols`` square cells of ``resolution`` metres.

    ``origin_x, origin_y`` is the lower-left corner of cell (0, 0); row 0 is the
    bottom row, so ``y`` grows with the row index.
    """

    origin_x: float
    origin_y: float
    resolution: float
    rows: int
    cols: int

    def __post_init__(self) -> None:
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ParameterError(f"--resolution must be a positive number of metres, got {self.resolution}")
        if self.rows <= 0 or self.cols <= 0:
            raise ParameterError(f"grid size must be positive, got {self.rows} x {self.cols}")
        if self.rows * self.cols > MAX_CELLS:
            megabytes = self.rows * self.cols * 8 * 4 / 2**20
            raise ParameterError(
                f"grid of {self.rows} x {self.cols} cells needs about {megabytes:.0f} MB, over the "
                f"limit of {MAX_CELLS} cells; use a coarser --resolution (now {self.resolution} m)"
            )

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    @property
    def size(self) -> int:
        return self.rows * self.cols

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """``(rows, cols)`` float64 arrays of cell-centre x and y, metres."""
        xs = self.origin_x + (np.arange(self.cols) + 0.5) * self.resolution
        ys = self.origin_y + (np.arange(self.rows) + 0.5) * self.resolution
        return np.meshgrid(xs, ys)

    def world_to_cell(self, x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices (int64) of the cells holding points ``x, y``; may be outside."""
        col = np.floor((np.asarray(x) - self.origin_x) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y) - self.origin_y) / self.resolution).astype(np.int64)
        return row, col

    def cell_to_world(self, row: ArrayLike, col: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Centre ``x, y`` (metres) of cells ``row, col``."""
        x = self.origin_x + (np.asarray(col) + 0.5) * self.resolution
        y = self.origin_y + (np.asarray(row) + 0.5) * self.resolution
        return x, y

    def offset_in(self, outer: GridSpec) -> tuple[int, int] | None:
        """Row and column of this grid's first cell in ``outer``, if this grid is a block of its cells."""
        col = (self.origin_x - outer.origin_x) / outer.resolution
        row = (self.origin_y - outer.origin_y) / outer.resolution
        rc, cc = round(row), round(col)
        if (
            abs(row - rc) > 1e-6
            or abs(col - cc) > 1e-6
            or self.resolution != outer.resolution
            or rc < 0
            or cc < 0
            or rc + self.rows > outer.rows
            or cc + self.cols > outer.cols
        ):
            return None
        return rc, cc

    def contains(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        return (row >= 0) & (row < self.rows) & (col >= 0) & (col < self.cols)

    @classmethod
    def around(cls, xmin: float, ymin: float, xmax: float, ymax: float, resolution: float) -> GridSpec:
        """The smallest grid of whole cells on the ``resolution`` lattice covering the box."""
        if not (resolution > 0 and math.isfinite(resolution)):
            raise ParameterError(f"--resolution must be a positive number of metres, got {resolution}")
        ox = math.floor(xmin / resolution) * resolution
        oy = math.floor(ymin / resolution) * resolution
        cols = max(1, math.ceil((xmax - ox) / resolution - 1e-9))
        rows = max(1, math.ceil((ymax - oy) / resolution - 1e-9))
        return cls(ox, oy, resolution, rows, cols)


def fit_grid(
    x: np.ndarray,
    y: np.ndarray,
    max_range: np.ndarray,
    *,
    resolution: float = DEFAULT_RESOLUTION,
    origin: tuple[float, float] | None = None,
    size: tuple[int, int] | None = None,
) -> GridSpec:
    """The grid covering every sensor position plus its max range, rounded out to whole cells.

    ``origin`` (metres) and ``size`` (rows, cols) override the fitted values.
    """
    if len(x) == 0:
        raise ParameterError("no readings to fit a grid to")
    reach = float(np.max(max_range))
    fitted = GridSpec.around(
        float(np.min(x)) - reach,
        float(np.min(y)) - reach,
        float(np.max(x)) + reach,
        float(np.max(y)) + reach,
        resolution,
    )
    ox, oy = origin if origin is not None else (fitted.origin_x, fitted.origin_y)
    if size is not None:
        rows, cols = size
    elif origin is not None:
        far = GridSpec.around(ox, oy, float(np.max(x)) + reach, float(np.max(y)) + reach, resolution)
        rows = max(1, round((far.origin_y + far.rows * resolution - oy) / resolution))
        cols = max(1, round((far.origin_x + far.cols * resolution - ox) / resolution))
    else:
        rows, cols = fitted.rows, fitted.cols
    return GridSpec(float(ox), float(oy), resolution, int(rows), int(cols))
