"""A CARMEN log whose odometry drifts, made from a log with corrected poses.

    python scripts/drift_log.py intel-corrected.log intel-drift.log [--seed 1]

The laser poses of the input (corrected, in the public "corrected" logs) stay on the FLASER lines,
where ``gridmap import`` makes them ``/corrected_odom``, the ground truth; the odometry, made to drift
from them by ``gridmap.sim.drift`` (seeded; its defaults: 2 % of every turn, 0.5 deg per square root
of a metre, 1 % length noise, a heading drift of 0.05 deg per metre and lengths 1 % long), replaces
the ODOM lines and the odometry fields of the FLASER lines, one ODOM line per scan. So
``gridmap compute OUT --pose odom`` maps the drift and ``--pose slam`` corrects it, with the truth
beside it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from gridmap.sim.drift import OdometryDrift, drifted


def drift_log(source: Path, out: Path, *, seed: int, model: OdometryDrift | None = None) -> int:
    lines = source.read_text(encoding="utf-8", errors="replace").splitlines()
    scans = []
    for number, line in enumerate(lines):
        parts = line.split()
        if parts and parts[0] == "FLASER":
            n = int(parts[1])
            scans.append((number, [float(v) for v in parts[2 + n : 5 + n]]))
    poses = np.array([pose for _, pose in scans])
    ox, oy, oth = drifted(poses[:, 0], poses[:, 1], poses[:, 2], model=model or OdometryDrift(), seed=seed)
    odometry = {number: (ox[k], oy[k], oth[k]) for k, (number, _) in enumerate(scans)}
    written = []
    for number, line in enumerate(lines):
        parts = line.split()
        if not parts or parts[0] == "ODOM":
            continue
        if number in odometry:
            n = int(parts[1])
            x, y, th = odometry[number]
            parts[5 + n : 8 + n] = [f"{x:.6f}", f"{y:.6f}", f"{th:.6f}"]
            stamp, host, logger = parts[8 + n : 11 + n]
            written.append(f"ODOM {x:.6f} {y:.6f} {th:.6f} 0 0 0 {stamp} {host} {logger}")
        written.append(" ".join(parts))
    out.write_text("\n".join(written) + "\n", encoding="utf-8")
    return len(scans)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("source", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    count = drift_log(args.source, args.out, seed=args.seed)
    print(f"{count} scans; odometry made to drift (seed {args.seed}) -> {args.out}")


if __name__ == "__main__":
    main()
