"""Sonar physics: a cone of rays against the exact geometry, specular loss, noise."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..world import World


@dataclass(frozen=True)
class SonarPhysics:
    """How a simulated sonar turns geometry into an echo.

    A ray that meets a surface at more than ``critical_angle`` (radians) from its
    normal reflects away and returns nothing; the echo is the nearest ray that
    returns; with none the sonar reports its max range.
    """

    rays_per_cone: int = 9
    critical_angle: float = math.radians(40.0)
    range_noise: float = 0.01  # metres, standard deviation
    spurious_rate: float = 0.005  # chance of a short echo from nothing


def echo_range(
    world: World,
    origin: np.ndarray,
    heading: float,
    aperture: float,
    min_range: float,
    max_range: float,
    physics: SonarPhysics,
    rng: np.random.Generator,
) -> float:
    """One sonar ping from ``origin`` (2,) metres along ``heading`` radians; the range in metres."""
    angles = heading + _offsets(aperture, physics.rays_per_cone)
    directions = np.empty((len(angles), 2))
    directions[:, 0], directions[:, 1] = np.cos(angles), np.sin(angles)
    distance, cos_incidence = world.raycast(origin, directions)
    returns = (cos_incidence >= math.cos(physics.critical_angle)) & (distance <= max_range)
    # Draw the random numbers every ping so that one ping's outcome never shifts the next's noise.
    noise, spurious, fraction = rng.normal(0.0, physics.range_noise), rng.random(), rng.random()
    if not returns.any():
        return max_range
    echo = float(distance[returns].min()) + noise
    if spurious < physics.spurious_rate:
        echo = min_range + fraction * (echo - min_range)
    return float(min(max(echo, min_range), max_range))


@lru_cache(maxsize=64)
def _offsets(aperture: float, rays: int) -> np.ndarray:
    """The rays' bearings off the cone's axis: a ring has a few apertures, pinged thousands of times."""
    offsets = np.linspace(-aperture / 2, aperture / 2, rays)
    offsets.flags.writeable = False
    return offsets
