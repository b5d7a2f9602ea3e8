"""The ROS map_server YAML that goes with a PGM map."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from ..errors import InputError
from ..grid import GridSpec

OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196


def map_yaml(image: str, grid: GridSpec) -> bytes:
    """map_server fields; the PGM holds P(occ) as brightness (white = occupied), hence ``negate: 1``."""
    doc = {
        "image": image,
        "mode": "trinary",
        "resolution": grid.resolution,
        "origin": [grid.origin_x, grid.origin_y, 0.0],
        "negate": 1,
        "occupied_thresh": OCCUPIED_THRESH,
        "free_thresh": FREE_THRESH,
    }
    return yaml.safe_dump(doc, sort_keys=False).encode()


def read_map_yaml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"map YAML not found: {path}") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        raise InputError(f"{path}: not a readable map YAML") from None
    if not isinstance(doc, dict) or not {"image", "resolution", "origin"} <= set(doc):
        raise InputError(f"{path}: a map YAML needs image, resolution and origin")
    return doc
