"""Map quality metrics: one occupancy score per cell against the truth on the map's grid.

A map calls a cell occupied above ``0.5 + margin`` and free below ``0.5 - margin``.
Besides the classic ranking and calibration figures (AUC, Brier, the match
score), some see what a person sees in a map: exact-cell F1 beside the
one-cell-tolerant one, how far invented walls lie from true ones, isolated
speckle in free space, and whether the walls found form continuous runs.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..cells.kernels import components, distance_to
from .truth import Truth, grow

TOLERANCE = 1  # cells: a wall found this far off still counts
LOG_FLOOR = 2.0**-20  # the map score's log2 is floored here, so one certain mistake costs 20 bits, not infinity
SPECKLE_CELLS = 2  # called-occupied blobs this small, away from walls, are speckle
RUN_CELLS = 3  # called cells (one-cell gaps bridged) that make a run of wall
HEADLINE = "f1"  # walls found where they are: the question a map answers first

METRIC_NAMES = (
    "auc",
    "precision",
    "recall",
    "f1",
    "f1_strict",
    "free_accuracy",
    "free_outside",
    "coverage",
    "brier",
    "map_score",
    "map_score_per_cell",
    "wall_distance_mean",
    "wall_distance_p95",
    "speckle",
    "continuity",
)
LOWER_IS_BETTER = frozenset({"brier", "wall_distance_mean", "wall_distance_p95", "speckle", "free_outside"})


def roc_auc(score: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve (ties count half): the chance a random positive outscores a random negative."""
    n_pos = int(positive.sum())
    n_neg = positive.size - n_pos
    if n_pos == 0 or n_neg == 0:
        return math.nan
    order = np.argsort(score, kind="mergesort")
    sorted_scores = score[order]
    ranks = np.empty(score.size, dtype=np.float64)
    _, first, counts = np.unique(sorted_scores, return_index=True, return_counts=True)
    tie_rank = first + (counts + 1) / 2.0
    ranks[order] = np.repeat(tie_rank, counts)
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def _f1(precision: float, recall: float) -> float:
    if math.isnan(recall):
        return math.nan
    return 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0


def runs(called: np.ndarray) -> np.ndarray:
    """Called cells in runs: 8-connected groups with gaps of one cell bridged, of at least RUN_CELLS cells.

    Cells at most two apart (one cell between them) are joined: on a grid of half
    cells each called cell, grown by one half cell, touches exactly those.
    """
    if not called.any():
        return called.copy()
    fine = np.zeros((called.shape[0] * 2, called.shape[1] * 2), dtype=bool)
    for dr in (0, 1):
        for dc in (0, 1):
            fine[dr::2, dc::2] = called
    labels, count = components(grow(fine, 1))
    cell_labels = labels[::2, ::2]
    sizes = np.bincount(cell_labels[called], minlength=count)
    return called & (sizes[np.maximum(cell_labels, 0)] >= RUN_CELLS)


def metrics(
    score: np.ndarray,
    observed: np.ndarray,
    truth: Truth,
    *,
    margin: float = 0.1,
    tolerance: int = TOLERANCE,
    resolution: float = 0.1,
) -> dict[str, float]:
    """Every metric of the README for one map; NaN where a metric is undefined (no walls, no free cells)."""
    labelled = truth.labelled
    scored = observed & labelled
    called = observed & (score > 0.5 + margin)
    called_free = observed & (score < 0.5 - margin)
    near_truth = grow(truth.occupied, tolerance)
    surface = truth.surface()
    near_found = grow(called, tolerance)
    predicted = int(called.sum())
    walls = int(surface.sum())
    precision = int((called & near_truth).sum()) / predicted if predicted else 0.0
    recall = int((surface & near_found).sum()) / walls if walls else math.nan
    precision_strict = int((called & truth.occupied).sum()) / predicted if predicted else 0.0
    recall_strict = int((surface & called).sum()) / walls if walls else math.nan
    free_cells = int(truth.free.sum())
    target = truth.occupied.astype(np.float64)
    p = np.clip(score, 0.0, 1.0)
    agreement = np.where(observed, p * target + (1 - p) * (1 - target), 0.5)
    bits = (1.0 + np.log2(np.maximum(agreement, LOG_FLOOR)))[labelled]
    # Distance (cells) from each called cell to the nearest true wall.
    if predicted and truth.occupied.any():
        distance = distance_to(truth.occupied)[called]
        distance_mean, distance_p95 = float(distance.mean()), float(np.percentile(distance, 95))
    else:
        distance_mean = distance_p95 = math.nan
    # Speckle: small called blobs, none of whose cells lies within the tolerance of a true wall.
    speckle = math.nan
    if free_cells:
        labels, count = components(called)
        if count:
            sizes = np.bincount(labels[called], minlength=count)
            near = np.bincount(labels[called & near_truth], minlength=count) > 0
            blobs = int(((sizes <= SPECKLE_CELLS) & ~near).sum())
        else:
            blobs = 0
        speckle = blobs / (free_cells * resolution**2)
    continuity = int((surface & grow(runs(called), tolerance)).sum()) / walls if walls else math.nan
    return {
        "auc": roc_auc(score[scored], truth.occupied[scored]),
        "precision": precision,
        "recall": recall,
        "f1": _f1(precision, recall),
        "f1_strict": _f1(precision_strict, recall_strict),
        "free_accuracy": float((called_free & truth.free).sum() / free_cells) if free_cells else math.nan,
        # Free space where no one has been: a cone whose echo was lost at a grazing wall clears what lies
        # behind it. Of the cells a map calls free, the share outside the building (neither wall nor
        # indoor space in the truth), whatever the grid's margin.
        "free_outside": float((called_free & ~labelled).sum() / called_free.sum()) if called_free.any() else math.nan,
        "coverage": float(scored.sum() / labelled.sum()) if labelled.any() else math.nan,
        "brier": float(((score[scored] - target[scored]) ** 2).mean()) if scored.any() else math.nan,
        "map_score": float(bits.sum()),
        "map_score_per_cell": float(bits.mean()) if bits.size else math.nan,
        "wall_distance_mean": distance_mean,
        "wall_distance_p95": distance_p95,
        "speckle": speckle,
        "continuity": continuity,
    }


def format_metrics(values: dict[str, Any]) -> str:
    def show(v: Any, digits: int = 3) -> str:
        return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"

    return (
        f"AUC {show(values['auc'])}, F1 {show(values['f1'])} "
        f"(P {show(values['precision'])} R {show(values['recall'])}; exact {show(values.get('f1_strict'))}), "
        f"free {show(values['free_accuracy'])}, free outside {show(values.get('free_outside'))}, "
        f"coverage {show(values['coverage'])}, Brier {show(values['brier'])}, "
        f"map score {show(values['map_score'], 0)} bits, speckle {show(values.get('speckle'), 2)}/m2, "
        f"continuity {show(values.get('continuity'))}"
    )
