"""The mapping engine: readings sorted by a policy, folded into layers by a theory (DESIGN section 7)."""

from .accumulate import MapAccumulator, MapResult, build_map, cone_extent, fitted_grid
from .policy import MAX_RANGE_MODES, Counts, Prepared, ReadingPolicy, prepare

__all__ = [
    "MAX_RANGE_MODES",
    "Counts",
    "MapAccumulator",
    "MapResult",
    "Prepared",
    "ReadingPolicy",
    "build_map",
    "cone_extent",
    "fitted_grid",
    "prepare",
]
