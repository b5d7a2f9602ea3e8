"""Benchmark of the mapping engine against the naive per-cell reference, in one process.

    python scripts/bench.py [--steps 50] [--repeat 5]

Prints, per model and fusion: the reference's and the engine's time on the
first STEPS steps of the bundled recording, their ratio and agreement; the
engine's readings and cell updates per second and its peak memory on the
whole recording; and the wall time of the whole `gridmap compute` command.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time
import tracemalloc

import numpy as np

from gridmap.compute import bundled_recording
from gridmap.engine import build_map
from gridmap.extract import extract_readings
from gridmap.grid import fit_grid
from gridmap.models import build_model
from gridmap.recording import read_recording
from gridmap.reference import reference_map

COMBINATIONS = [("p1", "bayes"), ("p2", "bayes"), ("p2-literal", "bayes"), ("fuzzy", "min"), ("fuzzy", "product")]


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50, help="steps of the recording the reference runs on")
    parser.add_argument("--repeat", type=int, default=5, help="engine runs per figure (the best counts)")
    args = parser.parse_args()

    path = bundled_recording()
    recording = read_recording(path)
    period = float(recording.info.get("period", 1.0))
    readings = extract_readings(recording).readings
    grid = fit_grid(readings.x, readings.y, readings.max_range)
    head = readings[readings.t < args.steps * period]
    print(
        f"gridmap engine benchmark: {path.name}, {len(readings)} readings, grid {grid.rows} x {grid.cols} "
        f"at {grid.resolution} m; Python {platform.python_version()}, numpy {np.__version__}"
    )
    print(f"first {args.steps} steps: {len(head)} readings\n")
    header = (
        f"{'model':18s} {'reference s':>11s} {'engine s':>9s} {'ratio':>7s} {'max diff':>9s} "
        f"{'readings/s':>11s} {'updates/s':>10s} {'peak MB':>8s}"
    )
    print(header)
    print("-" * len(header))
    for model_name, fuse in COMBINATIONS:
        model = build_model(model_name, fuse)
        started = time.perf_counter()
        reference = reference_map(head, grid, model)
        t_reference = time.perf_counter() - started
        engine = build_map(head, grid, model)
        diff = max(float(np.abs(engine.layers[k] - reference[k]).max()) for k in reference)
        t_engine = best_of(args.repeat, lambda model=model: build_map(head, grid, model))
        t_full = best_of(args.repeat, lambda model=model: build_map(readings, grid, model))
        full = build_map(readings, grid, model)
        tracemalloc.start()
        build_map(readings, grid, model)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(
            f"{model_name + '/' + fuse:18s} {t_reference:11.3f} {t_engine:9.4f} {t_reference / t_engine:6.0f}x "
            f"{diff:9.1e} {len(readings) / t_full:11.0f} {full.cell_updates / t_full:10.3g} {peak / 2**20:8.1f}"
        )

    command = [sys.executable, "-m", "gridmap", "compute", str(path), "-o", "/tmp/gridmap-bench-maps"]
    wall = best_of(3, lambda: subprocess.run(command, check=True, capture_output=True))
    print(f"\nwhole `gridmap compute` on the bundled recording (process start to exit, best of 3): {wall:.2f} s")


if __name__ == "__main__":
    main()
