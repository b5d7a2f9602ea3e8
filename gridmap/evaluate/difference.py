"""The difference picture: true walls grey, found green, missed red, invented blue."""

from __future__ import annotations

import numpy as np

from .metrics import TOLERANCE
from .truth import Truth, grow

TRUE_WALL_RGB = (200, 200, 200)
FOUND_RGB = (20, 140, 40)
MISSED_RGB = (220, 30, 30)
FALSE_RGB = (40, 80, 230)
FREE_RGB = (255, 255, 255)
OUTSIDE_RGB = (235, 235, 235)
LEGEND = (
    (FOUND_RGB, "wall found"),
    (MISSED_RGB, "wall face missed"),
    (FALSE_RGB, "wall where there is none"),
    (TRUE_WALL_RGB, "true wall"),
    (FREE_RGB, "free"),
    (OUTSIDE_RGB, "outside"),
)


def difference_rgb(
    score: np.ndarray, observed: np.ndarray, truth: Truth, *, margin: float = 0.1, tolerance: int = TOLERANCE
) -> np.ndarray:
    """``(rows, cols, 3)`` uint8, top row first."""
    rgb = np.empty(score.shape + (3,), dtype=np.uint8)
    rgb[:] = OUTSIDE_RGB
    rgb[truth.free] = FREE_RGB
    rgb[truth.occupied] = TRUE_WALL_RGB
    called = observed & (score > 0.5 + margin)
    near_found = grow(called, tolerance)
    surface = truth.surface()
    rgb[surface & ~near_found] = MISSED_RGB
    rgb[called & grow(truth.occupied, tolerance)] = FOUND_RGB
    rgb[called & ~grow(truth.occupied, tolerance)] = FALSE_RGB
    return rgb[::-1]
