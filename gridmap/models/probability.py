"""Probability theory (the report's Task 1): P(occ) per cell, Bayes fusion."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .base import BAYES, Fusion, ModelParams, confidence, confidence_scalar

SHAPES = ("p1", "p2", "p2-literal")
DEFAULTS = {"p1": (0.10, 0.05), "p2": (0.10, 0.15), "p2-literal": (0.10, 0.15)}


@dataclass(frozen=True)
class ProbabilityModel:
    """``p1``: uniform supports; ``p2``: scaled away from 0.5 by ``f``; ``p2-literal``: ``f`` times as typed."""

    name: str
    params: ModelParams
    fusion: Fusion = BAYES
    fused_layers: tuple[str, ...] = ("occ",)

    def __post_init__(self) -> None:
        eps = self.params.eps
        if not 0.0 < eps < 1.0:
            # eps = 0 or 1 makes a support 0 or 1: one reading would then fix a cell for ever.
            raise ParameterError(
                f"--eps for {self.name}/bayes must be in (0, 1): eps and 1 - eps are supports and "
                f"must stay above 0 and below 1; got {eps}"
            )

    def support(
        self, rho: np.ndarray, phi: np.ndarray, r: np.ndarray, half_fov: np.ndarray, free: np.ndarray
    ) -> Mapping[str, np.ndarray]:
        eps = self.params.eps
        if self.name == "p1":
            return {"occ": np.where(free, eps, 1.0 - eps)}
        f = confidence(rho, phi, r, half_fov)
        if self.name == "p2":
            return {"occ": np.where(free, 0.5 - f * (0.5 - eps), 0.5 + f * (0.5 - eps))}
        return {"occ": np.where(free, f * eps, f * (1.0 - eps))}

    def support_scalar(self, rho: float, phi: float, r: float, half_fov: float, free: bool) -> Mapping[str, float]:
        eps = self.params.eps
        if self.name == "p1":
            return {"occ": eps if free else 1.0 - eps}
        f = confidence_scalar(rho, phi, r, half_fov)
        if self.name == "p2":
            return {"occ": 0.5 - f * (0.5 - eps) if free else 0.5 + f * (0.5 - eps)}
        return {"occ": f * eps if free else f * (1.0 - eps)}

    def outputs(self, fused: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        occ = fused["occ"]
        return {"occ": occ, "ept": 1.0 - occ}

    def score(self, layers: Mapping[str, np.ndarray]) -> np.ndarray:
        return layers["occ"]
