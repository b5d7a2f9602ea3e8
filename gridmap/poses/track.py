"""Pose tracks: timed robot poses, interpolation at echo stamps, wheel odometry."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike


def wrap(angle: ArrayLike) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class PoseTrack:
    """Robot poses ``(M,)``: time (s, increasing), x, y (m), theta (rad) in the map frame."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray

    @classmethod
    def from_samples(cls, t: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray) -> PoseTrack:
        """Sorted by time; samples with a repeated stamp keep the last one; non-finite samples are left out."""
        t = np.asarray(t, dtype=np.float64)
        x, y, theta = (np.asarray(v, np.float64) for v in (x, y, theta))
        finite = np.isfinite(t) & np.isfinite(x) & np.isfinite(y) & np.isfinite(theta)
        if not finite.all():
            t, x, y, theta = t[finite], x[finite], y[finite], theta[finite]
        if not len(t):
            return cls(t, x, y, theta)
        order = np.argsort(t, kind="stable")
        t = t[order]
        keep = np.append(t[1:] != t[:-1], True)
        idx = order[keep]
        return cls(t[keep], x[idx], y[idx], theta[idx])

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def covers(self, t: np.ndarray) -> np.ndarray:
        return (t >= self.t[0]) & (t <= self.t[-1])

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose at times ``t`` ``(N,)`` inside the track: linear in x, y; theta the shorter way round.

        Each stamp uses only the two samples around it, so the result does not
        depend on which other samples the track holds.
        """
        x = np.interp(t, self.t, self.x)
        y = np.interp(t, self.t, self.y)
        if len(self.t) == 1:
            return x, y, np.full(np.shape(t), self.theta[0])
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2)
        span = self.t[k + 1] - self.t[k]
        alpha = np.clip((t - self.t[k]) / span, 0.0, 1.0)
        turn = wrap(self.theta[k + 1] - self.theta[k])
        return x, y, wrap(self.theta[k] + alpha * turn)


class WheelOdometry:
    """Dead reckoning from wheel angles, fed in pieces: the same poses however the samples are cut.

    ``add`` takes wheel angles (rad) at increasing times and returns the poses
    at those times (midpoint rule); the first sample ever is at ``start``.
    """

    def __init__(self, *, wheel_radius: float, wheel_separation: float, start: tuple[float, float, float]) -> None:
        self.radius, self.separation = wheel_radius, wheel_separation
        self.state: tuple[float, float, float, float, float, float] | None = None  # t, left, right, x, y, theta
        self.start = start

    def add(self, t: np.ndarray, left: np.ndarray, right: np.ndarray) -> PoseTrack:
        if not len(t):
            return PoseTrack(t, t, t, t)
        if self.state is None:
            x0, y0, th0 = self.start
            self.state = (float(t[0]) - 1.0, float(left[0]), float(right[0]), x0, y0, th0)
        t0, l0, r0, x0, y0, th0 = self.state
        dl = np.diff(np.concatenate([[l0], left])) * self.radius
        dr = np.diff(np.concatenate([[r0], right])) * self.radius
        ds = (dl + dr) / 2
        dth = (dr - dl) / self.separation
        theta = np.cumsum(np.concatenate([[th0], dth]))  # sequential sums: independent of the cut
        mid = theta[:-1] + dth / 2
        x = np.cumsum(np.concatenate([[x0], ds * np.cos(mid)]))[1:]
        y = np.cumsum(np.concatenate([[y0], ds * np.sin(mid)]))[1:]
        self.state = (float(t[-1]), float(left[-1]), float(right[-1]), float(x[-1]), float(y[-1]), float(theta[-1]))
        return PoseTrack(np.asarray(t, np.float64), x, y, wrap(theta[1:]))


Pose = tuple[Any, Any, Any]  # x, y (m), theta (rad): arrays of one shape, or floats


def compose(a: Pose, b: Pose) -> Pose:
    """Pose ``b`` given in the frame of pose ``a``, expressed in ``a``'s parent frame."""
    c, s = np.cos(a[2]), np.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap(a[2] + b[2])


def inverse(a: Pose) -> Pose:
    c, s = np.cos(a[2]), np.sin(a[2])
    return -c * a[0] - s * a[1], s * a[0] - c * a[1], wrap(-a[2])


def between(a: Pose, b: Pose) -> Pose:
    """Pose ``b`` in the frame of pose ``a``."""
    c, s = np.cos(a[2]), np.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return c * dx + s * dy, -s * dx + c * dy, wrap(b[2] - a[2])
