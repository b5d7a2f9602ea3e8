"""The robot's path from /tf: the chain of transforms above its base frame, composed as it moves.

Many logs carry the robot's pose only as transforms: ``odom -> base_link`` from the base controller,
often with ``map -> odom`` from a localiser on top. Each transform of a base frame is one pose sample:
the base frame's transform composed with the latest transform of every frame above it, up to the top
of the tree (``odom``, or ``map`` when a localiser publishes), stamped with the base transform's own
stamp. Which frame is the base is the first of the base frames (``base_footprint``, ``base_link``)
that /tf moves.
"""

from __future__ import annotations

import math

import numpy as np

from ..constants import BASE_FRAMES
from ..poses import compose
from .messages import Transforms

Pose = tuple[float, float, float]


class TfTrack:
    """Transforms in, pose samples of the base frame out (see the module's description)."""

    def __init__(self, bases: tuple[str, ...] = BASE_FRAMES) -> None:
        self.bases = bases
        self.base: str | None = None
        self.latest: dict[str, tuple[str, Pose]] = {}  # child frame: its parent and transform

    def add(self, transforms: Transforms) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The pose samples (t, x, y, yaw) that ``transforms`` make, in the order they came."""
        out: list[tuple[float, float, float, float]] = []
        for parent, child, x, y, yaw, t in zip(
            transforms.parent,
            transforms.child,
            transforms.x.tolist(),
            transforms.y.tolist(),
            transforms.yaw.tolist(),
            transforms.t.tolist(),
            strict=True,
        ):
            if not all(map(math.isfinite, (x, y, yaw, t))) or parent == child:
                continue
            self.latest[child] = (parent, (x, y, yaw))
            if self.base is None and child in self.bases:
                self.base = child
            if child == self.base:
                out.append((t, *self._pose(child)))
        if not out:
            empty = np.zeros(0)
            return empty, empty, empty, empty
        t, x, y, yaw = (np.array(column) for column in zip(*out, strict=True))
        return t, x, y, yaw

    def _pose(self, frame: str) -> Pose:
        parent, pose = self.latest[frame]
        seen = {frame}
        while parent in self.latest and parent not in seen:  # a loop in the tree ends the chain
            seen.add(parent)
            above, step = self.latest[parent]
            x, y, yaw = compose(step, pose)
            pose = (float(x), float(y), float(yaw))
            parent = above
        return pose
