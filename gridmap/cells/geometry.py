"""How a per-reading theory's readings meet the grid: the cells of each cone, or the cells along its axis.

A geometry owns what depends on that choice and nothing else: how far each reading reaches and how wide
its echo band is, the box its readings can touch, a bound on each reading's cells (to size the buffers)
and the enumeration of the cells themselves, chunk by chunk, through the compiled kernels. Theories
name theirs (``geometry = CONE``); the engine asks it, never which one it is.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from . import kernels as K

if TYPE_CHECKING:
    from ..engine.policy import Prepared
    from ..models.base import UpdateRule

Box = tuple[float, float, float, float]  # xmin, ymin, xmax, ymax (m)


@dataclass
class Region:
    """One region's updates of a chunk: cells, readings, and the distances and bearings a theory may need."""

    cells: np.ndarray
    readings: np.ndarray
    rho: np.ndarray | None
    phi: np.ndarray | None

    def select(self, keep: np.ndarray) -> Region:
        return Region(
            self.cells[keep],
            self.readings[keep],
            None if self.rho is None else self.rho[keep],
            None if self.phi is None else self.phi[keep],
        )

    @classmethod
    def of(cls, out: K.Buffers, cells: slice) -> Region:
        """The updates the kernels wrote to ``out[cells]``, with distances and bearings when it holds them."""
        if not out.geometry:
            return cls(out.cell[cells], out.reading[cells], None, None)
        return cls(out.cell[cells], out.reading[cells], out.rho[cells], out.phi[cells])


@dataclass
class Chunk:
    """The free and band updates of the readings ``batch`` (a slice of the prepared ones) from one kernel
    call; ``whole``: the call reached the end of the batch."""

    batch: slice
    band_width: np.ndarray  # the readings' echo-band half widths
    free: Region
    band: Region
    whole: bool


class Geometry(Protocol):
    def reach(self, band: np.ndarray, p: Prepared) -> np.ndarray:
        """How far (m) each reading updates cells, given its echo-band half width ``band``."""
        ...

    def extent(self, p: Prepared, reach: np.ndarray) -> Box | None:
        """The box holding every cell the readings can update (None for no readings)."""
        ...

    def cell_bound(self, p: Prepared, reach: np.ndarray, resolution: float) -> np.ndarray:
        """An upper bound on each reading's cells."""
        ...

    def capacity(self, capacity: int, bound: np.ndarray) -> int:
        """The buffer size the chunks need, at least ``capacity``."""
        ...

    def chunks(
        self, p: Prepared, band: np.ndarray, reach: np.ndarray, batches: list[slice], grid: K.GridTuple, out: K.Buffers
    ) -> Iterator[Chunk]:
        """The readings' updates, batch by batch and call by call, in reading order."""
        ...


