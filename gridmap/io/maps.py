"""Reading back maps that were written: manifest, layers, grid; or a bare map_server map."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..grid import GridSpec
from ..models import build_model
from .mapyaml import read_map_yaml
from .pgm import read_pgm


@dataclass
class LoadedMap:
    name: str
    label: str  # model/fusion
    grid: GridSpec
    score: np.ndarray  # (rows, cols), row 0 at the bottom
    observed: np.ndarray  # (rows, cols) bool
    manifest: dict[str, Any] | None


def _stem(path: Path) -> tuple[Path, str]:
    name = path.name
    for suffix in (".json", ".yaml", ".png", ".diff.png", ".occ.pgm", ".ept.pgm", ".score.pgm"):
        if name.endswith(suffix):
            return path.parent, name[: -len(suffix)]
    return path.parent, path.stem


def _layer(folder: Path, manifest: dict[str, Any], name: str) -> np.ndarray:
    file = manifest.get("files", {}).get(name)
    if file is None:
        raise InputError(f"{folder}: the manifest lists no {name} layer")
    levels, maxval = read_pgm(folder / file)
    return levels[::-1].astype(np.float64) / maxval


def load_map(path: str | Path, *, model: str | None = None, fuse: str | None = None) -> LoadedMap:
    """A map written by `gridmap compute` (found by its manifest), or with ``model`` a map_server map."""
    path = Path(path)
    folder, stem = _stem(path)
    manifest_path = folder / f"{stem}.json"
    if manifest_path.is_file():
        try:
            manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
            g = manifest["grid"]
            grid = GridSpec(
                float(g["origin"][0]), float(g["origin"][1]), float(g["resolution"]), int(g["rows"]), int(g["cols"])
            )
            sensor = build_model(manifest["model"], manifest["fuse"], eps=manifest["eps"], delta=manifest["delta"])
        except (OSError, ValueError, KeyError, TypeError):
            raise InputError(f"{manifest_path}: not a gridmap manifest") from None
        if "score" in sensor.fused_layers or sensor.fusion.name in ("min", "product"):
            occ, ept = _layer(folder, manifest, "occ"), _layer(folder, manifest, "ept")
            score = sensor.score({"occ": occ, "ept": ept})
            observed = ~((occ == 1.0) & (ept == 1.0))
        else:
            occ = _layer(folder, manifest, "occ")
            score = occ
            # Cells still at the prior 0.5 are the ones no reading changed.
            observed = occ != 0.5
        return LoadedMap(stem, f"{manifest['model']}/{manifest['fuse']}", grid, score, observed, manifest)
    if model is None:
        raise InputError(
            f"{path}: no manifest {manifest_path.name} beside it; give --model (and --fuse) to say how to read the map"
        )
    label = f"{model}/{fuse}" if fuse else model
    yaml_path = folder / f"{stem}.yaml" if path.suffix != ".yaml" else path
    doc = read_map_yaml(yaml_path)
    levels, maxval = read_pgm(yaml_path.parent / str(doc["image"]))
    value = levels[::-1].astype(np.float64) / maxval
    score = value if int(doc.get("negate", 0)) else 1.0 - value
    rows, cols = score.shape
    grid = GridSpec(float(doc["origin"][0]), float(doc["origin"][1]), float(doc["resolution"]), rows, cols)
    observed = np.abs(score - 0.5) > 0.5 / maxval
    return LoadedMap(stem, label, grid, score, observed, None)
