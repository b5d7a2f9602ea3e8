"""Reading back maps that were written: manifest, layers, grid; or a bare map_server map."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GridmapError, InputError
from ..grid import GridSpec
from ..models.base import options_text
from ..models.registry import build_model
from .mapyaml import inside, map_image_path, read_map_yaml
from .pgm import MAXVAL, read_pgm, to_levels

SUFFIXES = (".json", ".yaml", ".png", ".diff.png", ".map.mcap", ".saver.yaml", ".saver.pgm")
MAX_MANIFEST_BYTES = 4 << 20


@dataclass
class LoadedMap:
    name: str
    label: str  # model/fusion and parameters
    grid: GridSpec
    score: np.ndarray  # (rows, cols), row 0 at the bottom
    observed: np.ndarray  # (rows, cols) bool
    manifest: dict[str, Any] | None


def stem_of(path: Path) -> tuple[Path, str]:
    name = path.name
    for suffix in sorted(SUFFIXES, key=len, reverse=True):  # .diff.png before .png
        if name.endswith(suffix):
            return path.parent, name[: -len(suffix)]
    if name.endswith(".pgm") and name.count(".") >= 2:
        return path.parent, name.rsplit(".", 2)[0]
    return path.parent, path.stem


def read_manifest(path: Path) -> dict[str, Any]:
    try:
        if path.stat().st_size > MAX_MANIFEST_BYTES:
            raise InputError(f"{path}: over 4 MB, not a gridmap manifest")
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError, RecursionError):
        raise InputError(f"{path}: not a gridmap manifest (not readable JSON)") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("grid"), dict):
        raise InputError(f"{path}: not a gridmap manifest")
    return manifest


def theory_of(manifest: dict[str, Any], source: Path) -> Any:
    """The theory a manifest names, with its options (manifests of earlier versions: eps and delta)."""
    values = manifest.get("options")
    if not isinstance(values, dict):
        values = {k: manifest[k] for k in ("eps", "delta") if k in manifest}
    try:
        return build_model(str(manifest.get("model")), manifest.get("fuse"), values=values)
    except GridmapError as exc:
        raise InputError(f"{source}: the manifest names a theory gridmap cannot rebuild ({exc})") from None


def _grid(manifest: dict[str, Any], source: Path) -> GridSpec:
    g = manifest["grid"]
    try:
        return GridSpec(
            float(g["origin"][0]), float(g["origin"][1]), float(g["resolution"]), int(g["rows"]), int(g["cols"])
        )
    except (KeyError, TypeError, ValueError, IndexError):
        raise InputError(f"{source}: the manifest's grid is not origin, resolution, rows and cols") from None
    except GridmapError as exc:
        raise InputError(f"{source}: the manifest's grid: {exc}") from None


def _layer(folder: Path, file: Any, name: str, grid: GridSpec, source: Path) -> np.ndarray:
    if not isinstance(file, str):
        raise InputError(f"{source}: the manifest lists no {name} layer")
    levels, maxval = read_pgm(inside(folder, file, f"{source}: the {name} layer"))
    if levels.shape != grid.shape:
        raise InputError(
            f"{source}: the {name} layer is {levels.shape[1]} x {levels.shape[0]}, the grid {grid.cols} x {grid.rows}"
        )
    return levels[::-1].astype(np.float64) / maxval


def as_written(values: np.ndarray) -> np.ndarray:
    """A layer as its PGM holds it and gives it back: ``MAXVAL`` levels."""
    return to_levels(values)[::-1].astype(np.float64) / MAXVAL


def written_view(theory: Any, layers: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The score and the observed cells of a map as its written layers tell them (layers read back
    from their PGMs, or passed through :func:`as_written`): what ``gridmap evaluate`` scores, and so
    what ``compute --evaluate`` scores too. Raises KeyError when the score needs a layer not given."""
    score = np.asarray(theory.score(layers), dtype=np.float64)
    fusion = theory.fusion
    prior = theory.outputs(
        {name: np.full((1, 1), fusion.decode(np.float64(fusion.identity(name)))) for name in theory.layers}
    )
    # Cells still at the prior in every layer written are the ones no reading changed.
    observed = np.zeros(score.shape, dtype=bool)
    for name, values in layers.items():
        if name in prior:
            observed |= np.abs(values - np.round(float(prior[name].ravel()[0]) * 100) / 100) > 1e-9
    return score, observed


def scored_as_written(
    theory: Any, layers: dict[str, np.ndarray], wanted: tuple[str, ...] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`written_view` of layers still in memory, as a map set would write them: the ``wanted``
    layers (default: all) and the theory's map layer, each in ``MAXVAL`` levels."""
    names = [*(wanted or tuple(layers)), theory.map_layer]
    return written_view(theory, {n: as_written(layers[n]) for n in names if n in layers})


def load_map(path: str | Path, *, model: str | None = None, fuse: str | None = None) -> LoadedMap:
    """A map written by `gridmap compute` (found by its manifest), or with ``model`` a map_server map."""
    path = Path(path)
    folder, stem = stem_of(path)
    manifest_path = folder / f"{stem}.json"
    if manifest_path.is_file():
        manifest = read_manifest(manifest_path)
        grid = _grid(manifest, manifest_path)
        theory = theory_of(manifest, manifest_path)
        names = [n for n in manifest.get("layers", []) if isinstance(n, str)] or ["occ", "ept"]
        layers = {}
        for name in names:
            if isinstance(manifest.get("files"), dict) and name in manifest["files"]:
                layers[name] = _layer(folder, manifest["files"][name], name, grid, manifest_path)
        try:
            score, observed = written_view(theory, layers)
        except KeyError as exc:
            raise InputError(
                f"{manifest_path}: the layers written do not include {exc}, which the score needs"
            ) from None
        label = f"{theory.name}/{theory.fusion.name} {options_text(theory)}"
        policy = manifest.get("max_range")
        if isinstance(policy, str):
            label += f" max-range {policy}"
        return LoadedMap(stem, label, grid, score, observed, manifest)
    if model is None:
        raise InputError(
            f"{path}: no manifest {manifest_path.name} beside it; give --model (and --fuse) to say how to read the map"
        )
    label = f"{model}/{fuse}" if fuse else model
    yaml_path = folder / f"{stem}.yaml" if path.suffix != ".yaml" else path
    doc = read_map_yaml(yaml_path)
    levels, maxval = read_pgm(map_image_path(yaml_path, doc))
    value = levels[::-1].astype(np.float64) / maxval
    score = value if doc["negate"] else 1.0 - value
    rows, cols = score.shape
    grid = GridSpec(doc["origin"][0], doc["origin"][1], doc["resolution"], rows, cols)
    # Unobserved: the level nearest 0.5 (the two nearest for an odd maxval); a bilevel image has none.
    # Counted in whole levels: as fractions, 1/3 and 2/3 land a float's width either side of the line.
    middle = np.abs(2 * levels[::-1] - maxval) <= 1
    observed = ~middle if maxval > 1 else np.ones(score.shape, dtype=bool)
    return LoadedMap(stem, label, grid, score, observed, None)
