"""The corrector's settings: one frozen, checked options object, as every component here has."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from ..errors import ParameterError, shown

WHOLE = ("echoes", "max_scans", "span", "loops", "horizon")
OPTIONAL = ("search_xy", "search_theta", "min_step", "min_turn", "horizon")  # None: chosen by the sensor
MIN_HORIZON = 10  # nodes: half of them stay in the optimiser when the rest are frozen
AT_LEAST_ZERO = ("local_gain", "min_score", "odometry_per_metre", "odometry_per_radian", "min_step", "min_turn")


@dataclass(frozen=True)
class SlamOptions:
    """How the corrector works.

    ``resolution`` (m): the grids windows are matched on. A window closes at the end of the scan that
    brings it ``echoes`` echoes (after ``max_scans`` scans at most); echoes beyond ``max_range`` (m)
    are left out; a window begins only after the robot moved ``min_step`` metres or turned
    ``min_turn`` degrees since the last one ended (default: 0 for sonar, 0.2 m and 5 deg for lidar).
    A submap gathers ``submap`` metres of path for local matching; a local match is taken when it
    scores ``local_gain`` above the prediction. A window is searched for loop closures every
    ``loop_every`` metres of path, against up to ``loops`` local maps of ``span`` windows on
    each side of an older node: one at least ``loop_gap`` metres back along the path and within
    ``loop_radius`` metres (plus the search width) of where the window is predicted to be. The
    search spans 3 sigma of the pose uncertainty, at most ``search_xy`` metres and
    ``search_theta`` degrees (default: 0.5 m and 5 deg for sonar, 2 m and 15 deg for lidar); a
    match counts when it scores ``min_score`` (1: every echo on a wall of the map, no free space on
    one). ``tau`` reads scores as likelihoods per unit of echo weight (found by matching windows
    against maps made with true poses until the scores' spread matched the errors). Odometry edges
    have a heading deviation of ``odometry_per_metre`` rad per metre and ``odometry_per_radian`` per
    radian turned. ``calibrate``: when the first pass shows the odometry turning steadily one way,
    remove that drift and correct again. ``horizon``: the nodes the incremental optimiser holds at
    most; older ones are held at their estimates until the final optimisation of the whole graph
    (see ``graph``), so that a long log's memory and time per window stop growing (default: 800 for
    sonar, whose windows each close loops with several older ones; none for lidar, where holding
    old nodes fixed cost two drifted versions of Freiburg 079 0.026 F1 and iSAM2 was not what took
    the time).
    """

    resolution: float = 0.05
    echoes: int = 64
    max_scans: int = 24
    max_range: float = 10.0
    min_step: float | None = None
    min_turn: float | None = None
    clip: float = 3.0
    submap: float = 6.0
    local_gain: float = 0.02
    span: int = 3
    loops: int = 3
    loop_every: float = 0.1
    loop_gap: float = 12.0
    loop_radius: float = 1.5
    search_xy: float | None = None
    search_theta: float | None = None
    min_score: float = 0.1
    tau: float = 0.03
    odometry_per_metre: float = 0.005
    odometry_per_radian: float = 0.005
    calibrate: bool = True
    horizon: int | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "calibrate":
                if not isinstance(value, bool):
                    raise ParameterError(f"corrector setting calibrate must be true or false, got {shown(value)}")
            elif value is None and f.name in OPTIONAL:
                continue
            elif f.name in WHOLE:
                least = MIN_HORIZON if f.name == "horizon" else 1
                if not (isinstance(value, int) and not isinstance(value, bool) and least <= value <= 1_000_000):
                    raise ParameterError(
                        f"corrector setting {f.name} must be a whole number from {least} to 1000000, got {shown(value)}"
                    )
            elif not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)):
                raise ParameterError(f"corrector setting {f.name} must be a number, got {shown(value)}")
            elif f.name in AT_LEAST_ZERO and value < 0:
                raise ParameterError(f"corrector setting {f.name} must be at least 0, got {value}")
            elif f.name not in AT_LEAST_ZERO and value <= 0:
                raise ParameterError(f"corrector setting {f.name} must be positive, got {value}")

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> SlamOptions:
        """Settings by name (``--slam NAME=VALUE``): numbers of the whole-number settings may be given as
        floats that are whole."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ParameterError(
                f"unknown corrector setting {unknown[0]!r}; the settings are {', '.join(sorted(names))}"
            )
        converted = {}
        for name, value in values.items():
            if name in WHOLE and isinstance(value, float) and value.is_integer():
                value = int(value)
            converted[name] = value
        return cls(**converted)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def changed(self) -> dict[str, Any]:
        """The settings that differ from the defaults."""
        default = SlamOptions()
        return {k: v for k, v in self.as_dict().items() if getattr(default, k) != v}
