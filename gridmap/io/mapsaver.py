"""Nav2 map_saver's files: an 8-bit image (trinary 0 / 205 / 254, or scale) and its YAML (``negate: 0``).

Cells are first turned into an OccupancyGrid's values (-1 never observed,
else ``round(100 score)``); they are then written with the rules of
navigation2's ``map_io.cpp`` saveMapToFile. A trinary image holds
what map_saver makes of those values with its default thresholds (free at 25 or
less, occupied at 65 or more, else unknown), and its YAML the thresholds
map_saver writes with such an image, 0.65 and 0.196, fixed by the pixel values
(205 must read as unknown: 1 - 205/255 lies above 0.196). A scale image's YAML
holds the default thresholds, 0.65 and 0.25, and map_server grades the cells
between them. Either way map_server gets the occupied and free cells it gets
from gridmap's own 100-level map and YAML (but for cells of exactly 0.25, which
map_server's 8-bit reading of a 100-level image puts just above the threshold).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..grid import GridSpec
from .mapyaml import FREE_THRESH, OCCUPIED_THRESH, map_yaml
from .pgm import encode_levels

FREE, UNKNOWN, OCCUPIED = 254, 205, 0
TRINARY_FREE_THRESH = 0.196  # map_saver's with a trinary image: the unknown grey, 205, reads above it


def occupancy_values(score: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` int8 as nav_msgs/OccupancyGrid holds them: -1 unknown, 0..100; row 0 at the bottom."""
    values = np.clip(np.rint(100 * score), 0, 100).astype(np.int8)
    values[~observed] = -1
    return values


def trinary_levels(values: np.ndarray) -> np.ndarray:
    """map_saver's trinary image, top row first, as its saveMapToFile makes it: free at the free
    threshold (in whole percent) or less, else occupied at the occupied one or more, else unknown."""
    levels = np.full(values.shape, UNKNOWN, dtype=np.uint8)
    known = values >= 0
    levels[known & (values >= round(100 * OCCUPIED_THRESH))] = OCCUPIED
    levels[known & (values <= round(100 * FREE_THRESH))] = FREE
    return levels[::-1]


def scale_rgba(values: np.ndarray) -> np.ndarray:
    """map_saver's scale image, top row first: grey (100 - v) / 100, unknown transparent."""
    grey = np.rint(255.0 * (100.0 - np.clip(values.astype(np.float64), 0, 100)) / 100).astype(np.uint8)
    rgba = np.stack([grey, grey, grey, np.where(values >= 0, 255, 0).astype(np.uint8)], axis=-1)
    return rgba[::-1]


def saver_files(
    score: np.ndarray, observed: np.ndarray, grid: GridSpec, outdir: Path, stem: str, *, mode: str
) -> dict[Path, bytes]:
    values = occupancy_values(score, observed)
    if mode == "scale":
        import io

        from PIL import Image

        out = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(scale_rgba(values)), mode="RGBA").save(out, format="PNG")
        image, data = outdir / f"{stem}.png8.png", out.getvalue()
    else:
        image = outdir / f"{stem}.pgm"
        data = encode_levels(trinary_levels(values), maxval=255, comment="gridmap map_saver trinary")
    free_thresh = FREE_THRESH if mode == "scale" else TRINARY_FREE_THRESH
    yaml = map_yaml(image.name, grid, negate=0, mode=mode, free_thresh=free_thresh)
    return {image: data, outdir / f"{stem}.yaml": yaml}
