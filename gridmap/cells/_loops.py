"""Compiled loops of the engine: the cells of each reading (cone or ray) and the folds into layers.

numba compiles them (from wheels: no compiler needed to install) and caches the machine code. They
trust their arguments: ``kernels`` checks every length, index and bound before calling them.

Geometry uses the very expressions of the naive reference (``gridmap/reference.py``), in the same
order, so both take the same cells and the same rho and phi bit for bit: numba rounds as IEEE
arithmetic does (no fused multiply-add, no reassociation) unless fastmath is asked for, and it is not.
"""

from __future__ import annotations

import math

import numba
import numpy as np

HALF_PI = math.pi / 2
TWO_PI = 2.0 * math.pi
WEDGE_LIMIT = 1.5697963267948966  # below pi/2 - 1e-3 the cone is a convex wedge
# atan(k / 8): the table of the fast arctangent, whose series around the nearest entry has |u| <= 1/16
ATAN_TABLE = np.array([math.atan(k / 8.0) for k in range(9)])

GridTuple = tuple[float, float, float, bool, float, float, int, int, int, int]


@numba.njit(cache=True, inline="always")
def _centre_x(grid: GridTuple, col: int) -> float:
    """Cell centres as GridSpec computes them: on the resolution lattice when the origin lies on it,
    so that two grids sharing the lattice agree to the bit."""
    ox, _, res, aligned, ax, _, _, _, _, _ = grid
    return (ax + float(col) + 0.5) * res if aligned else ox + (float(col) + 0.5) * res


@numba.njit(cache=True, inline="always")
def _centre_y(grid: GridTuple, row: int) -> float:
    _, oy, res, aligned, _, ay, _, _, _, _ = grid
    return (ay + float(row) + 0.5) * res if aligned else oy + (float(row) + 0.5) * res


@numba.njit(cache=True, inline="always")
def _cell_index(grid: GridTuple, v: float, axis: int) -> int:
    """The grid column (axis 0) or row (axis 1) of the cell holding coordinate ``v``."""
    ox, oy, res, aligned, ax, ay, _, _, _, _ = grid
    if aligned:
        return int(np.floor(v / res)) - int(ay if axis else ax)
    return int(np.floor((v - (oy if axis else ox)) / res))


@numba.njit(cache=True, inline="always")
def _py_mod(vx: float, wx: float) -> float:
    """Python's float modulo (the sign follows the divisor), as the reference's wrap uses."""
    mod = np.fmod(vx, wx)  # exact, as every fmod is
    if mod != 0.0:
        if (wx < 0) != (mod < 0):
            mod += wx
    else:
        mod = math.copysign(0.0, wx)
    return mod


@numba.njit(cache=True, inline="always")
def _abs_bearing(dy: float, dx: float, theta: float) -> float:
    a = (math.atan2(dy, dx) - theta) + math.pi
    return abs(_py_mod(a, TWO_PI) - math.pi)


@numba.njit(cache=True, inline="always")
def _atan_series(t: float) -> float:
    """atan(t) for 0 <= t <= 1 to a few ulps (the series' 8th term is below 1e-17)."""
    k = int(t * 8.0 + 0.5)
    c = k / 8.0
    u = (t - c) / (1.0 + t * c)
    u2 = u * u
    p = u * (
        1.0 + u2 * (-1.0 / 3 + u2 * (1.0 / 5 + u2 * (-1.0 / 7 + u2 * (1.0 / 9 + u2 * (-1.0 / 11 + u2 * (1.0 / 13))))))
    )
    return ATAN_TABLE[k] + p


@numba.njit(cache=True, inline="always")
def _fast_atan2_pos(y: float, x: float) -> float:
    """atan2(y, x) for y >= 0: the angle in [0, pi]."""
    if y == 0 and x >= 0:
        return 0.0
    ax = abs(x)
    a = _atan_series(y / ax) if y <= ax else HALF_PI - _atan_series(ax / y)
    return math.pi - a if x < 0 else a


