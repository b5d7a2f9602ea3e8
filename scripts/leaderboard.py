"""The README's leaderboard: every model and fusion, with the report's default parameters,
on the bundled recording, under ground-truth and odometry poses.

    python scripts/leaderboard.py

Prints a Markdown table sorted by F1 under ground-truth poses.
"""

from __future__ import annotations

import math

from gridmap.app.compute import bundled_recording, map_recording, truth_for
from gridmap.app.options import ComputeOptions
from gridmap.evaluate import metrics
from gridmap.models.registry import THEORIES

POSES = ("ground-truth", "odom")
SHOWN = ("f1", "precision", "recall", "auc", "brier", "map_score_per_cell")


def main() -> None:
    path = bundled_recording()
    rows = []
    for model, spec in THEORIES.items():
        for fuse in spec.fusions:
            sensor = spec.make(fuse)
            scores = {}
            for pose in POSES:
                mapped = map_recording(path, ComputeOptions(model=model, fuse=fuse, pose=pose))
                truth = truth_for(mapped.result.grid, ComputeOptions(), mapped.world_text, str(path))
                scores[pose] = metrics(mapped.theory.score(mapped.result.layers), mapped.result.observed, truth)
            values = sensor.options.as_dict()
            rows.append((f"{model}/{fuse}", values.get("eps", math.nan), values.get("delta", math.nan), scores))
    rows.sort(key=lambda r: -r[3]["ground-truth"]["f1"])
    head = "| model | eps | delta | " + " | ".join(f"{m} (gt / odom)" for m in SHOWN) + " |"
    print(head)
    print("|" + "---|" * (3 + len(SHOWN)))
    for label, eps, delta, scores in rows:
        cells = []
        for m in SHOWN:
            a, b = scores["ground-truth"][m], scores["odom"][m]
            cells.append("n/a" if math.isnan(a) else f"{a:.3f} / {b:.3f}")
        print(f"| {label} | {eps:g} | {delta:g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
