"""Which max-range policy makes the best maps: every policy on every simulated recording.

    python scripts/policy_study.py [--cache study/] [--model p1] [--fuse bayes]

Records the study's recordings once (scripts/simulated.py: the bundled tour, a
wander, an office tour, a corridor tour and a 5000-step tour) and prints a
Markdown table of F1 (one-cell tolerance) and the other headline metrics per
policy, ground-truth poses, the theory's default parameters.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from simulated import RECORDINGS, recording

from gridmap.app.compute import map_recording, truth_for
from gridmap.app.options import ComputeOptions
from gridmap.engine.policy import ReadingPolicy
from gridmap.evaluate import metrics

POLICIES = (("use", None), ("skip", None), ("skip-occupied", None), ("clear", 1.5))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=Path("study"), help="folder for the recordings")
    parser.add_argument("--model", default="p1")
    parser.add_argument("--fuse", default=None)
    args = parser.parse_args()
    names = [f"{mode}" + (f" {clear:g} m" if clear else "") for mode, clear in POLICIES]
    print(f"{args.model}/{args.fuse or 'default'}, ground-truth poses: F1 / continuity / speckle per m2 by policy\n")
    print("| recording | " + " | ".join(names) + " | best |")
    print("|---|" + "---|" * (len(names) + 1))
    for name in RECORDINGS:
        path = recording(name, args.cache)
        cells = []
        best = (-math.inf, "")
        for (mode, clear), label in zip(POLICIES, names, strict=True):
            options = ComputeOptions(model=args.model, fuse=args.fuse, policy=ReadingPolicy(mode, clear))
            mapped = map_recording(path, options)
            truth = truth_for(mapped.result.grid, options, mapped.world_text, str(path))
            score = mapped.theory.score(mapped.result.layers)
            values = metrics(score, mapped.result.observed, truth, resolution=mapped.result.grid.resolution)
            cells.append(f"{values['f1']:.3f} / {values['continuity']:.3f} / {values['speckle']:.2f}")
            best = max(best, (values["f1"], label))
        print(f"| {name} | " + " | ".join(cells) + f" | {best[1]} |")


if __name__ == "__main__":
    main()