@numba.njit(cache=True, nogil=True)
def cone_cells(
    x: np.ndarray,
    y: np.ndarray,
    th: np.ndarray,
    half: np.ndarray,
    rr: np.ndarray,
    dd: np.ndarray,
    reach: np.ndarray,
    band_ok: np.ndarray,
    start: int,
    start_row: int,
    start_col: int,
    grid: GridTuple,
    want_geom: bool,
    cell: np.ndarray,
    which: np.ndarray,
    rho_out: np.ndarray,
    phi_out: np.ndarray,
) -> tuple[int, int, int, int, int]:
    """A reading's cells: every cell of the grid (rows row_lo..row_hi-1) whose centre is within
    ``reach`` of the sensor and within ``half`` of its axis; free when rho < r - d, echo band when
    |rho - r| <= d and band_ok. Free cells fill the output from the front, band cells from the back,
    both in reading order. Stops when the output is full and says where to resume: (free count, band
    count, reading, row, column)."""
    ox, oy, res, aligned, ax, ay, rows, cols, row_lo, row_hi = grid
    n = x.shape[0]
    cap = cell.shape[0]
    nf = 0
    nb = 0
    first_row = start_row
    first_col = start_col
    ybase = ay * res if aligned else oy
    xbase = ax * res if aligned else ox
    for i in range(start, n):
        R = reach[i]
        h = half[i]
        sx = x[i]
        sy = y[i]
        theta = th[i]
        r = rr[i]
        d = dd[i]
        if not (R > 0) or not (h > 0):
            continue
        slack = 1e-7 * (1.0 + R + abs(sx) + abs(sy))
        r0 = int(np.ceil((sy - R - slack - ybase) / res - 0.5))
        r1 = int(np.floor((sy + R + slack - ybase) / res - 0.5))
        if r0 < row_lo:
            r0 = row_lo
        if r1 > row_hi - 1:
            r1 = row_hi - 1
        skip_row = -1
        skip_col = -1  # resuming inside this reading
        if first_row >= 0:
            if first_row > r0:
                r0 = first_row
            skip_row = first_row
            skip_col = first_col
            first_row = -1
        wedge = h < WEDGE_LIMIT
        u1x = math.cos(theta - h)
        u1y = math.sin(theta - h)
        u2x = math.cos(theta + h)
        u2y = math.sin(theta + h)
        ct = math.cos(theta)
        st = math.sin(theta)
        tan_h = math.tan(h)
        for row in range(r0, r1 + 1):
            cy = _centre_y(grid, row)
            dy = cy - sy
            d2 = R * R - dy * dy
            if d2 < -slack * (R + 1.0):
                continue
            span = math.sqrt(d2 if d2 > 0 else 0.0)
            lo = -span
            hi = span
            if wedge:
                # left of the right edge (u1) and right of the left edge (u2)
                if u1y > 1e-12:
                    bnd = u1x * dy / u1y
                    if bnd < hi:
                        hi = bnd
                elif u1y < -1e-12:
                    bnd = u1x * dy / u1y
                    if bnd > lo:
                        lo = bnd
                elif u1x * dy < -slack:
                    continue
                if u2y > 1e-12:
                    bnd = dy * u2x / u2y
                    if bnd > lo:
                        lo = bnd
                elif u2y < -1e-12:
                    bnd = dy * u2x / u2y
                    if bnd < hi:
                        hi = bnd
                elif dy * u2x > slack:
                    continue
                if lo > hi + 2 * slack:
                    continue
            c0f = np.ceil((sx + lo - slack - xbase) / res - 0.5)
            c1f = np.floor((sx + hi + slack - xbase) / res - 0.5)
            if c0f < 0:
                c0f = 0.0
            if c1f > float(cols - 1):
                c1f = float(cols - 1)
            if c1f < c0f:
                continue
            c0 = int(c0f)
            c1 = int(c1f)
            if row == skip_row and skip_col > c0:
                c0 = skip_col
            for col in range(c0, c1 + 1):
                cx = _centre_x(grid, col)
                dx = cx - sx
                phi = -1.0
                if wedge:
                    # The cone test without trigonometry, unless the cell lies within rounding of the
                    # cone's edge (or on the sensor): there the reference's own formula decides.
                    along = dx * ct + dy * st
                    across = abs(dy * ct - dx * st)
                    margin = across - along * tan_h
                    scale = 1e-9 * (abs(along) + across + 1e-300)
                    if along <= 0 and not (dx == 0 and dy == 0):
                        if along < -scale:
                            continue
                        phi = _abs_bearing(dy, dx, theta)
                    elif margin > scale:
                        continue
                    elif margin >= -scale or (dx == 0 and dy == 0):
                        phi = _abs_bearing(dy, dx, theta)
                    if phi > h:
                        continue
                else:
                    phi = _abs_bearing(dy, dx, theta)
                    if phi > h:
                        continue
                rho = math.sqrt(dx * dx + dy * dy)
                if rho > R:
                    continue
                if nf + nb >= cap:
                    return nf, nb, i, row, col
                if rho < r - d:
                    k = nf
                    nf += 1
                elif band_ok[i] and abs(rho - r) <= d:
                    k = cap - 1 - nb
                    nb += 1
                else:
                    continue
                cell[k] = row * cols + col
                which[k] = i
                if want_geom:
                    rho_out[k] = rho
                    # Off the edge the angle itself is only needed for the supports: one atan2 of the
                    # cell's offsets along and across the axis gives it to the last bits.
                    phi_out[k] = phi if phi >= 0 else _fast_atan2_pos(abs(dy * ct - dx * st), dx * ct + dy * st)
    return nf, nb, n, -1, -1


