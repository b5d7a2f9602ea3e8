"""Uncertainty theories, one module each, listed in :mod:`gridmap.models.registry`."""

from .base import Cells, Fusion, Options, Param, Theory
from .registry import FUSIONS, MODELS, THEORIES, build_model, default_fusion

__all__ = [
    "Cells",
    "Fusion",
    "FUSIONS",
    "MODELS",
    "Options",
    "Param",
    "THEORIES",
    "Theory",
    "build_model",
    "default_fusion",
]
