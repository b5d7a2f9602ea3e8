"""How well `--pose slam` recovers maps and trajectories from odometry alone, measured.

    python scripts/slam_study.py [--cache study/] [--logs DIR] [--sim-lidar] [--no-drift] [--jobs 2]
                                  [--only sonar|lidar]

Sonar: simulated recordings (made once into the cache, seeds no default was tuned on) of tours and
wanders of the apartment, the office, the clinic (scripts/worlds/clinic.yaml, a 20 x 14 m floor
made for this study) and generated floors of four characters (``random:SEED``, fresh seeds), each
mapped with p1 from the true poses, the raw odometry and the corrected odometry: F1 against the
world, and the trajectory errors (ATE after the best turn and shift, and as it is) of the odometry
and of the corrected path.

Lidar: each CARMEN log with corrected poses found in ``--logs`` (``NAME-corrected.log``, such as the
public Radish / Freiburg logs) is given odometry that drifts (scripts/drift_log.py, seeds 4..6, which
no setting was tuned on), imported, mapped from its corrected poses (the reference map) and from the
corrected odometry: F1 against the reference map, ATE against the corrected poses, and the time.
A public log's corrected poses are another mapper's estimate, not the truth, so the study also makes
lidar logs whose poses are exact (``--sim-lidar``): a 180 deg, 361-beam scanner with 1 cm range noise
driven along the true path of some of the sonar recordings above, in their worlds, written as CARMEN
logs and then treated as the public ones (their odometry made to drift with seed 4); two of them
also with every third scan only, as sparse as many public logs. ``--no-drift`` also corrects each
log whose odometry is its reference poses, unchanged (seed 0).

A map's frame is where its first pose is, and the corrected poses can place the rest of the map only
as well as the first windows' heading is known: a map that is right but turned by half a degree about
its start loses F1 in a large building. So the corrected map's F1 is also measured after its frame is
aligned with the truth's (the corrected nodes turned and shifted as a whole by the fit the aligned ATE
uses, then mapped again): the gap that remains is the map's own, not its frame's.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import yaml

from gridmap.app.compute import evaluation, map_recording
from gridmap.app.evaluate import recording_track
from gridmap.app.options import ComputeOptions, GridOptions
from gridmap.app.written import write_maps
from gridmap.errors import ParameterError
from gridmap.evaluate.trajectory import alignment, trajectory_errors
from gridmap.inputs.extract import InputStream
from gridmap.sim.drift import OdometryDrift

sys.path.insert(0, str(Path(__file__).resolve().parent))
from drift_log import drift_log  # noqa: E402

HERE = Path(__file__).resolve().parent
GRIDMAP = [sys.executable, "-m", "gridmap.cli"]
CLINIC = str(HERE / "worlds" / "clinic.yaml")
# name: (world, motion, steps, seed)
SONAR = {
    "apartment-tour-2000": ("default", "tour", 2000, 201),
    "apartment-tour-5000": ("default", "tour", 5000, 202),
    "apartment-wander-2000": ("default", "wander", 2000, 203),
    "office-tour-2000": ("office", "tour", 2000, 204),
    "office-wander-2000": ("office", "wander", 2000, 205),
    "clinic-tour-2000": (CLINIC, "tour", 2000, 206),
    "clinic-tour-5000": (CLINIC, "tour", 5000, 207),
    "clinic-wander-2000": (CLINIC, "wander", 2000, 208),
    # Generated floors (gridmap world SEED) of each character, seeds no setting or test used.
    "rooms-5001-tour-2000": ("random:5001", "tour", 2000, 5001),
    "shelves-5002-tour-2000": ("random:5002", "tour", 2000, 5002),
    "shelves-5002-wander-2000": ("random:5002", "wander", 2000, 5012),
    "hall-5003-tour-2000": ("random:5003", "tour", 2000, 5003),
    "corridor-5005-tour-2000": ("random:5005", "tour", 2000, 5005),
    "corridor-5005-wander-2000": ("random:5005", "wander", 2000, 5015),
    # Generated floors first mapped after the loop closures' rival test was chosen on those above.
    "corridor-6001-tour-2000": ("random:6001", "tour", 2000, 6001),
    "shelves-6002-tour-2000": ("random:6002", "tour", 2000, 6002),
    "hall-6003-tour-2000": ("random:6003", "tour", 2000, 6003),
    "corridor-6004-tour-2000": ("random:6004", "tour", 2000, 6004),
    "rooms-6005-tour-2000": ("random:6005", "tour", 2000, 6005),
    "corridor-6006-tour-2000": ("random:6006", "tour", 2000, 6006),
    "corridor-6001-wander-2000": ("random:6001", "wander", 2000, 6101),
    "corridor-6004-wander-2000": ("random:6004", "wander", 2000, 6104),
    # The two generated floors larger than the apartment with a 2000-step tour and wander above, toured
    # for 5000 steps: added after every setting was fixed, so that the three recordings the issue names
    # exist for a world made for the study other than the clinic.
    "corridor-6001-tour-5000": ("random:6001", "tour", 5000, 6201),
    "corridor-6004-tour-5000": ("random:6004", "tour", 5000, 6204),
}
DRIFT_SEEDS = (4, 5, 6)
# Seed 0 (``--no-drift``): the odometry is the reference poses themselves. What the corrector does to
# poses that need no correction, and how far the scans and the reference poses agree.
NO_DRIFT = OdometryDrift(turn=0.0, walk=0.0, stretch=0.0, bias=0.0, scale=0.0)
# Simulated lidar logs: the sonar recording whose true path the scanner follows, and one scan per step.
SIM_LIDAR = ("apartment-tour-2000", "clinic-tour-2000", "corridor-6001-tour-2000", "rooms-6005-tour-2000")
SIM_LIDAR_SEED = 4
SIM_THINNED = ("clinic-tour-2000", "corridor-6001-tour-2000")  # also mapped with every third scan only
THIN = 3


def simulated_lidar(name: str, cache: Path, *, beams: int = 361, noise: float = 0.01) -> Path:
    """A CARMEN log of a lidar driven along the true path of sonar recording ``name`` in its world, one
    scan per step; beams that meet nothing within 30 m read 81.83 m (no return), as SICK logs do."""
    from gridmap.world import load_world

    path = cache / f"sim-{name}-corrected.log"
    if path.exists():
        return path
    _, truth = recording_track(sonar_recording(name, cache))
    world_name, _, steps, seed = SONAR[name]
    world = load_world(world_name)
    rng = np.random.default_rng(seed)
    angles = np.linspace(-np.pi / 2, np.pi / 2, beams)
    lines = []
    for t, x, y, th in truth[np.linspace(0, len(truth) - 1, steps).astype(int)]:
        directions = np.stack([np.cos(th + angles), np.sin(th + angles)], axis=1)
        distance, _ = world.raycast(np.array([x, y]), directions)
        ranges = np.where(np.isfinite(distance) & (distance < 30.0), distance + rng.normal(0.0, noise, beams), 81.83)
        body = " ".join(f"{r:.3f}" for r in ranges)
        lines.append(f"FLASER {beams} {body} {x:.5f} {y:.5f} {th:.6f} {x:.5f} {y:.5f} {th:.6f} {t:.3f} sim {t:.3f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def thinned(log: Path, every: int) -> Path:
    """``log`` with every ``every``-th scan only: a lidar log as sparse as many public ones."""
    path = log.with_name(log.name.replace("-corrected.log", f"-every{every}-corrected.log"))
    if not path.exists():
        path.write_text("".join(log.read_text().splitlines(keepends=True)[::every]))
    return path


def sonar_recording(name: str, cache: Path) -> Path:
    path = cache / f"{name}.mcap"
    if not path.exists():
        world, motion, steps, seed = SONAR[name]
        command = ["record", "--world", world, "--motion", motion, "--steps", str(steps), "--seed", str(seed)]
        subprocess.run([*GRIDMAP, *command, "-o", str(path)], check=True, capture_output=True)
    return path


def _mapped(path: Path, opts: ComputeOptions) -> tuple[float, Any, float]:
    """F1 of the map of ``path``, the mapped recording, and the seconds it took."""
    started = time.perf_counter()
    mapped = map_recording(path, opts)
    seconds = time.perf_counter() - started
    values, _ = evaluation(mapped, opts)
    return values["f1"], mapped, seconds


def _corrected(path: Path, opts: ComputeOptions, truth: np.ndarray) -> tuple[float, float, Any, float]:
    """F1 of the map from the corrected odometry, as it is and with its frame aligned with the truth's;
    the mapped recording and the seconds the first took."""
    corrections: list[Any] = []
    correct = InputStream._correct

    def kept(stream: InputStream) -> Any:
        corrections.append(correct(stream))
        return corrections[-1]

    with mock.patch.object(InputStream, "_correct", kept):
        f1, mapped, seconds = _mapped(path, opts)
    turn, shift = alignment(mapped.extraction.robot_path, truth)
    moved = corrections[-1].moved(turn, (float(shift[0]), float(shift[1])))
    with mock.patch.object(InputStream, "_correct", lambda _stream: moved):
        aligned_f1, _, _ = _mapped(path, opts)
    return f1, aligned_f1, mapped, seconds


def sonar_row(name: str, cache: Path) -> dict[str, object]:
    path = sonar_recording(name, cache)
    _, truth = recording_track(path)
    truth_f1, _, _ = _mapped(path, ComputeOptions(pose="ground-truth", evaluate=True))
    odom_f1, _, _ = _mapped(path, ComputeOptions(pose="odom", evaluate=True))
    slam_f1, aligned_f1, mapped, seconds = _corrected(path, ComputeOptions(pose="slam", evaluate=True), truth)
    _, odometry = recording_track(path, "/mobile_base_controller/odom")
    corrected = mapped.extraction.robot_path
    report = mapped.extraction.correction
    odo, cor = trajectory_errors(odometry, truth), trajectory_errors(corrected, truth)
    return {
        "recording": name,
        "f1_truth": truth_f1,
        "f1_odom": odom_f1,
        "f1_slam": slam_f1,
        "f1_slam_aligned": aligned_f1,
        "ate_odom": odo.raw_rmse,
        "ate_slam": cor.raw_rmse,
        "ate_odom_aligned": odo.ate_rmse,
        "ate_slam_aligned": cor.ate_rmse,
        "loops": report["loop_closures"],
        "seconds": seconds,
    }


def lidar_row(log: Path, seed: int, cache: Path) -> dict[str, object]:
    stem = f"{log.name.removesuffix('-corrected.log')}-drift{seed}"
    drifted, path = cache / f"{stem}.log", cache / f"{stem}.mcap"
    if not path.exists():
        drift_log(log, drifted, seed=seed, model=NO_DRIFT if seed == 0 else None)
        subprocess.run([*GRIDMAP, "import", str(drifted), "-o", str(path)], check=True, capture_output=True)
    grid = GridOptions(resolution=0.05)
    reference = cache / f"reference-{stem}"
    if not (reference / f"{stem}.yaml").exists():
        try:
            write_maps(map_recording(path, ComputeOptions(pose="ground-truth", grid=grid)), reference)
        except ParameterError:  # a building too large for a grid of 0.05 m (MIT's Infinite Corridor)
            grid = GridOptions(resolution=0.1)
            write_maps(map_recording(path, ComputeOptions(pose="ground-truth", grid=grid)), reference)
    else:
        grid = GridOptions(resolution=float(yaml.safe_load((reference / f"{stem}.yaml").read_text())["resolution"]))
    opts = ComputeOptions(pose="slam", grid=grid, evaluate=True, truth_map=reference / f"{stem}.yaml")
    _, truth = recording_track(path)
    f1, aligned_f1, mapped, seconds = _corrected(path, opts, truth)
    _, odometry = recording_track(path, "/mobile_base_controller/odom")
    cor, odo = trajectory_errors(mapped.extraction.robot_path, truth), trajectory_errors(odometry, truth)
    readings = mapped.result.counts.used + mapped.result.counts.skipped
    return {
        "log": stem,
        "beams": readings,
        "resolution": grid.resolution,
        "f1_vs_reference": f1,
        "f1_aligned": aligned_f1,
        "ate_odom": odo.raw_rmse,
        "ate_slam": cor.raw_rmse,
        "ate_slam_aligned": cor.ate_rmse,
        "loops": mapped.extraction.correction["loop_closures"],
        "seconds": seconds,
    }


def _table(rows: list[dict[str, object]]) -> list[str]:
    keys = list(rows[0])
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for row in rows:
        cells = [f"{v:.3f}" if isinstance(v, float) else str(v) for v in row.values()]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cache", type=Path, default=Path("study"))
    parser.add_argument("--logs", type=Path, help="a folder of CARMEN logs with corrected poses (NAME-corrected.log)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--only", choices=("sonar", "lidar"))
    parser.add_argument("--sim-lidar", action="store_true", help="also map the simulated lidar logs")
    parser.add_argument("--no-drift", action="store_true", help="also correct the public logs' reference poses")
    args = parser.parse_args()
    args.cache.mkdir(parents=True, exist_ok=True)
    results: dict[str, list[dict[str, object]]] = {}
    with ProcessPoolExecutor(args.jobs) as pool:
        if args.only != "lidar":
            results["sonar"] = list(pool.map(sonar_row, SONAR, [args.cache] * len(SONAR)))
        if args.only != "sonar" and args.logs is not None:
            logs = sorted(args.logs.glob("*-corrected.log"))
            seeds: tuple[int, ...] = (0, *DRIFT_SEEDS) if args.no_drift else DRIFT_SEEDS
            jobs = [(log, seed) for log in logs for seed in seeds]
            results["lidar"] = list(
                pool.map(lidar_row, [j[0] for j in jobs], [j[1] for j in jobs], [args.cache] * len(jobs))
            )
        if args.only != "sonar" and args.sim_lidar:
            logs = [simulated_lidar(name, args.cache) for name in SIM_LIDAR]
            logs += [thinned(simulated_lidar(name, args.cache), THIN) for name in SIM_THINNED]
            seeds = (0, SIM_LIDAR_SEED) if args.no_drift else (SIM_LIDAR_SEED,)
            jobs = [(log, seed) for log in logs for seed in seeds]
            results["simulated lidar"] = list(
                pool.map(lidar_row, [j[0] for j in jobs], [j[1] for j in jobs], [args.cache] * len(jobs))
            )
    for kind, rows in results.items():
        print(f"\n{kind}:")
        print("\n".join(_table(rows)))
        if kind == "sonar":
            for key, label in (("f1_slam", "as it is"), ("f1_slam_aligned", "aligned")):
                gap = np.array([float(r[key]) - float(r["f1_truth"]) for r in rows])  # type: ignore[arg-type]
                print(
                    f"F1 of the corrected map ({label}) minus that of the true poses: "
                    f"mean {gap.mean():+.3f}, worst {gap.min():+.3f}"
                )
    (args.cache / "slam_study.json").write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
