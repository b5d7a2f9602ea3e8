"""Time and peak memory of `gridmap compute` at scale, each run a separate process.

    python scripts/scale.py [--cache study/] [--only sonar|lidar]

Loads (recorded once into the cache folder, then reused):

- sonar: the simulated apartment tour at 2 000 and 20 000 steps (0.1 m): peak
  memory must not grow with the number of steps;
- lidar: a CARMEN log of 4 200 laser scans of 361 beams (1.5 M beams, exact ray
  casts in the office world along a tour), imported with ``gridmap import`` and
  mapped at 0.05 m with ``--jobs 1`` and ``--jobs 2``.

Wall time is the whole process's, start to exit; peak memory its own high-water
mark of resident memory (see ``gridmap.app.measure``). ``--jobs 2`` must write the same bytes as ``--jobs 1``:
the script compares the PGMs and says so.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

from gridmap.app.measure import measured
from gridmap.inputs.extract import InputStream
from gridmap.io.pgm import read_pgm
from gridmap.world import load_world

sys.path.insert(0, str(Path(__file__).resolve().parent))
from simulated import recording  # noqa: E402

GRIDMAP = [sys.executable, "-m", "gridmap.cli"]


def lidar_log(cache: Path, scans: int = 4200, beams: int = 361) -> Path:
    """A CARMEN FLASER log in the office world; poses follow the office tour's robot path."""
    path = cache / f"office-lidar-{scans}.clf"
    if path.exists():
        return path
    stream = InputStream(recording("office-tour-1000", cache), pose="ground-truth", keep_path=True)
    for _ in stream:
        pass
    robot = stream.extraction().robot_path
    assert robot is not None
    world = load_world("office")
    pick = np.linspace(0, len(robot) - 1, scans).astype(int)
    angles = np.linspace(-math.pi / 2, math.pi / 2, beams)
    lines = []
    for k, i in enumerate(pick):
        _, x, y, th = robot[i]
        directions = np.stack([np.cos(th + angles), np.sin(th + angles)], axis=1)
        distance, _ = world.raycast(np.array([x, y]), directions)
        ranges = np.where(np.isfinite(distance) & (distance < 30.0), distance, 81.83)
        t = k * 0.1
        body = " ".join(f"{r:.3f}" for r in ranges)
        lines.append(f"FLASER {beams} {body} {x:.4f} {y:.4f} {th:.5f} {x:.4f} {y:.4f} {th:.5f} {t:.3f} sim {t:.3f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def same_bytes(a: Path, b: Path) -> bool:
    pgms = sorted(p.name for p in a.glob("*.pgm"))
    return (
        bool(pgms)
        and pgms == sorted(p.name for p in b.glob("*.pgm"))
        and all((a / name).read_bytes() == (b / name).read_bytes() for name in pgms)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=Path("study"), help="folder for the recordings and maps")
    parser.add_argument("--only", choices=("sonar", "lidar"))
    args = parser.parse_args()
    cache: Path = args.cache
    cache.mkdir(parents=True, exist_ok=True)
    print(f"{'load':44s} {'wall s':>8s} {'peak MB':>8s}")
    if args.only in (None, "sonar"):
        for name, jobs in (
            ("apartment-tour-500", 1),
            ("apartment-tour-2000", 1),
            ("apartment-tour-20000", 1),
            ("apartment-tour-20000", 2),
        ):
            path = recording(name, cache)
            out = cache / "maps" / f"{name}-jobs{jobs}"
            wall, peak = measured(["compute", str(path), "--jobs", str(jobs), "-o", str(out), "--force"])
            print(f"{name + f' (sonar, 0.1 m), --jobs {jobs}':44s} {wall:8.2f} {peak:8.0f}")
        print(
            "20 000 steps, --jobs 2 PGMs byte-identical to --jobs 1:",
            "yes" if same_bytes(*(cache / "maps" / f"apartment-tour-20000-jobs{j}" for j in (1, 2))) else "NO",
        )
    if args.only in (None, "lidar"):
        log = lidar_log(cache)
        mcap = log.with_suffix(".mcap")
        if not mcap.exists():
            subprocess.run(GRIDMAP + ["import", str(log), "-o", str(mcap)], check=True, stdout=subprocess.DEVNULL)
        outs = []
        for jobs in (1, 2):
            out = cache / "maps" / f"lidar-jobs{jobs}"
            wall, peak = measured(
                ["compute", str(mcap), "--resolution", "0.05", "--jobs", str(jobs), "-o", str(out), "--force"]
            )
            outs.append(out)
            print(f"{'office lidar 4200 x 361 (0.05 m), --jobs ' + str(jobs):44s} {wall:8.2f} {peak:8.0f}")
        height, width = read_pgm(next(outs[0].glob("*.pgm")))[0].shape
        print(f"lidar grid: {width} x {height} cells ({width * height * 8 / 2**20:.1f} MB per float64 layer)")
        print("--jobs 2 PGMs byte-identical to --jobs 1:", "yes" if same_bytes(*outs) else "NO")


if __name__ == "__main__":
    main()
