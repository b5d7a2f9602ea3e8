"""The mapping engine: readings + grid + model -> layers, vectorised over chunks of readings.

Each reading touches only the cells of its cone up to ``min(r + delta, max_range)``
(DESIGN section 7). For a chunk of readings the engine lays out the bounding
box of every cone as one flat array of candidate cells, keeps those in the cone
and folds their supports into the grid in the fusion's encoded space.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .grid import GridSpec
from .models.base import SensorModel
from .poses import wrap
from .readings import Readings

CHUNK_CELLS = 1 << 20  # candidate cells per chunk: the engine's memory beyond the grid
BOX_STEP = 8  # cone boxes are padded to multiples of this many cells
MIN_PIECE_CELLS = 8  # radial pieces of a cone are at least this many cells long
PIECE_WIDTHS = 3.0  # ... and this many times as long as the cone is wide: a sonar cone stays whole
READINGS_PER_BLOCK = 100_000


@dataclass
class MapResult:
    grid: GridSpec
    layers: dict[str, np.ndarray]  # (rows, cols) float64, row 0 at the bottom
    observed: np.ndarray  # (rows, cols) bool: some reading's cone reached the cell
    readings_used: int
    skipped_invalid: int
    skipped_max_range: int
    cells_touched: int
    cell_updates: int  # (reading, cell) pairs folded in
    seconds: float

    @property
    def readings_skipped(self) -> int:
        return self.skipped_invalid + self.skipped_max_range


@dataclass(frozen=True)
class _Prepared:
    """Per-piece quantities the chunks need: each usable reading's cone cut into radial pieces.

    A long, narrow cone (a lidar beam, say) has a bounding box far larger than
    itself; cut into pieces a few times as long as the cone is wide, each
    piece's box stays close to the piece. A cell belongs to the piece whose ``[lo, hi)``
    holds its rho (the last piece closed), so no cell is counted twice.
    """

    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    r: np.ndarray
    half: np.ndarray
    reach: np.ndarray
    band_allowed: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    last: np.ndarray
    row0: np.ndarray
    col0: np.ndarray
    height: np.ndarray
    width: np.ndarray


def usable(readings: Readings, model: SensorModel) -> tuple[np.ndarray, int, int]:
    """Mask of readings the engine uses, and the counts skipped as invalid and as max-range."""
    valid = (
        readings.valid_mask()
        & np.isfinite(readings.x)
        & np.isfinite(readings.y)
        & np.isfinite(readings.theta)
        & np.isfinite(readings.fov)
        & (readings.fov > 0)
        & np.isfinite(readings.max_range)
        & (readings.max_range > 0)
    )
    keep = valid.copy()
    skipped_max = 0
    if model.params.max_range == "skip":
        at_max = valid & readings.max_range_mask()
        skipped_max = int(at_max.sum())
        keep &= ~at_max
    return keep, int((~valid).sum()), skipped_max


def cone_boxes(
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    half: np.ndarray,
    reach: np.ndarray,
    grid: GridSpec,
    inner: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Inclusive cell-index bounds (row0, row1, col0, col1) of the cells whose centres lie in the box of each
    sector, or of each annular sector from radius ``inner`` to ``reach``.

    The extremes of an annular sector are among its four corners and the outer
    arc's points at the cardinal directions it spans.
    """
    inner = np.zeros_like(reach) if inner is None else inner
    arc = np.stack([theta - half, theta + half], axis=1)
    cardinal = np.arange(4) * (np.pi / 2)
    inside = np.abs(wrap(cardinal[None, :] - theta[:, None])) <= half[:, None]
    angles = np.concatenate([arc, np.where(inside, cardinal[None, :], arc[:, :1])], axis=1)
    px = np.concatenate(
        [x[:, None] + inner[:, None] * np.cos(arc), x[:, None] + reach[:, None] * np.cos(angles)], axis=1
    )
    py = np.concatenate(
        [y[:, None] + inner[:, None] * np.sin(arc), y[:, None] + reach[:, None] * np.sin(angles)], axis=1
    )
    res = grid.resolution
    # A hair of slack so that rounding never drops a cell whose centre lies on the box edge.
    slack = 1e-9
    col0 = np.ceil((px.min(axis=1) - slack - grid.origin_x) / res - 0.5).astype(np.int64)
    col1 = np.floor((px.max(axis=1) + slack - grid.origin_x) / res - 0.5).astype(np.int64)
    row0 = np.ceil((py.min(axis=1) - slack - grid.origin_y) / res - 0.5).astype(np.int64)
    row1 = np.floor((py.max(axis=1) + slack - grid.origin_y) / res - 0.5).astype(np.int64)
    return (
        np.clip(row0, 0, grid.rows - 1),
        np.minimum(row1, grid.rows - 1),
        np.clip(col0, 0, grid.cols - 1),
        np.minimum(col1, grid.cols - 1),
    )


