"""The ROS map_server YAML that goes with a map image, written and read back (checked)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from ..errors import InputError
from ..grid import GridSpec
from ..yamltext import AliasError, safe_load

# navigation2's defaults (map_saver writes them, map_server's maps carry them): a cell is occupied at
# 0.65 or more and free at 0.25 or less.
OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.25
MAX_YAML_BYTES = 1 << 20


def map_yaml(
    image: str,
    grid: GridSpec,
    *,
    negate: int = 1,
    mode: str = "trinary",
    occupied_thresh: float = OCCUPIED_THRESH,
    free_thresh: float = FREE_THRESH,
) -> bytes:
    """map_server fields; gridmap's PGM holds P(occ) as brightness (white = occupied), hence ``negate: 1``."""
    doc = {
        "image": image,
        "mode": mode,
        "resolution": grid.resolution,
        "origin": [_decimal(grid.origin_x), _decimal(grid.origin_y), 0.0],
        "negate": negate,
        "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh,
    }
    return yaml.safe_dump(doc, sort_keys=False).encode()


def _decimal(value: float) -> float:
    """The number as a person would write it: -0.3, not -0.30000000000000004 (a grid's origin is the
    sum of cells; 12 significant digits keep it to far below a nanometre)."""
    return float(f"{value:.12g}") + 0.0


def _number(doc: dict[str, Any], key: str, path: Path, default: float | None = None) -> float:
    value = doc.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{path}: {key} must be a finite number")
    return float(value)


def read_map_yaml(path: str | Path) -> dict[str, Any]:
    """The YAML's fields, checked: image a file name, resolution > 0, origin [x, y(, yaw)], thresholds in [0, 1]."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_YAML_BYTES:
            raise InputError(f"{path}: over 1 MB, not a map YAML")
        doc = safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"map YAML not found: {path}") from None
    except AliasError as exc:
        raise InputError(f"{path}: {exc}") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError, RecursionError):
        raise InputError(f"{path}: not a readable map YAML") from None
    if not isinstance(doc, dict) or not {"image", "resolution", "origin"} <= set(doc):
        raise InputError(f"{path}: a map YAML needs image, resolution and origin")
    if not isinstance(doc["image"], str) or not doc["image"]:
        raise InputError(f"{path}: image must be a file name")
    origin = doc["origin"]
    if not (isinstance(origin, list) and len(origin) in (2, 3)) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in origin
    ):
        raise InputError(f"{path}: origin must be a list of two or three numbers [x, y, yaw]")
    resolution = _number(doc, "resolution", path)
    if resolution <= 0:
        raise InputError(f"{path}: resolution must be positive")
    occupied, free = (
        _number(doc, "occupied_thresh", path, OCCUPIED_THRESH),
        _number(doc, "free_thresh", path, FREE_THRESH),
    )
    if not (0 <= free <= 1 and 0 <= occupied <= 1):
        raise InputError(f"{path}: occupied_thresh and free_thresh must lie in [0, 1]")
    negate = doc.get("negate", 0)
    if negate not in (0, 1):  # True and False are 1 and 0
        raise InputError(f"{path}: negate must be 0 or 1")
    return {
        "image": doc["image"],
        "resolution": resolution,
        "origin": [float(v) for v in origin],
        "negate": int(negate),
        "occupied_thresh": occupied,
        "free_thresh": free,
        "mode": str(doc.get("mode", "trinary")),
    }


def map_image_path(yaml_path: Path, doc: dict[str, Any]) -> Path:
    """The YAML's image, next to it: a name that leaves the YAML's folder is refused."""
    return inside(yaml_path.parent, doc["image"], f"{yaml_path}: image")


def inside(folder: Path, name: str, what: str) -> Path:
    """``folder / name``, refusing names that lead out of ``folder`` (absolute, ``..``, symlinks out)."""
    candidate = Path(name)
    if candidate.is_absolute() or ".." in candidate.parts or not candidate.parts:
        raise InputError(f"{what} must be a file in {folder}, not {name[:80]!r}")
    full = folder / candidate
    try:
        resolved, base = full.resolve(), folder.resolve()
    except (OSError, RuntimeError):  # RuntimeError: a symlink loop
        raise InputError(f"{what}: cannot resolve {name[:80]!r}") from None
    if base not in resolved.parents:
        raise InputError(f"{what} must be a file in {folder}, not {name[:80]!r}")
    return full
