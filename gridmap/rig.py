"""Sonar rigs: where each sonar sits on the robot and what it can see.

A rig file is YAML; angles in radians (``yaw``, ``aperture``) or degrees
(``yaw_deg``, ``aperture_deg``), lengths in metres. Top-level values are the
defaults for every sonar::

    aperture_deg: 25
    min_range: 0.05
    max_range: 3.0
    sonars:
      - {name: base_sonar_01_link, x: 0.26, y: 0.0, yaw_deg: 0}
      - {name: base_sonar_02_link, x: 0.225, y: 0.13, yaw_deg: 30, max_range: 2.5}
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .constants import sonar_frame
from .errors import InputError, shown
from .yamltext import AliasError, safe_load

RING_RADIUS = 0.26
RING_COUNT = 12
APERTURE = math.radians(25.0)
MIN_RANGE = 0.05
MAX_RANGE = 3.0


@dataclass(frozen=True)
class SonarRig:
    """Mounts of ``N`` sonars in the robot base frame; arrays ``(N,)``."""

    names: tuple[str, ...]
    x: np.ndarray  # metres
    y: np.ndarray  # metres
    yaw: np.ndarray  # radians
    aperture: np.ndarray  # full cone aperture, radians
    min_range: np.ndarray  # metres
    max_range: np.ndarray  # metres

    def __len__(self) -> int:
        return len(self.names)

    def index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.names)}


def default_rig() -> SonarRig:
    """The TIAGo-like ring: 12 sonars every 30 deg on a 0.26 m ring, 25 deg aperture, 3 m range."""
    yaw = np.radians(np.arange(RING_COUNT) * 30.0)
    return SonarRig(
        names=tuple(sonar_frame(i) for i in range(RING_COUNT)),
        x=RING_RADIUS * np.cos(yaw),
        y=RING_RADIUS * np.sin(yaw),
        yaw=yaw,
        aperture=np.full(RING_COUNT, APERTURE),
        min_range=np.full(RING_COUNT, MIN_RANGE),
        max_range=np.full(RING_COUNT, MAX_RANGE),
    )


def _value(entry: dict[str, Any], defaults: dict[str, Any], key: str, where: str, fallback: float | None) -> float:
    """A number from the sonar entry, else the file's default, else ``fallback``; ``*_deg`` keys in degrees."""
    for source in (entry, defaults):
        for name, scale in ((key, 1.0), (f"{key}_deg", math.pi / 180)):
            if name in source:
                value = source[name]
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                    raise InputError(f"{where}: {name} must be a number, got {shown(value)}")
                return float(value) * scale
    if fallback is None:
        raise InputError(f"{where}: missing {key}")
    return fallback


def parse_rig(text: str, source: str = "rig") -> SonarRig:
    try:
        doc = safe_load(text)
    except AliasError as exc:
        raise InputError(f"{source}: {exc}") from None
    except yaml.YAMLError:
        raise InputError(f"{source}: not valid YAML") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("sonars"), list) or not doc["sonars"]:
        raise InputError(f"{source}: a rig file needs a non-empty 'sonars' list")
    columns: dict[str, list[float]] = {k: [] for k in ("x", "y", "yaw", "aperture", "min_range", "max_range")}
    names = []
    for i, entry in enumerate(doc["sonars"]):
        where = f"{source}: sonars[{i}]"
        if not isinstance(entry, dict):
            raise InputError(f"{where}: must be a mapping")
        names.append(str(entry.get("name", sonar_frame(i))))
        columns["x"].append(_value(entry, {}, "x", where, None))
        columns["y"].append(_value(entry, {}, "y", where, None))
        columns["yaw"].append(_value(entry, {}, "yaw", where, None))
        columns["aperture"].append(_value(entry, doc, "aperture", where, APERTURE))
        columns["min_range"].append(_value(entry, doc, "min_range", where, MIN_RANGE))
        columns["max_range"].append(_value(entry, doc, "max_range", where, MAX_RANGE))
        if not 0 < columns["aperture"][-1] < 2 * math.pi:
            raise InputError(f"{where}: aperture must be between 0 and 360 degrees")
        if not 0 <= columns["min_range"][-1] < columns["max_range"][-1]:
            raise InputError(f"{where}: need 0 <= min_range < max_range")
    if len(set(names)) != len(names):
        raise InputError(f"{source}: sonar names must be unique")
    return SonarRig(names=tuple(names), **{k: np.array(v) for k, v in columns.items()})


def load_rig(path: str | Path) -> SonarRig:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"rig file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read rig file {path}: {exc}") from None
    return parse_rig(text, str(path))
