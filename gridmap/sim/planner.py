"""Collision-free tours through a world, planned on an inflated occupancy grid."""

from __future__ import annotations

import math

import numba
import numpy as np

from ..grid import GridSpec
from ..world import World

PLAN_RESOLUTION = 0.1
WAYPOINT_SPACING = 1.4  # metres between tour waypoints: about one per sonar range


class FreeSpace:
    """Cells where the robot centre may go: at least ``clearance`` metres from any surface."""

    def __init__(self, world: World, clearance: float) -> None:
        xmin, ymin, xmax, ymax = world.bounds()
        self.grid = GridSpec.around(xmin, ymin, xmax, ymax, PLAN_RESOLUTION)
        cx, cy = self.grid.cell_centres()
        distance = world.clearance(cx.ravel(), cy.ravel()).reshape(self.grid.shape)
        self.distance = distance
        self.free = distance >= clearance

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        row, col = self.grid.world_to_cell(np.array(x), np.array(y))
        return int(row), int(col)

    def wavefront(self, start: tuple[int, int]) -> np.ndarray:
        """8-connected step distance from ``start`` to every free cell (-1 where unreachable)."""
        return _wavefront(self.free, start[0], start[1])

    def descend(self, dist: np.ndarray, goal: tuple[int, int]) -> list[tuple[int, int]]:
        """Cells from the wavefront's source to ``goal``, following decreasing distance."""
        path = [goal]
        row, col = goal
        while dist[row, col] > 0:
            best = None
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    r, c = row + dr, col + dc
                    if 0 <= r < dist.shape[0] and 0 <= c < dist.shape[1] and 0 <= dist[r, c] < dist[row, col]:
                        key = (dist[r, c], abs(dr) + abs(dc))
                        if best is None or key < best[0]:
                            best = (key, (r, c))
            assert best is not None  # a positive distance always has a smaller neighbour
            row, col = best[1]
            path.append((row, col))
        return path[::-1]

    def line_of_sight(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        n = max(2, int(math.hypot(b[0] - a[0], b[1] - a[1]) / (PLAN_RESOLUTION / 2)) + 1)
        xs, ys = np.linspace(a[0], b[0], n), np.linspace(a[1], b[1], n)
        rows, cols = self.grid.world_to_cell(xs, ys)
        if not self.grid.contains(rows, cols).all():
            return False
        return bool(self.free[rows, cols].all())


@numba.njit(cache=True)
def _wavefront(free: np.ndarray, start_row: int, start_col: int) -> np.ndarray:
    # A tour plans a wavefront from every waypoint it reaches: breadth first in compiled code, as a
    # whole-grid numpy expansion per step costs a second per tour.
    rows, cols = free.shape
    dist = np.full((rows, cols), -1, dtype=np.int64)
    if not free[start_row, start_col]:
        return dist
    queue = np.empty(rows * cols, dtype=np.int64)
    queue[0] = start_row * cols + start_col
    dist[start_row, start_col] = 0
    head, tail = 0, 1
    while head < tail:
        cell = queue[head]
        head += 1
        row, col = cell // cols, cell % cols
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                r, c = row + dr, col + dc
                if 0 <= r < rows and 0 <= c < cols and free[r, c] and dist[r, c] < 0:
                    dist[r, c] = dist[row, col] + 1
                    queue[tail] = r * cols + c
                    tail += 1
    return dist


def _simplify(space: FreeSpace, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Drop intermediate points while the straight line stays in free space."""
    out = [points[0]]
    i = 0
    while i < len(points) - 1:
        j = len(points) - 1
        while j > i + 1 and not space.line_of_sight(points[i], points[j]):
            j -= 1
        out.append(points[j])
        i = j
    return out


def plan_tour(world: World, start: tuple[float, float], clearance: float) -> list[tuple[float, float]]:
    """A closed path from ``start`` through every reachable part of the world and back.

    Waypoints are the most open cell of each ``WAYPOINT_SPACING`` block, visited
    greedily nearest-first along the free space; every leg keeps ``clearance``.
    """
    space = FreeSpace(world, clearance)
    here = space.cell_of(*start)
    reachable = space.wavefront(here) >= 0
    if not reachable.any():
        return [start]
    block = max(1, round(WAYPOINT_SPACING / PLAN_RESOLUTION))
    candidates = []
    rows, cols = space.grid.shape
    for r0 in range(0, rows, block):
        for c0 in range(0, cols, block):
            window = np.where(
                reachable[r0 : r0 + block, c0 : c0 + block], space.distance[r0 : r0 + block, c0 : c0 + block], -1.0
            )
            if window.max() >= clearance:
                r, c = np.unravel_index(np.argmax(window), window.shape)
                candidates.append((r0 + int(r), c0 + int(c)))
    legs: list[list[tuple[int, int]]] = []
    current = here
    remaining = set(candidates)
    while remaining:
        dist = space.wavefront(current)
        goal = min(remaining, key=lambda rc: (dist[rc], rc))
        remaining.discard(goal)
        legs.append(space.descend(dist, goal))
        current = goal
    legs.append(space.descend(space.wavefront(current), here))
    tour: list[tuple[float, float]] = [start]
    for leg in legs:
        points = [tuple(float(v) for v in space.grid.cell_to_world(r, c)) for r, c in leg]
        points[0] = tour[-1]
        # Each leg is simplified on its own so that no waypoint is cut away.
        tour.extend(_simplify(space, points)[1:])  # type: ignore[arg-type]
    return tour
