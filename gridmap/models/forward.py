"""The forward model (``--model forward``): the map that best explains every reading (MAP).

Inverse models judge each cell alone, reading by reading; a sonar's echo lost at
a grazing wall then erases the wall. Here a map is scored by how well it
explains all readings at once (Thrun, "Learning occupancy grid maps with forward
sensor models", Autonomous Robots 15, 2003; Probabilistic Robotics 9.4).

The sensor model. A reading's cone meets its first occupied cell at distance
``d``; the occupied cells up to ``surface`` metres behind it are the surface
that can return the echo, ``k`` of them. Each returns it with chance ``q``, so
an echo comes back with chance ``1 - (1 - q)^k``; ``q`` is learned for three
bins of the first cell's bearing off the cone's axis (inner, middle, edge: at
the edge the surface is met at a slant and the sound more often reflects away).
A reading is then, with ``w_short`` a share of random echoes anywhere in
``[0, max range)``:

- an echo: density ``(1 - w_short) (1 - (1 - q)^k) N(z; d, sigma) + w_short / max``;
- no echo (max range): ``(1 - w_short) (1 - q)^k`` (``1 - w_short`` for an empty cone).

The search. It starts from the p1 inverse map (max-range readings left out) and
flips one cell at a time whenever that raises the log-posterior, sweep after
sweep, until no flip helps (coordinate ascent, as in the paper). The prior of a
cell is ``prior`` plus ``inverse`` times the p1 map's log-odds (clipped to
``inverse_cap``): where no reading can tell (a stretch of wall that is never the
nearest thing in a cone) the arcs of the inverse map decide; ``line`` adds a
log-prior gain for each three occupied cells in a row. With ``learn`` on (the
default), after every sweep ``q``, ``w_short`` and ``sigma`` are re-estimated
from the current map by one EM step: the parameters are learned from the data.
No step can lower the log-posterior; the manifest lists it per iteration.

What it has seen. A cone lists every cell up to its range, those behind a wall
it grazed included, and where nothing was explained the prior leans free; so a
cell the search calls free stays unknown (0.5, not observed) unless some
reading's straight sight line from its sensor reaches it, nearer than that
reading's range, past no occupied cell of the final map (walked cell by cell;
farther than a cell from either end, the occupied cells grown by one, so that a
line cannot slip through a dotted wall). Cells called occupied are kept.

Layers: ``occ``, the probability of the cell being occupied given the rest of
the map, ``sigmoid`` of the log-posterior change of flipping it; ``llr``, that
change in nats (clipped to +-50). The model needs the max-range readings, so
its default policy is ``--max-range use``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..cells import kernels as K
from ..cells.geometry import CONE, Box
from ..errors import ParameterError
from ..grid import GridSpec
from .base import Fusion, Options, Param, logit, sigmoid, whole_log_fusion
from .spec import TheorySpec

if TYPE_CHECKING:
    from ..engine.accumulate import MapResult
    from ..engine.policy import Counts, Prepared
    from .forward_search import SensorModel


def _search_loops() -> Any:
    """The search's compiled loops, loaded with the first map, not with the theory registry."""
    from . import forward_search

    return forward_search


MAX_PAIRS = 60_000_000  # (reading, cell) pairs held in memory: about 1.5 GB
LIST_BUFFER = 1 << 20  # (reading, cell) pairs per kernel call while the lists are built
LLR_CLIP = 50.0


@dataclass(frozen=True)
class ForwardOptions(Options):
    prior: float = 0.1
    q: float = 0.5
    w_short: float = 0.1
    sigma: float = 0.05
    surface: float = 0.2
    window: float = 0.3
    learn: bool = True
    iterations: int = 40
    inverse: float = 0.6
    inverse_cap: float = 4.0
    line: float = 0.0
    PARAMS: ClassVar[tuple[Param, ...]] = (
        Param("prior", "P(occ) of a cell before any reading", lo=0.0, hi=1.0),
        Param("q", "chance that one occupied cell of the surface a cone meets returns the echo", lo=0.0, hi=1.0),
        Param("w_short", "share of random echoes", lo=0.0, hi=1.0),
        Param("sigma", "range noise of an echo", lo=0.0, unit="m"),
        Param(
            "surface",
            "depth behind a cone's first occupied cell whose cells also return its echo",
            lo=0.0,
            lo_open=False,
            unit="m",
        ),
        Param("window", "cells beyond an echo that can still explain it", lo=0.0, unit="m"),
        Param("learn", "re-estimate the weights and sigma by EM after every sweep (false: keep them)", kind="bool"),
        Param("iterations", "sweeps at most", lo=1.0, hi=10_000.0, lo_open=False, hi_open=False, kind="int"),
        Param("inverse", "weight of the p1 inverse map in each cell's prior log-odds", lo=0.0, lo_open=False),
        Param("inverse_cap", "the inverse map's log-odds are clipped to +-this", lo=0.0, lo_open=False),
        Param("line", "log-prior gain of each three occupied cells in a row (walls are lines)", lo=0.0, lo_open=False),
    )


