"""Pose tracks: timed robot poses, interpolation at echo stamps, wheel odometry."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def wrap(angle: np.ndarray) -> np.ndarray:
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
        """Sorted by time; samples with a repeated stamp keep the last one."""
        t = np.asarray(t, dtype=np.float64)
        order = np.argsort(t, kind="stable")
        t = t[order]
        keep = np.append(t[1:] != t[:-1], True)
        idx = order[keep]
        return cls(
            t[keep], np.asarray(x, np.float64)[idx], np.asarray(y, np.float64)[idx], np.asarray(theta, np.float64)[idx]
        )

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def covers(self, t: np.ndarray) -> np.ndarray:
        return (t >= self.t[0]) & (t <= self.t[-1])

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose at times ``t`` ``(N,)``: linear in x, y; theta along the shorter way round the circle."""
        x = np.interp(t, self.t, self.x)
        y = np.interp(t, self.t, self.y)
        theta = wrap(np.interp(t, self.t, np.unwrap(self.theta)))
        return x, y, theta


def integrate_wheels(
    t: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    *,
    wheel_radius: float,
    wheel_separation: float,
    start: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> PoseTrack:
    """Dead reckoning from wheel angles (rad) ``(M,)`` with the midpoint rule."""
    dl = np.diff(left) * wheel_radius
    dr = np.diff(right) * wheel_radius
    ds = (dl + dr) / 2
    dth = (dr - dl) / wheel_separation
    theta = start[2] + np.concatenate([[0.0], np.cumsum(dth)])
    mid = theta[:-1] + dth / 2
    x = start[0] + np.concatenate([[0.0], np.cumsum(ds * np.cos(mid))])
    y = start[1] + np.concatenate([[0.0], np.cumsum(ds * np.sin(mid))])
    return PoseTrack(np.asarray(t, np.float64), x, y, wrap(theta))
