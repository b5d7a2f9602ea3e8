"""Map quality against ground truth: truth on the map's own grid, metrics, a difference picture.

Every metric works on one occupancy score per cell in [0, 1] (P(occ) for
probability maps, ``(1 + mu_ept - mu_occ) / 2`` for fuzzy maps) and on the
mask of cells some reading reached ("observed").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .grid import GridSpec
from .io.mapyaml import read_map_yaml
from .io.pgm import read_pgm
from .world import World

DEFAULT_MARGIN = 0.1  # a cell is called occupied above 0.5 + margin, free below 0.5 - margin
TOLERANCE = 1  # cells: a wall found this far off still counts
LOG_FLOOR = 2.0**-20  # the map score's log2 is floored here, so one certain mistake costs 20 bits, not infinity
HEADLINE = "f1"  # walls found where they are: the question a map answers first


@dataclass(frozen=True)
class Truth:
    """On a map's grid, ``(rows, cols)`` bool each: occupied cells, free cells; neither = not scored."""

    occupied: np.ndarray
    free: np.ndarray

    @property
    def labelled(self) -> np.ndarray:
        return self.occupied | self.free

    def surface(self) -> np.ndarray:
        """Occupied cells next to free space: the walls a range sensor can see."""
        return self.occupied & _grow(self.free, 1, diagonal=False)


def _grow(mask: np.ndarray, cells: int, *, diagonal: bool = True) -> np.ndarray:
    """``mask`` dilated by ``cells`` (8-neighbourhood, or 4 with ``diagonal=False``); no wrap-around."""
    out = mask.copy()
    for _ in range(cells):
        grown = out.copy()
        grown[1:, :] |= out[:-1, :]
        grown[:-1, :] |= out[1:, :]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        if diagonal:
            grown[1:, 1:] |= out[:-1, :-1]
            grown[1:, :-1] |= out[:-1, 1:]
            grown[:-1, 1:] |= out[1:, :-1]
            grown[:-1, :-1] |= out[1:, 1:]
        out = grown
    return out


def truth_from_world(world: World, grid: GridSpec) -> Truth:
    """Occupied where the geometry covers any part of a cell; free inside the walls; cells outside the
    building are neither.

    Inside means not reachable from outside the world's bounds without crossing
    geometry; the flood fill runs on the map's cell lattice grown to hold the
    whole world, so a map that covers only part of the building still knows
    which of its cells are indoors.
    """
    res = grid.resolution
    xmin, ymin, xmax, ymax = world.bounds()
    pad_left = max(0, math.ceil((grid.origin_x - xmin) / res) + 1)
    pad_bottom = max(0, math.ceil((grid.origin_y - ymin) / res) + 1)
    pad_right = max(0, math.ceil((xmax - (grid.origin_x + grid.cols * res)) / res) + 1)
    pad_top = max(0, math.ceil((ymax - (grid.origin_y + grid.rows * res)) / res) + 1)
    big = GridSpec(
        grid.origin_x - pad_left * res,
        grid.origin_y - pad_bottom * res,
        res,
        grid.rows + pad_bottom + pad_top,
        grid.cols + pad_left + pad_right,
    )
    occupied = world.rasterise(big)
    outside = np.zeros(big.shape, dtype=bool)
    for edge in (np.s_[0, :], np.s_[-1, :], np.s_[:, 0], np.s_[:, -1]):
        outside[edge] = ~occupied[edge]
    while True:
        grown = _grow(outside, 1, diagonal=False) & ~occupied
        if np.array_equal(grown, outside):
            break
        outside = grown
    window = np.s_[pad_bottom : pad_bottom + grid.rows, pad_left : pad_left + grid.cols]
    return Truth(occupied[window], (~occupied & ~outside)[window])


def truth_from_map(path: str | Path, grid: GridSpec) -> Truth:
    """A map_server map (YAML + image) as truth, resampled to ``grid`` by cell centre."""
    path = Path(path)
    doc = read_map_yaml(path)
    levels, maxval = read_pgm(path.parent / str(doc["image"]))
    value = levels[::-1].astype(np.float64) / maxval  # row 0 at the bottom
    occ = value if int(doc.get("negate", 0)) else 1.0 - value
    try:
        res, (ox, oy) = float(doc["resolution"]), (float(doc["origin"][0]), float(doc["origin"][1]))
        occupied_thresh, free_thresh = float(doc.get("occupied_thresh", 0.65)), float(doc.get("free_thresh", 0.196))
    except (TypeError, ValueError, IndexError):
        raise InputError(f"{path}: resolution, origin or thresholds are not numbers") from None
    cx, cy = grid.cell_centres()
    col = np.floor((cx - ox) / res).astype(np.int64)
    row = np.floor((cy - oy) / res).astype(np.int64)
    inside = (row >= 0) & (row < occ.shape[0]) & (col >= 0) & (col < occ.shape[1])
    sampled = np.full(grid.shape, 0.5)
    sampled[inside] = occ[row[inside], col[inside]]
    return Truth(inside & (sampled > occupied_thresh), inside & (sampled < free_thresh))


