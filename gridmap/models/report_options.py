"""The lab report's options: ``eps`` the support's uncertainty, ``delta`` the echo band's half thickness."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from .base import Options, Param

EPS_HELP = "support uncertainty"
DELTA = Param("delta", "half thickness of the echo band", lo=0.0, lo_open=False, unit="m")


@dataclass(frozen=True)
class ProbabilityOptions(Options):
    """eps in (0, 1): eps and 1 - eps are supports; 0 or 1 would fix a cell for ever."""

    eps: float = 0.10
    delta: float = 0.05
    PARAMS: ClassVar[tuple[Param, ...]] = (Param("eps", EPS_HELP, lo=0.0, hi=1.0), DELTA)

    def warnings(self) -> list[str]:
        if math.isclose(self.eps, 0.5):
            return ["eps 0.5 makes every support 0.5 under bayes: the map stays blank"]
        if self.eps > 0.5:
            return [
                f"eps {self.eps:g} is above 0.5 under bayes: free space gets supports above 0.5 and echoes below, "
                "so the map comes out inverted"
            ]
        return []


@dataclass(frozen=True)
class FuzzyOptions(Options):
    """eps in [0, 1]: the memberships 1 - g stay in [0, 1]."""

    eps: float = 0.80
    delta: float = 0.02
    PARAMS: ClassVar[tuple[Param, ...]] = (
        Param("eps", EPS_HELP, lo=0.0, hi=1.0, lo_open=False, hi_open=False),
        DELTA,
    )


def report_defaults(shape: str, fuse: str) -> dict[str, Any]:
    """The report's eps and delta for a support shape under a fusion (docs/theories.md)."""
    if fuse == "bayes":
        return {"eps": 0.10, "delta": 0.05 if shape == "p1" else 0.15}
    return {"eps": 0.02, "delta": 0.02} if fuse == "min" else {"eps": 0.80, "delta": 0.02}
