"""Benchmark of the mapping engine, as ratios against a naive per-cell reference and a compiled yardstick.

    python scripts/bench.py [--steps 50] [--repeat 5] [--no-lidar]

Everything runs in this one process, side by side:

- the naive reference (the course base code's loop: every cell of the
  window, one support and one fusion call per cell) on the first STEPS steps
  of the bundled recording, against the engine on the same readings;
- a compiled yardstick (scripts/yardstick.c, built here with the system's C
  compiler: the same cone loop with support, encoding and fold fused, as one
  would write it for one model) against the engine, on the whole bundled
  recording (sonar, 0.1 m) and on a lidar load (686 scans of 361 beams cast in
  the default world along the bundled tour, 0.05 m); both checked equal;
- decoding the bundled recording (MCAP -> readings), and the whole
  `gridmap compute` command from process start to exit.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gridmap.app.compute import bundled_recording
from gridmap.cells.geometry import reach_of
from gridmap.engine import ReadingPolicy, build_map, prepare
from gridmap.inputs.extract import extract_readings
from gridmap.models import build_model
from gridmap.readings import Readings
from gridmap.reference import reference_map
from gridmap.world import load_world

COMBINATIONS = [("p1", "bayes"), ("p2", "bayes"), ("p2-literal", "bayes"), ("fuzzy", "min"), ("fuzzy", "product")]
YARDSTICK_MODEL = {("p1", "bayes"): 0, ("p2", "bayes"): 1, ("p2-literal", "bayes"): 2, ("fuzzy", "min"): 3,
                   ("fuzzy", "product"): 4}  # fmt: skip
HERE = Path(__file__).resolve().parent


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return min(times)


def build_yardstick() -> ctypes.CDLL:
    out = Path(tempfile.mkdtemp()) / "yardstick.so"
    compiler = os.environ.get("CC", "cc")
    subprocess.run(
        [compiler, "-O3", "-ffp-contract=off", "-shared", "-fPIC", "-o", str(out), str(HERE / "yardstick.c"), "-lm"],
        check=True,
    )
    return ctypes.CDLL(str(out))


def yardstick_map(lib: ctypes.CDLL, model: int, prepared, grid, theory) -> list[np.ndarray]:
    p = lambda a: np.ascontiguousarray(a).ctypes.data_as(ctypes.c_void_p)  # noqa: E731
    _, reach = reach_of(theory, prepared, grid.resolution)
    band_ok = np.ascontiguousarray(~prepared.miss, dtype=np.uint8)
    fusion = theory.fusion
    a0 = np.full(grid.size, fusion.identity("occ"))
    a1 = np.full(grid.size, fusion.identity("ept") if "ept" in theory.layers else 0.0)
    kx, ky = grid.lattice
    arrays = [
        np.ascontiguousarray(v) for v in (prepared.x, prepared.y, prepared.theta, prepared.half, prepared.r, reach)
    ]
    lib.yard_cone(
        ctypes.c_int(model), ctypes.c_int64(len(prepared)), *[p(a) for a in arrays], p(band_ok),
        ctypes.c_double(theory.options.delta), ctypes.c_double(theory.options.eps), ctypes.c_double(kx),
        ctypes.c_double(ky), ctypes.c_double(grid.resolution), ctypes.c_int64(grid.rows), ctypes.c_int64(grid.cols),
        p(a0), p(a1),
    )  # fmt: skip
    return [fusion.decode(a0).reshape(grid.shape), fusion.decode(a1).reshape(grid.shape)]


def lidar_readings(bundled: Path, scans: int = 686, beams: int = 361) -> Readings:
    """Laser scans (180 deg, exact ray casts in the default world) at poses along the bundled tour."""
    world = load_world("default")
    poses = extract_readings(bundled).readings
    pick = np.linspace(0, len(poses) - 1, scans).astype(int)
    angles = np.linspace(-np.pi / 2, np.pi / 2, beams)
    parts = []
    for k, i in enumerate(pick):
        x, y, th = poses.x[i], poses.y[i], poses.theta[i]
        directions = np.stack([np.cos(th + angles), np.sin(th + angles)], axis=1)
        distance, _ = world.raycast(np.array([x, y]), directions)
        n = beams
        parts.append(
            Readings(
                t=np.full(n, float(k)),
                x=np.full(n, x),
                y=np.full(n, y),
                theta=th + angles,
                range=np.minimum(distance, 30.0),
                fov=np.full(n, np.pi / (beams - 1)),
                max_range=np.full(n, 30.0),
                scan=np.full(n, k),
            )  # fmt: skip
        )
    return Readings.concatenate(parts)


def compare(label: str, lib: ctypes.CDLL, readings: Readings, resolution: float, repeat: int) -> None:
    print(f"\n{label}: {len(readings)} readings at {resolution} m")
    header = (
        f"{'model':18s} {'engine':>9s} {'yardstick':>10s} {'ratio':>6s} {'max diff':>9s} {'updates':>9s} "
        f"{'ns/update':>9s}"
    )
    print(header)
    print("-" * len(header))
    for model, fuse in COMBINATIONS:
        theory = build_model(model, fuse)
        prepared, counts = prepare(readings, ReadingPolicy("use"))
        result = build_map(prepared, None, theory, counts=counts, resolution=resolution)
        grid = result.grid
        yard = yardstick_map(lib, YARDSTICK_MODEL[(model, fuse)], prepared, grid, theory)
        diff = float(np.abs(yard[0] - result.layers["occ"]).max())
        if "ept" in theory.layers:
            diff = max(diff, float(np.abs(yard[1] - result.layers["ept"]).max()))
        code = YARDSTICK_MODEL[(model, fuse)]
        t_engine = best_of(repeat, lambda p=prepared, g=grid, th=theory: build_map(p, g, th))
        t_yard = best_of(repeat, lambda p=prepared, g=grid, th=theory, c=code: yardstick_map(lib, c, p, g, th))
        print(
            f"{model + '/' + fuse:18s} {t_engine * 1e3:7.1f}ms {t_yard * 1e3:8.1f}ms {t_engine / t_yard:5.2f}x "
            f"{diff:9.1e} {result.cell_updates / 1e6:8.2f}M {t_engine / result.cell_updates * 1e9:9.1f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50, help="steps of the recording the reference runs on")
    parser.add_argument("--repeat", type=int, default=5, help="runs per figure (the best counts)")
    parser.add_argument("--no-lidar", action="store_true", help="skip the lidar load")
    args = parser.parse_args()

    path = bundled_recording()
    readings = extract_readings(path).readings
    decode = best_of(args.repeat, lambda: extract_readings(path))
    print(
        f"gridmap benchmark on {platform.machine()} ({os.cpu_count()} cores), Python {platform.python_version()}, "
        f"numpy {np.__version__}; {path.name}: {len(readings)} readings"
    )
    print(f"decoding the bundled recording (MCAP -> readings, best of {args.repeat}): {decode * 1e3:.1f} ms")

    head = readings[readings.t < args.steps]
    print(f"\nnaive reference on the first {args.steps} steps ({len(head)} readings)")
    header = f"{'model':18s} {'reference s':>11s} {'engine s':>9s} {'ratio':>7s} {'max diff':>9s}"
    print(header)
    print("-" * len(header))
    for model, fuse in COMBINATIONS:
        theory = build_model(model, fuse)
        prepared, counts = prepare(head, ReadingPolicy("use"))
        grid = build_map(prepared, None, theory, counts=counts).grid
        started = time.perf_counter()
        reference = reference_map(prepared, grid, theory)
        t_reference = time.perf_counter() - started
        engine = build_map(prepared, grid, theory)
        diff = max(float(np.abs(engine.layers[k] - reference[k]).max()) for k in reference)
        t_engine = best_of(args.repeat, lambda p=prepared, g=grid, th=theory: build_map(p, g, th))
        print(
            f"{model + '/' + fuse:18s} {t_reference:11.3f} {t_engine:9.4f} {t_reference / t_engine:6.0f}x {diff:9.1e}"
        )

    lib = build_yardstick()
    compare("sonar load: the whole bundled recording", lib, readings, 0.1, args.repeat)
    if not args.no_lidar:
        compare("lidar load: 686 scans x 361 beams", lib, lidar_readings(path), 0.05, max(1, args.repeat // 2))

    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "gridmap", "compute", str(path), "-o", out, "--force"]
        wall = best_of(3, lambda: subprocess.run(command, check=True, capture_output=True))
    print(f"\nwhole `gridmap compute` on the bundled recording (process start to exit, best of 3): {wall:.2f} s")


if __name__ == "__main__":
    main()
