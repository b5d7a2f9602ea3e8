"""Map quality against ground truth: truth on the map's own grid, metrics, a difference picture."""

from .difference import difference_rgb
from .metrics import HEADLINE, LOWER_IS_BETTER, METRIC_NAMES, format_metrics, metrics, roc_auc
from .truth import Truth, grow, truth_from_map, truth_from_world, within_sight

__all__ = [
    "HEADLINE",
    "LOWER_IS_BETTER",
    "METRIC_NAMES",
    "Truth",
    "difference_rgb",
    "format_metrics",
    "grow",
    "metrics",
    "roc_auc",
    "truth_from_map",
    "truth_from_world",
    "within_sight",
]
