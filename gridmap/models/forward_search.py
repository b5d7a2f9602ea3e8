"""The forward model's MAP search, compiled (numba), behind a wrapper that checks the lists first.

Each reading i lists the cells of its cone sorted by distance (``r_cell``, ``r_rho``, and
``r_bin``: the incidence bin of the cell, from its bearing off the axis) in
``r_ptr[i]..r_ptr[i+1]``; each cell c lists where it sits in those lists (``c_pos``) in
``c_ptr[c]..c_ptr[c+1]``, with the reading (``c_read``). ``f1[i]`` is the position of reading i's
first occupied cell (``r_ptr[i+1]``: none), ``k1[i]`` how many occupied cells lie within ``band``
behind it (itself included: the surface that can return the echo), and ``cur[i]`` the
log-likelihood of the reading's measurement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

BINS = 3  # incidence bins of q
SWEEP, GAINS, RECOMPUTE = 0, 1, 2  # what a call does (see forward_sweep)


@dataclass(frozen=True)
class SensorModel:
    """The mixture as the search takes it."""

    log_miss: tuple[float, float, float]  # log(1 - q) per bin: a reflecting cell returns no echo
    w_short: float
    norm: float  # 1 / (sigma sqrt(2 pi))
    sigma: float
    band: float
    line: float  # log-prior gain of each three occupied cells in a row (walls are lines)


@numba.njit(cache=True, inline="always")
def _ll(log_miss, w_short, norm, sigma, r_bin, r_rho, z, is_max, inv_m, i, f, k):
    """The log-likelihood of reading i when its first occupied cell is at position f with k occupied
    cells in its band: the echo comes back with probability 1 - (1 - q)^k."""
    silent = math.exp(float(k) * log_miss[r_bin[f]]) if k > 0 else 1.0
    if is_max[i]:
        return math.log(1.0 - w_short) + (float(k) * log_miss[r_bin[f]] if k > 0 else 0.0)
    density = w_short * inv_m[i]
    if k > 0:
        e = (z[i] - r_rho[f]) / sigma
        density += (1.0 - w_short) * (1.0 - silent) * norm * math.exp(-0.5 * e * e)
    return math.log(density)


@numba.njit(cache=True, inline="always")
def _band_count(r_ptr, r_cell, r_rho, occ, band, i, f, skip):
    """Occupied cells of reading i from position f to ``band`` behind it, not counting cell ``skip``."""
    count = 0
    end = r_ptr[i + 1]
    limit = r_rho[f] + band
    k = f
    while k < end and r_rho[k] <= limit:
        if occ[r_cell[k]] and r_cell[k] != skip:
            count += 1
        k += 1
    return count


@numba.njit(cache=True, inline="always")
def _next_hit(r_ptr, r_cell, occ, i, pos):
    k = pos + 1
    while k < r_ptr[i + 1] and not occ[r_cell[k]]:
        k += 1
    return k


@numba.njit(cache=True, inline="always")
def _after_flip(r_ptr, r_cell, r_rho, occ, f1, k1, band, i, pos, c, now):
    """Reading i's first hit and band count after cell c, at position pos, flips to ``now``."""
    first = f1[i]
    end = r_ptr[i + 1]
    f = first
    k = k1[i]
    if now:
        if pos < first:
            f = pos
            k = _band_count(r_ptr, r_cell, r_rho, occ, band, i, pos, c) + 1
        elif first < end and r_rho[pos] <= r_rho[first] + band:
            k += 1
    elif pos == first:
        nxt = _next_hit(r_ptr, r_cell, occ, i, pos)
        f = nxt
        k = _band_count(r_ptr, r_cell, r_rho, occ, band, i, nxt, c) if nxt < end else 0
    elif first < end and pos > first and r_rho[pos] <= r_rho[first] + band:
        k -= 1
    return f, k


@numba.njit(cache=True, inline="always")
def _occupied_at(occ, rows, cols, row, col):
    return 0 <= row < rows and 0 <= col < cols and occ[row * cols + col] != 0


@numba.njit(cache=True, inline="always")
def _lines_through(occ, rows, cols, c):
    """How many rows of three occupied cells (along a row, a column or a diagonal) cell c would
    complete: as their middle, or as one of their ends."""
    row = c // cols
    col = c % cols
    count = 0
    for k in range(8):
        dr = (0, 1, 1, 1, 0, -1, -1, -1)[k]
        dc = (1, 1, 0, -1, -1, -1, 0, 1)[k]
        if not _occupied_at(occ, rows, cols, row + dr, col + dc):
            continue
        count += _occupied_at(occ, rows, cols, row + 2 * dr, col + 2 * dc)
        if k < 4:
            count += _occupied_at(occ, rows, cols, row - dr, col - dc)
    return count


