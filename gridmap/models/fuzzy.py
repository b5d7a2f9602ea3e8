"""Fuzzy sets (the report's Task 2): memberships mu(occ), mu(ept), fused by a t-norm."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .base import MINIMUM, PRODUCT, Fusion, ModelParams, confidence, confidence_scalar

SHAPES = ("p1", "p2", "p2-literal", "fuzzy")
DEFAULTS = {"min": (0.02, 0.02), "product": (0.80, 0.02)}
FUSIONS = {"min": MINIMUM, "product": PRODUCT}


@dataclass(frozen=True)
class FuzzyModel:
    """``g = 1 - eps`` for ``p1``, ``g = f (1 - eps)`` otherwise; the echo band lowers mu(occ) to
    ``1 - g`` and the free region lowers mu(ept) to ``1 - g`` (DESIGN section 6)."""

    name: str
    params: ModelParams
    fusion: Fusion = PRODUCT
    fused_layers: tuple[str, ...] = ("occ", "ept")

    def __post_init__(self) -> None:
        eps = self.params.eps
        if not 0.0 <= eps <= 1.0:
            raise ParameterError(
                f"--eps for {self.name}/{self.fusion.name} must be in [0, 1]: "
                f"memberships 1 - g must stay in [0, 1]; got {eps}"
            )

    def _g(self, rho: np.ndarray, phi: np.ndarray, r: np.ndarray, half_fov: np.ndarray) -> np.ndarray:
        if self.name == "p1":
            return np.full(rho.shape, 1.0 - self.params.eps)
        return confidence(rho, phi, r, half_fov) * (1.0 - self.params.eps)

    def support(
        self, rho: np.ndarray, phi: np.ndarray, r: np.ndarray, half_fov: np.ndarray, free: np.ndarray
    ) -> Mapping[str, np.ndarray]:
        lowered = 1.0 - self._g(rho, phi, r, half_fov)
        return {"occ": np.where(free, 1.0, lowered), "ept": np.where(free, lowered, 1.0)}

    def support_scalar(self, rho: float, phi: float, r: float, half_fov: float, free: bool) -> Mapping[str, float]:
        eps = self.params.eps
        g = 1.0 - eps if self.name == "p1" else confidence_scalar(rho, phi, r, half_fov) * (1.0 - eps)
        return {"occ": 1.0, "ept": 1.0 - g} if free else {"occ": 1.0 - g, "ept": 1.0}

    def outputs(self, fused: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {"occ": fused["occ"], "ept": fused["ept"], "score": self.score(fused)}

    def score(self, layers: Mapping[str, np.ndarray]) -> np.ndarray:
        return (1.0 + layers["ept"] - layers["occ"]) / 2