BINS = (0.5, 0.85)  # bearing off the axis / half the aperture: inner, middle, edge of the cone


@dataclass
class Mixture:
    """The sensor model as the search uses it: ``q`` per incidence bin of the first occupied
    cell (its bearing off the cone's axis), the share of random echoes and the range noise."""

    q: tuple[float, float, float]
    w_short: float
    sigma: float

    def packed(self, band: float, line: float) -> SensorModel:
        a, b, c = (math.log1p(-q) for q in self.q)  # q < 1: its bound, and _best_q's
        norm = 1.0 / (self.sigma * math.sqrt(2 * math.pi))
        return _search_loops().SensorModel((a, b, c), self.w_short, norm, self.sigma, band, line)


@dataclass
class Lists:
    """Each reading's cone cells sorted by distance, with their incidence bin, and where each
    cell sits in those lists (see forward_search)."""

    r_ptr: np.ndarray
    r_cell: np.ndarray
    r_rho: np.ndarray
    r_bin: np.ndarray
    c_ptr: np.ndarray
    c_read: np.ndarray
    c_pos: np.ndarray

    @property
    def observed(self) -> np.ndarray:
        return np.diff(self.c_ptr) > 0

    @property
    def ends(self) -> np.ndarray:
        return self.r_ptr[1:]


def cone_lists(x, y, theta, half, reach, grid: GridSpec) -> Lists:
    """Every cell of each reading's cone up to ``reach``, with its distance from the sensor."""
    n = len(x)
    x, y, theta, half = (np.ascontiguousarray(a, dtype=np.float64) for a in (x, y, theta, half))
    reach = np.ascontiguousarray(reach, dtype=np.float64)
    r = reach + 1.0  # every cell inside the reach is in the "free region": one list, no echo band
    d = np.zeros(n)
    no_band = np.zeros(n, dtype=np.uint8)
    out = K.Buffers(LIST_BUFFER, geometry=True)
    gridt = K.grid_tuple(grid)
    cells, readings, rhos, offs = [], [], [], []
    start = (0, -1, -1)
    total = 0
    while start[0] < n:
        nf, _nb, resume = K.cone_cells(
            x=x, y=y, theta=theta, half=half, r=r, d=d, reach=reach, band_ok=no_band, start=start, grid=gridt, out=out
        )
        assert resume != start, "cone_cells made no progress"  # else the loop would never end
        start = resume
        cells.append(out.cell[:nf].copy())
        readings.append(out.reading[:nf].copy())
        rhos.append(out.rho[:nf].copy())
        offs.append(out.phi[:nf].copy())
        total += nf
        if total > MAX_PAIRS:
            raise ParameterError(
                f"the forward model would hold over {MAX_PAIRS} (reading, cell) pairs; "
                "use a coarser --resolution or fewer readings"
            )
    cell, reading, rho, off = (
        np.concatenate(parts) if parts else np.zeros(0, kind)
        for parts, kind in ((cells, np.int32), (readings, np.int32), (rhos, np.float64), (offs, np.float64))
    )
    order = np.lexsort((cell, rho, reading))
    r_cell, r_read, r_rho = cell[order], reading[order], rho[order]
    share = off[order] / np.maximum(half[r_read], 1e-12)
    r_bin = np.searchsorted(np.array(BINS), share, side="right").astype(np.uint8)
    r_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(r_read, minlength=n), out=r_ptr[1:])
    by_cell = np.argsort(r_cell, kind="stable")
    c_ptr = np.zeros(grid.size + 1, dtype=np.int64)
    np.cumsum(np.bincount(r_cell, minlength=grid.size), out=c_ptr[1:])
    return Lists(
        r_ptr,
        np.ascontiguousarray(r_cell, dtype=np.int32),
        np.ascontiguousarray(r_rho),
        np.ascontiguousarray(r_bin),
        c_ptr,
        np.ascontiguousarray(r_read[by_cell], dtype=np.int32),
        np.ascontiguousarray(by_cell, dtype=np.int64),
    )


