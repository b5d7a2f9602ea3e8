"""The lab report's options: ``eps`` the support's uncertainty, ``delta`` the echo band's half thickness."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, ClassVar

from .base import BAYES, MINIMUM, PRODUCT, Fusion, Options, Param
from .spec import TheorySpec

EPS_HELP = "support uncertainty"
DELTA = Param("delta", "half thickness of the echo band", lo=0.0, lo_open=False, unit="m")


@dataclass(frozen=True)
class ProbabilityOptions(Options):
    """eps in (0, 1): eps and 1 - eps are supports; 0 or 1 would fix a cell for ever."""

    eps: float = 0.10
    delta: float = 0.05
    PARAMS: ClassVar[tuple[Param, ...]] = (Param("eps", EPS_HELP, lo=0.0, hi=1.0), DELTA)

    def warnings(self) -> list[str]:
        if math.isclose(self.eps, 0.5):
            return ["eps 0.5 makes every support 0.5 under bayes: the map stays blank"]
        if self.eps > 0.5:
            return [
                f"eps {self.eps:g} is above 0.5 under bayes: free space gets supports above 0.5 and echoes below, "
                "so the map comes out inverted"
            ]
        return []


@dataclass(frozen=True)
class FuzzyOptions(Options):
    """eps in [0, 1]: the memberships 1 - g stay in [0, 1]."""

    eps: float = 0.80
    delta: float = 0.02
    PARAMS: ClassVar[tuple[Param, ...]] = (
        Param("eps", EPS_HELP, lo=0.0, hi=1.0, lo_open=False, hi_open=False),
        DELTA,
    )


def report_defaults(shape: str, fuse: str) -> dict[str, Any]:
    """The report's eps and delta for a support shape under a fusion (docs/theories.md)."""
    if fuse == "bayes":
        return {"eps": 0.10, "delta": 0.05 if shape == "p1" else 0.15}
    return {"eps": 0.02, "delta": 0.02} if fuse == "min" else {"eps": 0.80, "delta": 0.02}


# ---- the report's registry entries ---------------------------------------------------

REPORT_FUSIONS = {"bayes": BAYES, "min": MINIMUM, "product": PRODUCT}


def _options(fuse: str) -> type[Options]:
    return ProbabilityOptions if fuse == "bayes" else FuzzyOptions


def build_report_model(shape: str, options: Options, fusion: Fusion) -> Any:
    """The report's model of support ``shape`` under ``fusion``: probabilities under bayes, memberships else."""
    from .fuzzy import FuzzyModel
    from .probability import ProbabilityModel

    if fusion.name == "bayes":
        return ProbabilityModel(shape, options, fusion)  # type: ignore[arg-type]
    return FuzzyModel(shape, options, fusion)  # type: ignore[arg-type]


def _spec(name: str, fusions: tuple[str, ...], summary: str, equation: str) -> TheorySpec:
    return TheorySpec(
        name=name,
        summary=summary,
        source="the AI & Robotics occupancy-grid lab report (docs/theories.md)",
        equation=equation,
        fusions=fusions,
        options=_options,
        defaults=functools.partial(report_defaults, name),
        fusion=lambda fuse, _options: REPORT_FUSIONS[fuse],
        build=functools.partial(build_report_model, name),
    )


SPECS = (
    _spec(
        "p1",
        ("bayes", "min", "product"),
        "probability P1: uniform supports in the free region and the echo band",
        "free eps, echo 1 - eps (fuzzy: g = 1 - eps)",
    ),
    _spec(
        "p2",
        ("bayes", "min", "product"),
        "probability P2: supports scaled away from 0.5 by the confidence f",
        "free 0.5 - f (0.5 - eps), echo 0.5 + f (0.5 - eps) (fuzzy: g = f (1 - eps))",
    ),
    _spec(
        "p2-literal",
        ("bayes", "min", "product"),
        "probability P2 as the report typed it: f times eps and 1 - eps",
        "free f eps, echo f (1 - eps) (fuzzy: g = f (1 - eps))",
    ),
    _spec(
        "fuzzy",
        ("product", "min"),
        "the report's fuzzy-set model: memberships lowered to 1 - g, g = f (1 - eps), by a t-norm",
        "mu_ept = 1 - g in the free region, mu_occ = 1 - g in the echo band; score (1 + mu_ept - mu_occ) / 2",
    ),
)
