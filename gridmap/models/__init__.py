"""Uncertainty theories, one module each, listed in :mod:`gridmap.models.registry`."""

from .base import Cells, Fusion, Options, Param, Theory, UpdateRule, WholeLogMapper, maps_whole_log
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
    "UpdateRule",
    "WholeLogMapper",
    "build_model",
    "default_fusion",
    "maps_whole_log",
]