def reach_of(theory: UpdateRule, p: Prepared, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """Each reading's echo-band half width and reach (m) under a per-reading theory."""
    band = np.broadcast_to(np.asarray(theory.band(p.r, resolution), dtype=np.float64), p.r.shape)
    band = np.ascontiguousarray(band)
    return band, theory.geometry.reach(band, p)


def sector_extent(x: np.ndarray, y: np.ndarray, theta: np.ndarray, half: np.ndarray, reach: np.ndarray) -> Box | None:
    """The box holding every sector: sensor, arc ends and the arc's cardinal points."""
    if not len(x):
        return None
    ends = (theta - half, theta + half)
    xs = [x, *(x + reach * np.cos(a) for a in ends)]
    ys = [y, *(y + reach * np.sin(a) for a in ends)]
    for k in range(4):  # the arc's cardinal points, where the arc holds them
        cardinal = k * (np.pi / 2)
        inside = np.abs((cardinal - theta + np.pi) % (2 * np.pi) - np.pi) <= half
        if inside.any():
            xs.append(x[inside] + reach[inside] * np.cos(cardinal))
            ys.append(y[inside] + reach[inside] * np.sin(cardinal))
    return (
        min(float(v.min()) for v in xs if len(v)),
        min(float(v.min()) for v in ys if len(v)),
        max(float(v.max()) for v in xs if len(v)),
        max(float(v.max()) for v in ys if len(v)),
    )


def cone_cell_bound(half: np.ndarray, reach: np.ndarray, resolution: float) -> np.ndarray:
    """An upper bound on each cone's cells: its area grown by half a cell's diagonal."""
    eps = resolution * math.sqrt(0.5)
    h = np.minimum(half, np.pi)
    return (h * reach**2 + (2 * reach + 2 * h * reach) * eps + np.pi * eps**2) / resolution**2 + 2


def ray_cell_bound(r: np.ndarray, theta: np.ndarray, resolution: float) -> np.ndarray:
    """An upper bound on the cells a ray crosses: one per cell boundary, plus its ends."""
    return np.abs(r * np.cos(theta)) / resolution + np.abs(r * np.sin(theta)) / resolution + 4


class Cones:
    """Every cell of each reading's cone: free short of the echo band, band around the range. Misses reach
    their range (they have no band), echoes the far edge of their band, never past the sensor's limit."""

    def reach(self, band: np.ndarray, p: Prepared) -> np.ndarray:
        return np.where(p.miss, p.r, np.minimum(p.r + band, p.max_range))

    def extent(self, p: Prepared, reach: np.ndarray) -> Box | None:
        return sector_extent(p.x, p.y, p.theta, p.half, reach)

    def cell_bound(self, p: Prepared, reach: np.ndarray, resolution: float) -> np.ndarray:
        return cone_cell_bound(p.half, reach, resolution)

    def capacity(self, capacity: int, bound: np.ndarray) -> int:
        return capacity

    def chunks(
        self, p: Prepared, band: np.ndarray, reach: np.ndarray, batches: list[slice], grid: K.GridTuple, out: K.Buffers
    ) -> Iterator[Chunk]:
        band_ok = np.ascontiguousarray(~p.miss, dtype=np.uint8)
        cap = out.capacity
        for batch in batches:
            q = p[batch]
            x, y, theta, half, r = (np.ascontiguousarray(c) for c in (q.x, q.y, q.theta, q.half, q.r))
            d, rr, ok = (np.ascontiguousarray(c) for c in (band[batch], reach[batch], band_ok[batch]))
            start = (0, -1, -1)
            while start[0] < len(q):
                nf, nb, resume = K.cone_cells(
                    x=x, y=y, theta=theta, half=half, r=r, d=d, reach=rr, band_ok=ok, start=start, grid=grid, out=out
                )
                # A call that cannot place one cell would be called again forever: fail instead.
                assert resume != start, "cone_cells made no progress"
                start = resume
                free, band_region = Region.of(out, slice(0, nf)), Region.of(out, slice(cap - nb, cap))
                yield Chunk(batch, d, free, band_region, start[0] == len(q))


class Rays:
    """The cells along each reading's axis, as OctoMap walks them: misses up to the end cell, the end cell
    a hit; there is no echo band, and every reading reaches its range."""

    def reach(self, band: np.ndarray, p: Prepared) -> np.ndarray:
        return p.r

    def extent(self, p: Prepared, reach: np.ndarray) -> Box | None:
        return sector_extent(p.x, p.y, p.theta, np.zeros_like(reach), reach)

    def cell_bound(self, p: Prepared, reach: np.ndarray, resolution: float) -> np.ndarray:
        return ray_cell_bound(p.r, p.theta, resolution)

    def capacity(self, capacity: int, bound: np.ndarray) -> int:
        return max(capacity, int(bound.max()) + 16)  # the kernel refuses a buffer that cannot hold one ray

    def chunks(
        self, p: Prepared, band: np.ndarray, reach: np.ndarray, batches: list[slice], grid: K.GridTuple, out: K.Buffers
    ) -> Iterator[Chunk]:
        hit = np.ascontiguousarray(~p.miss, dtype=np.uint8)
        cap = out.capacity
        for batch in batches:
            q = p[batch]
            x, y, theta, r, h = (np.ascontiguousarray(c) for c in (q.x, q.y, q.theta, q.r, hit[batch]))
            no_band = np.zeros(len(q))
            start = 0
            while start < len(q):
                nm, nh, resume = K.ray_cells(x=x, y=y, theta=theta, r=r, hit=h, start=start, grid=grid, out=out)
                assert resume != start, "ray_cells made no progress"
                start = resume
                free, band_region = Region.of(out, slice(0, nm)), Region.of(out, slice(cap - nh, cap))
                yield Chunk(batch, no_band, free, band_region, start == len(q))


CONE: Geometry = Cones()
RAY: Geometry = Rays()
