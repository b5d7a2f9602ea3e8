"""The readings table: the one currency between input readers and the engine."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

COLUMNS = ("t", "x", "y", "theta", "range", "fov", "max_range", "scan")


@dataclass(frozen=True)
class Readings:
    """One row per echo, in time order; columns ``(N,)``.

    ``t`` seconds; ``x``, ``y`` metres and ``theta`` radians: the sensor pose in
    the map frame; ``range`` and ``max_range`` metres; ``fov`` the full cone
    aperture in radians (all float64); ``scan`` (int64, non-decreasing) numbers
    the scans, the readings of one step of a sonar ring or of one LaserScan,
    which order-dependent fusions apply one at a time. Without ``scan`` every
    reading is its own scan.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    range: np.ndarray
    fov: np.ndarray
    max_range: np.ndarray
    scan: np.ndarray = None  # type: ignore[assignment]  # numbered in __post_init__ when not given

    def __post_init__(self) -> None:
        n = None
        for field in fields(self):
            value = getattr(self, field.name)
            if value is None:
                continue
            column = np.ascontiguousarray(value, dtype=np.int64 if field.name == "scan" else np.float64)
            if column.ndim != 1:
                raise ValueError(f"readings column {field.name} must be 1-D")
            if n is None:
                n = column.shape[0]
            elif column.shape[0] != n:
                raise ValueError("readings columns must have the same length")
            object.__setattr__(self, field.name, column)
        if self.scan is None:
            object.__setattr__(self, "scan", np.arange(n or 0, dtype=np.int64))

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
