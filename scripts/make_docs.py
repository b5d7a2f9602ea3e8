"""Regenerate the README's pictures from the bundled recording.

    python scripts/make_docs.py

Writes docs/maps/MODEL-FUSE.png for every model the README shows,
docs/maps/p1-bayes-odom.png with odometry poses, the difference picture
docs/maps/p1-bayes.diff.png, the contact sheet of a 3 x 3 p1/bayes sweep, the side-by-side
docs/maps/comparison.png (ray, p1 under use and skip, forward, with their F1) and
docs/maps/door.png (the corridor's open door under the same four; the corridor is
recorded into --cache once). Every theory runs with its own default max-range policy. Probability maps are the
preview `gridmap compute` writes (P(occ): black = occupied); fuzzy maps show
their two layers side by side as the report's figures do, mu(ept) left and
mu(occ) right, brightness = membership, never-observed cells pale blue.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from gridmap.app.compute import bundled_recording, evaluation, map_recording
from gridmap.app.options import ComputeOptions
from gridmap.app.sweep import combinations, run_sweep
from gridmap.engine.policy import ReadingPolicy
from gridmap.io.atomic import write_atomic
from gridmap.io.png import encode_png, panels_png, preview_rgb
from gridmap.models.registry import spec_of

sys.path.insert(0, str(Path(__file__).resolve().parent))
import simulated  # noqa: E402

SHOWN = [
    ("p1", "bayes", "ground-truth"),
    ("p2", "bayes", "ground-truth"),
    ("p2-literal", "bayes", "ground-truth"),
    ("fuzzy", "min", "ground-truth"),
    ("fuzzy", "product", "ground-truth"),
    ("p1", "bayes", "odom"),
    ("ds", "dempster", "ground-truth"),
    ("rsl", "bayes", "ground-truth"),
    ("rsl", "costmap", "ground-truth"),
    ("logodds", "clamped", "ground-truth"),
    ("ray", "clamped", "ground-truth"),
    ("forward", "map", "ground-truth"),
]
# (label, model, fusion, max-range policy): the peer baseline, the report's model under the
# old and the new default policy, and the forward model.
COMPARED = [
    ("ray (OctoMap-like)", "ray", "clamped", None),
    ("p1, max-range use", "p1", "bayes", "use"),
    ("p1, max-range skip", "p1", "bayes", "skip"),
    ("forward", "forward", "map", None),
]
DOOR = (3.5, -0.3, 8.5, 4.2)  # x0, y0, x1, y1 in metres: the corridor's door and the walls beside it


def compared(recording: Path, window: tuple[float, float, float, float] | None = None) -> bytes:
    """The four COMPARED maps side by side, labelled with their F1; cropped to ``window``."""
    panels = []
    for label, model, fuse, policy in COMPARED:
        options = ComputeOptions(model=model, fuse=fuse, policy=ReadingPolicy(policy or spec_of(model).max_range))
        mapped = map_recording(recording, options)
        values, _ = evaluation(mapped, options)
        score, observed = mapped.theory.score(mapped.result.layers), mapped.result.observed
        if window is not None:
            grid = mapped.result.grid
            r0, c0 = (int(v) for v in grid.world_to_cell(window[0], window[1]))
            r1, c1 = (int(v) for v in grid.world_to_cell(window[2], window[3]))
            score, observed = score[r0:r1, c0:c1], observed[r0:r1, c0:c1]
        panels.append((f"{label}: F1 {values['f1']:.2f}", preview_rgb(score, observed)))
    return panels_png(panels, scale=3 if window is None else 6)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=Path("study"), help="folder for the corridor recording")
    args = parser.parse_args()
    out = Path(__file__).resolve().parents[1] / "docs" / "maps"
    recording = bundled_recording()
    for model, fuse, pose in SHOWN:
        policy = ReadingPolicy(spec_of(model).max_range)
        mapped = map_recording(recording, ComputeOptions(model=model, fuse=fuse, pose=pose, policy=policy))
        name = f"{model}-{fuse}" + ("-odom" if pose == "odom" else "") + ".png"
        layers, observed = mapped.result.layers, mapped.result.observed
        if fuse in ("min", "product"):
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
    write_atomic(out / "comparison.png", compared(recording))
    args.cache.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "door.png", compared(simulated.recording("corridor-tour-600", args.cache), DOOR))
    print(f"{out / 'comparison.png'}, {out / 'door.png'}")


if __name__ == "__main__":
    main()
