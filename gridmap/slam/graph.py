"""The pose graph: window nodes, odometry edges and match edges, optimised by gtsam.

Nodes are the robots poses of the windows (gtsam ``Pose2``). Odometry between consecutive nodes is a
``BetweenFactorPose2`` whose noise grows with the path and the turns it took; a match of one window
against the local map anchored at another node is one too, with the match's covariance and, for
loop closures, a Cauchy kernel, so that a wrong closure pulls little (Agarwal et al., ICRA 2013
discuss such robust kernels). iSAM2 keeps the estimate current as the graph grows (Kaess et al.,
IJRR 2012); a final Levenberg-Marquardt run over the whole graph polishes it.

iSAM2 holds only the latest ``horizon`` nodes or so. A closure to an old node re-eliminates the
Bayes tree from that node's clique to the root, and on a long log that passes every place again and
again that tree ties every node to many others: its memory and each update's time grew with the
log (750 MB and 350 s for a 20 000-step tour, 162 s of it in iSAM2). So once the nodes in iSAM2
pass ``horizon``, the older half is frozen at its estimate and iSAM2 begins again from the newer
half: an edge to a frozen node becomes a prior on the live one, as if that node were exact (the
frozen part of the path is a map the new windows are placed in). The final Levenberg-Marquardt
run still takes every edge as it is, over the whole graph, so frozen nodes are corrected there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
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


def _isam() -> gtsam.ISAM2:
    params = gtsam.ISAM2Params()
    params.setRelinearizeThreshold(0.01)
    return gtsam.ISAM2(params)


@dataclass(frozen=True)
class Edge:
    """An edge as measured: node ``j`` at ``relative`` in the frame of node ``i``, with the error's
    covariance (in ``j``'s axes, as gtsam's ``BetweenFactorPose2`` takes it) and robust or not; and
    the factor that says so."""

    i: int
    j: int
    relative: gtsam.Pose2
    covariance: np.ndarray
    robust: bool
    factor: gtsam.NonlinearFactor


class PoseGraph:
    def __init__(self, *, horizon: int = 1_000_000) -> None:
        self.horizon = horizon
        self.isam = _isam()
        self.graph = gtsam.NonlinearFactorGraph()  # every factor, for the final polish
        self.edges: list[Edge] = []  # every edge, for iSAM2 to begin again from
        self.frozen = 0  # nodes below this key are held at their estimate, out of iSAM2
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

    def _add_edge(self, edge: Edge) -> None:
        self.graph.add(edge.factor)
        self.edges.append(edge)
        live = self._live(edge)
        if live is not None:
            self._new.add(live)

    def _noise(self, covariance: np.ndarray, robust: bool) -> Any:
        noise: Any = gtsam.noiseModel.Gaussian.Covariance(covariance)
        return gtsam.noiseModel.Robust.Create(self._cauchy, noise) if robust else noise

    def _live(self, edge: Edge) -> gtsam.NonlinearFactor | None:
        """The edge as iSAM2 takes it: its factor between live nodes, a prior on its live end when
        the other is frozen, nothing when both are."""
        i_frozen, j_frozen = edge.i < self.frozen, edge.j < self.frozen
        if not (i_frozen or j_frozen):
            return edge.factor
        if i_frozen and j_frozen:
            return None
        if i_frozen:
            # The between factor's error, with x_i fixed, is exactly a prior's at x_i * relative.
            at = pose2(self.poses[edge.i]).compose(edge.relative)
            return gtsam.PriorFactorPose2(edge.j, at, self._noise(edge.covariance, edge.robust))
        # x_j fixed: x_i at x_j * relative^-1, the error carried over to i's axes by the adjoint.
        adjoint = edge.relative.AdjointMap()
        at = pose2(self.poses[edge.j]).compose(edge.relative.inverse())
        return gtsam.PriorFactorPose2(edge.i, at, self._noise(adjoint @ edge.covariance @ adjoint.T, edge.robust))

    def add_node(self, key: int, initial: Pose3, *, prior: np.ndarray | None = None) -> None:
        self._values.insert(key, pose2(initial))
        self._waiting.add(key)
        self.poses = np.vstack([self.poses, np.asarray(initial, dtype=np.float64)[None, :]])
        if prior is not None:
            self._add(gtsam.PriorFactorPose2(key, pose2(initial), gtsam.noiseModel.Diagonal.Sigmas(prior)))

    def add_odometry(self, i: int, j: int, delta: Pose3, sigmas: np.ndarray) -> None:
        measured = pose2(delta)
        factor = gtsam.BetweenFactorPose2(i, j, measured, gtsam.noiseModel.Diagonal.Sigmas(sigmas))
        self._add_edge(Edge(i, j, measured, np.diag(np.asarray(sigmas, dtype=np.float64) ** 2), False, factor))

    def add_match(self, i: int, j: int, relative: Pose3, covariance: np.ndarray, *, robust: bool) -> None:
        """Node ``j`` seen at ``relative`` in the frame of node ``i``; ``covariance`` in ``i``'s axes."""
        measured, covariance = pose2(relative), in_axes(relative, covariance)
        factor = gtsam.BetweenFactorPose2(i, j, measured, self._noise(covariance, robust))
        self._add_edge(Edge(i, j, measured, covariance, robust, factor))

    def update(self, *, full: bool = False) -> None:
        """Fold the new nodes and factors in; ``full`` also reads every node's estimate back into
        ``poses`` (else only the newest node's: older rows may lag a little behind, see ``pose``)."""
        self.isam.update(self._new, self._values)
        self._new = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        self._fresh.clear()
        self._waiting.clear()
        over = len(self) - self.frozen > self.horizon
        if full or over:
            self.poses[self.frozen :] = gtsam.utilities.extractPose2(self.isam.calculateEstimate())
        elif len(self):
            self.poses[-1] = self.pose(len(self) - 1)
        if over:
            self._freeze(len(self) - self.horizon // 2)

    def _freeze(self, below: int) -> None:
        """Hold the nodes below ``below`` at their estimates and begin iSAM2 again from the rest."""
        self.frozen = below
        self.isam = _isam()
        values = gtsam.Values()
        for key in range(below, len(self)):
            values.insert(key, pose2(self.poses[key]))
        factors = gtsam.NonlinearFactorGraph()
        for edge in self.edges:
            live = self._live(edge)
            if live is not None:
                factors.add(live)
        self.isam.update(factors, values)
        self.poses[below:] = gtsam.utilities.extractPose2(self.isam.calculateEstimate())

    def pose(self, key: int) -> np.ndarray:
        """The current estimate of one node."""
        if key in self._waiting or key < self.frozen:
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
