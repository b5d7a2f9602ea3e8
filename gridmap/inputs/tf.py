"""Sensor mounts: planar transforms chained up to the robot base, from TF or from a rig file."""

from __future__ import annotations

import math

from ..constants import BASE_FRAMES
from ..errors import RecordingError
from ..rig import SonarRig
from .messages import Transforms

Mount = tuple[float, float, float]  # x, y (m), yaw (rad) in the robot base frame


def compose(a: Mount, b: Mount) -> Mount:
    """Pose ``b`` given in frame ``a``, expressed in ``a``'s parent."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]


class Mounts:
    """Where each sensor frame sits on the robot: ``rig`` when given, else TF chained to a base frame.

    Transforms are added as they are read (``/tf_static`` and ``/tf`` alike;
    the first transform of each child frame wins).
    """

    def __init__(self, rig: SonarRig | None = None, bases: tuple[str, ...] = BASE_FRAMES, source: str = "") -> None:
        self.rig, self.source = rig, source
        self.bases = bases
        self.edges: dict[str, tuple[str, Mount]] = {}
        self.known: dict[str, Mount] = {}

    def prefer_base(self, frame: str) -> None:
        """The pose source's body frame goes first among the base frames."""
        frame = frame.lstrip("/")
        if frame and self.bases[0] != frame:
            self.bases = (frame, *[b for b in self.bases if b != frame])
            self.known.clear()

    def add(self, transforms: Transforms) -> None:
        for parent, child, x, y, yaw in zip(
            transforms.parent,
            transforms.child,
            transforms.x.tolist(),
            transforms.y.tolist(),
            transforms.yaw.tolist(),
            strict=True,
        ):
            if child not in self.edges and all(map(math.isfinite, (x, y, yaw))):
                self.edges[child] = (parent, (x, y, yaw))

    def chain(self, frame: str, base: str) -> Mount | None:
        """Transforms from ``frame`` up to ``base``; None when the chain never reaches it."""
        pose: Mount = (0.0, 0.0, 0.0)
        seen = set()
        while frame != base:
            if frame not in self.edges or frame in seen:
                return None
            seen.add(frame)
            parent, step = self.edges[frame]
            pose = compose(step, pose)
            frame = parent
        return pose

    def lookup(self, frame: str) -> Mount | None:
        frame = frame.lstrip("/")
        if frame in self.known:
            return self.known[frame]
        mount: Mount | None = None
        if self.rig is not None:
            index = self.rig.index()
            if frame in index:
                i = index[frame]
                mount = (float(self.rig.x[i]), float(self.rig.y[i]), float(self.rig.yaw[i]))
        elif frame in self.bases:
            mount = (0.0, 0.0, 0.0)
        else:
            for base in self.bases:
                mount = self.chain(frame, base)
                if mount is not None:
                    break
        if mount is not None:
            self.known[frame] = mount
        return mount

    def require(self, frame: str) -> Mount:
        mount = self.lookup(frame)
        if mount is not None:
            return mount
        if self.rig is not None:
            raise RecordingError(f"--rig has no sonar named {frame} (it has {', '.join(self.rig.names)})")
        raise RecordingError(
            f"{self.source}: no transform from {frame} to {self.bases[0]} on /tf_static or /tf; "
            "give the mounts with --rig"
        )
