"""`gridmap evaluate`: metrics of maps already written, against ground truth, as a table."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..evaluate import METRIC_NAMES, metrics
from ..io.maps import LoadedMap, load_map
from .compute import truth_for
from .options import ComputeOptions

SHOWN = (
    "auc",
    "precision",
    "recall",
    "f1",
    "f1_strict",
    "free_accuracy",
    "coverage",
    "brier",
    "map_score",
    "speckle",
    "continuity",
)


@dataclass
class Row:
    name: str  # the map's path relative to where it was found
    label: str  # theory, fusion and parameters
    values: dict[str, float]


def find_maps(paths: tuple[Path, ...]) -> list[Path]:
    found: list[Path] = []
    for path in paths:
        if path.is_dir():
            inner = sorted(path.rglob("*.json")) or sorted(p for p in path.rglob("*.yaml") if ".saver." not in p.name)
            if not inner:
                raise InputError(f"no maps (*.json manifests or *.yaml) in folder {path}")
            found.extend(p for p in inner if p.name != "sweep.json")
        elif path.exists():
            found.append(path)
        else:
            raise InputError(f"map not found: {path}")
    return found


def _world_of(loaded: LoadedMap, path: Path) -> str | None:
    from ..recording import attached_world

    source_name = loaded.manifest.get("input") if loaded.manifest else None
    if not isinstance(source_name, str):
        return None
    source = Path(source_name)
    if not source.is_absolute():
        source = (path.parent / source).resolve()
    if not source.exists():
        return None
    return attached_world(source)


def evaluate_maps(
    paths: tuple[Path, ...], options: ComputeOptions, *, model: str | None, fuse: str | None
) -> list[Row]:
    rows = []
    for path in find_maps(paths):
        loaded = load_map(path, model=model, fuse=fuse)
        world_text = None
        if options.truth_map is None and options.truth_world is None:
            world_text = _world_of(loaded, path)
            if world_text is None:
                raise InputError(
                    f"{path}: no ground truth (its recording has no world, or is not here); give --world or --truth"
                )
        source = loaded.manifest.get("input", str(path)) if loaded.manifest else str(path)
        truth = truth_for(loaded.grid, options, world_text, str(source))
        values = metrics(loaded.score, loaded.observed, truth, margin=options.margin, resolution=loaded.grid.resolution)
        rows.append(Row(str(path.parent / loaded.name), loaded.label, values))
    return rows


def table(rows: list[Row]) -> list[str]:
    name_w = max([len(r.name) for r in rows] + [3])
    label_w = max([len(r.label) for r in rows] + [5])
    lines = [f"{'map':{name_w}s}  {'model':{label_w}s} " + " ".join(f"{m[:9]:>9s}" for m in SHOWN)]
    for row in rows:
        cells = []
        for m in SHOWN:
            v = row.values[m]
            cells.append("      n/a" if math.isnan(v) else (f"{v:9.0f}" if m == "map_score" else f"{v:9.3f}"))
        lines.append(f"{row.name:{name_w}s}  {row.label:{label_w}s} " + " ".join(cells))
    return lines


__all__ = ["METRIC_NAMES", "Row", "evaluate_maps", "table"]
