"""PNG previews: the occupancy score in grey, cells no reading reached in a pale blue."""

from __future__ import annotations

import io
import math

import numpy as np
from PIL import Image

UNKNOWN_RGB = (196, 214, 236)
MIN_PREVIEW_PIXELS = 600
MAX_SCALE = 8


def preview_rgb(score: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """``(rows, cols, 3)`` uint8, top row first: free white, occupied black."""
    grey = np.clip(np.rint(255 * (1.0 - score)), 0, 255).astype(np.uint8)
    rgb = np.repeat(grey[..., None], 3, axis=2)
    rgb[~observed] = UNKNOWN_RGB
    return rgb[::-1]


def scale_for(shape: tuple[int, int]) -> int:
    return max(1, min(MAX_SCALE, math.ceil(MIN_PREVIEW_PIXELS / max(shape))))


def encode_png(rgb: np.ndarray, *, scale: int | None = None) -> bytes:
    image = Image.fromarray(rgb, mode="RGB")
    factor = scale_for(rgb.shape[:2]) if scale is None else scale
    if factor > 1:
        image = image.resize((image.width * factor, image.height * factor), Image.Resampling.NEAREST)
    out = io.BytesIO()
    image.save(out, format="PNG", optimize=True)
    return out.getvalue()
