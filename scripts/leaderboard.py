"""The README's leaderboard: every registered theory and fusion, each with its best max-range
policy, on three simulated worlds, under ground-truth, odometry and corrected (slam) poses, with
every metric.

    python scripts/leaderboard.py [--cache study/] [--generated 20]

Worlds: the bundled apartment tour (500 steps), an office tour (3000 steps) and
the corridor with an open door (600 steps), the last two recorded once into the
cache folder. Every map of a world is made on the same grid, the world's own
(its bounds and half a metre), so that no theory's fitted grid decides what is
scored; recall counts the walls the recording's sonars had in sight (each
cone cast as 17 rays in the true world, gridmap.evaluate.within_sight), so that
no map is blamed for a room the robot never looked into. Each theory runs with
its defaults under every max-range policy; its best policy is the one with the
highest F1 under ground-truth poses, averaged over the worlds, and the tables
show that policy. Prints Markdown tables, one per world, sorted by F1 under
ground truth, and F1 under each pose source. Then every theory, with that policy and
ground-truth poses, on generated floors (``random:SEED``, seeds from 9001, a tour of
800 steps each, none used by any test or tuning): mean and worst F1, and on how
many floors it is first.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

from gridmap.app.compute import map_readings
from gridmap.app.options import ComputeOptions
from gridmap.engine.policy import ReadingPolicy, valid_mask
from gridmap.evaluate import metrics, truth_from_world, within_sight
from gridmap.grid import GridSpec
from gridmap.inputs.extract import extract_readings
from gridmap.io.maps import scored_as_written
from gridmap.models.registry import THEORIES
from gridmap.world import load_world

sys.path.insert(0, str(Path(__file__).resolve().parent))
from simulated import generated_recording, recording  # noqa: E402

WORLDS = {"apartment": "apartment-tour-500", "office": "office-tour-3000", "corridor": "corridor-tour-600"}
FIRST_GENERATED, GENERATED_STEPS = 9001, 800
POSES = ("ground-truth", "odom", "slam")
# The max-range policies tried (README, "Max-range readings"); clear reaches 1.5 m, as in the policy study.
POLICIES = {
    "skip": ReadingPolicy("skip"),
    "use": ReadingPolicy("use"),
    "skip-occupied": ReadingPolicy("skip-occupied"),
    "clear 1.5 m": ReadingPolicy("clear", clear_range=1.5),
}
COLUMNS = [
    ("f1", "F1", 3),
    ("f1_strict", "F1 exact", 3),
    ("auc", "AUC", 3),
    ("brier", "Brier", 3),
    ("map_score_per_cell", "bits/cell", 2),
    ("wall_distance_mean", "wall dist", 2),
    ("wall_distance_p95", "wall p95", 1),
    ("speckle", "speckle/m²", 2),
    ("continuity", "continuity", 3),
    ("free_outside", "free outside", 3),
]


def pairs() -> list[tuple[str, str]]:
    return [(name, fuse) for name, spec in THEORIES.items() for fuse in spec.fusions]


def world_truth(shape: object, path: Path) -> tuple[GridSpec, object]:
    """The world's own grid (its bounds and half a metre) and its truth there, recall limited to what
    the recording's sonars had in sight."""
    x0, y0, x1, y1 = shape.bounds()  # type: ignore[attr-defined]
    grid = GridSpec.around(x0 - 0.5, y0 - 0.5, x1 + 0.5, y1 + 0.5, 0.1)
    seen_by = extract_readings(path, pose="ground-truth").readings
    ok = valid_mask(seen_by)
    truth = replace(
        truth_from_world(shape, grid),
        seen=within_sight(
            shape, grid, seen_by.x[ok], seen_by.y[ok], seen_by.theta[ok], seen_by.fov[ok] / 2, seen_by.max_range[ok]
        ),
    )
    return grid, truth