def _prepare(readings: Readings, keep: np.ndarray, model: SensorModel, grid: GridSpec) -> _Prepared:
    delta = model.params.delta
    r = readings.range[keep]
    max_range = readings.max_range[keep]
    half = readings.fov[keep] / 2
    reach = np.minimum(r + delta, max_range)
    band_allowed = ~((r >= max_range) & (model.params.max_range == "skip-occupied"))
    # Pieces a few times as long as the cone is wide at its far end, and no shorter than a few cells.
    width_far = 2 * reach * np.sin(np.minimum(half, np.pi / 2))
    piece = np.maximum(PIECE_WIDTHS * width_far, MIN_PIECE_CELLS * grid.resolution)
    pieces = np.maximum(1, np.ceil(reach / piece)).astype(np.int64)
    src = np.repeat(np.arange(len(r)), pieces)
    k = np.arange(len(src)) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    n = pieces[src]
    lo = reach[src] * k / n
    hi = reach[src] * (k + 1) / n
    x, y, theta = readings.x[keep][src], readings.y[keep][src], readings.theta[keep][src]
    row0, row1, col0, col1 = cone_boxes(x, y, theta, half[src], hi, grid, inner=lo)
    height = np.maximum(row1 - row0 + 1, 0)
    width = np.maximum(col1 - col0 + 1, 0)
    # A piece entirely off the grid gives an inverted box; clipping turns it into zero cells.
    off = (row1 < 0) | (col1 < 0) | (row0 > grid.rows - 1) | (col0 > grid.cols - 1)
    height[off] = 0
    width[off] = 0
    return _Prepared(
        x, y, theta, r[src], half[src], reach[src], band_allowed[src], lo, hi, k == n - 1, row0, col0, height, width
    )