@dataclass
class Search:
    """One MAP search: the lists, the measurements and the state (map, first hits, likelihoods)."""

    lists: Lists
    z: np.ndarray
    is_max: np.ndarray
    inv_m: np.ndarray
    occ: np.ndarray
    mixture: Mixture
    prior: np.ndarray  # each cell's prior P(occ)
    shape: tuple[int, int]  # the grid's rows and columns
    band: float  # how far behind the first occupied cell others still return the echo
    line: float = 0.0  # log-prior gain of each three occupied cells in a row
    f1: np.ndarray = field(init=False)
    k1: np.ndarray = field(init=False)
    cur: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = len(self.z)
        self.f1, self.k1, self.cur = np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n)
        self.prior_logit = np.ascontiguousarray(logit(self.prior), dtype=np.float64)
        self._run(_search_loops().RECOMPUTE)

    def _run(self, mode: int, gains: np.ndarray | None = None) -> int:
        L = self.lists
        return _search_loops().forward_sweep(
            (L.r_ptr, L.r_cell, L.r_rho, L.r_bin, L.c_ptr, L.c_read, L.c_pos),
            z=self.z,
            is_max=self.is_max,
            inv_m=self.inv_m,
            occ=self.occ,
            f1=self.f1,
            k1=self.k1,
            cur=self.cur,
            prior=self.prior_logit,
            model=self.mixture.packed(self.band, self.line),
            shape=self.shape,
            mode=mode,
            gains=gains,
        )

    def sweep(self) -> int:
        return self._run(_search_loops().SWEEP)

    def gains(self) -> np.ndarray:
        out = np.zeros(len(self.occ))
        self._run(_search_loops().GAINS, out)
        return out

    def log_posterior(self) -> float:
        observed = self.lists.observed
        occupied = self.occ.astype(bool)
        prior = np.where(occupied, np.log(self.prior), np.log1p(-self.prior))
        total = float(self.cur.sum()) + float(prior[observed].sum())
        if self.line:
            total += self.line * float(lines(occupied.reshape(self.shape)))
        return total

    def learn(self, floor_sigma: float) -> None:
        """One EM step for the sensor model, the map held fixed: ``w_short`` and ``sigma`` in closed
        form, each bin's ``q`` by bisection (its expected log-likelihood is concave in ``q``)."""
        m = self.mixture
        L = self.lists
        hit = self.k1 > 0
        first = self.f1[hit]  # readings with no occupied cell have none (f1 is past their list)
        d, bins = np.zeros(len(hit)), np.zeros(len(hit), dtype=np.int64)
        d[hit], bins[hit] = L.r_rho[first], L.r_bin[first]
        echo = ~self.is_max.astype(bool)
        q = np.asarray(m.q)[bins]
        reflect = np.where(hit, 1.0 - (1.0 - q) ** self.k1, 0.0)
        e = (self.z - d) / m.sigma
        hit_density = (1 - m.w_short) * reflect * np.exp(-0.5 * e * e) / (m.sigma * math.sqrt(2 * math.pi))
        hit_density = np.where(hit & echo, hit_density, 0.0)
        total_density = hit_density + m.w_short * self.inv_m
        r = np.divide(hit_density, total_density, out=np.zeros_like(hit_density), where=total_density > 0)
        r = np.where(echo, r, 0.0)
        n_short = float(echo.sum()) - float(r.sum())
        n_rest = float(r.sum()) + float((~echo).sum())
        w_short = n_short / (n_short + n_rest) if n_short + n_rest > 0 else m.w_short
        sigma = m.sigma
        if r.sum() > 0:
            sigma = max(math.sqrt(float((r * e * e).sum()) / float(r.sum())) * m.sigma, floor_sigma)
        qs = []
        for b in range(3):
            echoes = echo & hit & (bins == b)
            silent = ~echo & hit & (bins == b)
            qs.append(_best_q(r[echoes], self.k1[echoes], self.k1[silent], m.q[b]))
        self.mixture = Mixture((qs[0], qs[1], qs[2]), w_short, sigma)
        self._run(_search_loops().RECOMPUTE)


