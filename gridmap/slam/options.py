"""The corrector's settings: one frozen, checked options object, as every component here has."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from ..errors import ParameterError


@dataclass(frozen=True)
class SlamOptions:
    """``resolution`` (m) of the grids windows are matched on; a window closes at the end of the scan
    that brings it ``echoes`` echoes (``max_scans`` at most), echoes beyond ``max_range`` (m) left
    out. Local maps hold the ``span`` windows on each side of their anchor. A window is searched for
    loop closures against up to ``loops`` local maps whose anchors lie at least ``loop_gap`` metres
    back along the path and within ``loop_radius`` metres (plus the pose uncertainty) of where the
    window is predicted to be, searched within 3 sigma of the pose uncertainty but at most ``search_xy``
    metres and ``search_theta`` degrees (default: 0.5 m and 5 deg for sonar, 2 m and 15 deg for
    lidar); a match counts when its score reaches ``min_score`` (1 is perfect
    agreement); a local match moves the window only when it scores ``local_gain`` above the
    prediction. ``tau`` scales match scores into likelihoods (per unit of window weight, found by
    matching windows against maps made with true poses). Odometry edges have a heading deviation of
    ``odometry_per_metre`` rad per metre travelled and ``odometry_per_radian`` per radian turned.
    ``calibrate``: estimate the odometry's heading drift per metre from a first pass and correct
    again with it removed."""

    resolution: float = 0.05
    echoes: int = 64
    max_scans: int = 24
    max_range: float = 10.0
    clip: float = 3.0
    span: int = 3
    loops: int = 3
    loop_gap: float = 12.0
    loop_every: float = 0.5
    loop_radius: float = 1.5
    search_xy: float | None = None
    search_theta: float | None = None
    min_score: float = 0.1
    local_gain: float = 0.02
    tau: float | None = None
    submap: float = 6.0
    odometry_per_metre: float = 0.005
    odometry_per_radian: float = 0.02
    calibrate: bool = True

    def __post_init__(self) -> None:
        positive = ("resolution", "max_range", "clip", "loop_gap", "loop_every", "loop_radius", "submap")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"slam {name} must be a positive number, got {value}")
        for name in ("search_xy", "search_theta", "tau"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"slam {name} must be a positive number, got {value}")
        for name in ("echoes", "max_scans", "span", "loops"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ParameterError(f"slam {name} must be a whole number of at least 1, got {value}")
        for name in ("min_score", "local_gain", "odometry_per_metre", "odometry_per_radian"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ParameterError(f"slam {name} must be a number of at least 0, got {value}")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)
