"""Probability theory (the report's Task 1): P(occ) per cell, Bayes fusion.

``p1`` gives uniform supports in each region; ``p2`` scales them away from 0.5
by the confidence ``f``; ``p2-literal`` is P2 as the report typed it, ``f``
times eps and 1 - eps (docs/theories.md). Under min or product the same
shapes give fuzzy memberships (:mod:`gridmap.models.fuzzy`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..cells.geometry import CONE, Geometry
from .base import BAYES, Cells, Fusion, Value, confidence
from .report_options import ProbabilityOptions

GEOMETRY = frozenset({"rho", "phi", "r", "half"})


@dataclass(frozen=True)
class ProbabilityModel:
    name: str
    options: ProbabilityOptions
    fusion: Fusion = BAYES
    layers: tuple[str, ...] = ("occ",)
    geometry: Geometry = CONE
    map_layer: str = "occ"
    preview: tuple[str, ...] = ()

    @property
    def needs(self) -> frozenset[str]:
        return frozenset() if self.name == "p1" else GEOMETRY

    def band(self, r: Value, resolution: float) -> Value:
        return self.options.delta

    def free(self, c: Cells) -> Mapping[str, Value]:
        eps = self.options.eps
        if self.name == "p1":
            return {"occ": eps}
        f = confidence(c.rho, c.phi, c.r, c.half)
        return {"occ": 0.5 - f * (0.5 - eps) if self.name == "p2" else f * eps}

    def echo(self, c: Cells) -> Mapping[str, Value]:
        eps = self.options.eps
        if self.name == "p1":
            return {"occ": 1.0 - eps}
        f = confidence(c.rho, c.phi, c.r, c.half)
        return {"occ": 0.5 + f * (0.5 - eps) if self.name == "p2" else f * (1.0 - eps)}

    def outputs(self, fused: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        occ = fused["occ"]
        return {"occ": occ, "ept": 1.0 - occ}

    def score(self, outputs: Mapping[str, np.ndarray]) -> np.ndarray:
        return outputs["occ"]
