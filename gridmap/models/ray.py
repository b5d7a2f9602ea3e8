"""One ray per reading (``--model ray``): what OctoMap's insertRay / insertPointCloud does in 2-D.

Each reading is a ray along its sensor's axis, walked cell by cell as
OctoMap's computeRayKeys does (Amanatides-Woo); the cells it passes are
misses, its end cell a hit (a max-range miss marks nothing). Log-odds are
added and clamped after every scan, each cell once per scan, hits first:
OctoMap's defaults hit 0.7, miss 0.4, clamp 0.12 / 0.97.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..cells.geometry import RAY, Geometry
from .base import Cells, Fusion, Options, Param, Value
from .logodds import CLAMP_PARAMS, clamped
from .spec import TheorySpec


@dataclass(frozen=True)
class RayOptions(Options):
    hit: float = 0.7
    miss: float = 0.4
    clamp_min: float = 0.12
    clamp_max: float = 0.97
    PARAMS: ClassVar[tuple[Param, ...]] = CLAMP_PARAMS


@dataclass(frozen=True)
class RayModel:
    options: RayOptions
    fusion: Fusion
    name: str = "ray"
    layers: tuple[str, ...] = ("occ",)
    needs: frozenset[str] = frozenset()
    geometry: Geometry = RAY
    map_layer: str = "occ"
    preview: tuple[str, ...] = ()

    def band(self, r: Value, resolution: float) -> Value:
        return 0.0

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
    name="ray",
    summary="one ray per reading along its axis, OctoMap-style: cells passed are misses, the end cell a hit",
    source="OctoMap insertRay / computeRayKeys (Hornung et al. 2013); Amanatides and Woo 1987",
    equation="L += logit(miss) on every cell the axis crosses, logit(hit) on its end cell; clamp after every scan",
    fusions=("clamped",),
    options=lambda fuse: RayOptions,
    defaults=lambda fuse: {},
    fusion=lambda fuse, o: clamped(o.clamp_min, o.clamp_max),  # type: ignore[attr-defined]
    build=lambda options, fusion: RayModel(options, fusion),  # type: ignore[arg-type]
)
