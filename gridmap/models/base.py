"""The sensor-model interface: what the engine needs from an uncertainty theory.

A model gives, for the cells a reading reaches, the support of each of its
fused layers; a :class:`Fusion` says how supports combine. The engine works in
the fusion's *encoded* space, where combining is a sum or a minimum, so that
readings can be folded in with ``np.bincount`` / ``np.minimum.at`` in any order.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

MaxRangeMode = Literal["use", "skip-occupied", "skip"]
MAX_RANGE_MODES: tuple[str, ...] = ("use", "skip-occupied", "skip")


@dataclass(frozen=True)
class ModelParams:
    """``eps`` the support's uncertainty, ``delta`` the half thickness (m) of the echo band."""

    eps: float
    delta: float
    max_range: MaxRangeMode = "use"


@dataclass(frozen=True)
class Fusion:
    """How supports combine: ``combine`` one by one, or ``encode``, reduce, ``decode`` in bulk."""

    name: str
    prior: float
    reduce: Literal["add", "min"]
    encode: Callable[[np.ndarray], np.ndarray]
    decode: Callable[[np.ndarray], np.ndarray]
    combine: Callable[[float, float], float]

    @property
    def identity(self) -> float:
        """The encoded value of a cell no reading has touched."""
        return float(self.encode(np.array(self.prior)))


def confidence(rho: np.ndarray, phi: np.ndarray, r: np.ndarray, half_fov: np.ndarray) -> np.ndarray:
    """The report's weight ``f`` (DESIGN section 6): high on the axis far before the echo."""
    return np.clip((np.abs(r - rho) / r + (half_fov - np.abs(phi)) / half_fov) / 2, 0.0, 1.0)


def confidence_scalar(rho: float, phi: float, r: float, half_fov: float) -> float:
    return min(max((abs(r - rho) / r + (half_fov - abs(phi)) / half_fov) / 2, 0.0), 1.0)


class SensorModel(Protocol):
    """An update rule: supports for the cells of one reading's cone, and their fusion."""

    @property
    def name(self) -> str: ...

    @property
    def fusion(self) -> Fusion: ...

    @property
    def params(self) -> ModelParams: ...

    @property
    def fused_layers(self) -> tuple[str, ...]: ...

    def support(
        self, rho: np.ndarray, phi: np.ndarray, r: np.ndarray, half_fov: np.ndarray, free: np.ndarray
    ) -> Mapping[str, np.ndarray]:
        """Support of each fused layer at cells ``(K,)`` in a cone's free region (``free``) or echo band."""
        ...

    def support_scalar(self, rho: float, phi: float, r: float, half_fov: float, free: bool) -> Mapping[str, float]:
        """The same rule for one cell, written plainly: the tests' and benchmark's reference."""
        ...

    def outputs(self, fused: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The layers written to disk, from the fused layers."""
        ...

    def score(self, layers: Mapping[str, np.ndarray]) -> np.ndarray:
        """One occupancy score per cell in [0, 1], 0.5 = unknown."""
        ...


def _log(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(x)


def _bayes_combine(p: float, s: float) -> float:
    num = s * p
    den = s * p + (1 - s) * (1 - p)
    return num / den if den > 0 else p


def _sigmoid(x: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.exp(-x))


BAYES = Fusion(
    name="bayes",
    prior=0.5,
    reduce="add",
    encode=lambda s: _log(s) - _log(1.0 - s),
    decode=_sigmoid,
    combine=_bayes_combine,
)
PRODUCT = Fusion(name="product", prior=1.0, reduce="add", encode=_log, decode=np.exp, combine=lambda a, b: a * b)
MINIMUM = Fusion(name="min", prior=1.0, reduce="min", encode=lambda s: s, decode=lambda s: s, combine=min)
