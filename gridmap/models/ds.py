"""Dempster-Shafer evidence grids (``--model ds``): masses on occupied, empty and unknown.

Every cell starts all unknown, m(unknown) = 1. A reading gives the cells of
its echo band the hit masses and those of its free region the free masses
(constant, or with ``shape=f`` scaled by the report's confidence ``f``, the rest
going to unknown). Two fusions:

- ``dempster``: the conjunctive rule, normalised (Dempster's rule). It
  multiplies commonalities Q(occ) = m(occ) + m(unk), Q(ept) = m(ept) + m(unk),
  Q(unk) = m(unk), so it is order-free: the engine sums their logarithms and
  normalises at the end; ``conflict`` is the mass the normalisation removed,
  1 - prod(1 - K_i).
- ``yager``: Yager's rule, the conflict of each update goes to unknown, applied
  scan by scan in time order (it is not associative); ``conflict`` is again
  1 - prod(1 - K_i) over the updates.

Score: the pignistic probability BetP(occ) = m(occ) + m(unk) / 2. The default
masses keep the unknown share of Berlenko and Krinkin's (0.75, 0.10, 0.15) but
are matched to p1 (eps 0.1) by pignistic probability, BetP 0.9 for a hit and 0.1
for a free cell, so that the two theories are compared on equal terms (their
paper, arXiv 2602.18872, shows unmatched masses flip the verdict).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..cells.geometry import CONE, Geometry
from ..errors import ParameterError
from .base import Cells, Fusion, Options, Param, Value, confidence
from .spec import TheorySpec


def _mass(name: str, help: str) -> Param:
    return Param(name, help, lo=0.0, hi=1.0, lo_open=False)


@dataclass(frozen=True)
class DsOptions(Options):
    hit_occ: float = 0.825
    hit_ept: float = 0.025
    free_occ: float = 0.025
    free_ept: float = 0.825
    shape: str = "const"
    delta: float = 0.05
    PARAMS: ClassVar[tuple[Param, ...]] = (
        _mass("hit_occ", "m(occ) an echo gives the cells of its echo band"),
        _mass("hit_ept", "m(ept) an echo gives the cells of its echo band"),
        _mass("free_occ", "m(occ) a reading gives the cells of its free region"),
        _mass("free_ept", "m(ept) a reading gives the cells of its free region"),
        Param("shape", "const: the masses as given; f: scaled by the report's confidence f", choices=("const", "f")),
        Param("delta", "half thickness of the echo band", lo=0.0, lo_open=False, unit="m"),
    )

    def check(self) -> None:
        for region in ("hit", "free"):
            occ, ept = getattr(self, f"{region}_occ"), getattr(self, f"{region}_ept")
            if not occ + ept < 1.0:
                raise ParameterError(
                    f"{region}_occ + {region}_ept must stay below 1 (the rest is m(unknown), which Dempster's rule "
                    f"needs above 0); got {occ + ept:g}"
                )


def _log(x: Any) -> Any:
    with np.errstate(divide="ignore"):
        return np.log(x)


def _dempster_combine(state: dict[str, float], support: Mapping[str, float]) -> dict[str, float]:
    return {name: state[name] + float(_log(support[name])) if name in support else state[name] for name in state}


DEMPSTER = Fusion(
    name="dempster",
    kind="add",
    prior={"q_occ": 1.0, "q_ept": 1.0, "q_unk": 1.0},
    encode=_log,
    decode=lambda a: a,  # the theory normalises the log commonalities itself (no underflow)
    combine=_dempster_combine,
    summary="Dempster's rule: commonalities multiply (sums of logs), normalised at the end; order-free",
)


def _yager(m: Mapping[str, Any], s: Mapping[str, Any]) -> dict[str, Any]:
    conflict = m["occ"] * s["ept"] + m["ept"] * s["occ"]
    with np.errstate(divide="ignore"):
        keep = np.log1p(-conflict)
    return {
        "occ": m["occ"] * s["occ"] + m["occ"] * s["unk"] + m["unk"] * s["occ"],
        "ept": m["ept"] * s["ept"] + m["ept"] * s["unk"] + m["unk"] * s["ept"],
        "unk": m["unk"] * s["unk"] + conflict,
        "log_keep": m["log_keep"] + keep,
    }


def _yager_combine(state: dict[str, float], support: Mapping[str, float]) -> dict[str, float]:
    return {k: float(v) for k, v in _yager(state, support).items()}


YAGER = Fusion(
    name="yager",
    kind="scan",
    prior={"occ": 0.0, "ept": 0.0, "unk": 1.0, "log_keep": 0.0},
    encode=lambda s: s,
    decode=lambda s: s,
    combine=_yager_combine,
    apply=lambda state, supports: _yager(state, supports),
    summary="Yager's rule: each update's conflict goes to unknown; scan by scan, in time order",
)


@dataclass(frozen=True)
class DsModel:
    options: DsOptions
    fusion: Fusion
    name: str = "ds"
    geometry: Geometry = CONE
    map_layer: str = "score"
    preview: tuple[str, ...] = ("occ", "ept", "unk", "conflict")
    preview_high_at_walls: tuple[str, ...] = ("occ",)

    @property
    def layers(self) -> tuple[str, ...]:
        return ("q_occ", "q_ept", "q_unk") if self.fusion.name == "dempster" else ("occ", "ept", "unk", "log_keep")

    @property
    def needs(self) -> frozenset[str]:
        return frozenset({"rho", "phi", "r", "half"}) if self.options.shape == "f" else frozenset()

    def band(self, r: Value, resolution: float) -> Value:
        return self.options.delta

    def _masses(self, c: Cells, occ: float, ept: float) -> tuple[Value, Value, Value]:
        if self.options.shape == "f":
            f = confidence(c.rho, c.phi, c.r, c.half)
            return f * occ, f * ept, 1.0 - f * (occ + ept)
        return occ, ept, 1.0 - occ - ept

    def _support(self, masses: tuple[Value, Value, Value]) -> dict[str, Value]:
        occ, ept, unk = masses
        if self.fusion.name == "dempster":
            return {"q_occ": occ + unk, "q_ept": ept + unk, "q_unk": unk}
        return {"occ": occ, "ept": ept, "unk": unk}

    def free(self, c: Cells) -> Mapping[str, Value]:
        return self._support(self._masses(c, self.options.free_occ, self.options.free_ept))

    def echo(self, c: Cells) -> Mapping[str, Value]:
        return self._support(self._masses(c, self.options.hit_occ, self.options.hit_ept))

    def outputs(self, fused: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        if self.fusion.name == "dempster":
            a, b, c = fused["q_occ"], fused["q_ept"], fused["q_unk"]
            top = np.maximum(a, b)
            e_occ, e_ept, e_unk = np.exp(a - top), np.exp(b - top), np.exp(c - top)
            norm = e_occ + e_ept - e_unk
            occ = np.clip((e_occ - e_unk) / norm, 0.0, 1.0)
            ept = np.clip((e_ept - e_unk) / norm, 0.0, 1.0)
            unk = np.clip(e_unk / norm, 0.0, 1.0)
            with np.errstate(over="ignore"):
                conflict = np.clip(1.0 - np.exp(top) * norm, 0.0, 1.0)
        else:
            occ, ept, unk = fused["occ"], fused["ept"], fused["unk"]
            conflict = np.clip(-np.expm1(fused["log_keep"]), 0.0, 1.0)
        layers = {"occ": occ, "ept": ept, "unk": unk, "conflict": conflict}
        return {**layers, "score": self.score(layers)}

    def score(self, outputs: Mapping[str, np.ndarray]) -> np.ndarray:
        return outputs["occ"] + outputs["unk"] / 2


SPEC = TheorySpec(
    name="ds",
    summary="Dempster-Shafer evidence grid: masses on occupied, empty and unknown; pignistic score",
    source="Dempster-Shafer occupancy grids (Pagac et al. 1998); Berlenko and Krinkin 2026 (arXiv 2602.18872)",
    equation="hit masses in the echo band, free masses in the free region; dempster (normalised conjunctive) "
    "or yager (conflict to unknown); score m(occ) + m(unk)/2",
    fusions=("dempster", "yager"),
    options=lambda fuse: DsOptions,
    defaults=lambda fuse: {},
    fusion=lambda fuse, o: DEMPSTER if fuse == "dempster" else YAGER,
    build=lambda options, fusion: DsModel(options, fusion),  # type: ignore[arg-type]
)
