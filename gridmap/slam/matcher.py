"""Correlative matching of a window of readings against a local map (Olson, ICRA 2009; Cartographer's
real-time correlative matcher).

Both sides are log-odds grids of the same sensor model: the map a grid in its anchor's frame, the
window a set of weighted points (its own grid's cells) in the window's frame. The score of a pose is
``sum(w * map(pose * p))``: positive where the window's free space meets the map's free space and its
echoes the map's walls. A coarse exhaustive search over the whole window of poses (cells of twice the
resolution, points pooled to match) keeps a few peaks; each is searched again at the full resolution
nearby, and the best peak refined by a parabola through its neighbours. The covariance is that of the
scores read as likelihoods, ``exp(score / tau)`` over the searched poses, at both levels: a corridor,
where the score is flat along one axis, gives a long axis the pose graph then trusts odometry for.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cache

import numpy as np

from ..cells.kernels import components
from ..grid import GridSpec
from ._kernels import score_cube, score_poses

COARSE = 2  # cells of the fine grid per cell of the coarse one
# A window's free space that falls on the map's free space earns nothing, and an echo that falls on
# it costs only a share of the evidence: rewarding overlap would favour poses where the two maps
# overlap most (back towards where the map's windows were taken), not where they agree, and a
# sonar's echo band covers the whole width of its cone, most of it free in any map.
FREE_REWARD = 0.0
MISS_PENALTY = 0.3
PEAKS = 3  # coarse peaks searched again at the full resolution


@dataclass(frozen=True)
class Points:
    """A window as weighted points ``(K,)`` in its own frame (metres), and pooled for the coarse search."""

    x: np.ndarray
    y: np.ndarray
    w: np.ndarray
    coarse_x: np.ndarray
    coarse_y: np.ndarray
    coarse_w: np.ndarray
    reach: float  # metres from the frame's origin to the farthest point

    @property
    def total(self) -> float:
        return float(np.abs(self.w).sum())

    @property
    def hits(self) -> float:
        """The weight of the echoes: what a perfect match scores, per unit of the map's clip."""
        return float(self.w[self.w > 0].sum())

    @classmethod
    def from_grid(cls, grid: GridSpec, logodds: np.ndarray, *, clip: float, free_ratio: float) -> Points | None:
        """The cells of a window's own map that hold evidence; free cells thinned to at most
        ``free_ratio`` per occupied one (their weight scaled up to keep their sum), as a lidar scan's
        long free beams would otherwise outnumber its echoes a hundred to one."""
        rows, cols = np.nonzero(logodds)
        if not len(rows):
            return None
        w = np.clip(logodds[rows, cols], -clip, clip)
        free = w < 0
        keep_free = int(max(free_ratio * (~free).sum(), 1))
        if free.sum() > keep_free:
            step = free.sum() / keep_free
            index = np.flatnonzero(free)
            kept = index[np.floor(np.arange(keep_free) * step).astype(np.int64)]
            scale = w[index].sum() / w[kept].sum()
            mask = ~free
            mask[kept] = True
            w = np.where(free, w * scale, w)[mask]
            rows, cols = rows[mask], cols[mask]
        x, y = grid.cell_to_world(rows, cols)
        coarse = grid.resolution * COARSE
        kx, ky = np.floor(x / coarse).astype(np.int64), np.floor(y / coarse).astype(np.int64)
        kx, ky = kx - kx.min(), ky - ky.min()
        key = kx * (int(ky.max()) + 1) + ky
        pooled = np.bincount(key, weights=w)
        cells = np.flatnonzero(pooled)
        base_x, base_y = np.floor(x.min() / coarse), np.floor(y.min() / coarse)
        return cls(
            x,
            y,
            w,
            (base_x + cells // (int(ky.max()) + 1) + 0.5) * coarse,
            (base_y + cells % (int(ky.max()) + 1) + 0.5) * coarse,
            pooled[cells],
            float(np.sqrt(x * x + y * y).max()),
        )


def _read(logodds: np.ndarray, clip: float) -> tuple[np.ndarray, np.ndarray]:
    """What an echo and what free space meet in cells of these log-odds."""
    clipped = np.clip(logodds, -clip, clip)
    return np.where(clipped > 0, clipped, MISS_PENALTY * clipped), np.where(clipped > 0, clipped, FREE_REWARD * clipped)


def _pooled(values: np.ndarray) -> np.ndarray:
    rows, cols = values.shape
    padded = np.zeros((-(-rows // COARSE) * COARSE, -(-cols // COARSE) * COARSE))
    padded[:rows, :cols] = values
    return padded.reshape(padded.shape[0] // COARSE, COARSE, -1, COARSE).mean(axis=(1, 3))


@dataclass(frozen=True)
class LocalMap:
    """Clipped log-odds ``(rows, cols)`` on ``grid``, in the frame of the node it is anchored at."""

    grid: GridSpec
    values: np.ndarray  # what a window's echoes meet
    free: np.ndarray  # what its free space meets: walls count against it, free space FREE_REWARD
    coarse: np.ndarray  # COARSE x COARSE block means of both, on a grid of COARSE times the resolution
    coarse_free: np.ndarray
    clip: float  # the largest value a cell can hold

    @classmethod
    def from_logodds(cls, grid: GridSpec, logodds: np.ndarray, *, clip: float) -> LocalMap:
        values, free = _read(logodds, clip)
        return cls(grid, values, free, _pooled(values), _pooled(free), clip)

    def refresh(self, logodds: np.ndarray, rows: slice, cols: slice) -> None:
        """Read the block ``rows, cols`` of ``logodds`` (the whole grid's) again, where it has changed."""
        r0, c0 = rows.start // COARSE * COARSE, cols.start // COARSE * COARSE
        r1 = min(-(-rows.stop // COARSE) * COARSE, logodds.shape[0])
        c1 = min(-(-cols.stop // COARSE) * COARSE, logodds.shape[1])
        values, free = _read(logodds[r0:r1, c0:c1], self.clip)
        self.values[r0:r1, c0:c1] = values
        self.free[r0:r1, c0:c1] = free
        self.coarse[r0 // COARSE : -(-r1 // COARSE), c0 // COARSE : -(-c1 // COARSE)] = _pooled(values)
        self.coarse_free[r0 // COARSE : -(-r1 // COARSE), c0 // COARSE : -(-c1 // COARSE)] = _pooled(free)

    def extent(self) -> tuple[float, float, float, float]:
        return self.grid.extent()


@dataclass(frozen=True)
class Match:
    """The best pose of a window in a local map's frame, how good it is, and how sure."""

    pose: tuple[float, float, float]
    score: float  # normalised: 1 when every point agrees fully with the map
    gain: float  # normalised score above that of the predicted pose
    covariance: np.ndarray  # (3, 3): x, y (m), theta (rad) in the map's frame
    rival: float = 0.0  # the best coarse score of another place in the search, as a share of the best


# Below this many point-cell reads a second thread costs more than it saves (a few tens of
# microseconds to hand over against about 2 ns a read).
MIN_SHARED_READS = 100_000


@cache
def _pool() -> ThreadPoolExecutor | None:
    """Threads for the kernels (they release the GIL): one per core the process may use, at most
    two, as a search's poses split evenly and each part is summed as it would be alone."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return ThreadPoolExecutor(2) if cores >= 2 else None


def _shared(score: Callable[[np.ndarray], np.ndarray], poses: np.ndarray, reads: int) -> np.ndarray:
    """``score(poses)`` along the first axis of ``poses``, in two halves on two threads when the work
    is worth it; the same numbers either way, each pose's sum taken in the same order."""
    pool = _pool()
    if pool is None or reads < MIN_SHARED_READS or len(poses) < 2:
        return score(poses)
    half = len(poses) // 2
    first = pool.submit(score, poses[:half])
    second = score(poses[half:])
    return np.concatenate([first.result(), second])


def _cube(
    x: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    values: tuple[np.ndarray, np.ndarray],
    grid: GridSpec,
    resolution: float,
    centre: tuple[float, float, float],
    angles: np.ndarray,
    half: int,
) -> np.ndarray:
    side = 2 * half + 1

    def score(part: np.ndarray) -> np.ndarray:
        origin = (grid.origin_x, grid.origin_y)
        return score_cube(x, y, w, values[0], values[1], *origin, resolution, centre[0], centre[1], part, half)

    return _shared(score, angles, len(x) * side * side * len(angles))


def _rival(cube: np.ndarray) -> float:
    """The best score of another place in the search, as a share of the best match's (1: another
    place fits as well, so the match cannot tell them apart; 0: none does).

    A place is a peak of the scores over x and y (the best turn at each): a part of the search that
    scores above halfway from the typical score to the best and does not touch the best's own part.
    A corridor's ridge is one part, however long, so a match along it has no rival; shelf rows
    two metres apart are parts of their own.
    """
    plane = cube.max(axis=0)
    best = float(plane.max())
    if best <= 0:
        return 0.0
    high = plane >= 0.5 * (best + float(np.median(plane)))
    labels, _ = components(high)
    others = high & (labels != labels.flat[int(np.argmax(plane))])
    return max(float(plane[others].max()), 0.0) / best if others.any() else 0.0


def _spread(cube: np.ndarray, angles: np.ndarray, xs: np.ndarray, ys: np.ndarray, tau: float) -> np.ndarray:
    """Covariance of the poses of a score cube, weighted by ``exp(score / tau)``."""
    p = np.exp((cube - cube.max()) / tau)
    p /= p.sum()
    pa, py, px = p.sum(axis=(1, 2)), p.sum(axis=(0, 2)), p.sum(axis=(0, 1))
    mean = np.array([px @ xs, py @ ys, pa @ angles])
    a, y, x = np.meshgrid(angles - mean[2], ys - mean[1], xs - mean[0], indexing="ij")
    d = np.stack([x.ravel(), y.ravel(), a.ravel()])
    return (d * p.ravel()) @ d.T


REFINE_STEPS = 4  # halvings of the refinement's step: a sixteenth of a cell and of the angular step


def _refine(
    points: tuple[np.ndarray, np.ndarray, np.ndarray],
    maps: tuple[np.ndarray, np.ndarray],
    grid: GridSpec,
    start: tuple[float, float, float],
    score: float,
    step_xy: float,
    step_theta: float,
) -> tuple[tuple[float, float, float], float]:
    """Climb from ``start`` on the grids read between cells: the best of the 27 poses a step around,
    then half the step, and so on (the cube's cells are too coarse for a lidar scan of a room, whose
    turn is told mostly by a shift of a few centimetres)."""
    best = np.array(start, dtype=np.float64)
    top = float(score_poses(*points, *maps, grid.origin_x, grid.origin_y, grid.resolution, best[None, :])[0])
    offsets = np.stack(np.meshgrid([-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], indexing="ij"), -1).reshape(
        -1, 3
    )
    for _ in range(REFINE_STEPS):
        candidates = best + offsets * np.array([step_xy, step_xy, step_theta])
        scores = _shared(
            lambda part: score_poses(*points, *maps, grid.origin_x, grid.origin_y, grid.resolution, part),
            candidates,
            len(points[0]) * len(candidates),
        )
        k = int(np.argmax(scores))
        if scores[k] > top:
            best, top = candidates[k], float(scores[k])
        step_xy, step_theta = step_xy / 2, step_theta / 2
    return (float(best[0]), float(best[1]), float(best[2])), max(top, score)


def angular_step(points: Points, resolution: float) -> float:
    """The turn that moves the farthest point by one cell (Cartographer's choice), within 0.1-2 deg."""
    return float(np.clip(resolution / max(points.reach, 1e-3), math.radians(0.1), math.radians(2.0)))


def match(
    points: Points,
    local: LocalMap,
    prediction: tuple[float, float, float],
    *,
    half_xy: float,
    half_theta: float,
    tau_per_weight: float,
    sharper_than: tuple[float, float] | None = None,
    rival_below: float | None = None,
) -> Match | None:
    """Search poses within ``half_xy`` metres and ``half_theta`` radians of ``prediction``.

    None, before the refinement that most of the time goes into, when the match is one the caller
    would not take: when its standard deviations are not below ``sharper_than`` (metres, radians)
    or another place scores ``rival_below`` of the best or more (see ``Match.rival``).
    """
    grid = local.grid
    res = grid.resolution
    coarse_res = res * COARSE
    n = max(1, math.ceil(half_xy / coarse_res))
    step = angular_step(points, coarse_res)
    m = max(1, math.ceil(half_theta / step))
    angles = prediction[2] + step * np.arange(-m, m + 1)
    pooled, coarse_maps = (points.coarse_x, points.coarse_y, points.coarse_w), (local.coarse, local.coarse_free)
    cube = _cube(*pooled, coarse_maps, grid, coarse_res, prediction, angles, n)
    rival = _rival(cube)
    if rival_below is not None and rival >= rival_below:
        return None
    offsets = coarse_res * np.arange(-n, n + 1)
    tau = tau_per_weight * max(points.hits, 1e-9)
    coarse_cov = _spread(cube, angles, prediction[0] + offsets, prediction[1] + offsets, tau)
    fine_step = step / COARSE
    # No match places a window better than a cell and the turn that moves its farthest point by one:
    # the local map's own windows are that much off from each other.
    quantum = np.diag([res**2, res**2, fine_step**2])
    extent = np.array([n * coarse_res, n * coarse_res, m * step])
    flat = _flat_directions(coarse_cov, extent)
    # The fine search only adds to the variances, so a match already too vague without it is refused
    # before it is searched.
    if sharper_than is not None and not _sharp(_unknown_along(coarse_cov + quantum, flat, extent), sharper_than):
        return None
    fine_angles = fine_step * np.arange(-COARSE, COARSE + 1)
    fine_offsets = res * np.arange(-COARSE, COARSE + 1)
    full, both = (points.x, points.y, points.w), (local.values, local.free)
    best: tuple[np.ndarray, tuple[float, float, float]] | None = None
    flat_cube = cube.ravel()
    peaks = np.argpartition(-flat_cube, PEAKS - 1)[:PEAKS] if flat_cube.size > PEAKS else np.arange(flat_cube.size)
    for flat_index in peaks[np.argsort(-flat_cube[peaks], kind="stable")]:
        a, i, j = np.unravel_index(flat_index, cube.shape)
        centre = (float(prediction[0] + offsets[j]), float(prediction[1] + offsets[i]), float(angles[a]))
        fine = _cube(*full, both, grid, res, centre, centre[2] + fine_angles, COARSE)
        if best is None or fine.max() > best[0].max():
            best = (fine, centre)
    assert best is not None
    fine, centre = best
    a, i, j = np.unravel_index(int(np.argmax(fine)), fine.shape)
    start = (
        float(centre[0] + fine_offsets[j]),
        float(centre[1] + fine_offsets[i]),
        float(centre[2] + fine_angles[a]),
    )
    fine_cov = _spread(fine, centre[2] + fine_angles, centre[0] + fine_offsets, centre[1] + fine_offsets, tau)
    covariance = _unknown_along(fine_cov + coarse_cov + quantum, flat, extent)
    if sharper_than is not None and not _sharp(covariance, sharper_than):
        return None
    pose, top = _refine(full, both, grid, start, float(fine[a, i, j]), res / 2, fine_step / 2)
    pose = _kept_along(pose, prediction, flat, extent)
    here = _cube(*full, both, grid, res, prediction, np.array([prediction[2]]), 0)
    scale = max(points.hits, 1e-9) * local.clip
    return Match(pose, top / scale, (top - float(here[0, 0, 0])) / scale, covariance, rival)


def _sharp(covariance: np.ndarray, sharper_than: tuple[float, float]) -> bool:
    """Whether the standard deviations are below ``sharper_than`` (metres, radians)."""
    deviation = np.sqrt(np.diag(covariance))
    return bool(deviation[2] < sharper_than[1] and max(deviation[0], deviation[1]) < sharper_than[0])


FLAT = 0.5  # of a uniform spread over the search: a direction the scores are that flat along is not known
UNKNOWN = 1e4  # its variance then, in units of the search's extent: the graph takes the odometry's word


def _flat_directions(spread: np.ndarray, extent: np.ndarray) -> np.ndarray:
    """The directions ``(3, k)``, in units of the search's ``extent``, along which the coarse scores are
    about as high across the whole search (along a corridor, say): the best pose along them is an
    accident of the noise, so a match is seen along the other directions only."""
    unit = np.diag(1.0 / extent)
    values, vectors = np.linalg.eigh(unit @ spread @ unit)
    return vectors[:, values > FLAT / 3.0]


def _unknown_along(covariance: np.ndarray, flat: np.ndarray, extent: np.ndarray) -> np.ndarray:
    """``covariance`` with the ``flat`` directions unknown: the graph takes the odometry's word there."""
    if not flat.shape[1]:
        return covariance
    unit, back = np.diag(1.0 / extent), np.diag(extent)
    return back @ (unit @ covariance @ unit + UNKNOWN * (flat @ flat.T)) @ back


def _kept_along(
    pose: tuple[float, float, float], prediction: tuple[float, float, float], flat: np.ndarray, extent: np.ndarray
) -> tuple[float, float, float]:
    """``pose`` with the prediction's value along the ``flat`` directions."""
    if not flat.shape[1]:
        return pose
    offset = np.diag(1.0 / extent) @ (np.array(pose) - np.array(prediction))
    offset -= flat @ (flat.T @ offset)
    moved = np.array(prediction) + offset * extent
    return float(moved[0]), float(moved[1]), float(moved[2])
