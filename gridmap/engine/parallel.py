"""All cores for one big log: the rows of one grid shared between threads.

Each thread folds every reading into its own band of rows of the same
layers (the kernels release the GIL), so no cell is touched by two threads,
each cell sees its updates in the same order as with one thread, and the
map is the same to the bit, for every fusion, order-free or not.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

import numpy as np

from ..cells.geometry import reach_of
from ..grid import GridSpec
from ..models.base import UpdateRule
from .policy import Prepared

if TYPE_CHECKING:
    from .accumulate import MapAccumulator

MIN_UPDATES_PER_JOB = 250_000  # below this a second thread costs more than it saves


def expected_updates(prepared: Prepared, theory: UpdateRule, resolution: float) -> float:
    """About how many cell updates the readings make (the kernels' own bound, a little above the
    count: thin laser beams touch a cell per row or column they cross, not their area)."""
    _, reach = reach_of(theory, prepared, resolution)
    return float(theory.geometry.cell_bound(prepared, reach, resolution).sum())


def row_bands(prepared: Prepared, grid: GridSpec, theory: UpdateRule, jobs: int) -> list[tuple[int, int]]:
    """``jobs`` bands of rows with about the same expected work each."""
    _, reach = reach_of(theory, prepared, grid.resolution)
    res = grid.resolution
    y0 = grid.origin_y
    lo = np.clip(np.floor((prepared.y - reach - y0) / res), 0, grid.rows - 1).astype(np.int64)
    hi = np.clip(np.floor((prepared.y + reach - y0) / res), 0, grid.rows - 1).astype(np.int64)
    weight = np.minimum(prepared.half, np.pi) * reach**2 / np.maximum(hi - lo + 1, 1) + 1e-9
    per_row = np.zeros(grid.rows + 1)
    np.add.at(per_row, lo, weight)
    np.add.at(per_row, hi + 1, -weight)
    work = np.cumsum(per_row[:-1])
    total = np.cumsum(work)
    cuts = [0]
    for k in range(1, jobs):
        cuts.append(int(np.searchsorted(total, total[-1] * k / jobs)))
    cuts.append(grid.rows)
    cuts = sorted(set(cuts))
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]


def fold_in_bands(accumulator: MapAccumulator, prepared: Prepared, d: np.ndarray, reach: np.ndarray) -> None:
    """Fold a batch into ``accumulator``'s current grid with its ``jobs`` threads, one band of rows each."""
    grid = accumulator.grid
    assert grid is not None
    if expected_updates(prepared, accumulator.theory, grid.resolution) < accumulator.min_parallel_updates:
        accumulator.fold(prepared, d, reach)
        return
    workers = [accumulator.sharing(band) for band in row_bands(prepared, grid, accumulator.theory, accumulator.jobs)]
    with ThreadPoolExecutor(len(workers)) as pool:
        list(pool.map(lambda w: w.fold(prepared, d, reach), workers))
    accumulator.cell_updates += sum(w.cell_updates for w in workers)
