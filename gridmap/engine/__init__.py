"""The mapping engine: readings sorted by a policy, folded into layers by a theory.

Names are loaded when first used, so that importing the policy constants does not pull in the
whole engine (the command line starts faster).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .accumulate import MapAccumulator, MapResult, build_map, extent_of, fitted_grid
    from .policy import Counts, Prepared, ReadingPolicy, prepare

_WHERE = {
    "MapAccumulator": "accumulate",
    "MapResult": "accumulate",
    "build_map": "accumulate",
    "extent_of": "accumulate",
    "fitted_grid": "accumulate",
    "Counts": "policy",
    "Prepared": "policy",
    "ReadingPolicy": "policy",
    "prepare": "policy",
}
__all__ = [
    "Counts",
    "MapAccumulator",
    "MapResult",
    "Prepared",
    "ReadingPolicy",
    "build_map",
    "extent_of",
    "fitted_grid",
    "prepare",
]


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
