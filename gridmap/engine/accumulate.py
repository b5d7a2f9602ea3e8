"""The mapping engine: prepared readings + theory -> layers.

The theory's geometry lists, chunk by chunk through the compiled kernels, the
cells of each reading's cone (or of its axis) split into free region and echo band;
the theory gives their supports as arrays, and the kernels fold them into the
layers in the fusion's encoded space. Order-free fusions fold every update in
reading order; scan-ordered fusions keep one update per cell per scan (echo
band first) and apply them scan by scan. A theory that maps all readings at
once (a whole-log mapper) is given them whole by :func:`build_map`.

The grid either is given (cells outside it are skipped) or grows with what
the readings reach, so that a recording can be mapped as it is decoded, and
:meth:`MapAccumulator.result` cuts it to the fitted grid.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..cells import kernels as K
from ..cells.geometry import Box, Region, reach_of
from ..errors import ParameterError
from ..grid import GridSpec
from ..models.base import Cells, Fusion, Theory, UpdateRule, WholeLogMapper
from .parallel import MIN_UPDATES_PER_JOB, fold_in_bands
from .policy import Counts, Prepared

CHUNK_UPDATES = 1 << 18  # updates per kernel call: the engine's memory beyond the grid (about 6 MB)
GROW_MARGIN = 4.0  # metres added around a growing grid, so that it seldom has to grow again
NO_SCAN = np.iinfo(np.int64).min  # a cell's stamp before any scan reached it


@dataclass
class MapResult:
    grid: GridSpec
    layers: dict[str, np.ndarray]  # output layers (rows, cols) float64, row 0 at the bottom
    observed: np.ndarray  # (rows, cols) bool: some reading's update reached the cell
    counts: Counts
    cells_touched: int
    cell_updates: int  # (reading, cell) updates applied
    seconds: float
    extent: tuple[float, float, float, float] | None = None  # what the readings reach, metres
    details: dict[str, Any] = field(default_factory=dict)  # a theory's own account (the manifest shows it)

    @property
    def readings_used(self) -> int:
        return self.counts.used

    @property
    def skipped_invalid(self) -> int:
        return self.counts.skipped_invalid

    @property
    def skipped_max_range(self) -> int:
        return self.counts.skipped_max_range

    @property
    def readings_skipped(self) -> int:
        return self.counts.skipped


def _union(a: tuple[float, ...] | None, b: tuple[float, ...] | None) -> tuple[float, float, float, float] | None:
    if a is None or b is None:
        return b if a is None else a  # type: ignore[return-value]
    return min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])


def fitted_grid(extent: tuple[float, float, float, float], resolution: float) -> GridSpec:
    """The cells the readings can touch, plus one cell all round."""
    res = resolution
    return GridSpec.around(extent[0] - res, extent[1] - res, extent[2] + res, extent[3] + res, res)


def _contains(grid: GridSpec, box: tuple[float, float, float, float]) -> bool:
    x0, y0, x1, y1 = grid.extent()
    return box[0] >= x0 and box[1] >= y0 and box[2] <= x1 and box[3] <= y1


def _values(support: Any) -> np.ndarray:
    return np.ascontiguousarray(support, dtype=np.float64)


class MapAccumulator:
    """A map being built: fold prepared readings in with :meth:`add`, read it with :meth:`result`.

    Fused layers are kept in the fusion's encoded space. With ``grid`` None the
    grid grows to hold what the readings reach. ``rows`` restricts the work to
    a band of rows of a given grid (for sharing one map between threads).
    """

    def __init__(
        self,
        theory: UpdateRule,
        grid: GridSpec | None = None,
        *,
        resolution: float | None = None,
        rows: tuple[int, int] | None = None,
        capacity: int = CHUNK_UPDATES,
        jobs: int = 1,
    ) -> None:
        if grid is None and resolution is None:
            raise ValueError("a growing grid needs its resolution")
        self.resolution = float(grid.resolution if grid is not None else resolution)  # type: ignore[arg-type]
        self.theory = theory
        self.fusion: Fusion = theory.fusion
        self.fixed = grid is not None
        self.rows = rows
        self.capacity = capacity
        self.jobs = jobs
        self.min_parallel_updates = 500_000.0  # smaller batches are folded by one thread (a thread costs ~0.3 ms)
        self.counts = Counts()
        self.extent: tuple[float, float, float, float] | None = None
        self.cell_updates = 0
        self.seconds = 0.0
        self.grid: GridSpec | None = None
        self.acc: dict[str, np.ndarray] = {}
        self.observed = np.zeros(0, dtype=np.uint8)
        self.stamp = np.zeros(0, dtype=np.int64)
        self._buffers: K.Buffers | None = None
        if grid is not None:
            self._regrid(grid)

    def sharing(self, rows: tuple[int, int]) -> MapAccumulator:
        """An accumulator that folds into this one's layers (as they are now), only rows ``rows[0]..rows[1]-1``."""
        assert self.grid is not None
        other = MapAccumulator(self.theory, None, resolution=self.resolution, rows=rows, capacity=self.capacity)
        other.fixed, other.grid = True, self.grid
        other.acc, other.observed, other.stamp = self.acc, self.observed, self.stamp
        return other

    # ---- storage -------------------------------------------------------------------

    def _regrid(self, grid: GridSpec) -> None:
        """Move the layers onto ``grid``, a grid on the same lattice holding the current one."""
        old, fusion = self.grid, self.fusion
        acc = {name: np.full(grid.size, fusion.identity(name)) for name in self.theory.layers}
        observed = np.zeros(grid.size, dtype=np.uint8)
        # Each cell's last scan. Users may number scans from any value, -1 included.
        stamp = np.full(grid.size, NO_SCAN, dtype=np.int64) if not fusion.order_free else self.stamp
        if old is not None:
            offset = old.offset_in(grid)
            assert offset is not None, "a growing grid keeps its lattice"
            block = np.s_[offset[0] : offset[0] + old.rows, offset[1] : offset[1] + old.cols]
            for name in acc:
                acc[name].reshape(grid.shape)[block] = self.acc[name].reshape(old.shape)
            observed.reshape(grid.shape)[block] = self.observed.reshape(old.shape)
            if not fusion.order_free:
                stamp.reshape(grid.shape)[block] = self.stamp.reshape(old.shape)
        self.grid, self.acc, self.observed, self.stamp = grid, acc, observed, stamp

    def _ensure(self, box: tuple[float, float, float, float]) -> None:
        # The fitted grid adds a cell all round the box: the grid must hold that too.
        edge = 2 * self.resolution
        box = (box[0] - edge, box[1] - edge, box[2] + edge, box[3] + edge)
        if self.grid is not None and _contains(self.grid, box):
            return
        base = self.grid.extent() if self.grid is not None else box
        span = max(base[2] - base[0], base[3] - base[1])
        margin = max(GROW_MARGIN, 0.25 * span)
        wanted = (box[0] - margin, box[1] - margin, box[2] + margin, box[3] + margin)
        res = self.resolution
        try:
            grid = GridSpec.around(*wanted, res) if self.grid is None else self.grid.union(wanted)
        except ParameterError:  # the margin would pass the size limit: grow to exactly what is needed
            grid = GridSpec.around(*box, res) if self.grid is None else self.grid.union(box)
        self._regrid(grid)

    def buffers(self, geometry: bool, capacity: int) -> K.Buffers:
        # An accumulator's theory is either cones or rays, so the geometry it asks for never changes.
        if self._buffers is None or self._buffers.capacity < capacity:
            self._buffers = K.Buffers(capacity, geometry)
        return self._buffers

    # ---- folding ---------------------------------------------------------------------

    def add(self, prepared: Prepared, counts: Counts | None = None) -> MapAccumulator:
        started = time.perf_counter()
        if counts is not None:
            self.counts += counts
        if len(prepared):
            d, reach = reach_of(self.theory, prepared, self.resolution)
            if not self.fixed:
                box = self.theory.geometry.extent(prepared, reach)
                if box is not None:  # None is the extent of no readings
                    self.extent = _union(self.extent, box)
                    self._ensure(box)
            if self.jobs > 1 and self.rows is None:
                fold_in_bands(self, prepared, d, reach)
            else:
                self.fold(prepared, d, reach)
        self.seconds += time.perf_counter() - started
        return self

    def fold(self, prepared: Prepared, d: np.ndarray, reach: np.ndarray) -> None:
        """Fold readings into the current grid (no growing): this accumulator's rows only."""
        assert self.grid is not None
        geometry = self.theory.geometry
        bound = geometry.cell_bound(prepared, reach, self.grid.resolution)
        batches, capacity = self._batches(prepared, bound)
        out = self.buffers(bool(self.theory.needs & {"rho", "phi"}), geometry.capacity(capacity, bound))
        for chunk in geometry.chunks(prepared, d, reach, batches, K.grid_tuple(self.grid, self.rows), out):
            assert self.fusion.order_free or chunk.whole, "a scan was cut between kernel calls"
            self._fold(prepared[chunk.batch], chunk.band_width, chunk.free, chunk.band)

    def _batches(self, p: Prepared, bound: np.ndarray) -> tuple[list[slice], int]:
        """Runs of readings for the kernel calls, and the buffer size they need. Scan-ordered
        fusions must not cut a scan between calls, so their runs are whole scans that fit."""
        if self.fusion.order_free:
            return [slice(0, len(p))], self.capacity
        starts = np.flatnonzero(np.diff(p.scan, prepend=p.scan[0] - 1))
        per_scan = np.add.reduceat(bound, starts)
        capacity = max(self.capacity, int(per_scan.max()) + 16)
        batches: list[slice] = []
        lo, total = 0, 0.0
        for start, size in zip(starts.tolist(), per_scan.tolist(), strict=True):
            if total and total + size > capacity:
                batches.append(slice(lo, start))
                lo, total = start, 0.0
            total += size
        batches.append(slice(lo, len(p)))
        return batches, capacity

    def _cells(self, p: Prepared, d: np.ndarray, region: Region) -> Cells:
        needs = self.theory.needs
        idx = region.readings
        return Cells(
            rho=region.rho if "rho" in needs else None,
            phi=region.phi if "phi" in needs else None,
            r=p.r[idx] if "r" in needs else None,
            half=p.half[idx] if "half" in needs else None,
            miss=p.miss[idx] if "miss" in needs else None,
            band=d[idx] if "band" in needs else None,
        )

    def _fold(self, p: Prepared, d: np.ndarray, free: Region, band: Region) -> None:
        theory, fusion = self.theory, self.fusion
        if not fusion.order_free:
            self._apply_scans(p, d, free, band)
            return
        supports_free = theory.free(self._cells(p, d, free)) if len(free.cells) else {}
        supports_band = theory.echo(self._cells(p, d, band)) if len(band.cells) else {}
        empty = np.zeros(0)
        for name in theory.layers:
            if name not in supports_free and name not in supports_band:
                continue
            terms = []
            for region, supports in ((free, supports_free), (band, supports_band)):
                if name in supports:
                    value = fusion.encode(supports[name])
                    terms.append(
                        (region, empty, float(value)) if np.ndim(value) == 0 else (region, _values(value), 0.0)
                    )
                else:  # the layer keeps its value in this region: fold nothing there
                    terms.append((Region(region.cells[:0], region.readings[:0], None, None), empty, 0.0))
            (fr, ft, fc), (br, bt, bc) = terms
            K.fold(
                self.acc[name],
                free_cells=fr.cells,
                free_readings=fr.readings,
                free_terms=ft,
                free_constant=fc,
                band_cells=br.cells,
                band_readings=br.readings,
                band_terms=bt,
                band_constant=bc,
                minimum=fusion.kind == "min",
                observed=self.observed,
            )
        self.cell_updates += len(free.cells) + len(band.cells)

    def _apply_scans(self, p: Prepared, d: np.ndarray, free: Region, band: Region) -> None:
        """One update per cell per scan (band first), applied in rounds of distinct cells, scan order kept."""
        keep_band, keep_free = K.scan_winners(free.cells, free.readings, band.cells, band.readings, p.scan, self.stamp)
        won_free, won_band = free.select(keep_free), band.select(keep_band)
        theory, fusion = self.theory, self.fusion
        parts = []
        for region, rule in ((won_band, theory.echo), (won_free, theory.free)):
            if len(region.cells):
                supports = rule(self._cells(p, d, region))
                parts.append(
                    (
                        region,
                        {
                            k: np.broadcast_to(np.asarray(v, np.float64), region.cells.shape)
                            for k, v in supports.items()
                        },
                    )
                )
        if not parts:
            return
        cells = np.concatenate([r.cells for r, _ in parts])
        scans = np.concatenate([p.scan[r.readings] for r, _ in parts])
        layers = sorted({k for _, s in parts for k in s})
        supports = {k: np.concatenate([s.get(k, np.full(r.cells.shape, np.nan)) for r, s in parts]) for k in layers}
        # Rank of each update among the updates of its cell, in scan order: round k applies every cell's k-th.
        order = np.lexsort((scans, cells))
        sorted_cells = cells[order]
        first = np.flatnonzero(np.diff(sorted_cells, prepend=-1))
        rank = np.empty(len(cells), dtype=np.int64)
        rank[order] = np.arange(len(cells)) - np.repeat(first, np.diff(np.append(first, len(cells))))
        by_round = np.argsort(rank, kind="stable")
        bounds = np.searchsorted(rank[by_round], np.arange(rank.max() + 2))
        assert fusion.apply is not None
        for k in range(len(bounds) - 1):
            sel = by_round[bounds[k] : bounds[k + 1]]
            if not len(sel):
                continue
            c = cells[sel]
            state = {name: self.acc[name][c] for name in theory.layers}
            new = fusion.apply(state, {name: supports[name][sel] for name in layers})
            for name, values in new.items():
                self.acc[name][c] = values
        K.mark(self.observed, cells.astype(np.int32))
        self.cell_updates += len(cells)

    # ---- moving between processes --------------------------------------------------------

    def state(self) -> dict[str, Any]:
        """Everything :meth:`merged` needs, as plain values and arrays (for another process)."""
        g = self.grid
        return {
            "grid": None if g is None else (g.origin_x, g.origin_y, g.resolution, g.rows, g.cols),
            "fixed": self.fixed,
            "acc": self.acc,
            "observed": self.observed,
            "counts": vars(self.counts),
            "extent": self.extent,
            "cell_updates": self.cell_updates,
            "seconds": self.seconds,
        }

    @classmethod
    def merged(cls, theory: UpdateRule, resolution: float, states: list[dict[str, Any]]) -> MapAccumulator:
        """One map of the readings of several accumulators (each a :meth:`state`) of an order-free
        fusion: encoded layers added (less the prior each one started from) or minimised, cell by cell."""
        if not theory.fusion.order_free:
            raise ValueError("only order-free fusions merge")
        out = cls(theory, None, resolution=resolution)
        grids = [GridSpec(*s["grid"]) for s in states if s["grid"] is not None]
        for s in states:
            out.counts += Counts(**s["counts"])
            out.extent = _union(out.extent, s["extent"])
            out.cell_updates += s["cell_updates"]
            out.seconds += s["seconds"]
        if not grids:
            return out
        if all(s["fixed"] for s in states if s["grid"] is not None):
            out.fixed, union = True, grids[0]
        else:
            boxes = [g.extent() for g in grids]
            union = GridSpec.around(
                min(b[0] for b in boxes),
                min(b[1] for b in boxes),
                max(b[2] for b in boxes),
                max(b[3] for b in boxes),
                resolution,
            ).snapped_to(grids[0])
        out._regrid(union)
        fusion = out.fusion
        for s, g in zip([s for s in states if s["grid"] is not None], grids, strict=True):
            offset = g.offset_in(union)
            assert offset is not None, "slices share the lattice of their resolution"
            block = np.s_[offset[0] : offset[0] + g.rows, offset[1] : offset[1] + g.cols]
            for name, values in s["acc"].items():
                target = out.acc[name].reshape(union.shape)
                part = values.reshape(g.shape)
                if fusion.kind == "min":
                    target[block] = np.minimum(target[block], part)
                else:
                    target[block] += part - fusion.identity(name)
            out.observed.reshape(union.shape)[block] |= s["observed"].reshape(g.shape)
        return out

    # ---- reading out ----------------------------------------------------------------------

    def fitted(self) -> GridSpec | None:
        """The grid fitted to what the readings reach (None before any reading)."""
        if self.extent is None:
            return None
        grid = fitted_grid(self.extent, self.resolution)
        return grid.snapped_to(self.grid) if self.grid is not None else grid

    def result(self, window: GridSpec | None = None) -> MapResult:
        """The map so far, on the whole grid or on ``window``, a block of the same cells
        (a growing grid is cut to :meth:`fitted` unless a window is given)."""
        grid = self.grid
        if grid is None:
            raise ValueError("no readings reached the grid")
        if window is None and not self.fixed:
            window = self.fitted()
        acc = {name: a.reshape(grid.shape) for name, a in self.acc.items()}
        observed = self.observed.reshape(grid.shape).astype(bool)
        if window is not None and window != grid:
            offset = window.offset_in(grid)
            if offset is None:
                raise ValueError("window is not a block of the grid's cells")
            block = np.s_[offset[0] : offset[0] + window.rows, offset[1] : offset[1] + window.cols]
            acc = {name: a[block] for name, a in acc.items()}
            observed = observed[block]
            grid = window
        fused = {name: self.fusion.decode(a) for name, a in acc.items()}
        return MapResult(
            grid=grid,
            layers=self.theory.outputs(fused),
            observed=observed.copy(),
            counts=Counts(**vars(self.counts)),
            cells_touched=int(observed.sum()),
            cell_updates=self.cell_updates,
            seconds=self.seconds,
            extent=self.extent,
        )