@numba.njit(cache=True, nogil=True)
def ray_cells(
    x: np.ndarray,
    y: np.ndarray,
    th: np.ndarray,
    rr: np.ndarray,
    hit: np.ndarray,
    start: int,
    grid: GridTuple,
    cell: np.ndarray,
    which: np.ndarray,
) -> tuple[int, int, int]:
    """Cells each reading's axis passes through from the sensor to its range, as OctoMap's
    computeRayKeys walks them (Amanatides-Woo): the sensor's cell and every cell up to, not including,
    the end cell are misses; the end cell is the hit unless the reading is a miss (``hit`` 0). Misses
    fill the output from the front, hits from the back. Returns (misses, hits, next reading)."""
    _, _, res, _, _, _, _, cols, row_lo, row_hi = grid
    n = x.shape[0]
    cap = cell.shape[0]
    nm = 0
    nh = 0
    i = start
    while i < n:
        sx = x[i]
        sy = y[i]
        r = rr[i]
        ex = sx + r * math.cos(th[i])
        ey = sy + r * math.sin(th[i])
        bound = abs(ex - sx) / res + abs(ey - sy) / res + 4
        if float(nm + nh) + bound > float(cap):
            break  # the caller sizes cap for the longest ray
        # Cells by their index on the resolution lattice, so that grids sharing it agree to the bit.
        kx = _cell_index(grid, sx, 0)
        ky = _cell_index(grid, sy, 1)
        ekx = _cell_index(grid, ex, 0)
        eky = _cell_index(grid, ey, 1)
        if hit[i] and ekx >= 0 and ekx < cols and eky >= row_lo and eky < row_hi:
            k = cap - 1 - nh
            nh += 1
            cell[k] = eky * cols + ekx
            which[k] = i
        if kx == ekx and ky == eky:
            i += 1
            continue
        dx = ex - sx
        dy = ey - sy
        length = math.sqrt(dx * dx + dy * dy)
        ux = dx / length
        uy = dy / length
        sxs = 1 if ux > 0 else (-1 if ux < 0 else 0)
        sys_ = 1 if uy > 0 else (-1 if uy < 0 else 0)
        tmx = math.inf
        tmy = math.inf
        tdx = math.inf
        tdy = math.inf
        if sxs != 0:
            border = _centre_x(grid, kx) + sxs * res * 0.5
            tmx = (border - sx) / ux
            tdx = res / abs(ux)
        if sys_ != 0:
            border = _centre_y(grid, ky) + sys_ * res * 0.5
            tmy = (border - sy) / uy
            tdy = res / abs(uy)
        while True:
            if kx >= 0 and kx < cols and ky >= row_lo and ky < row_hi:
                cell[nm] = ky * cols + kx
                which[nm] = i
                nm += 1
            if tmx < tmy:
                kx += sxs
                tmx += tdx
            else:
                ky += sys_
                tmy += tdy
            if kx == ekx and ky == eky:
                break
            travelled = tmx if tmx < tmy else tmy
            if travelled > length:
                break  # rounding at the end cell, as OctoMap checks
        i += 1
    return nm, nh, i


