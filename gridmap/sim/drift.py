"""Odometry made to drift from true poses: for testing a pose corrector on logs that only have good poses.

The public laser datasets ship corrected poses, not the raw odometry; to see how well poses are
recovered from odometry alone, the odometry is made from the corrected poses the way a wheeled base
gets it wrong (the odometry motion model of Thrun, Burgard and Fox, Probabilistic Robotics, 5.4):
every step between two poses is turned and stretched by seeded random errors that grow with the
turn and the distance, plus a systematic heading drift per metre and a scale error, as unequal or
misjudged wheel radii give.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..poses import between, wrap


@dataclass(frozen=True)
class OdometryDrift:
    """Errors per step: ``turn`` (std, per radian turned), ``walk`` (heading std, rad per square root of
    a metre travelled), ``stretch`` (length std, per square root of a metre); systematic ``bias`` (rad
    of heading per metre travelled) and ``scale`` (relative error of every length)."""

    turn: float = 0.02
    walk: float = math.radians(0.5)
    stretch: float = 0.01
    bias: float = math.radians(0.05)
    scale: float = 0.01


def drifted(
    x: np.ndarray, y: np.ndarray, theta: np.ndarray, *, model: OdometryDrift, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Odometry poses ``(N,)`` for true poses ``(N,)`` in time order: the first the same, then each step
    of the truth with the model's errors, integrated."""
    rng = np.random.default_rng(seed)
    dx, dy, dth = between((x[:-1], y[:-1], theta[:-1]), (x[1:], y[1:], theta[1:]))
    length = np.hypot(dx, dy)
    n = len(length)
    turn_error = rng.normal(0.0, 1.0, n) * model.turn * np.abs(dth)
    turn_error += rng.normal(0.0, 1.0, n) * model.walk * np.sqrt(length)
    stretch = 1.0 + model.scale + rng.normal(0.0, 1.0, n) * model.stretch / np.sqrt(np.maximum(length, 1e-9))
    stretch = np.where(length > 0, stretch, 1.0)
    steps_theta = dth + turn_error + model.bias * length
    out_x, out_y, out_theta = np.empty(n + 1), np.empty(n + 1), np.empty(n + 1)
    out_x[0], out_y[0], out_theta[0] = x[0], y[0], theta[0]
    # Each step is taken in the odometry's own heading before it (sequential: cumulative sums).
    heading = theta[0] + np.concatenate([[0.0], np.cumsum(steps_theta)])
    c, s = np.cos(heading[:-1]), np.sin(heading[:-1])
    out_x[1:] = x[0] + np.cumsum((c * dx - s * dy) * stretch)
    out_y[1:] = y[0] + np.cumsum((s * dx + c * dy) * stretch)
    out_theta[:] = wrap(heading)
    return out_x, out_y, out_theta
