"""Ground truth on a map's own grid: from a world's geometry, or from a map_server map."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..grid import GridSpec
from ..io.mapyaml import map_image_path, read_map_yaml
from ..io.pgm import read_pgm
from ..world import World


@dataclass(frozen=True)
class Truth:
    """On a map's grid, ``(rows, cols)`` bool each: occupied cells, free cells; neither = not scored."""

    occupied: np.ndarray
    free: np.ndarray
    seen: np.ndarray | None = None  # the wall cells the sensors had in sight (see within_sight)

    @property
    def labelled(self) -> np.ndarray:
        return self.occupied | self.free

    def surface(self) -> np.ndarray:
        """Occupied cells next to free space: the walls a range sensor can see (of them, with
        ``seen``, those the recording's sensors had in sight)."""
        surface = self.occupied & grow(self.free, 1, diagonal=False)
        return surface & self.seen if self.seen is not None else surface


def grow(mask: np.ndarray, cells: int, *, diagonal: bool = True) -> np.ndarray:
    """``mask`` dilated by ``cells`` (8-neighbourhood, or 4 with ``diagonal=False``); no wrap-around."""
    out = mask.copy()
    for _ in range(cells):
        grown = out.copy()
        grown[1:, :] |= out[:-1, :]
        grown[:-1, :] |= out[1:, :]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        if diagonal:
            grown[1:, 1:] |= out[:-1, :-1]
            grown[1:, :-1] |= out[:-1, 1:]
            grown[:-1, 1:] |= out[1:, :-1]
            grown[:-1, :-1] |= out[1:, 1:]
        out = grown
    return out


def truth_from_world(world: World, grid: GridSpec) -> Truth:
    """Occupied where the geometry covers any part of a cell; free inside the walls; cells outside the
    building are neither.

    Inside means not reachable from outside the world's bounds without crossing
    geometry; the flood fill runs on the map's cell lattice grown to hold the
    whole world, so a map that covers only part of the building still knows
    which of its cells are indoors.
    """
    res = grid.resolution
    xmin, ymin, xmax, ymax = world.bounds()
    pad_left = max(0, math.ceil((grid.origin_x - xmin) / res) + 1)
    pad_bottom = max(0, math.ceil((grid.origin_y - ymin) / res) + 1)
    pad_right = max(0, math.ceil((xmax - (grid.origin_x + grid.cols * res)) / res) + 1)
    pad_top = max(0, math.ceil((ymax - (grid.origin_y + grid.rows * res)) / res) + 1)
    big = GridSpec(
        grid.origin_x - pad_left * res,
        grid.origin_y - pad_bottom * res,
        res,
        grid.rows + pad_bottom + pad_top,
        grid.cols + pad_left + pad_right,
    )
    occupied = world.rasterise(big)
    outside = np.zeros(big.shape, dtype=bool)
    for edge in (np.s_[0, :], np.s_[-1, :], np.s_[:, 0], np.s_[:, -1]):
        outside[edge] = ~occupied[edge]
    while True:
        grown = grow(outside, 1, diagonal=False) & ~occupied
        if np.array_equal(grown, outside):
            break
        outside = grown
    window = np.s_[pad_bottom : pad_bottom + grid.rows, pad_left : pad_left + grid.cols]
    return Truth(occupied[window], (~occupied & ~outside)[window])


def within_sight(
    world: World,
    grid: GridSpec,
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    half: np.ndarray,
    max_range: np.ndarray,
    rays: int = 17,
) -> np.ndarray:
    """Cells where a ray of some reading's cone first meets the world within its max range:
    the walls the recording could have shown (recall counts only these, so a map is not blamed
    for rooms the robot never looked into). Each cone is cast as ``rays`` rays, 1.5 degrees
    apart for a 25 degree sonar."""
    seen = np.zeros(grid.shape, dtype=bool)
    spread = np.linspace(-1.0, 1.0, rays)
    for xi, yi, ti, hi, mi in zip(
        x.tolist(), y.tolist(), theta.tolist(), half.tolist(), max_range.tolist(), strict=True
    ):
        angles = ti + hi * spread
        directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        distance, _ = world.raycast(np.array([xi, yi]), directions)
        hit = np.isfinite(distance) & (distance <= mi)
        if not hit.any():
            continue
        reach = distance[hit] + 1e-3  # just inside the surface
        px = xi + reach * directions[hit, 0]
        py = yi + reach * directions[hit, 1]
        col = np.floor((px - grid.origin_x) / grid.resolution).astype(np.int64)
        row = np.floor((py - grid.origin_y) / grid.resolution).astype(np.int64)
        inside = (row >= 0) & (row < grid.rows) & (col >= 0) & (col < grid.cols)
        seen[row[inside], col[inside]] = True
    return seen


def truth_from_map(path: str | Path, grid: GridSpec) -> Truth:
    """A map_server map (YAML + image) as truth, resampled to ``grid`` by cell centre."""
    path = Path(path)
    doc = read_map_yaml(path)
    levels, maxval = read_pgm(map_image_path(path, doc))
    value = levels[::-1].astype(np.float64) / maxval  # row 0 at the bottom
    occ = value if doc["negate"] else 1.0 - value
    res, (ox, oy) = doc["resolution"], doc["origin"][:2]
    cx, cy = grid.cell_centres()
    col = np.floor((cx - ox) / res).astype(np.int64)
    row = np.floor((cy - oy) / res).astype(np.int64)
    inside = (row >= 0) & (row < occ.shape[0]) & (col >= 0) & (col < occ.shape[1])
    sampled = np.full(grid.shape, 0.5)
    sampled[inside] = occ[row[inside], col[inside]]
    return Truth(inside & (sampled > doc["occupied_thresh"]), inside & (sampled < doc["free_thresh"]))
