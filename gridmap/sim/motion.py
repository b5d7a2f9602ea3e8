"""Motion modes: each turns what the robot knows into a velocity command ``(v, w)``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
import yaml

from ..errors import InputError
from ..world import World
from ..yamltext import safe_load
from .planner import plan_tour


@dataclass
class Situation:
    """What a motion mode may look at: true pose, time, the latest range of each sonar."""

    t: float
    x: float
    y: float
    theta: float
    ranges: np.ndarray  # (N,) metres, latest echo per sonar
    bearings: np.ndarray  # (N,) radians, sonar yaw on the robot
    blocked: bool = False  # the last commanded move was stopped by a collision


class Motion(Protocol):
    finished: bool

    def command(self, situation: Situation) -> tuple[float, float]:
        """Linear (m/s) and angular (rad/s) velocity for the next tick."""
        ...


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


@dataclass
class Tour:
    """Follow a planned closed tour through the world with pure pursuit, lap after lap."""

    world: World
    start: tuple[float, float]
    clearance: float
    max_speed: float = 0.3
    max_turn: float = 1.0
    reach: float = 0.15  # metres from a tour vertex at which the next one is taken
    finished: bool = False
    path: list[tuple[float, float]] = field(default_factory=list)
    _index: int = 0

    def __post_init__(self) -> None:
        self.path = plan_tour(self.world, self.start, self.clearance)

    def command(self, s: Situation) -> tuple[float, float]:
        if len(self.path) < 2:
            return 0.0, 0.0
        # Aiming at the vertices themselves keeps the robot on the planned,
        # collision-free polyline; cutting corners is what hits door frames.
        while math.dist((s.x, s.y), self.path[self._index]) < self.reach:
            self._index += 1
            if self._index == len(self.path):
                self._index = 1  # the tour is closed: start the next lap
        tx, ty = self.path[self._index]
        error = _wrap(math.atan2(ty - s.y, tx - s.x) - s.theta)
        turn = max(-self.max_turn, min(self.max_turn, 2.5 * error))
        if abs(error) > 0.3:
            return 0.0, turn
        return self.max_speed * (1.0 - abs(error) / 0.6), turn


@dataclass
class Wander:
    """A random walk that turns away from what the front sonars see."""

    rng: np.random.Generator
    speed: float = 0.3
    safe_distance: float = 0.8
    finished: bool = False
    _turn: float = 0.0
    _until: float = 0.0
    _escaping: float = 0.0
    _escape_until: float = -1.0

    def command(self, s: Situation) -> tuple[float, float]:
        bearings = np.angle(np.exp(1j * s.bearings))
        front = np.abs(bearings) <= math.radians(45)
        if s.blocked:
            # The bumper met a wall the sonars missed (a grazing or specular one): turning
            # until the sonars clear is not enough, they still miss it, so turn for a while.
            self._escape_until = s.t + 1.5
        if s.t < self._escape_until or s.ranges[front].min(initial=np.inf) < self.safe_distance:
            if self._escaping == 0.0:
                left = s.ranges[bearings > 0].mean() if (bearings > 0).any() else 0.0
                right = s.ranges[bearings < 0].mean() if (bearings < 0).any() else 0.0
                self._escaping = 0.8 if left >= right else -0.8
            return 0.0, self._escaping
        self._escaping = 0.0
        if s.t >= self._until:
            self._turn = float(self.rng.normal(0.0, 0.3))
            self._until = s.t + float(self.rng.uniform(1.0, 4.0))
        return self.speed, self._turn


@dataclass
class Script:
    """Timed velocity commands from a YAML file; the robot stops after the last one.

    File format: ``commands: [{duration: 5.0, v: 0.2, w: 0.0}, ...]`` (s, m/s, rad/s).
    """

    commands: list[tuple[float, float, float]]
    finished: bool = False

    def command(self, s: Situation) -> tuple[float, float]:
        elapsed = 0.0
        for duration, v, w in self.commands:
            elapsed += duration
            if s.t < elapsed:
                return v, w
        return 0.0, 0.0


def load_script(path: str | Path) -> Script:
    path = Path(path)
    try:
        doc = safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"motion script not found: {path}") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise InputError(f"cannot read motion script {path}: {str(exc).splitlines()[0]}") from None
    items = doc.get("commands") if isinstance(doc, dict) else None
    if not isinstance(items, list) or not items:
        raise InputError(f"{path}: a motion script needs a non-empty 'commands' list of {{duration, v, w}}")
    commands = []
    for i, item in enumerate(items):
        try:
            duration, v, w = float(item["duration"]), float(item.get("v", 0.0)), float(item.get("w", 0.0))
        except (TypeError, KeyError, ValueError):
            raise InputError(f"{path}: commands[{i}] needs numbers duration, v and w") from None
        if not (duration > 0 and all(map(math.isfinite, (duration, v, w)))):
            raise InputError(f"{path}: commands[{i}] needs a positive duration and finite v, w")
        commands.append((duration, v, w))
    return Script(commands)