def roc_auc(score: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve (ties count half): the chance a random positive outscores a random negative."""
    n_pos = int(positive.sum())
    n_neg = positive.size - n_pos
    if n_pos == 0 or n_neg == 0:
        return math.nan
    order = np.argsort(score, kind="mergesort")
    sorted_scores = score[order]
    ranks = np.empty(score.size, dtype=np.float64)
    # Average ranks over ties.
    _, first, counts = np.unique(sorted_scores, return_index=True, return_counts=True)
    tie_rank = first + (counts + 1) / 2.0
    ranks[order] = np.repeat(tie_rank, counts)
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def metrics(
    score: np.ndarray, observed: np.ndarray, truth: Truth, *, margin: float = DEFAULT_MARGIN, tolerance: int = TOLERANCE
) -> dict[str, float]:
    """Every metric of the README for one map; NaN where a metric is undefined (e.g. no free cells)."""
    labelled = truth.labelled
    scored = observed & labelled
    called_occupied = observed & (score > 0.5 + margin)
    called_free = observed & (score < 0.5 - margin)
    near_truth = _grow(truth.occupied, tolerance)
    surface = truth.surface()
    near_found = _grow(called_occupied, tolerance)
    tp = int((called_occupied & near_truth).sum())
    predicted = int(called_occupied.sum())
    found = int((surface & near_found).sum())
    walls = int(surface.sum())
    precision = tp / predicted if predicted else 0.0
    recall = found / walls if walls else math.nan
    f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    free_cells = int(truth.free.sum())
    target = truth.occupied.astype(np.float64)
    p = np.clip(score, 0.0, 1.0)
    agreement = np.where(observed, p * target + (1 - p) * (1 - target), 0.5)
    bits = (1.0 + np.log2(np.maximum(agreement, LOG_FLOOR)))[labelled]
    return {
        "auc": roc_auc(score[scored], truth.occupied[scored]),
        "precision": precision,
        "recall": recall,
        "f1": f1 if not math.isnan(recall) else math.nan,
        "free_accuracy": float((called_free & truth.free).sum() / free_cells) if free_cells else math.nan,
        "coverage": float(scored.sum() / labelled.sum()) if labelled.any() else math.nan,
        "brier": float(((score[scored] - target[scored]) ** 2).mean()) if scored.any() else math.nan,
        "map_score": float(bits.sum()),
        "map_score_per_cell": float(bits.mean()) if bits.size else math.nan,
    }


METRIC_NAMES = (
    "auc",
    "precision",
    "recall",
    "f1",
    "free_accuracy",
    "coverage",
    "brier",
    "map_score",
    "map_score_per_cell",
)

TRUE_WALL_RGB = (200, 200, 200)
FOUND_RGB = (20, 140, 40)
MISSED_RGB = (220, 30, 30)
FALSE_RGB = (40, 80, 230)
FREE_RGB = (255, 255, 255)
OUTSIDE_RGB = (235, 235, 235)


def difference_rgb(
    score: np.ndarray, observed: np.ndarray, truth: Truth, *, margin: float = DEFAULT_MARGIN, tolerance: int = TOLERANCE
) -> np.ndarray:
    """``(rows, cols, 3)`` uint8, top row first: true walls grey, found walls green, missed walls red,
    walls the map invented blue."""
    rgb = np.empty(score.shape + (3,), dtype=np.uint8)
    rgb[:] = OUTSIDE_RGB
    rgb[truth.free] = FREE_RGB
    rgb[truth.occupied] = TRUE_WALL_RGB
    called = observed & (score > 0.5 + margin)
    near_found = _grow(called, tolerance)
    surface = truth.surface()
    rgb[surface & ~near_found] = MISSED_RGB
    rgb[called & _grow(truth.occupied, tolerance)] = FOUND_RGB
    rgb[called & ~_grow(truth.occupied, tolerance)] = FALSE_RGB
    return rgb[::-1]


def format_metrics(values: dict[str, Any]) -> str:
    def show(v: Any) -> str:
        return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3f}"

    return (
        f"AUC {show(values['auc'])}, F1 {show(values['f1'])} "
        f"(P {show(values['precision'])} R {show(values['recall'])}), "
        f"free {show(values['free_accuracy'])}, coverage {show(values['coverage'])}, Brier {show(values['brier'])}, "
        f"map score {values['map_score']:.0f} bits"
    )