@numba.njit(cache=True, nogil=True)
def _sweep(
    r_ptr, r_cell, r_rho, r_bin, c_ptr, c_read, c_pos, z, is_max, inv_m, occ, f1, k1, cur, gains, prior,
    log_miss, w_short, norm, sigma, band, line, rows, cols, mode,
):  # fmt: skip
    readings = r_ptr.shape[0] - 1
    cells = c_ptr.shape[0] - 1
    flips = 0
    if mode == RECOMPUTE:
        for i in range(readings):
            f = r_ptr[i]
            while f < r_ptr[i + 1] and not occ[r_cell[f]]:
                f += 1
            f1[i] = f
            k1[i] = _band_count(r_ptr, r_cell, r_rho, occ, band, i, f, -1) if f < r_ptr[i + 1] else 0
            cur[i] = _ll(log_miss, w_short, norm, sigma, r_bin, r_rho, z, is_max, inv_m, i, f, k1[i])
        return 0
    for c in range(cells):
        if c_ptr[c + 1] == c_ptr[c]:
            if mode == GAINS:
                gains[c] = 0.0
            continue
        # The change of the log-posterior if cell c flips; in a sweep, flip it when that is a gain.
        own = prior[c] + (line * _lines_through(occ, rows, cols, c) if line != 0 else 0.0)
        now = occ[c] == 0
        gain = own if now else -own
        for j in range(c_ptr[c], c_ptr[c + 1]):
            i = c_read[j]
            f, k = _after_flip(r_ptr, r_cell, r_rho, occ, f1, k1, band, i, c_pos[j], c, now)
            if f != f1[i] or k != k1[i]:
                gain += _ll(log_miss, w_short, norm, sigma, r_bin, r_rho, z, is_max, inv_m, i, f, k) - cur[i]
        if mode == GAINS:
            gains[c] = gain
            continue
        if not (gain > 0):
            continue
        for j in range(c_ptr[c], c_ptr[c + 1]):
            i = c_read[j]
            f, k = _after_flip(r_ptr, r_cell, r_rho, occ, f1, k1, band, i, c_pos[j], c, now)
            if f != f1[i] or k != k1[i]:
                f1[i] = f
                k1[i] = k
                cur[i] = _ll(log_miss, w_short, norm, sigma, r_bin, r_rho, z, is_max, inv_m, i, f, k)
        occ[c] = 1 if now else 0
        flips += 1
    return flips


@numba.njit(cache=True, nogil=True)
def _consistent(r_ptr, r_cell, r_bin, c_ptr, c_read, c_pos) -> bool:
    readings = r_ptr.shape[0] - 1
    cells = c_ptr.shape[0] - 1
    pairs = r_cell.shape[0]
    if r_ptr[0] != 0 or r_ptr[readings] != pairs or c_ptr[0] != 0 or c_ptr[cells] != pairs:
        return False
    for i in range(readings):
        if r_ptr[i + 1] < r_ptr[i]:
            return False
    for c in range(cells):
        if c_ptr[c + 1] < c_ptr[c]:
            return False
    for k in range(pairs):
        i = c_read[k]
        if r_cell[k] < 0 or r_cell[k] >= cells or r_bin[k] >= BINS or i < 0 or i >= readings:
            return False
        if c_pos[k] < r_ptr[i] or c_pos[k] >= r_ptr[i + 1]:
            return False
    for c in range(cells):  # each pair points back at its own cell
        for k in range(c_ptr[c], c_ptr[c + 1]):
            if r_cell[c_pos[k]] != c:
                return False
    return True


