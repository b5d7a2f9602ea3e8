"""Local maps: a few consecutive windows drawn by the engine into a grid in the frame of their anchor.

A loop closure matches a new window against the windows recorded around an older node, drawn at
their current estimates relative to it: the map they make is only as wide as those few metres of
path, so the drift between the anchor and the far end of the map stays small (a map anchored far
from where the window falls would turn a small error of the anchor's heading into a large one of
position). Maps are drawn with the report's p1 model, whose log-odds add up: free space negative,
echoes positive. They are kept while their windows have not moved against each other.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..engine import build_map
from ..engine.policy import Prepared
from ..grid import GridSpec
from ..models.registry import build_model
from ..poses import between
from ._kernels import splat
from .matcher import LocalMap, Points
from .windows import Window

CACHED_MAPS = 48
MOVED = (0.02, np.radians(0.2))  # metres, radians: a window moved this much against the anchor is drawn again


def _logodds(prepared: Prepared, resolution: float) -> tuple[object, np.ndarray] | None:
    if not len(prepared):
        return None
    result = build_map(prepared, None, _THEORY, resolution=resolution)
    p = np.clip(result.layers["occ"], 1e-9, 1 - 1e-9)
    values = np.log(p / (1 - p))
    values[~result.observed] = 0.0
    return result.grid, values


_THEORY = build_model("p1", "bayes")


class LocalMaps:
    """Local maps by anchor node, drawn on demand and kept (the latest ``CACHED_MAPS``) until moved."""

    def __init__(self, windows: list[Window], *, span: int, resolution: float, clip: float) -> None:
        self.windows, self.span, self.resolution, self.clip = windows, span, resolution, clip
        self._cache: OrderedDict[int, tuple[np.ndarray, LocalMap | None]] = OrderedDict()
        self.drawn = 0

    def nodes(self, anchor: int, limit: int) -> range:
        """The windows a local map anchored at ``anchor`` holds (none at or after ``limit``)."""
        return range(max(0, anchor - self.span), min(limit, anchor + self.span + 1))

    def get(self, anchor: int, poses: np.ndarray, limit: int) -> LocalMap | None:
        members = self.nodes(anchor, limit)
        a = poses[anchor]
        rx, ry, rth = between((a[0], a[1], a[2]), (poses[members, 0], poses[members, 1], poses[members, 2]))
        relative = np.stack([rx, ry, rth], axis=1)
        cached = self._cache.get(anchor)
        if cached is not None and cached[0].shape == relative.shape:
            moved = np.abs(cached[0] - relative)
            if (moved[:, :2].max() <= MOVED[0]) and (moved[:, 2].max() <= MOVED[1]):
                self._cache.move_to_end(anchor)
                return cached[1]
        parts = [self.windows[q].prepared(tuple(row)) for q, row in zip(members, relative, strict=True)]
        drawn = _logodds(Prepared.concatenate(parts), self.resolution)
        local = None if drawn is None else LocalMap.from_logodds(drawn[0], drawn[1], clip=self.clip)  # type: ignore[arg-type]
        self.drawn += 1
        self._cache[anchor] = (relative, local)
        self._cache.move_to_end(anchor)
        while len(self._cache) > CACHED_MAPS:
            self._cache.popitem(last=False)
        return local


@dataclass(frozen=True)
class Drawn:
    """A window's own map: its cells with evidence, as points ``(K,)`` in the node's frame."""

    x: np.ndarray
    y: np.ndarray
    value: np.ndarray
    points: Points | None  # the same, thinned for matching

    @classmethod
    def of(cls, window: Window, *, resolution: float, clip: float, free_ratio: float) -> Drawn | None:
        drawn = _logodds(window.prepared(), resolution)
        if drawn is None:
            return None
        grid, values = drawn
        assert isinstance(grid, GridSpec)
        rows, cols = np.nonzero(values)
        x, y = grid.cell_to_world(rows, cols)
        points = Points.from_grid(grid, values, clip=clip, free_ratio=free_ratio)
        return cls(x, y, values[rows, cols], points)


class Submap:
    """The windows of a stretch of path added up as they come (Cartographer's active submap), in the
    frame their first node had when the submap began, so that new windows are matched against what
    the last few metres showed without drawing them all again for every window. A window's own map
    is added turned and shifted to its pose, each cell shared among the four it falls between."""

    def __init__(self, anchor: int, frame: tuple[float, float, float], *, resolution: float, clip: float) -> None:
        self.anchor, self.frame, self.resolution, self.clip = anchor, frame, resolution, clip
        self.grid: GridSpec | None = None
        self.values = np.zeros((0, 0))
        self.windows = 0
        self.path = 0.0  # metres of path its windows span
        self._local: LocalMap | None = None

    def insert(self, drawn: Drawn, pose: tuple[float, float, float]) -> None:
        """Add a window's own map with its node at ``pose`` in the submap's frame."""
        self.windows += 1
        c, s = math.cos(pose[2]), math.sin(pose[2])
        x = pose[0] + c * drawn.x - s * drawn.y
        y = pose[1] + s * drawn.x + c * drawn.y
        res = self.resolution
        box = GridSpec.around(x.min() - res, y.min() - res, x.max() + res, y.max() + res, res)
        if self.grid is None:
            self.grid, self.values = box, np.zeros(box.shape)
        else:
            union = self.grid.union(box.extent())
            if union != self.grid:
                grown = np.zeros(union.shape)
                r0, c0 = self.grid.offset_in(union) or (0, 0)
                grown[r0 : r0 + self.grid.rows, c0 : c0 + self.grid.cols] = self.values
                self.grid, self.values = union, grown
                self._local = None
        g = self.grid
        splat(drawn.x, drawn.y, drawn.value, self.values, g.origin_x, g.origin_y, res, *pose)
        if self._local is not None:
            r0, c0 = box.snapped_to(g).offset_in(g) or (0, 0)
            self._local.refresh(self.values, slice(r0, r0 + box.rows), slice(c0, c0 + box.cols))

    def local_map(self) -> LocalMap | None:
        if self.grid is None:
            return None
        if self._local is None:
            self._local = LocalMap.from_logodds(self.grid, self.values, clip=self.clip)
        return self._local