def scored(readings: object, grid: GridSpec, truth: object, model: str, fuse: str, rule: ReadingPolicy) -> dict:
    """The metrics of the map as its files would hold it (as `compute --evaluate` scores it)."""
    options = ComputeOptions(model=model, fuse=fuse, policy=rule)
    theory = options.theory()
    result = map_readings(readings, grid, theory, options)
    score, observed = scored_as_written(theory, result.layers)
    return metrics(score, observed, truth, resolution=result.grid.resolution)


def score_all(cache: Path) -> dict[tuple[str, str, str, str, str], dict[str, float]]:
    """metrics[(world, model, fuse, policy, pose)] for every combination."""
    table = {}
    for world, name in WORLDS.items():
        path = recording(name, cache)
        grid, truth = world_truth(load_world(world), path)
        for pose in POSES:
            readings = extract_readings(path, pose=pose).readings
            for model, fuse in pairs():
                for policy, rule in POLICIES.items():
                    table[(world, model, fuse, policy, pose)] = scored(readings, grid, truth, model, fuse, rule)
                print(f"{world} {pose}: {model}/{fuse}", file=sys.stderr)
    return table


def score_generated(cache: Path, count: int, best: dict) -> dict[tuple[int, str, str], dict[str, float]]:
    """Metrics[(seed, model, fuse)] on generated floors, ground-truth poses, each theory's policy."""
    table = {}
    for seed in range(FIRST_GENERATED, FIRST_GENERATED + count):
        path = generated_recording(seed, GENERATED_STEPS, cache)
        grid, truth = world_truth(load_world(f"random:{seed}"), path)
        readings = extract_readings(path, pose="ground-truth").readings
        for model, fuse in pairs():
            rule = POLICIES[best[(model, fuse)]]
            table[(seed, model, fuse)] = scored(readings, grid, truth, model, fuse, rule)
        print(f"random:{seed}", file=sys.stderr)
    return table


