"""Pose correction from odometry: windows, correlative matching, local maps, loop closure, a pose graph
(README, "Maps from odometry alone"). :func:`correct_log` runs the passes a log needs; the readings builder then applies
the :class:`Correction` to the odometry samples as they are decoded.

Names are loaded when first used: the matcher's compiled loops and gtsam are only loaded by a job
that corrects poses.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .correction import Calibration, Correction
    from .corrector import Corrector, correct_log
    from .options import SlamOptions

_WHERE = {
    "Calibration": "correction",
    "Correction": "correction",
    "Corrector": "corrector",
    "correct_log": "corrector",
    "SlamOptions": "options",
}
__all__ = ["Calibration", "Correction", "Corrector", "SlamOptions", "correct_log"]


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
