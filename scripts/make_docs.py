"""Regenerate the README's pictures from the bundled recording.

    python scripts/make_docs.py

Writes docs/maps/MODEL-FUSE.png for every model the README shows,
docs/maps/p1-bayes-odom.png with odometry poses, the difference picture
docs/maps/p1-bayes.diff.png and the contact sheet of a 3 x 3 p1/bayes sweep. Probability maps are the
preview `gridmap compute` writes (P(occ): black = occupied); fuzzy maps show
their two layers side by side as the report's figures do, mu(ept) left and
mu(occ) right, brightness = membership, never-observed cells pale blue.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from gridmap.app.compute import bundled_recording, evaluation, map_recording
from gridmap.app.options import ComputeOptions
from gridmap.app.sweep import combinations, run_sweep
from gridmap.io.atomic import write_atomic
from gridmap.io.png import encode_png, preview_rgb

SHOWN = [
    ("p1", "bayes", "ground-truth"),
    ("p2", "bayes", "ground-truth"),
    ("p2-literal", "bayes", "ground-truth"),
    ("fuzzy", "min", "ground-truth"),
    ("fuzzy", "product", "ground-truth"),
    ("p1", "bayes", "odom"),
]


def main() -> None:
    out = Path(__file__).resolve().parents[1] / "docs" / "maps"
    recording = bundled_recording()
    for model, fuse, pose in SHOWN:
        mapped = map_recording(recording, ComputeOptions(model=model, fuse=fuse, pose=pose))
        name = f"{model}-{fuse}" + ("-odom" if pose == "odom" else "") + ".png"
        layers, observed = mapped.result.layers, mapped.result.observed
        if "score" in layers:
            # preview_rgb draws 1 - value, so pass 1 - mu to draw mu as brightness.
            panels = [preview_rgb(1.0 - layers[name], observed) for name in ("ept", "occ")]
            gap = np.full((panels[0].shape[0], 4, 3), 255, dtype=np.uint8)
            rgb = np.concatenate([panels[0], gap, panels[1]], axis=1)
        else:
            rgb = preview_rgb(mapped.theory.score(layers), observed)
        write_atomic(out / name, encode_png(rgb, scale=3))
        print(f"{out / name}: {mapped.result.readings_used} readings, {mapped.result.cells_touched} cells")
        if (model, fuse, pose) == ("p1", "bayes", "ground-truth"):
            _, picture = evaluation(mapped, ComputeOptions(evaluate=True))
            write_atomic(out / "p1-bayes.diff.png", picture)
    combos, _ = combinations(["p1"], ["bayes"], [0.02, 0.1, 0.8], [0.02, 0.05, 0.15], ["skip"], ["ground-truth"])
    with tempfile.TemporaryDirectory() as scratch:
        result = run_sweep(recording, combos, [], ComputeOptions(), Path(scratch), workers=2)
        write_atomic(out / "contact-sheet.png", result.sheet.read_bytes())
    print(f"{out / 'contact-sheet.png'}: {len(result.rows)} maps")


if __name__ == "__main__":
    main()
