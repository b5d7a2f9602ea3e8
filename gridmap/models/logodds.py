"""Clamped log-odds (``--model logodds``): the update OctoMap and Cartographer apply, on the report's cone.

A cell in a reading's echo band gains ``logit(hit)``, a cell in its free region
``logit(miss)``; after every scan the log-odds are clamped to
``[logit(clamp_min), logit(clamp_max)]``, and within a scan each cell is
updated once, the echo band first. Defaults are OctoMap's (hit 0.7, miss 0.4,
clamp 0.12 / 0.97); Cartographer's are hit 0.55, miss 0.49.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..cells.geometry import CONE, Geometry
from .base import Cells, Fusion, Options, Param, Value, logit, sigmoid
from .spec import TheorySpec

CLAMP_PARAMS = (
    Param("hit", "P(occ) an echo gives its cell", lo=0.5, hi=1.0),
    Param("miss", "P(occ) a pass-through gives its cell", lo=0.0, hi=0.5),
    Param("clamp_min", "lowest P(occ) a cell can reach", lo=0.0, hi=0.5),
    Param("clamp_max", "highest P(occ) a cell can reach", lo=0.5, hi=1.0),
)


def clamped(lo: float, hi: float) -> Fusion:
    """Log-odds summed and clamped to ``[lo, hi]`` (probabilities) after every scan, in time order."""
    low, high = float(logit(lo)), float(logit(hi))

    def apply(state: dict[str, np.ndarray], supports: Mapping[str, Any]) -> dict[str, np.ndarray]:
        return {name: np.clip(state[name] + logit(supports[name]), low, high) for name in supports}

    def combine(state: dict[str, float], support: Mapping[str, float]) -> dict[str, float]:
        out = dict(state)
        for name, s in support.items():
            out[name] = float(sigmoid(min(max(float(logit(state[name])) + float(logit(s)), low), high)))
        return out

    return Fusion(
        name="clamped",
        kind="scan",
        prior=0.5,
        encode=logit,
        decode=sigmoid,
        combine=combine,
        apply=apply,
        summary=f"log-odds added and clamped to [{lo:g}, {hi:g}] after every scan, in time order",
    )


@dataclass(frozen=True)
class LogOddsOptions(Options):
    hit: float = 0.7
    miss: float = 0.4
    clamp_min: float = 0.12
    clamp_max: float = 0.97
    delta: float = 0.05
    PARAMS: ClassVar[tuple[Param, ...]] = (
        *CLAMP_PARAMS,
        Param("delta", "half thickness of the echo band", lo=0.0, lo_open=False, unit="m"),
    )


@dataclass(frozen=True)
class LogOddsModel:
    options: LogOddsOptions
    fusion: Fusion
    name: str = "logodds"
    layers: tuple[str, ...] = ("occ",)
    needs: frozenset[str] = frozenset()
    geometry: Geometry = CONE
    map_layer: str = "occ"
    preview: tuple[str, ...] = ()

    def band(self, r: Value, resolution: float) -> Value:
        return self.options.delta

    def free(self, c: Cells) -> Mapping[str, Value]:
        return {"occ": self.options.miss}

    def echo(self, c: Cells) -> Mapping[str, Value]:
        return {"occ": self.options.hit}

    def outputs(self, fused: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        occ = fused["occ"]
        return {"occ": occ, "ept": 1.0 - occ}

    def score(self, outputs: Mapping[str, np.ndarray]) -> np.ndarray:
        return outputs["occ"]


SPEC = TheorySpec(
    name="logodds",
    summary="clamped log-odds on the report's cone: hit in the echo band, miss in the free region",
    source="OctoMap (Hornung et al. 2013) and Cartographer's probability grids",
    equation="L += logit(hit) in the echo band, logit(miss) in the free region; clamp after every scan",
    fusions=("clamped",),
    options=lambda fuse: LogOddsOptions,
    defaults=lambda fuse: {},
    fusion=lambda fuse, o: clamped(o.clamp_min, o.clamp_max),  # type: ignore[attr-defined]
    build=lambda options, fusion: LogOddsModel(options, fusion),  # type: ignore[arg-type]
)
