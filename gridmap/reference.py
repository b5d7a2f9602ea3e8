"""The naive reference mapper, shaped like the course's base code.

For every reading and every cell of the square window around the sensor
(half side: the max range), compute rho and phi, ask the theory for the
cell's support and fuse it into the cell: one Python call per cell, in
reading order. Scan-ordered fusions collect, per scan, the first echo-band
support of each cell (else its first free one) and apply them when the scan
ends. Ray theories walk each reading's axis cell by cell.

It is the oracle the engine is tested against (to 1e-9) and the benchmark's
baseline, and shares no code with the engine beyond the theory's support
rules and the fusion's plain ``combine``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .cells.geometry import RAY
from .engine.policy import Prepared
from .grid import GridSpec
from .models.base import Cells, UpdateRule


def _centres(grid: GridSpec) -> tuple[list[float], list[float]]:
    res = grid.resolution
    if grid.aligned:
        kx, ky = grid.lattice
        return [(kx + c + 0.5) * res for c in range(grid.cols)], [(ky + r + 0.5) * res for r in range(grid.rows)]
    return (
        [grid.origin_x + (c + 0.5) * res for c in range(grid.cols)],
        [grid.origin_y + (r + 0.5) * res for r in range(grid.rows)],
    )


def ray_walk(
    grid: GridSpec, sx: float, sy: float, ex: float, ey: float
) -> tuple[list[tuple[int, int]], tuple[int, int]]:
    """Lattice cells (col, row) a segment passes through before its end cell, and the end cell,
    walked as OctoMap's computeRayKeys does (Amanatides and Woo, 1987)."""
    res = grid.resolution

    def index(v: float, axis: int) -> int:
        if grid.aligned:
            return math.floor(v / res) - grid.lattice[axis]
        return math.floor((v - (grid.origin_y if axis else grid.origin_x)) / res)

    kx, ky = index(sx, 0), index(sy, 1)
    end = (index(ex, 0), index(ey, 1))
    if (kx, ky) == end:
        return [], end
    dx, dy = ex - sx, ey - sy
    length = math.sqrt(dx * dx + dy * dy)
    ux, uy = dx / length, dy / length
    step_x = 1 if ux > 0 else (-1 if ux < 0 else 0)
    step_y = 1 if uy > 0 else (-1 if uy < 0 else 0)

    t_max_x = t_max_y = t_delta_x = t_delta_y = math.inf
    if step_x:
        cx = (grid.lattice[0] + kx + 0.5) * res if grid.aligned else grid.origin_x + (kx + 0.5) * res
        t_max_x = (cx + step_x * res * 0.5 - sx) / ux
        t_delta_x = res / abs(ux)
    if step_y:
        cy = (grid.lattice[1] + ky + 0.5) * res if grid.aligned else grid.origin_y + (ky + 0.5) * res
        t_max_y = (cy + step_y * res * 0.5 - sy) / uy
        t_delta_y = res / abs(uy)
    cells = []
    while True:
        cells.append((kx, ky))
        if t_max_x < t_max_y:
            kx += step_x
            t_max_x += t_delta_x
        else:
            ky += step_y
            t_max_y += t_delta_y
        if (kx, ky) == end or min(t_max_x, t_max_y) > length:
            break
    return cells, end


def reference_map(prepared: Prepared, grid: GridSpec, theory: UpdateRule) -> dict[str, np.ndarray]:
    """Output layers ``(rows, cols)``, computed one cell at a time in reading order."""
    fusion = theory.fusion
    # The fused state as the fusion's combine rule keeps it (for most fusions the prior itself).
    start = {name: float(fusion.decode(np.float64(fusion.identity(name)))) for name in theory.layers}
    state = [[dict(start) for _ in range(grid.cols)] for _ in range(grid.rows)]
    xs, ys = _centres(grid)
    res = grid.resolution
    scan_ordered = not fusion.order_free
    pending: dict[tuple[int, int], tuple[bool, Any]] = {}
    current_scan = None

    def flush() -> None:
        for (row, col), (_band, support) in pending.items():
            state[row][col] = fusion.combine(state[row][col], support)
        pending.clear()

    def offer(row: int, col: int, band: bool, support: Any) -> None:
        if not scan_ordered:
            state[row][col] = fusion.combine(state[row][col], support)
            return
        held = pending.get((row, col))
        if held is None or (band and not held[0]):
            pending[(row, col)] = (band, support)

    for i in range(len(prepared)):
        sx, sy, th = float(prepared.x[i]), float(prepared.y[i]), float(prepared.theta[i])
        half, r, max_range = float(prepared.half[i]), float(prepared.r[i]), float(prepared.max_range[i])
        miss = bool(prepared.miss[i])
        scan = int(prepared.scan[i])
        if scan_ordered and scan != current_scan:
            flush()
            current_scan = scan
        d = float(theory.band(r, res))
        if theory.geometry is RAY:
            walked, (ecol, erow) = ray_walk(grid, sx, sy, sx + r * math.cos(th), sy + r * math.sin(th))
            cell = Cells(r=r, half=half, miss=miss, band=d)
            if not miss and 0 <= erow < grid.rows and 0 <= ecol < grid.cols:
                offer(erow, ecol, True, theory.echo(cell))
            for col, row in walked:
                if 0 <= row < grid.rows and 0 <= col < grid.cols:
                    offer(row, col, False, theory.free(cell))
            continue
        reach = r if miss else min(r + d, max_range)
        col_lo = max(0, math.floor((sx - max_range - grid.origin_x) / res))
        col_hi = min(grid.cols - 1, math.floor((sx + max_range - grid.origin_x) / res))
        row_lo = max(0, math.floor((sy - max_range - grid.origin_y) / res))
        row_hi = min(grid.rows - 1, math.floor((sy + max_range - grid.origin_y) / res))
        for row in range(row_lo, row_hi + 1):
            dy = ys[row] - sy
            for col in range(col_lo, col_hi + 1):
                dx = xs[col] - sx
                rho = math.sqrt(dx * dx + dy * dy)
                phi = abs((math.atan2(dy, dx) - th + math.pi) % (2 * math.pi) - math.pi)
                if phi > half or rho > reach:
                    continue
                cell = Cells(rho=rho, phi=phi, r=r, half=half, miss=miss, band=d)
                if rho < r - d:
                    offer(row, col, False, theory.free(cell))
                elif not miss and abs(rho - r) <= d:
                    offer(row, col, True, theory.echo(cell))
    flush()
    fused = {
        name: np.array([[cell[name] for cell in row] for row in state], dtype=np.float64) for name in theory.layers
    }
    return theory.outputs(fused)
