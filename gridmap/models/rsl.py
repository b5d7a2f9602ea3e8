"""ROS range_sensor_layer (``--model rsl``): the sonar model of navigation2's costmap plugin.

The formulas of ``nav2_costmap_2d/plugins/range_sensor_layer.cpp``, with ``phi``
the cell's distance and ``theta`` its bearing: an angular term
``gamma = 1 - (theta / half_fov)^2`` and a range term
``delta(phi) = 1 - (1 + tanh(2 (phi - phi_v))) / 2`` make ``lambda``; with
``d = resolution * r`` the model is ``(1 - lambda) / 2`` up to ``r - 2d``, a
quadratic ramp from there to ``r - d``, and ``lambda ((1 - J^2 / 2) - 0.5) + 0.5``
with ``J = (r - phi) / d`` in the band ``r +- d``; cells fuse by Bayes' rule. A
reading that clears (``--max-range clear`` or ``skip-occupied``, nav2's
``clear_on_max_reading``) sets its cells' sensor value to 0, as nav2 does.
The default fusion, ``costmap``, runs the layer as navigation2 does: reading by
reading in time order, the reading's end cell set to cost 233 before the cone
is fused over it, 8-bit costs truncated after every update, the cone's whole
bounding box updated; a map of rsl is the map a navigation2 user gets.
``--fuse bayes`` keeps the same formulas in floating point and fuses each
cell's updates in any order (so a log can be split, and no 233 is left where
no later cone clears it).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..cells.geometry import CONE, Box, Geometry
from .base import BAYES, Cells, Fusion, Options, Param, Value, whole_log_fusion
from .spec import TheorySpec

if TYPE_CHECKING:
    from ..engine.accumulate import MapResult
    from ..engine.policy import Counts, Prepared
    from ..grid import GridSpec


@dataclass(frozen=True)
class RslOptions(Options):
    phi: float = 1.2
    resolution: float | None = None
    PARAMS: ClassVar[tuple[Param, ...]] = (
        Param("phi", "distance (m) where the range term falls to one half (nav2's phi)", lo=0.0, lo_open=False),
        Param(
            "resolution",
            "the band's half width per metre of range (nav2 uses the costmap's resolution) [default: the grid's]",
            lo=0.0,
            optional=True,
        ),
    )


def _lambda(o: RslOptions, c: Cells) -> Value:
    delta = 1.0 - (1.0 + np.tanh(2.0 * (c.rho - o.phi))) / 2.0
    gamma = 1.0 - (c.phi / c.half) ** 2
    return delta * gamma


class _RslMaps:
    """What both ways of running rsl share: the echo band, and P(occ) as the map and its complement."""

    options: RslOptions

    def band(self, r: Value, resolution: float) -> Value:
        return (self.options.resolution or resolution) * r

    def outputs(self, fused: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        occ = fused["occ"]
        return {"occ": occ, "ept": 1.0 - occ}

    def score(self, outputs: Mapping[str, np.ndarray]) -> np.ndarray:
        return outputs["occ"]


@dataclass(frozen=True)
class RslModel(_RslMaps):
    options: RslOptions
    fusion: Fusion = BAYES
    name: str = "rsl"
    layers: tuple[str, ...] = ("occ",)
    needs: frozenset[str] = frozenset({"rho", "phi", "r", "half", "miss", "band"})
    geometry: Geometry = CONE
    map_layer: str = "occ"
    preview: tuple[str, ...] = ()

    def free(self, c: Cells) -> Mapping[str, Value]:
        lam = _lambda(self.options, c)
        near = c.r - 2.0 * c.band
        ramp = lam * 0.5 * ((c.rho - near) / c.band) ** 2 + (1.0 - lam) * 0.5
        value = np.where(c.miss, 0.0, np.where(c.rho < near, (1.0 - lam) * 0.5, ramp))
        return {"occ": value if np.ndim(value) else float(value)}

    def echo(self, c: Cells) -> Mapping[str, Value]:
        lam = _lambda(self.options, c)
        j = (c.r - c.rho) / c.band
        return {"occ": lam * ((1.0 - 0.5 * j**2) - 0.5) + 0.5}


COSTMAP = whole_log_fusion(
    "costmap", "navigation2's costmap layer as it runs: reading by reading in time order, 8-bit costs", in_order=True
)


@dataclass(frozen=True)
class RslCostmap(_RslMaps):
    """``rsl`` as navigation2's RangeSensorLayer runs it (see ``costmap``): the whole log at once, in
    time order, since each reading's end cell is set before its cone is fused (an order that no
    per-cell fold can keep)."""

    options: RslOptions
    fusion: Fusion = COSTMAP
    name: str = "rsl"
    layers: tuple[str, ...] = ("occ",)
    map_layer: str = "occ"
    preview: tuple[str, ...] = ()

    def extent(self, prepared: Prepared, resolution: float) -> Box | None:
        """The cones to the end of their band: beyond it the model leaves a cell at its cost."""
        band = np.asarray(self.band(prepared.r, resolution), dtype=np.float64)
        return CONE.extent(prepared, CONE.reach(band, prepared))

    def map(
        self,
        prepared: Prepared,
        grid: GridSpec,
        *,
        counts: Counts | None = None,
        on_iteration: Callable[[int, float], None] | None = None,
    ) -> MapResult:
        from ..engine.accumulate import MapResult
        from ..engine.policy import Counts
        from .costmap import LETHAL, START, run_layer

        started = time.perf_counter()
        order = np.argsort(prepared.t, kind="stable")
        p = prepared[order]
        cost = np.full(grid.shape, START, dtype=np.uint8)
        touched = np.zeros(grid.shape, dtype=bool)
        updates = run_layer(
            np.ascontiguousarray(p.x, dtype=np.float64),
            np.ascontiguousarray(p.y, dtype=np.float64),
            np.ascontiguousarray(p.theta, dtype=np.float64),
            np.ascontiguousarray(p.r, dtype=np.float64),
            np.ascontiguousarray(p.half, dtype=np.float64),
            np.ascontiguousarray(p.miss, dtype=np.bool_),
            cost,
            touched,
            grid.origin_x,
            grid.origin_y,
            grid.resolution,
            self.options.phi,
            float(self.band(1.0, grid.resolution)),  # the band's half width per metre of range
        )
        occ = np.where(touched, cost / LETHAL, 0.5)
        return MapResult(
            grid=grid,
            layers=self.outputs({"occ": occ}),
            observed=touched,
            counts=counts if counts is not None else Counts(used=len(prepared)),
            cells_touched=int(touched.sum()),
            cell_updates=int(updates),
            seconds=time.perf_counter() - started,
        )


SPEC = TheorySpec(
    name="rsl",
    summary="ROS range_sensor_layer's sonar model (navigation2): its costmap layer as it runs, or Bayes fusion",
    source="navigation2, nav2_costmap_2d/plugins/range_sensor_layer.cpp (after Lu's ROS 1 range_sensor_layer)",
    equation="lambda = (1 - (1 + tanh(2 (rho - phi))) / 2) (1 - (theta / half)^2); free (1 - lambda) / 2, "
    "ramp to r - d, band lambda ((1 - J^2/2) - 0.5) + 0.5, d = resolution r",
    fusions=("costmap", "bayes"),
    options=lambda fuse: RslOptions,
    defaults=lambda fuse: {},
    fusion=lambda fuse, o: COSTMAP if fuse == "costmap" else BAYES,
    build=lambda options, fusion: (
        RslCostmap(options, fusion) if fusion is COSTMAP else RslModel(options, fusion)  # type: ignore[arg-type]
    ),
)
