"""The README's leaderboard: every model and fusion, with the report's default parameters,
on the bundled recording, under ground-truth and odometry poses.

    python scripts/leaderboard.py

Prints a Markdown table sorted by F1 under ground-truth poses.
"""

from __future__ import annotations

import math

from gridmap.compute import ComputeOptions, bundled_recording, map_recording, truth_for
from gridmap.errors import ParameterError
from gridmap.evaluate import metrics
from gridmap.models import FUSIONS, MODELS, build_model

POSES = ("ground-truth", "odom")
SHOWN = ("f1", "precision", "recall", "auc", "brier", "map_score_per_cell")


def main() -> None:
    path = bundled_recording()
    rows = []
    for model in MODELS:
        for fuse in FUSIONS:
            try:
                sensor = build_model(model, fuse)
            except ParameterError:
                continue  # fuzzy/bayes is not a model
            scores = {}
            for pose in POSES:
                mapped = map_recording(path, ComputeOptions(model=model, fuse=fuse, pose=pose))
                truth = truth_for(mapped.result.grid, ComputeOptions(), mapped.world_text, str(path))
                scores[pose] = metrics(mapped.model.score(mapped.result.layers), mapped.result.observed, truth)
            rows.append((f"{model}/{fuse}", sensor.params.eps, sensor.params.delta, scores))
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
