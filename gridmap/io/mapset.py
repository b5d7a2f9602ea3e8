"""A map set: one map and everything written with it, as the writers take it.

The app fills one in from a mapped recording and asks ``writers.set_files`` for its files; nothing here
knows how the map was made beyond what the theory says about reading its layers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..grid import GridSpec

if TYPE_CHECKING:
    from ..models.base import TheoryBase


@dataclass(frozen=True)
class Layers:
    """Output layers on a grid, with the cells some reading reached."""

    layers: dict[str, np.ndarray]  # (rows, cols) float64 each, row 0 at the bottom
    observed: np.ndarray  # (rows, cols) bool
    grid: GridSpec


@dataclass(frozen=True)
class Trajectory:
    """The robot's path the map was made with, and the ones to draw beside it; (M, 4): t, x, y, theta."""

    path: np.ndarray
    corrected: bool = False  # the path is a pose corrector's output (written as TUM, drawn against the others)
    odometry: np.ndarray | None = None
    truth: np.ndarray | None = None


@dataclass(frozen=True)
class MapSet:
    """What a map set's files are made from.

    ``theory`` reads the layers (its score, its map layer, its preview layers); ``label`` names it in the
    files' comments; ``written`` are the layers written as PGM images (the map layer always is).
    ``snapshots``: (stamp, layers) of the map as it grew, for the map MCAP.
    """

    theory: TheoryBase
    label: str
    final: Layers
    written: tuple[str, ...]
    trajectory: Trajectory | None = None
    snapshots: list[tuple[float, Layers]] = field(default_factory=list)
    ascii: bool = False

    def score(self, layers: Layers | None = None) -> np.ndarray:
        """The theory's occupancy score of each cell (0.5 unknown), of the final map or of ``layers``."""
        return np.asarray(self.theory.score((layers or self.final).layers), dtype=np.float64)
