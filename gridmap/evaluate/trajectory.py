"""Trajectory errors as the SLAM community measures them (Sturm et al., IROS 2012; the ``evo`` package).

Poses are associated by stamp: each pose of the shorter trajectory with the nearest of the other, when
within ``max_diff`` seconds (evo's default association). The absolute trajectory error (ATE) is the
distance between associated positions, as they are and after the rigid motion that fits the estimate
best to the reference (Umeyama's least squares, in the plane: a turn and a shift, no scale). The
relative pose error (RPE) compares the motion between pairs of poses ``delta`` metres of reference
path apart (consecutive pairs): the length of the translation, and the angle, of
``inv(ref_i^-1 ref_j) est_i^-1 est_j``. Paths are ``(M, 4)`` rows of stamp, x, y, theta.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..poses import between, wrap

MAX_DIFF = 0.01  # seconds: evo's default for associating poses by stamp


@dataclass(frozen=True)
class TrajectoryErrors:
    poses: int  # associated poses
    ate_rmse: float  # metres, after alignment
    ate_mean: float
    ate_max: float
    raw_rmse: float  # metres, as the trajectories are (no alignment)
    raw_mean: float
    raw_max: float
    rpe_pairs: int
    rpe_rmse: float  # metres of translation error per ``delta`` metres of path
    rpe_mean: float
    rpe_angle_rmse: float  # degrees per ``delta`` metres of path
    delta: float
    turn: float  # degrees: the turn of the alignment

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.__dict__.items()}


def associate(first: np.ndarray, second: np.ndarray, max_diff: float = MAX_DIFF) -> tuple[np.ndarray, np.ndarray]:
    """Row indices of the poses of ``first`` and ``second`` that share a stamp within ``max_diff``:
    each of the shorter's with the nearest of the longer's."""
    swap = len(second) < len(first)
    short, long = (second, first) if swap else (first, second)
    stamps = long[:, 0]
    right = np.clip(np.searchsorted(stamps, short[:, 0]), 1, max(len(stamps) - 1, 1))
    left = right - 1
    nearest = np.where(np.abs(stamps[left] - short[:, 0]) <= np.abs(stamps[right] - short[:, 0]), left, right)
    ok = np.abs(stamps[nearest] - short[:, 0]) <= max_diff
    a, b = np.flatnonzero(ok), nearest[ok]
    return (b, a) if swap else (a, b)


def fit(estimate: np.ndarray, reference: np.ndarray) -> tuple[float, np.ndarray]:
    """The turn (rad) and shift ``(2,)`` that bring positions ``estimate`` ``(M, 2)`` closest to
    ``reference`` in least squares (Umeyama 1991, without scale)."""
    mean_e, mean_r = estimate.mean(axis=0), reference.mean(axis=0)
    covariance = (reference - mean_r).T @ (estimate - mean_e) / len(estimate)
    u, _, vt = np.linalg.svd(covariance)
    s = np.diag([1.0, np.sign(np.linalg.det(u) * np.linalg.det(vt)) or 1.0])
    rotation = u @ s @ vt
    return math.atan2(rotation[1, 0], rotation[0, 0]), mean_r - rotation @ mean_e


def alignment(estimate: np.ndarray, reference: np.ndarray, *, max_diff: float = MAX_DIFF) -> tuple[float, np.ndarray]:
    """The turn (rad) and shift of the alignment the ATE is measured after: of paths ``(M, 4)``,
    associated by stamp."""
    est, ref = _associated(estimate, reference, max_diff)
    return fit(est[:, 1:3], ref[:, 1:3])


def _associated(estimate: np.ndarray, reference: np.ndarray, max_diff: float) -> tuple[np.ndarray, np.ndarray]:
    """The rows of both paths that pair up by stamp; at least three."""
    e_rows, r_rows = associate(estimate, reference, max_diff)
    if len(e_rows) < 3:
        raise InputError(
            f"only {len(e_rows)} poses of the trajectory have a reference pose within {max_diff:g} s "
            "(are both on the same clock?)"
        )
    return estimate[e_rows], reference[r_rows]


def _stats(values: np.ndarray) -> tuple[float, float, float]:
    return float(np.sqrt(np.mean(values**2))), float(values.mean()), float(values.max())


def trajectory_errors(
    estimate: np.ndarray, reference: np.ndarray, *, delta: float = 1.0, max_diff: float = MAX_DIFF
) -> TrajectoryErrors:
    est, ref = _associated(estimate, reference, max_diff)
    turn, shift = fit(est[:, 1:3], ref[:, 1:3])
    c, s = math.cos(turn), math.sin(turn)
    moved = est[:, 1:3] @ np.array([[c, s], [-s, c]]) + shift
    aligned = np.hypot(*(moved - ref[:, 1:3]).T)
    raw = np.hypot(*(est[:, 1:3] - ref[:, 1:3]).T)
    # RPE: consecutive pairs, each ``delta`` metres of reference path after the one before.
    step = np.hypot(np.diff(ref[:, 1]), np.diff(ref[:, 2]))
    ids = [0]
    path = 0.0
    for row, length in enumerate(step.tolist(), start=1):
        path += length
        if path >= delta:
            ids.append(row)
            path = 0.0
    i, j = np.array(ids[:-1], dtype=np.int64), np.array(ids[1:], dtype=np.int64)
    ref_motion = between((ref[i, 1], ref[i, 2], ref[i, 3]), (ref[j, 1], ref[j, 2], ref[j, 3]))
    est_motion = between((est[i, 1], est[i, 2], est[i, 3]), (est[j, 1], est[j, 2], est[j, 3]))
    error = between(ref_motion, est_motion)
    translation = np.hypot(error[0], error[1])
    angle = np.degrees(np.abs(wrap(error[2])))
    rpe = _stats(translation) if len(translation) else (math.nan, math.nan, math.nan)
    return TrajectoryErrors(
        len(est),
        *_stats(aligned),
        *_stats(raw),
        len(translation),
        rpe[0],
        rpe[1],
        float(np.sqrt(np.mean(angle**2))) if len(angle) else math.nan,
        delta,
        math.degrees(turn),
    )
