"""What a mapping job is asked to do: theory, readings policy, inputs, grid, outputs, evaluation."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..constants import DEFAULT_RESOLUTION
from ..engine.policy import ReadingPolicy
from ..errors import ParameterError
from ..grid import GridSpec
from ..models.base import Theory
from ..models.registry import build_model
from ..rig import SonarRig
from ..slam.options import SlamOptions

DEFAULT_MARGIN = 0.1


@dataclass(frozen=True)
class GridOptions:
    resolution: float = DEFAULT_RESOLUTION
    origin: tuple[float, float] | None = None
    size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.resolution, (int, float)) and math.isfinite(self.resolution) and self.resolution > 0):
            raise ParameterError(f"--resolution must be a positive number of metres, got {self.resolution}")
        if self.origin is not None and not all(math.isfinite(v) for v in self.origin):
            raise ParameterError(f"--origin must be finite numbers of metres, got {self.origin[0]} {self.origin[1]}")
        if self.size is not None and min(self.size) <= 0:
            raise ParameterError(f"--size must be positive numbers of cells, got {self.size[0]} {self.size[1]}")
        fixed = self.fixed()
        if fixed is None and self.origin is not None:
            GridSpec(self.origin[0], self.origin[1], self.resolution, 1, 1)  # checks the origin's range
        if fixed is None and self.size is not None:
            GridSpec(0.0, 0.0, self.resolution, *self.size)  # checks the size

    def fixed(self) -> GridSpec | None:
        """The grid itself when origin and size are both given; else it is fitted to the readings."""
        if self.origin is None or self.size is None:
            return None
        return GridSpec(self.origin[0], self.origin[1], self.resolution, self.size[0], self.size[1])

    @property
    def partial(self) -> bool:
        """Only one of origin and size is given: the rest is fitted."""
        return (self.origin is None) != (self.size is None)


@dataclass(frozen=True)
class ComputeOptions:
    model: str = "p1"
    fuse: str | None = None
    eps: float | None = None
    delta: float | None = None
    sets: tuple[tuple[str, Any], ...] = ()  # --set NAME=VALUE
    policy: ReadingPolicy = field(default_factory=ReadingPolicy)
    pose: str | None = None  # None: ground truth if named so, else odometry corrected, else any pose topic
    pose_topic: str | None = None
    slam: SlamOptions = field(default_factory=SlamOptions)  # the pose corrector's settings
    beam_fov: float | None = None  # radians; aperture of a LaserScan beam, default its spacing
    rig: SonarRig | None = None
    grid: GridOptions = field(default_factory=GridOptions)
    ascii: bool = False
    layers: tuple[str, ...] | None = None
    format: str = "gridmap"
    mcap: bool = False
    snapshot_every: int = 0
    force: bool = False
    evaluate: bool = False
    truth_world: str | None = None  # "default" or a world file
    truth_map: Path | None = None  # a map_server YAML
    margin: float = DEFAULT_MARGIN
    jobs: int = 1

    def theory(self) -> Theory:
        return build_model(self.model, self.fuse, eps=self.eps, delta=self.delta, values=dict(self.sets))

    @property
    def wants_truth(self) -> bool:
        return self.evaluate or self.truth_world is not None or self.truth_map is not None
