"""The pose graph: window nodes, odometry edges and match edges, optimised by gtsam.

Nodes are the robots poses of the windows (gtsam ``Pose2``). Odometry between consecutive nodes is a
``BetweenFactorPose2`` whose noise grows with the path and the turns it took; a match of one window
against the local map anchored at another node is one too, with the match's covariance and, for
loop closures, a Cauchy kernel, so that a wrong closure pulls little (Agarwal et al., ICRA 2013
discuss such robust kernels). iSAM2 keeps the estimate current as the graph grows (Kaess et al.,
IJRR 2012); a final Levenberg-Marquardt run over the whole graph polishes it.
"""

from __future__ import annotations

import math
from typing import Any

import gtsam
import numpy as np

from .windows import Motion

Pose3 = tuple[float, float, float]
# The Cauchy kernel's scale, in standard deviations: a match errs beyond its covariance more often than
# a Gaussian would, but a kernel that gave way at one sigma would let the odometry's steady drift
# outweigh the loop closures and turn the whole map; wrong closures lie tens of sigma off.
CAUCHY = 6.0


def pose2(p: Any) -> gtsam.Pose2:
    """``p``: x, y, theta (a tuple or a row of an array)."""
    return gtsam.Pose2(float(p[0]), float(p[1]), float(p[2]))


def odometry_sigmas(motion: Motion, *, per_metre: float, per_radian: float) -> np.ndarray:
    """Standard deviations (x, y in m; theta in rad) of an odometry edge over ``motion``."""
    xy = 0.005 + 0.02 * motion.travel
    theta = math.radians(0.05) + per_metre * motion.travel + per_radian * motion.turn
    return np.array([xy, xy, theta])


def in_axes(pose: Pose3, covariance: np.ndarray) -> np.ndarray:
    """A covariance given in the axes of a map, expressed in the axes of ``pose`` in that map."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return rotation.T @ covariance @ rotation


class PoseGraph:
    def __init__(self) -> None:
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(0.01)
        self.isam = gtsam.ISAM2(params)
        self.graph = gtsam.NonlinearFactorGraph()  # every factor, for the final polish
        self._new = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        self.poses = np.zeros((0, 3))  # the estimate after the latest update, one row per node
        self._cauchy = gtsam.noiseModel.mEstimator.Cauchy.Create(CAUCHY)
        self._fresh: dict[int, np.ndarray] = {}
        self._waiting: set[int] = set()  # nodes not yet folded in: their estimate is their initial pose

    def __len__(self) -> int:
        return int(self.poses.shape[0])

    def _add(self, factor: gtsam.NonlinearFactor) -> None:
        self._new.add(factor)
        self.graph.add(factor)

    def add_node(self, key: int, initial: Pose3, *, prior: np.ndarray | None = None) -> None:
        self._values.insert(key, pose2(initial))
        self._waiting.add(key)
        self.poses = np.vstack([self.poses, np.asarray(initial, dtype=np.float64)[None, :]])
        if prior is not None:
            self._add(gtsam.PriorFactorPose2(key, pose2(initial), gtsam.noiseModel.Diagonal.Sigmas(prior)))

    def add_odometry(self, i: int, j: int, delta: Pose3, sigmas: np.ndarray) -> None:
        self._add(gtsam.BetweenFactorPose2(i, j, pose2(delta), gtsam.noiseModel.Diagonal.Sigmas(sigmas)))

    def add_match(self, i: int, j: int, relative: Pose3, covariance: np.ndarray, *, robust: bool) -> None:
        """Node ``j`` seen at ``relative`` in the frame of node ``i``; ``covariance`` in ``i``'s axes."""
        noise: Any = gtsam.noiseModel.Gaussian.Covariance(in_axes(relative, covariance))
        if robust:
            noise = gtsam.noiseModel.Robust.Create(self._cauchy, noise)
        self._add(gtsam.BetweenFactorPose2(i, j, pose2(relative), noise))

    def update(self, *, full: bool = False) -> None:
        """Fold the new nodes and factors in; ``full`` also reads every node's estimate back into
        ``poses`` (else only the newest node's: older rows may lag a little behind, see ``pose``)."""
        self.isam.update(self._new, self._values)
        self._new = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        self._fresh.clear()
        self._waiting.clear()
        if full:
            self.poses = gtsam.utilities.extractPose2(self.isam.calculateEstimate())
        elif len(self):
            self.poses[-1] = self.pose(len(self) - 1)

    def pose(self, key: int) -> np.ndarray:
        """The current estimate of one node."""
        if key in self._waiting:
            return self.poses[key]
        if key not in self._fresh:
            p = self.isam.calculateEstimatePose2(key)
            self._fresh[key] = np.array([p.x(), p.y(), p.theta()])
        return self._fresh[key]

    def polish(self) -> np.ndarray:
        """Levenberg-Marquardt over the whole graph from the current estimate; the poses it finds."""
        self.update(full=True)
        initial = gtsam.Values()
        for key, row in enumerate(self.poses):
            initial.insert(key, pose2(row))
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(50)
        result = gtsam.LevenbergMarquardtOptimizer(self.graph, initial, params).optimize()
        self.poses = gtsam.utilities.extractPose2(result)
        return self.poses
