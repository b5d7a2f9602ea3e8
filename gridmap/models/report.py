"""The lab report's theories as registry entries: p1, p2 and p2 as typed under bayes, min and product, and
its fuzzy-set model. Their options are in ``report_options``."""

from __future__ import annotations

import functools
from typing import Any

from .base import BAYES, MINIMUM, PRODUCT, Fusion, Options
from .fuzzy import FuzzyModel
from .probability import ProbabilityModel
from .report_options import FuzzyOptions, ProbabilityOptions, report_defaults
from .spec import TheorySpec

__all__ = ["SPECS", "FuzzyOptions", "ProbabilityOptions", "report_defaults"]

# ---- the report's registry entries ---------------------------------------------------

REPORT_FUSIONS = {"bayes": BAYES, "min": MINIMUM, "product": PRODUCT}


def _options(fuse: str) -> type[Options]:
    return ProbabilityOptions if fuse == "bayes" else FuzzyOptions


def build_report_model(shape: str, options: Options, fusion: Fusion) -> Any:
    """The report's model of support ``shape`` under ``fusion``: probabilities under bayes, memberships else."""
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