def print_generated(table: dict, generated: dict, best: dict, count: int) -> None:
    groups = distinct(table)
    seeds = range(FIRST_GENERATED, FIRST_GENERATED + count)
    top = {seed: max(generated[(seed, *g[0])]["f1"] for g in groups) for seed in seeds}
    fewest = {seed: min(_nan_last(generated[(seed, *g[0])]["free_outside"]) for g in groups) for seed in seeds}
    print(
        f"\nUnder ground-truth poses, each theory's policy: F1 on the three worlds above (mean) and on {count} "
        f"generated floors (random:{FIRST_GENERATED} to random:{FIRST_GENERATED + count - 1}, {GENERATED_STEPS}-step "
        "tours), and on the generated floors the share of cells called free that lie outside the building, "
        "and the speckle:\n"
    )
    print(
        "| model | max-range | three worlds, mean | generated, mean | generated, worst | first on "
        "| free outside, mean | fewest free outside on | speckle/m², mean |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for group in groups:
        model, fuse = group[0]
        values = [generated[(seed, model, fuse)] for seed in seeds]
        f1 = [v["f1"] for v in values]
        builtin = sum(table[(w, model, fuse, best[(model, fuse)], "ground-truth")]["f1"] for w in WORLDS) / len(WORLDS)
        wins = sum(1 for seed, value in zip(seeds, f1, strict=True) if value >= top[seed])
        outside = [_nan_last(v["free_outside"]) for v in values]
        least = sum(1 for seed, value in zip(seeds, outside, strict=True) if value <= fewest[seed])
        speckle = sum(v["speckle"] for v in values) / len(values)
        mean_outside = sum(outside) / len(outside)
        rows.append(
            (sum(f1) / len(f1), label(group), best[(model, fuse)], builtin, min(f1), wins, mean_outside, least, speckle)
        )
    for mean, name, policy, builtin, worst, wins, outside, least, speckle in sorted(rows, key=lambda r: -r[0]):
        print(
            f"| {name} | {policy} | {show(builtin, 3)} | {show(mean, 3)} | {show(worst, 3)} | {wins} of {count} "
            f"| {show(outside, 3)} | {least} of {count} | {show(speckle, 2)} |"
        )


def _nan_last(value: float) -> float:
    """A share that is not defined (a map that calls nothing free) ranks as the worst."""
    return 1.0 if value is None or math.isnan(value) else value


def best_policies(table: dict) -> dict[tuple[str, str], str]:
    best = {}
    for model, fuse in pairs():
        f1 = {p: sum(table[(w, model, fuse, p, "ground-truth")]["f1"] for w in WORLDS) / len(WORLDS) for p in POLICIES}
        best[(model, fuse)] = max(POLICIES, key=f1.__getitem__)
    return best


def show(value: float | None, digits: int) -> str:
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def distinct(table: dict) -> list[list[tuple[str, str]]]:
    """The pairs grouped by identical maps (p2/product is fuzzy/product by design, docs/theories.md)."""
    groups: dict[str, list[tuple[str, str]]] = {}
    for model, fuse in pairs():
        key = repr([table[k] for k in sorted(table) if k[1:3] == (model, fuse)])
        groups.setdefault(key, []).append((model, fuse))
    return list(groups.values())


def print_tables(table: dict, best: dict) -> None:
    groups = distinct(table)
    for world in WORLDS:
        print(f"\n**{world}** ({WORLDS[world]}; each cell: ground-truth poses / odometry)\n")
        print("| model | max-range | " + " | ".join(label for _, label, _ in COLUMNS) + " |")
        print("|---|---|" + "---|" * len(COLUMNS))
        rows = sorted(groups, key=lambda g: -table[(world, *g[0], best[g[0]], "ground-truth")]["f1"])
        for group in rows:
            model, fuse = group[0]
            gt = table[(world, model, fuse, best[(model, fuse)], "ground-truth")]
            odom = table[(world, model, fuse, best[(model, fuse)], "odom")]
            cells = [f"{show(gt[key], d)} / {show(odom[key], d)}" for key, _, d in COLUMNS]
            print(f"| {label(group)} | {best[(model, fuse)]} | " + " | ".join(cells) + " |")
    print("\nF1 under ground-truth poses / odometry / corrected odometry (--pose slam), each theory's policy:\n")
    print("| model | " + " | ".join(WORLDS) + " |")
    print("|---|" + "---|" * len(WORLDS))
    for group in rows_by_truth(table, best, groups):
        model, fuse = group[0]
        cells = [
            " / ".join(show(table[(w, model, fuse, best[(model, fuse)], pose)]["f1"], 3) for pose in POSES)
            for w in WORLDS
        ]
        print(f"| {label(group)} | " + " | ".join(cells) + " |")
    print("\nF1 under ground-truth poses, every policy (" + " / ".join(WORLDS) + "):\n")
    print("| model | " + " | ".join(POLICIES) + " |")
    print("|---|" + "---|" * len(POLICIES))
    for group in groups:
        model, fuse = group[0]
        cells = [
            " / ".join(show(table[(w, model, fuse, policy, "ground-truth")]["f1"], 3) for w in WORLDS)
            for policy in POLICIES
        ]
        print(f"| {label(group)} | " + " | ".join(cells) + " |")


def rows_by_truth(table: dict, best: dict, groups: list[list[tuple[str, str]]]) -> list[list[tuple[str, str]]]:
    """The groups by their mean F1 under ground-truth poses over the worlds, best first."""

    def mean(group: list[tuple[str, str]]) -> float:
        return sum(table[(w, *group[0], best[group[0]], "ground-truth")]["f1"] for w in WORLDS) / len(WORLDS)

    return sorted(groups, key=lambda g: -mean(g))


def label(group: list[tuple[str, str]]) -> str:
    return " = ".join(f"{model}/{fuse}" for model, fuse in group)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=Path("study"), help="folder for the recordings")
    parser.add_argument("--generated", type=int, default=20, help="generated floors to rank the theories on too")
    args = parser.parse_args()
    table = score_all(args.cache)
    best = best_policies(table)
    print_tables(table, best)
    if args.generated > 0:
        print_generated(table, score_generated(args.cache, args.generated, best), best, args.generated)


if __name__ == "__main__":
    main()
