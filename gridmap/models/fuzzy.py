"""Fuzzy sets (the report's Task 2): memberships mu(occ), mu(ept) from 1, fused by a t-norm.

With ``g = 1 - eps`` for ``p1`` and ``g = f (1 - eps)`` for the other shapes,
the echo band lowers mu(occ) to ``1 - g`` and the free region lowers mu(ept)
to ``1 - g`` (docs/theories.md). ``fuzzy`` is the report's fuzzy model: the p2
shape under a t-norm.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..cells.geometry import CONE, Geometry
from .base import PRODUCT, Cells, Fusion, Value, confidence
from .report_options import FuzzyOptions

GEOMETRY = frozenset({"rho", "phi", "r", "half"})


@dataclass(frozen=True)
class FuzzyModel:
    name: str
    options: FuzzyOptions
    fusion: Fusion = PRODUCT
    layers: tuple[str, ...] = ("occ", "ept")
    geometry: Geometry = CONE
    map_layer: str = "score"
    preview: tuple[str, ...] = ("ept", "occ")
    preview_high_at_walls: tuple[str, ...] = ("ept",)  # mu(ept) falls only where space was seen free

    @property
    def needs(self) -> frozenset[str]:
        return frozenset() if self.name == "p1" else GEOMETRY

    def band(self, r: Value, resolution: float) -> Value:
        return self.options.delta

    def _lowered(self, c: Cells) -> Value:
        keep = 1.0 - self.options.eps
        return 1.0 - (keep if self.name == "p1" else confidence(c.rho, c.phi, c.r, c.half) * keep)

    def free(self, c: Cells) -> Mapping[str, Value]:
        return {"ept": self._lowered(c)}

    def echo(self, c: Cells) -> Mapping[str, Value]:
        return {"occ": self._lowered(c)}

    def outputs(self, fused: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {"occ": fused["occ"], "ept": fused["ept"], "score": self.score(fused)}

    def score(self, outputs: Mapping[str, np.ndarray]) -> np.ndarray:
        return (1.0 + outputs["ept"] - outputs["occ"]) / 2
