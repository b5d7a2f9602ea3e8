"""The naive reference mapper, shaped like the course's base code.

For every reading and every cell of the square window around the sensor
(half side: the max range), compute rho and phi, ask the model for the
cell's support and fuse it into the cell: one Python call per cell. It is the
oracle the engine is tested against (to 1e-9) and the benchmark's baseline,
and shares no code with the engine beyond the model's scalar support rule.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .grid import GridSpec
from .models.base import SensorModel
from .readings import Readings


def reference_support(
    model: SensorModel, rho: float, phi: float, r: float, half: float, reach: float, band_allowed: bool
) -> Mapping[str, float]:
    """The support of one cell: the model's rule inside the cone's regions, the prior elsewhere."""
    delta = model.params.delta
    if abs(phi) <= half and rho <= reach:
        if rho < r - delta:
            return model.support_scalar(rho, phi, r, half, True)
        if abs(rho - r) <= delta and band_allowed:
            return model.support_scalar(rho, phi, r, half, False)
    return {name: model.fusion.prior for name in model.fused_layers}


def reference_map(readings: Readings, grid: GridSpec, model: SensorModel) -> dict[str, np.ndarray]:
    """Output layers ``(rows, cols)``, computed one cell at a time in reading order."""
    fusion = model.fusion
    fused = {name: [[fusion.prior] * grid.cols for _ in range(grid.rows)] for name in model.fused_layers}
    delta = model.params.delta
    mode = model.params.max_range
    res = grid.resolution
    for i in range(len(readings)):
        r = float(readings.range[i])
        max_range = float(readings.max_range[i])
        sx, sy, th = float(readings.x[i]), float(readings.y[i]), float(readings.theta[i])
        fov = float(readings.fov[i])
        if not (math.isfinite(r) and r > 0 and all(map(math.isfinite, (sx, sy, th, fov, max_range)))):
            continue
        if fov <= 0 or max_range <= 0:
            continue
        at_max = r >= max_range
        if at_max and mode == "skip":
            continue
        band_allowed = not (at_max and mode == "skip-occupied")
        half = fov / 2
        reach = min(r + delta, max_range)
        col_lo = max(0, int(math.floor((sx - max_range - grid.origin_x) / res)))
        col_hi = min(grid.cols - 1, int(math.floor((sx + max_range - grid.origin_x) / res)))
        row_lo = max(0, int(math.floor((sy - max_range - grid.origin_y) / res)))
        row_hi = min(grid.rows - 1, int(math.floor((sy + max_range - grid.origin_y) / res)))
        for row in range(row_lo, row_hi + 1):
            cy = grid.origin_y + (row + 0.5) * res
            for col in range(col_lo, col_hi + 1):
                cx = grid.origin_x + (col + 0.5) * res
                rho = math.hypot(cx - sx, cy - sy)
                phi = (math.atan2(cy - sy, cx - sx) - th + math.pi) % (2 * math.pi) - math.pi
                support = reference_support(model, rho, phi, r, half, reach, band_allowed)
                for name, s in support.items():
                    fused[name][row][col] = fusion.combine(fused[name][row][col], s)
    return model.outputs({name: np.array(v, dtype=np.float64) for name, v in fused.items()})