def extent_of(theory: Theory, prepared: Prepared, resolution: float) -> Box | None:
    """The box holding every cell the readings can update under ``theory`` (None for no readings)."""
    if isinstance(theory, WholeLogMapper):
        return theory.extent(prepared, resolution)
    _, reach = reach_of(theory, prepared, resolution)
    return theory.geometry.extent(prepared, reach)


def build_map(
    prepared: Prepared,
    grid: GridSpec | None,
    theory: Theory,
    *,
    counts: Counts | None = None,
    resolution: float = 0.1,
    capacity: int = CHUNK_UPDATES,
    jobs: int = 1,
    on_iteration: Callable[[int, float], None] | None = None,
) -> MapResult:
    """Map every prepared reading with ``theory``, on ``grid`` or on the fitted grid: an update rule's
    readings are folded in (``jobs`` threads share the rows of large batches), a whole-log mapper is
    given them whole (and tells ``on_iteration`` of its passes)."""
    if isinstance(theory, WholeLogMapper):
        if grid is None:
            extent = extent_of(theory, prepared, resolution)
            if extent is None:
                raise ValueError("no readings to map")
            grid = fitted_grid(extent, resolution)
        return theory.map(prepared, grid, counts=counts, on_iteration=on_iteration)
    accumulator = MapAccumulator(theory, grid, resolution=resolution, capacity=capacity, jobs=jobs)
    accumulator.add(prepared, counts)
    if accumulator.grid is None:
        raise ValueError("no readings to map")
    return accumulator.result()


def map_in_rows(
    prepared: Prepared,
    grid: GridSpec,
    theory: UpdateRule,
    *,
    counts: Counts | None = None,
    jobs: int = 1,
    min_updates: float = 2 * MIN_UPDATES_PER_JOB,
) -> MapResult:
    """The map of ``prepared`` on ``grid``, computed by up to ``jobs`` threads on bands of rows
    (when the work is at least ``min_updates`` expected cell updates)."""
    accumulator = MapAccumulator(theory, grid, jobs=jobs)
    accumulator.min_parallel_updates = min_updates
    return accumulator.add(prepared, counts).result()