@numba.njit(cache=True, nogil=True)
def fold2(
    acc: np.ndarray,
    fc: np.ndarray,
    fr: np.ndarray,
    ft: np.ndarray,
    fconst: float,
    bc: np.ndarray,
    br: np.ndarray,
    bt: np.ndarray,
    bconst: float,
    use_min: bool,
    observed: np.ndarray,
) -> None:
    """Fold a chunk's free and band updates into one layer in reading order, so that every cell sees
    its updates in the same order however the readings were cut into chunks or the rows shared
    between threads (sums then round the same way). The band list comes as the kernels write it, last
    reading first. A term array of length 0 means the constant given beside it."""
    nf = fc.shape[0]
    nb = bc.shape[0]
    free_terms = ft.shape[0] > 0
    band_terms = bt.shape[0] > 0
    kf = 0
    kb = nb - 1
    while kf < nf or kb >= 0:
        if kb < 0 or (kf < nf and fr[kf] <= br[kb]):
            c = fc[kf]
            t = ft[kf] if free_terms else fconst
            kf += 1
        else:
            c = bc[kb]
            t = bt[kb] if band_terms else bconst
            kb -= 1
        if use_min:
            if t < acc[c]:
                acc[c] = t
        else:
            acc[c] += t
        observed[c] = 1


@numba.njit(cache=True, nogil=True)
def mark(flags: np.ndarray, cells: np.ndarray) -> None:
    for k in range(cells.shape[0]):
        flags[cells[k]] = 1


@numba.njit(cache=True, nogil=True)
def scan_winners(
    fc: np.ndarray,
    fr: np.ndarray,
    bc: np.ndarray,
    br: np.ndarray,
    scan: np.ndarray,
    stamp: np.ndarray,
    keep: np.ndarray,
) -> int:
    """Free updates (in reading order) and band updates (last reading first, as the kernels write
    them); readings in scan order: keep, for every scan and cell, the first band update, else the
    first free one, as Cartographer's update marker and OctoMap's occupied-over-free rule do.
    ``stamp`` (one per cell) remembers the last scan that updated each cell, across calls. ``keep``
    holds the band flags first, then the free ones. Returns how many were kept."""
    nf = fc.shape[0]
    nb = bc.shape[0]
    last = np.iinfo(np.int64).max
    kf = 0
    kb = nb - 1
    kept = 0
    while kf < nf or kb >= 0:
        s = scan[br[kb]] if kb >= 0 else last
        sf = scan[fr[kf]] if kf < nf else last
        if sf < s:
            s = sf
        while kb >= 0 and scan[br[kb]] == s:
            c = bc[kb]
            won = stamp[c] != s
            keep[kb] = won
            if won:
                stamp[c] = s
                kept += 1
            kb -= 1
        while kf < nf and scan[fr[kf]] == s:
            c = fc[kf]
            won = stamp[c] != s
            keep[nb + kf] = won
            if won:
                stamp[c] = s
                kept += 1
            kf += 1
    return kept
