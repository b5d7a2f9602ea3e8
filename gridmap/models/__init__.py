"""Sensor models, one module per uncertainty theory, chosen from explicit tables.

``--fuse`` picks the theory (bayes: probability; min, product: fuzzy sets) and
``--model`` the shape of the support; adding a theory means a new module and a
line in :data:`FUSIONS`.
"""

from __future__ import annotations

import math

from ..errors import ParameterError
from . import fuzzy, probability
from .base import MAX_RANGE_MODES, ModelParams, SensorModel

MODELS: tuple[str, ...] = ("p1", "p2", "p2-literal", "fuzzy")
FUSIONS: dict[str, str] = {"bayes": "probability", "min": "fuzzy", "product": "fuzzy"}
DEFAULT_FUSION = {"p1": "bayes", "p2": "bayes", "p2-literal": "bayes", "fuzzy": "product"}


def default_params(model: str, fuse: str) -> tuple[float, float]:
    """The report's eps and delta for ``model`` under ``fuse``."""
    if fuse == "bayes":
        return probability.DEFAULTS[model]
    return fuzzy.DEFAULTS[fuse]


def build_model(
    model: str,
    fuse: str | None = None,
    *,
    eps: float | None = None,
    delta: float | None = None,
    max_range: str = "use",
) -> SensorModel:
    """A sensor model by name, with the report's defaults for whatever is not given."""
    if model not in MODELS:
        raise ParameterError(f"unknown model {model!r}; choose one of {', '.join(MODELS)}")
    fuse = fuse or DEFAULT_FUSION[model]
    if fuse not in FUSIONS:
        raise ParameterError(f"unknown fusion {fuse!r}; choose one of {', '.join(FUSIONS)}")
    if max_range not in MAX_RANGE_MODES:
        raise ParameterError(f"unknown --max-range {max_range!r}; choose one of {', '.join(MAX_RANGE_MODES)}")
    if fuse == "bayes" and model not in probability.SHAPES:
        raise ParameterError(
            f"--model {model} is a fuzzy-set model and cannot use --fuse bayes; use min or product, "
            "or a probability model (p1, p2, p2-literal)"
        )
    default_eps, default_delta = default_params(model, fuse)
    eps = default_eps if eps is None else float(eps)
    delta = default_delta if delta is None else float(delta)
    if not (delta >= 0 and math.isfinite(delta)):
        raise ParameterError(f"--delta must be a finite number of metres >= 0, got {delta}")
    params = ModelParams(eps=eps, delta=delta, max_range=max_range)  # type: ignore[arg-type]
    if fuse == "bayes":
        return probability.ProbabilityModel(model, params)
    return fuzzy.FuzzyModel(model, params, fusion=fuzzy.FUSIONS[fuse])


__all__ = [
    "MODELS",
    "FUSIONS",
    "DEFAULT_FUSION",
    "MAX_RANGE_MODES",
    "ModelParams",
    "SensorModel",
    "build_model",
    "default_params",
]