def forward_sweep(
    lists: tuple[np.ndarray, ...],
    *,
    z: np.ndarray,
    is_max: np.ndarray,
    inv_m: np.ndarray,
    occ: np.ndarray,
    f1: np.ndarray,
    k1: np.ndarray,
    cur: np.ndarray,
    prior: np.ndarray,
    model: SensorModel,
    shape: tuple[int, int],
    mode: int,
    gains: np.ndarray | None = None,
) -> int:
    """``mode`` SWEEP: one sweep of coordinate ascent over the cells in order (each flip that raises
    the log-posterior is made at once); returns the flips. GAINS: ``gains[c]`` = the change of
    flipping c alone, nothing flipped. RECOMPUTE: ``f1``, ``k1`` and ``cur`` from the map.
    ``lists``: r_ptr, r_cell, r_rho, r_bin, c_ptr, c_read, c_pos (the search's Lists)."""
    r_ptr, r_cell, r_rho, r_bin, c_ptr, c_read, c_pos = lists
    readings, cells, pairs = len(r_ptr) - 1, len(c_ptr) - 1, len(r_cell)
    expected = (
        (r_ptr, np.int64, readings + 1), (r_cell, np.int32, pairs), (r_rho, np.float64, pairs),
        (r_bin, np.uint8, pairs), (c_ptr, np.int64, cells + 1), (c_read, np.int32, pairs), (c_pos, np.int64, pairs),
        (z, np.float64, readings), (is_max, np.uint8, readings), (inv_m, np.float64, readings),
        (occ, np.uint8, cells), (f1, np.int64, readings), (k1, np.int64, readings), (cur, np.float64, readings),
        (prior, np.float64, cells),
    )  # fmt: skip
    for array, dtype, n in expected:
        if array.dtype != dtype or array.ndim != 1 or not array.flags.c_contiguous or len(array) != n:
            raise ValueError("forward_sweep: inconsistent lists or state")
    if gains is None:
        gains = np.zeros(cells if mode == GAINS else 0)
    rows, cols = shape
    if (
        readings < 0
        or cells < 0
        or rows * cols != cells
        or mode not in (SWEEP, GAINS, RECOMPUTE)
        or (mode == GAINS and (gains.dtype != np.float64 or len(gains) != cells))
        or not model.sigma > 0
        or not model.band >= 0
        or not all(m <= 0 for m in model.log_miss)
        or not _consistent(r_ptr, r_cell, r_bin, c_ptr, c_read, c_pos)
    ):
        raise ValueError("forward_sweep: inconsistent lists, state or parameters")
    log_miss = np.array(model.log_miss, dtype=np.float64)
    flips = _sweep(
        r_ptr, r_cell, r_rho, r_bin, c_ptr, c_read, c_pos, z, is_max, inv_m, occ, f1, k1, cur, gains, prior,
        log_miss, model.w_short, model.norm, model.sigma, model.band, model.line, rows, cols, mode,
    )  # fmt: skip
    return int(flips)


@numba.njit(cache=True, nogil=True)
def seen_from_a_sensor(r_ptr, r_cell, r_rho, x, y, limit, occ, wall, rows, cols, origin_x, origin_y, resolution):
    """1 for every cell some reading's cone holds nearer than ``limit[i]`` (its range: the cells it
    says are free) whose segment from that reading's sensor crosses no occupied cell, walked cell
    by cell (Amanatides and Woo). Within a cell of either end a cell blocks when ``occ`` says it is
    occupied; farther on, when ``wall`` does (``occ`` grown by a cell, so that a sight line cannot
    slip through the one-cell gaps of a dotted wall)."""
    seen = np.zeros(rows * cols, dtype=np.uint8)
    n = len(r_ptr) - 1
    for i in range(n):
        sx, sy = (x[i] - origin_x) / resolution, (y[i] - origin_y) / resolution  # in cells
        start_col, start_row = math.floor(sx), math.floor(sy)
        for k in range(r_ptr[i], r_ptr[i + 1]):
            if r_rho[k] >= limit[i]:
                break  # sorted by distance: the rest lies past the range
            cell = r_cell[k]
            if seen[cell] or occ[cell]:
                continue
            row, col = cell // cols, cell % cols
            tx, ty = col + 0.5, row + 0.5
            dx, dy = tx - sx, ty - sy
            step_c = 1 if dx > 0 else -1
            step_r = 1 if dy > 0 else -1
            next_x = (start_col + (1 if dx > 0 else 0) - sx) / dx if dx != 0 else math.inf
            next_y = (start_row + (1 if dy > 0 else 0) - sy) / dy if dy != 0 else math.inf
            delta_x = abs(1.0 / dx) if dx != 0 else math.inf
            delta_y = abs(1.0 / dy) if dy != 0 else math.inf
            c, r = start_col, start_row
            clear = True
            while c != col or r != row:
                if next_x < next_y:
                    c += step_c
                    next_x += delta_x
                else:
                    r += step_r
                    next_y += delta_y
                if c == col and r == row:
                    break
                if r < 0 or r >= rows or c < 0 or c >= cols:
                    continue  # off the grid: nothing there to block
                by_target = abs(c - col) <= 1 and abs(r - row) <= 1
                by_sensor = abs(c - start_col) <= 1 and abs(r - start_row) <= 1
                if (occ if by_target or by_sensor else wall)[r * cols + c]:
                    clear = False
                    break
                if next_x > 1.0 and next_y > 1.0:
                    break  # past the target (rounding at its corner)
            if clear:
                seen[cell] = 1
    return seen