def _groups(height: np.ndarray, width: np.ndarray, limit: int) -> list[tuple[int, int, np.ndarray]]:
    """Readings grouped by box size rounded up to ``BOX_STEP`` cells, in chunks of at most ``limit`` cells.

    Every reading of a group is laid out on the same padded ``(H, W)`` box, so a
    chunk is a dense ``(K, H, W)`` block computed by broadcasting.
    """
    live = np.flatnonzero((height > 0) & (width > 0))
    h = -(-height[live] // BOX_STEP) * BOX_STEP
    w = -(-width[live] // BOX_STEP) * BOX_STEP
    order = np.lexsort((w, h))
    live, h, w = live[order], h[order], w[order]
    starts = np.flatnonzero(np.diff(h, prepend=-1) | np.diff(w, prepend=-1))
    ends = np.append(starts[1:], len(live)) if len(starts) else starts
    groups = []
    for start, end in zip(starts.tolist(), ends.tolist(), strict=True):
        hh, ww = int(h[start]), int(w[start])
        per_chunk = max(1, limit // (hh * ww))
        for lo in range(start, end, per_chunk):
            groups.append((hh, ww, live[lo : min(end, lo + per_chunk)]))
    return groups


class MapAccumulator:
    """A map being built: fold readings in with :meth:`add` as they come, read it with :meth:`result`.

    The fused layers are kept in the fusion's encoded space (sums of log-odds or
    logs, or running minima), so adding readings in any batches gives the map
    that one call with all of them gives.
    """

    def __init__(self, grid: GridSpec, model: SensorModel, *, chunk_cells: int = CHUNK_CELLS) -> None:
        self.grid, self.model, self.chunk_cells = grid, model, chunk_cells
        self.acc = {name: np.full(grid.size, model.fusion.identity) for name in model.fused_layers}
        self.hits = np.zeros(grid.size, dtype=bool)
        self.readings_used = self.skipped_invalid = self.skipped_max_range = self.cell_updates = 0
        self.seconds = 0.0

    def add(self, readings: Readings, on_chunk: Callable[[int], None] | None = None) -> MapAccumulator:
        started = time.perf_counter()
        grid, model, fusion = self.grid, self.model, self.model.fusion
        keep, skipped_invalid, skipped_max = usable(readings, model)
        self.readings_used += int(keep.sum())
        self.skipped_invalid += skipped_invalid
        self.skipped_max_range += skipped_max
        prep = _prepare(readings, keep, model, grid)
        delta = model.params.delta
        res = grid.resolution
        cos_t, sin_t = np.cos(prep.theta), np.sin(prep.theta)
        # The dense pass only pre-selects cells, with a little slack; the exact
        # rho and phi of the survivors decide, as in the reference.
        reach2 = (prep.hi * (1 + 1e-9) + 1e-12) ** 2
        inner2 = np.maximum(prep.lo * (1 - 1e-9) - 1e-12, 0.0) ** 2
        wide = prep.half >= np.pi / 2 - 1e-3
        tan_half = np.tan(np.where(wide, 0.0, prep.half + 1e-7))
        for hh, ww, idx in _groups(prep.height, prep.width, self.chunk_cells):
            # Boxes are padded past the cone; keep them inside the grid by sliding
            # them back, so that every box cell is a real cell.
            hh, ww = min(hh, grid.rows), min(ww, grid.cols)
            row0 = np.minimum(prep.row0[idx], grid.rows - hh)
            col0 = np.minimum(prep.col0[idx], grid.cols - ww)
            cols = col0[:, None] + np.arange(ww)
            rows = row0[:, None] + np.arange(hh)
            dx = grid.origin_x + (cols + 0.5) * res - prep.x[idx, None]  # (K, W)
            dy = grid.origin_y + (rows + 0.5) * res - prep.y[idx, None]  # (K, H)
            c, s = cos_t[idx, None], sin_t[idx, None]
            along = (dx * c)[:, None, :] + (dy * s)[:, :, None]  # (K, H, W)
            across = (dy * c)[:, :, None] - (dx * s)[:, None, :]
            rho2 = (dx * dx)[:, None, :] + (dy * dy)[:, :, None]
            candidate = rho2 <= reach2[idx, None, None]
            # Any piece of a cut cone in this chunk? Whole cones need no radial bounds.
            split = bool((prep.lo[idx] > 0).any() or not prep.last[idx].all())
            if split:
                candidate &= rho2 >= inner2[idx, None, None]
            candidate &= (np.abs(across) <= along * tan_half[idx, None, None]) | wide[idx, None, None]
            picked = np.flatnonzero(candidate)
            k, rest = np.divmod(picked, hh * ww)
            h, w = np.divmod(rest, ww)
            which = idx[k]
            rho = np.sqrt(rho2.ravel()[picked])
            # |phi| straight from the cell's coordinates along and across the axis:
            # the same angle as wrap(atan2(dy, dx) - theta), without the wrap.
            phi = np.arctan2(np.abs(across.ravel()[picked]), along.ravel()[picked])
            at_sensor = rho == 0.0
            if at_sensor.any():
                # A cell centred on the sensor: DESIGN's atan2(0, 0) = 0 puts it at bearing -theta.
                phi[at_sensor] = np.abs(wrap(-prep.theta[which[at_sensor]]))
            r = prep.r[which]
            half = prep.half[which]
            free = rho < r - delta
            band = (np.abs(rho - r) <= delta) & prep.band_allowed[which]
            active = (phi <= half) & (rho <= prep.reach[which]) & (free | band)
            if split:
                active &= (rho >= prep.lo[which]) & ((rho < prep.hi[which]) | prep.last[which])
            flat = ((row0[k] + h) * grid.cols + col0[k] + w)[active]
            supports = model.support(rho[active], phi[active], r[active], half[active], free[active])
            for name, support in supports.items():
                term = fusion.encode(support)
                if fusion.reduce == "add":
                    self.acc[name] += np.bincount(flat, weights=term, minlength=grid.size)
                else:
                    np.minimum.at(self.acc[name], flat, term)
            self.hits[flat] = True
            self.cell_updates += len(flat)
            if on_chunk is not None:
                on_chunk(len(idx))
        self.seconds += time.perf_counter() - started
        return self

    def result(self, window: GridSpec | None = None) -> MapResult:
        """The map so far, on the whole grid or on ``window``, a block of the same cells."""
        grid = self.grid
        acc = {name: a.reshape(grid.shape) for name, a in self.acc.items()}
        hits = self.hits.reshape(grid.shape)
        if window is not None:
            offset = window.offset_in(grid)
            if offset is None:
                raise ValueError("window is not a block of the grid's cells")
            row0, col0 = offset
            block = (slice(row0, row0 + window.rows), slice(col0, col0 + window.cols))
            acc = {name: a[block] for name, a in acc.items()}
            hits = hits[block]
            grid = window
        fused = {name: self.model.fusion.decode(a) for name, a in acc.items()}
        return MapResult(
            grid=grid,
            layers=self.model.outputs(fused),
            observed=hits.copy(),
            readings_used=self.readings_used,
            skipped_invalid=self.skipped_invalid,
            skipped_max_range=self.skipped_max_range,
            cells_touched=int(hits.sum()),
            cell_updates=self.cell_updates,
            seconds=self.seconds,
        )


def build_map(
    readings: Readings,
    grid: GridSpec,
    model: SensorModel,
    *,
    chunk_cells: int = CHUNK_CELLS,
    on_chunk: Callable[[int], None] | None = None,
) -> MapResult:
    """Fold every usable reading into a map on ``grid`` with ``model``."""
    accumulator = MapAccumulator(grid, model, chunk_cells=chunk_cells)
    # Blocks of readings keep the per-piece arrays small for logs of millions of lidar beams.
    for start in range(0, max(len(readings), 1), READINGS_PER_BLOCK):
        accumulator.add(readings[start : start + READINGS_PER_BLOCK], on_chunk)
    return accumulator.result()
