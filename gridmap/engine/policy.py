"""Readings sorted into what the engine uses: echoes (hits) and max-range misses.

As Cartographer's ``RangeData`` keeps returns and misses apart, a reading
knows before the engine sees it whether it is an echo, a max-range reading
that only clears space, or nothing to use (docs/theories.md, max-range readings).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..constants import MAX_RANGE_MODES
from ..errors import ParameterError
from ..readings import Readings

# The default first: it gives the best maps on our simulated worlds (README, "Max-range readings").


@dataclass(frozen=True)
class ReadingPolicy:
    """``max_range``: what a max-range reading (range >= its max range, or beyond ``range_cap``) does.

    ``use``: clears and marks like any echo; ``skip-occupied``: only clears its
    free region; ``clear``: only clears, up to ``clear_range`` metres (default:
    its max range, which is ``skip-occupied``); ``skip``: ignored. ``range_cap``
    treats every range beyond it as a max-range reading at the cap (a lidar's
    "no return" value).
    """

    max_range: str = MAX_RANGE_MODES[0]
    clear_range: float | None = None
    range_cap: float | None = None

    def __post_init__(self) -> None:
        if self.max_range not in MAX_RANGE_MODES:
            raise ParameterError(f"unknown --max-range {self.max_range!r}; choose one of {', '.join(MAX_RANGE_MODES)}")
        for name, value in (("--clear-range", self.clear_range), ("--range-cap", self.range_cap)):
            if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"{name} must be a positive number of metres, got {value}")
        if self.clear_range is not None and self.max_range != "clear":
            raise ParameterError(f"--clear-range applies to --max-range clear only (now --max-range {self.max_range})")

    def describe(self) -> str:
        text = f"max-range {self.max_range}"
        if self.clear_range is not None:
            text += f" to {self.clear_range:g} m"
        if self.range_cap is not None:
            text += f", range cap {self.range_cap:g} m"
        return text


@dataclass
class Counts:
    """What became of the readings: used (``misses`` of them only clear), skipped, capped."""

    used: int = 0
    misses: int = 0
    skipped_invalid: int = 0
    skipped_max_range: int = 0
    capped: int = 0

    def __iadd__(self, other: Counts) -> Counts:
        for field in fields(self):
            setattr(self, field.name, getattr(self, field.name) + getattr(other, field.name))
        return self

    @property
    def skipped(self) -> int:
        return self.skipped_invalid + self.skipped_max_range


@dataclass(frozen=True)
class Prepared:
    """The readings the engine uses, in scan order; columns ``(K,)``.

    ``r`` is the range the engine works with (a cleared miss: its clearing
    distance), ``half`` half the aperture, ``miss`` marks readings that only
    clear space (no echo band).
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    half: np.ndarray
    r: np.ndarray
    max_range: np.ndarray
    miss: np.ndarray
    scan: np.ndarray

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def __getitem__(self, index: slice | np.ndarray) -> Prepared:
        return Prepared(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @classmethod
    def concatenate(cls, parts: list[Prepared]) -> Prepared:
        return cls(**{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)})


def valid_mask(readings: Readings) -> np.ndarray:
    """Rows the engine can use at all: finite positive range, finite pose, positive aperture and max range."""
    return (
        np.isfinite(readings.range)
        & (readings.range > 0)
        & np.isfinite(readings.x)
        & np.isfinite(readings.y)
        & np.isfinite(readings.theta)
        & np.isfinite(readings.fov)
        & (readings.fov > 0)
        & np.isfinite(readings.max_range)
        & (readings.max_range > 0)
    )


def prepare(readings: Readings, policy: ReadingPolicy) -> tuple[Prepared, Counts]:
    """Sort ``readings`` into echoes and misses under ``policy``; count what is skipped."""
    valid = valid_mask(readings)
    r = readings.range.copy()
    max_range = readings.max_range.copy()
    capped = 0
    if policy.range_cap is not None:  # a reading beyond the cap is at its (capped) max range below
        capped = int((valid & (r > policy.range_cap)).sum())
        max_range = np.minimum(max_range, policy.range_cap)
    at_max = valid & (r >= max_range)
    r = np.where(at_max, max_range, r)
    keep = valid.copy()
    miss = np.zeros(len(readings), dtype=bool)
    if policy.max_range == "skip":
        keep &= ~at_max
    elif policy.max_range in ("skip-occupied", "clear"):
        miss = at_max
        if policy.clear_range is not None:
            r = np.where(at_max, np.minimum(policy.clear_range, max_range), r)
    counts = Counts(
        used=int(keep.sum()),
        misses=int((miss & keep).sum()),
        skipped_invalid=int((~valid).sum()),
        skipped_max_range=int((valid & ~keep).sum()),
        capped=capped,
    )
    idx = np.flatnonzero(keep)
    # Scan order, readings of one scan in the order given; as cheap as checking whether it is needed.
    idx = idx[np.argsort(readings.scan[idx], kind="stable")]
    prepared = Prepared(
        t=readings.t[idx],
        x=readings.x[idx],
        y=readings.y[idx],
        theta=readings.theta[idx],
        half=readings.fov[idx] / 2,
        r=r[idx],
        max_range=max_range[idx],
        miss=miss[idx],
        scan=readings.scan[idx],
    )
    return prepared, counts