def _best_q(weight: np.ndarray, k_echo: np.ndarray, k_silent: np.ndarray, q: float) -> float:
    """The q that maximises sum weight log(1 - (1 - q)^k_echo) + sum k_silent log(1 - q)."""
    if not len(weight) or weight.sum() <= 0:
        return q
    silent = float(k_silent.sum())
    k = k_echo.astype(np.float64)

    def slope(x: float) -> float:
        miss = (1.0 - x) ** k
        return float((weight * k * miss / (1.0 - x) / np.maximum(1.0 - miss, 1e-300)).sum()) - silent / (1.0 - x)

    lo, hi = 1e-6, 1.0 - 1e-9
    if slope(hi) >= 0:
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if slope(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def lines(occupied: np.ndarray) -> int:
    """Rows of three occupied cells in a grid, along rows, columns and both diagonals."""
    g = occupied
    return int(
        (g[:, :-2] & g[:, 1:-1] & g[:, 2:]).sum()
        + (g[:-2, :] & g[1:-1, :] & g[2:, :]).sum()
        + (g[:-2, :-2] & g[1:-1, 1:-1] & g[2:, 2:]).sum()
        + (g[:-2, 2:] & g[1:-1, 1:-1] & g[2:, :-2]).sum()
    )


MAP_FUSION = whole_log_fusion(
    "map", "the map that best explains all readings, found by coordinate ascent (MAP)", in_order=False
)


@dataclass(frozen=True)
class ForwardModel:
    options: ForwardOptions
    fusion: Fusion
    name: str = "forward"
    layers: tuple[str, ...] = ("occ", "llr")
    map_layer: str = "occ"
    preview: tuple[str, ...] = ()

    def extent(self, prepared: Prepared, resolution: float) -> Box | None:
        """The cones up to each reading's range, whatever the resolution: what the readings tell of (the
        window beyond an echo only says where its surface may be, and the map is not grown for it)."""
        return CONE.extent(prepared, CONE.reach(np.zeros(len(prepared)), prepared))

    def outputs(self, fused: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        return dict(fused)

    def score(self, outputs: Mapping[str, np.ndarray]) -> np.ndarray:
        return outputs["occ"]

    def map(
        self,
        prepared: Prepared,
        grid: GridSpec,
        *,
        counts: Counts | None = None,
        on_iteration: Callable[[int, float], None] | None = None,
    ) -> MapResult:
        # The engine runs the theories: it is loaded when a search starts, for its p1 starting map.
        from ..engine.accumulate import MapResult, build_map
        from ..engine.policy import Counts
        from .report import SPECS

        started = time.perf_counter()
        o = self.options
        counts = counts if counts is not None else Counts(used=len(prepared))
        is_max = (prepared.r >= prepared.max_range * (1 - 1e-12)) | prepared.miss
        # A miss tells of its range only (under --max-range clear, the clear range); an echo's cone
        # reaches a window beyond its range, for the cells that may have returned it.
        reach = np.where(is_max, prepared.r, np.minimum(prepared.r + o.window, prepared.max_range))
        lists = cone_lists(
            prepared.x,
            prepared.y,
            prepared.theta,
            prepared.half,
            reach,
            grid,
        )
        # The start: the p1 inverse map without the max-range readings, on the same grid.
        echoes = prepared[~is_max]
        occ = np.zeros(grid.size, dtype=np.uint8)
        prior_logit = np.full(grid.size, float(logit(o.prior)))
        if len(echoes):
            p1 = next(spec for spec in SPECS if spec.name == "p1").make("bayes")
            inverse = build_map(echoes, grid, p1).layers["occ"].ravel()
            occ = (inverse > 0.5).astype(np.uint8) & lists.observed
            # Where the readings cannot tell (a wall cell no cone meets first), the inverse map's
            # arcs of echoes decide: a share of its log-odds joins the prior.
            prior_logit += o.inverse * np.clip(logit(np.clip(inverse, 1e-12, 1 - 1e-12)), -o.inverse_cap, o.inverse_cap)
        search = Search(
            lists,
            np.ascontiguousarray(prepared.r, dtype=np.float64),
            np.ascontiguousarray(is_max, dtype=np.uint8),
            np.ascontiguousarray(1.0 / prepared.max_range, dtype=np.float64),
            np.ascontiguousarray(occ),
            Mixture((o.q,) * 3, o.w_short, o.sigma),
            sigmoid(prior_logit),
            grid.shape,
            o.surface,
            o.line,
        )
        history = [search.log_posterior()]
        iterations = 0
        for iterations in range(1, o.iterations + 1):
            flips = search.sweep()
            before = search.mixture
            if o.learn:
                search.learn(floor_sigma=grid.resolution / 4)
            history.append(search.log_posterior())
            if on_iteration is not None:
                on_iteration(iterations, history[-1])
            if flips == 0 and _settled(before, search.mixture):
                break
        gains = search.gains()
        # The log-posterior change of making the cell occupied, given the rest of the map.
        llr = np.where(search.occ.astype(bool), -gains, gains)
        # A cell the search calls free is free only where some reading could have seen it: a cone
        # lists the cells behind a wall it grazed, and the prior leans free where nothing was explained.
        seen = _search_loops().seen_from_a_sensor(
            lists.r_ptr,
            lists.r_cell,
            lists.r_rho,
            np.ascontiguousarray(prepared.x, dtype=np.float64),
            np.ascontiguousarray(prepared.y, dtype=np.float64),
            np.ascontiguousarray(prepared.r, dtype=np.float64),
            search.occ,
            grown_by_a_cell(search.occ.reshape(grid.shape)).ravel(),
            grid.rows,
            grid.cols,
            float(grid.origin_x),
            float(grid.origin_y),
            float(grid.resolution),
        )
        observed = (lists.observed & (search.occ.astype(bool) | seen.astype(bool))).reshape(grid.shape)
        llr = np.clip(llr, -LLR_CLIP, LLR_CLIP).reshape(grid.shape)
        occ_layer = np.where(observed, sigmoid(llr), 0.5)
        llr = np.where(observed, llr, 0.0)
        details = {
            "iterations": iterations,
            "log_posterior": [round(v, 3) for v in history],
            "mixture": mixture_details(search.mixture),
            "pairs": int(len(lists.r_cell)),
        }
        return MapResult(
            grid=grid,
            layers={"occ": occ_layer, "llr": llr},
            observed=observed,
            counts=counts,
            cells_touched=int(observed.sum()),
            cell_updates=int(len(lists.r_cell)),
            seconds=time.perf_counter() - started,
            details=details,
        )


def grown_by_a_cell(occupied: np.ndarray) -> np.ndarray:
    """``occupied`` (uint8, rows x cols) with its 8 neighbours of every occupied cell set too."""
    from scipy import ndimage

    return ndimage.binary_dilation(occupied.astype(bool), structure=np.ones((3, 3), dtype=bool)).astype(np.uint8)


def mixture_details(m: Mixture) -> dict[str, Any]:
    """The sensor model as the manifest tells it, to six digits."""
    return {
        "q": [round(q, 6) for q in m.q],
        "w_short": round(m.w_short, 6),
        "sigma": round(m.sigma, 6),
        "bins": "inner, middle, edge of the cone: bearing off the axis below 0.5, 0.85, 1 of half the aperture",
    }


def _settled(a: Mixture, b: Mixture) -> bool:
    pairs = [*zip(a.q, b.q, strict=True), (a.w_short, b.w_short), (a.sigma, b.sigma)]
    return all(abs(x - y) < 1e-6 for x, y in pairs)


SPEC = TheorySpec(
    name="forward",
    summary="the map that best explains every reading: forward sonar model, MAP by coordinate ascent",
    source="Thrun, Learning occupancy grid maps with forward sensor models, Autonomous Robots 15 (2003)",
    equation="max over maps of sum_i log p(z_i | m) + log P(m); echo: (1 - w_short)(1 - (1 - q)^k) N(z; d, sigma) "
    "+ w_short / max, no echo: (1 - w_short)(1 - q)^k; d the cone's first occupied cell, k the cells of its surface",
    fusions=("map",),
    options=lambda fuse: ForwardOptions,
    defaults=lambda fuse: {},
    fusion=lambda fuse, o: MAP_FUSION,
    build=lambda options, fusion: ForwardModel(options, fusion),  # type: ignore[arg-type]
    max_range="use",
)
