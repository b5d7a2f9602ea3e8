"""Simulated recordings the studies share, recorded once into a cache folder and reused."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gridmap.app.compute import bundled_recording
from gridmap.app.record import record
from gridmap.rig import default_rig
from gridmap.sim.motion import Tour, Wander
from gridmap.sim.simulator import BODY_RADIUS, TOUR_CLEARANCE, SimConfig, Simulator, world_start
from gridmap.world import load_world

# name: (world, motion, steps, seed)
RECORDINGS = {
    "apartment-tour-500": None,  # the bundled recording
    "apartment-wander-1000": ("default", "wander", 1000, 1),
    "office-tour-1000": ("office", "tour", 1000, 2),
    "corridor-tour-600": ("corridor", "tour", 600, 3),
    "apartment-tour-5000": ("default", "tour", 5000, 4),
    "office-tour-3000": ("office", "tour", 3000, 2),
    "apartment-tour-2000": ("default", "tour", 2000, 5),
    "apartment-tour-20000": ("default", "tour", 20000, 5),
}


def recording(name: str, cache: Path) -> Path:
    spec = RECORDINGS[name]
    if spec is None:
        return bundled_recording()
    path = cache / f"{name}.mcap"
    if path.exists():
        return path
    world_name, motion, steps, seed = spec
    return _recorded(path, world_name, motion, steps, seed)


def generated_recording(seed: int, steps: int, cache: Path) -> Path:
    """A tour of the generated floor ``random:SEED``, recorded with the same seed."""
    path = cache / f"random-{seed}-tour-{steps}.mcap"
    return path if path.exists() else _recorded(path, f"random:{seed}", "tour", steps, seed)


def _recorded(path: Path, world_name: str, motion: str, steps: int, seed: int) -> Path:
    world = load_world(world_name)
    start = world_start(world, BODY_RADIUS)
    if motion == "tour":
        mover = Tour(world, start[:2], clearance=TOUR_CLEARANCE)
    else:
        mover = Wander(np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2]))
    sim = Simulator(world, default_rig(), mover, SimConfig(seed=seed), start=start)
    path.parent.mkdir(parents=True, exist_ok=True)
    record(path, sim, steps, world_name=world_name, motion=motion)
    return path
