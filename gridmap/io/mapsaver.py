"""Nav2 map_saver's files: an 8-bit image (trinary 0 / 205 / 254, or scale) and its YAML (``negate: 0``).

Cells are first turned into an OccupancyGrid's values (-1 never observed,
else ``round(100 score)``); they are then written with the rules of
navigation2's ``map_io.cpp`` saveMapToFile. The thresholds are placed so that
map_server reading these files gets the very occupied, free and unknown cells
it gets from gridmap's own 100-level map (``occupied_thresh`` 0.65,
``free_thresh`` 0.196: 205 reads as unknown only below 1 - 205/255).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..grid import GridSpec
from .mapyaml import FREE_THRESH, OCCUPIED_THRESH, map_yaml
from .pgm import encode_levels

FREE, UNKNOWN, OCCUPIED = 254, 205, 0


def occupancy_values(score: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` int8 as nav_msgs/OccupancyGrid holds them: -1 unknown, 0..100; row 0 at the bottom."""
    values = np.clip(np.rint(100 * score), 0, 100).astype(np.int8)
    values[~observed] = -1
    return values


def trinary_levels(values: np.ndarray) -> np.ndarray:
    """map_saver's trinary image, top row first: occupied above 0.65, free below 0.196, else unknown."""
    levels = np.full(values.shape, UNKNOWN, dtype=np.uint8)
    known = values >= 0
    levels[known & (values > 100 * OCCUPIED_THRESH)] = OCCUPIED
    levels[known & (values < 100 * FREE_THRESH)] = FREE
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
    yaml = map_yaml(image.name, grid, negate=0, mode=mode)
    return {image: data, outdir / f"{stem}.yaml": yaml}
