"""The readings table: the one currency between input readers and the engine."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

COLUMNS = ("t", "x", "y", "theta", "range", "fov", "max_range")


@dataclass(frozen=True)
class Readings:
    """One row per sonar echo; every column is ``(N,) float64``.

    ``t`` seconds; ``x``, ``y`` metres and ``theta`` radians: the sensor pose in
    the map frame; ``range`` and ``max_range`` metres; ``fov`` the full cone
    aperture in radians.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    range: np.ndarray
    fov: np.ndarray
    max_range: np.ndarray

    def __post_init__(self) -> None:
        n = None
        for field in fields(self):
            column = np.ascontiguousarray(getattr(self, field.name), dtype=np.float64)
            if column.ndim != 1:
                raise ValueError(f"readings column {field.name} must be 1-D")
            if n is None:
                n = column.shape[0]
            elif column.shape[0] != n:
                raise ValueError("readings columns must have the same length")
            object.__setattr__(self, field.name, column)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def __getitem__(self, index: slice | np.ndarray) -> Readings:
        return Readings(**{name: getattr(self, name)[index] for name in COLUMNS})

    @classmethod
    def empty(cls) -> Readings:
        return cls(**{name: np.zeros(0) for name in COLUMNS})

    @classmethod
    def concatenate(cls, parts: list[Readings]) -> Readings:
        if not parts:
            return cls.empty()
        return cls(**{name: np.concatenate([getattr(p, name) for p in parts]) for name in COLUMNS})

    def valid_mask(self) -> np.ndarray:
        """Rows with a finite, positive range (DESIGN section 5); the rest are skipped."""
        return np.isfinite(self.range) & (self.range > 0)

    def max_range_mask(self) -> np.ndarray:
        return self.range >= self.max_range
