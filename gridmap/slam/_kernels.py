"""Compiled loops of the scan matcher (numba: installs from wheels, compiled once and cached)."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def score_cube(
    px: np.ndarray,
    py: np.ndarray,
    weight: np.ndarray,
    grid: np.ndarray,
    free_grid: np.ndarray,
    origin_x: float,
    origin_y: float,
    resolution: float,
    cx: float,
    cy: float,
    angles: np.ndarray,
    half: int,
) -> np.ndarray:
    """``out[a, i, j]``: the sum of ``weight * grid`` over the points ``px, py`` placed at pose
    ``(cx + (j - half) res, cy + (i - half) res, angles[a])``, where points of negative weight read
    ``free_grid`` instead; points off the grid count 0."""
    rows, cols = grid.shape
    side = 2 * half + 1
    out = np.zeros((angles.shape[0], side, side))
    for a in range(angles.shape[0]):
        c, s = math.cos(angles[a]), math.sin(angles[a])
        for k in range(px.shape[0]):
            qx = cx + c * px[k] - s * py[k]
            qy = cy + s * px[k] + c * py[k]
            col0 = int(math.floor((qx - origin_x) / resolution)) - half
            row0 = int(math.floor((qy - origin_y) / resolution)) - half
            w = weight[k]
            values = grid if w > 0 else free_grid
            for i in range(side):
                r = row0 + i
                if r < 0 or r >= rows:
                    continue
                for j in range(side):
                    cc = col0 + j
                    if 0 <= cc < cols:
                        out[a, i, j] += w * values[r, cc]
    return out


@numba.njit(cache=True, nogil=True)
def splat(
    px: np.ndarray,
    py: np.ndarray,
    value: np.ndarray,
    grid: np.ndarray,
    origin_x: float,
    origin_y: float,
    resolution: float,
    x: float,
    y: float,
    theta: float,
) -> None:
    """Add ``value`` at the points ``px, py`` placed at pose ``(x, y, theta)`` into ``grid``, each shared
    between the four cells around it by distance (bilinear), so that a turned grid leaves no holes."""
    rows, cols = grid.shape
    c, s = math.cos(theta), math.sin(theta)
    for k in range(px.shape[0]):
        fx = (x + c * px[k] - s * py[k] - origin_x) / resolution - 0.5
        fy = (y + s * px[k] + c * py[k] - origin_y) / resolution - 0.5
        c0, r0 = int(math.floor(fx)), int(math.floor(fy))
        ax, ay = fx - c0, fy - r0
        for dr in range(2):
            r = r0 + dr
            if r < 0 or r >= rows:
                continue
            wy = ay if dr else 1.0 - ay
            for dc in range(2):
                cc = c0 + dc
                if 0 <= cc < cols:
                    grid[r, cc] += value[k] * wy * (ax if dc else 1.0 - ax)


@numba.njit(cache=True, nogil=True)
def score_poses(
    px: np.ndarray,
    py: np.ndarray,
    weight: np.ndarray,
    grid: np.ndarray,
    free_grid: np.ndarray,
    origin_x: float,
    origin_y: float,
    resolution: float,
    poses: np.ndarray,
) -> np.ndarray:
    """The score of ``score_cube`` at each of ``poses`` ``(K, 3)``, the grids read between cell centres
    (bilinear), so that a pose can be refined within a cell."""
    rows, cols = grid.shape
    out = np.zeros(poses.shape[0])
    for p in range(poses.shape[0]):
        c, s = math.cos(poses[p, 2]), math.sin(poses[p, 2])
        total = 0.0
        for k in range(px.shape[0]):
            fx = (poses[p, 0] + c * px[k] - s * py[k] - origin_x) / resolution - 0.5
            fy = (poses[p, 1] + s * px[k] + c * py[k] - origin_y) / resolution - 0.5
            c0, r0 = int(math.floor(fx)), int(math.floor(fy))
            if r0 < 0 or c0 < 0 or r0 + 1 >= rows or c0 + 1 >= cols:
                continue
            ax, ay = fx - c0, fy - r0
            values = grid if weight[k] > 0 else free_grid
            top = (1.0 - ax) * values[r0 + 1, c0] + ax * values[r0 + 1, c0 + 1]
            bottom = (1.0 - ax) * values[r0, c0] + ax * values[r0, c0 + 1]
            total += weight[k] * ((1.0 - ay) * bottom + ay * top)
        out[p] = total
    return out
