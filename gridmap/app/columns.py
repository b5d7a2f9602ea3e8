"""The columns of `gridmap evaluate`'s table, light enough for the command line to offer them as choices."""

from __future__ import annotations

# (metric, column title, digits): every figure README's metrics section describes, per cell where it
# is a rate (bits per cell, not the map's total, which grows with its size).
COLUMNS = (
    ("f1", "f1", 3),
    ("precision", "precision", 3),
    ("recall", "recall", 3),
    ("f1_strict", "f1_strict", 3),
    ("auc", "auc", 3),
    ("free_accuracy", "free_accuracy", 3),
    ("free_outside", "free_outside", 3),
    ("coverage", "coverage", 3),
    ("brier", "brier", 3),
    ("map_score_per_cell", "bits_per_cell", 3),
    ("wall_distance_mean", "wall_distance_mean", 2),
    ("wall_distance_p95", "wall_distance_p95", 1),
    ("speckle", "speckle_per_m2", 3),
    ("continuity", "continuity", 3),
)
SORT_KEYS = ("map", *(key for key, _, _ in COLUMNS))
FORMATS = ("table", "csv", "json", "markdown")
