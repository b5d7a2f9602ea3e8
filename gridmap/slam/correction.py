"""What the corrector hands on: the odometry's calibration and the corrected poses of its nodes, as
transforms of odometry tracks that the readings builder applies to the samples as they are decoded."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..poses import PoseTrack, between, compose, wrap


@dataclass(frozen=True)
class Calibration:
    """A heading drift the odometry has and should not: ``heading_per_metre`` rad are added to its
    heading for every metre it travels (unequal wheel radii turn a robot slowly one way)."""

    heading_per_metre: float = 0.0

    def start(self) -> Calibrator:
        return Calibrator(self.heading_per_metre)


class Calibrator:
    """Odometry tracks through a calibration, piece by piece: the same samples, to the last bit, however
    they are cut (a reader's batches cut them where its buffers fill, and the corrector's discrete
    choices can turn on a difference in the twelfth decimal)."""

    def __init__(self, heading_per_metre: float) -> None:
        self.kappa = heading_per_metre
        # The last sample's raw x, y; calibrated x, y; and the extra heading reached, unwrapped.
        self.last: tuple[float, float, float, float, float] | None = None

    def __call__(self, track: PoseTrack) -> PoseTrack:
        if not len(track) or self.kappa == 0.0:
            return track
        x, y, theta = track.x, track.y, track.theta
        if self.last is None:
            self.last = (float(x[0]), float(y[0]), float(x[0]), float(y[0]), 0.0)
        rx, ry, cx, cy, extra0 = self.last
        # The extra heading grows with the path; each step of the raw track is turned by the extra
        # heading reached before it. Every running sum starts from the carried value and adds one
        # term at a time, so a cut changes no rounding.
        step_x, step_y = np.diff(np.concatenate([[rx], x])), np.diff(np.concatenate([[ry], y]))
        extra = np.cumsum(np.concatenate([[extra0], self.kappa * np.hypot(step_x, step_y)]))
        c, s = np.cos(extra[:-1]), np.sin(extra[:-1])
        out_x = np.cumsum(np.concatenate([[cx], c * step_x - s * step_y]))[1:]
        out_y = np.cumsum(np.concatenate([[cy], s * step_x + c * step_y]))[1:]
        self.last = (float(x[-1]), float(y[-1]), float(out_x[-1]), float(out_y[-1]), float(extra[-1]))
        return PoseTrack(track.t, out_x, out_y, wrap(theta + extra[1:]))


@dataclass(frozen=True)
class Correction:
    """Corrected poses ``(K, 3)`` of the nodes at ``times`` ``(K,)``, against their (calibrated)
    odometry poses; between nodes, the odometry since the node before and until the node after,
    blended by time, so the correction follows the path without any lever arm."""

    times: np.ndarray
    odometry: np.ndarray
    corrected: np.ndarray
    calibration: Calibration = field(default_factory=Calibration)
    report: dict[str, Any] = field(default_factory=dict)

    def transform(self) -> Any:
        """A callable taking the raw odometry track piece by piece to corrected poses."""
        calibrator = self.calibration.start()
        return lambda track: self.apply(calibrator(track))

    def apply(self, track: PoseTrack) -> PoseTrack:
        if not len(track) or not len(self.times):
            return track
        t = track.t
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 1)
        after = np.minimum(k + 1, len(self.times) - 1)
        span = self.times[after] - self.times[k]
        alpha = np.where(span > 0, np.clip((t - self.times[k]) / np.where(span > 0, span, 1.0), 0.0, 1.0), 0.0)
        here = (track.x, track.y, track.theta)

        def through(index: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            odometry = (self.odometry[index, 0], self.odometry[index, 1], self.odometry[index, 2])
            corrected = (self.corrected[index, 0], self.corrected[index, 1], self.corrected[index, 2])
            return compose(corrected, between(odometry, here))

        a, b = through(k), through(after)
        x = a[0] + alpha * (b[0] - a[0])
        y = a[1] + alpha * (b[1] - a[1])
        theta = wrap(a[2] + alpha * wrap(b[2] - a[2]))
        return PoseTrack(t, x, y, theta)

    def moved(self, turn: float, shift: tuple[float, float]) -> Correction:
        """The same correction in a frame turned by ``turn`` (rad) about the origin and then shifted:
        its map, as rigid as before, moved as a whole (to take the gauge out of a comparison)."""
        x, y, theta = compose(
            (shift[0], shift[1], turn), (self.corrected[:, 0], self.corrected[:, 1], self.corrected[:, 2])
        )
        return replace(self, corrected=np.c_[x, y, theta])

    @property
    def identity(self) -> bool:
        return bool(np.array_equal(self.odometry, self.corrected)) and self.calibration.heading_per_metre == 0.0


def heading_drift(
    times: np.ndarray, odometry: np.ndarray, corrected: np.ndarray, travel: np.ndarray
) -> tuple[float, float]:
    """The odometry's heading drift per metre (rad/m) that the corrected nodes show, and its standard
    error: the least-squares slope of the heading the corrected poses turned beyond the odometry's,
    node to node, against the path travelled."""
    if len(times) < 3 or not travel.sum() > 0:
        return 0.0, math.inf
    extra = wrap(np.diff(np.unwrap(corrected[:, 2])) - np.diff(np.unwrap(odometry[:, 2])))
    slope = float((travel @ extra) / (travel @ travel))
    residual = extra - slope * travel
    error = float(np.sqrt((residual @ residual) / max(len(travel) - 1, 1) / (travel @ travel)))
    return slope, error
