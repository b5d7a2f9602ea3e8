"""PNG previews: the occupancy score in grey (black = occupied), never-observed cells pale blue;
theories with several layers get one labelled panel per layer beside the score, drawn so that walls
are dark in every panel: a layer that is high at walls (m(occ), or a fuzzy mu(ept), which falls only
in free space) with black = 1, any other (free space, unknown, conflict) with white = 1."""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence

import numpy as np

UNKNOWN_RGB = (196, 214, 236)
MIN_PREVIEW_PIXELS = 600
MAX_SCALE = 8
LABEL_HEIGHT = 22
PANEL_GAP = 6


def preview_rgb(score: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """``(rows, cols, 3)`` uint8, top row first: free white, occupied black."""
    return brightness_rgb(1.0 - np.asarray(score, dtype=np.float64), observed)


def brightness_rgb(values: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """``(rows, cols, 3)`` uint8, top row first: a value in [0, 1] as brightness (white = 1)."""
    grey = np.clip(np.rint(255 * np.asarray(values, dtype=np.float64)), 0, 255).astype(np.uint8)
    rgb = np.repeat(grey[..., None], 3, axis=2)
    rgb[~observed] = UNKNOWN_RGB
    return rgb[::-1]


def scale_for(shape: tuple[int, ...]) -> int:
    return max(1, min(MAX_SCALE, math.ceil(MIN_PREVIEW_PIXELS / max(shape[:2]))))


def encode_png(rgb: np.ndarray, *, scale: int | None = None) -> bytes:
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(rgb), mode="RGB")
    factor = scale_for(rgb.shape) if scale is None else scale
    if factor > 1:
        image = image.resize((image.width * factor, image.height * factor), Image.Resampling.NEAREST)
    out = io.BytesIO()
    image.save(out, format="PNG", compress_level=6)  # optimize=True: 5% smaller, 3x slower
    return out.getvalue()


def legend_png(rgb: np.ndarray, entries: Sequence[tuple[tuple[int, int, int], str]]) -> bytes:
    """A picture (scaled as :func:`encode_png` scales it) with a legend below it, not over it: a
    swatch and a name for each colour, as many to a line as the picture is wide."""
    from PIL import Image, ImageDraw, ImageFont

    factor = scale_for(rgb.shape)
    picture = Image.fromarray(np.ascontiguousarray(rgb), mode="RGB")
    picture = picture.resize((picture.width * factor, picture.height * factor), Image.Resampling.NEAREST)
    font = ImageFont.load_default(size=13)
    measure = ImageDraw.Draw(picture)
    widths = [int(measure.textlength(name, font=font)) + 34 for _, name in entries]
    width = max(picture.width, max(widths, default=0) + 8)
    lines: list[list[int]] = [[]]
    used = 4
    for k, w in enumerate(widths):
        if lines[-1] and used + w > width:
            lines.append([])
            used = 4
        lines[-1].append(k)
        used += w
    sheet = Image.new("RGB", (width, picture.height + 8 + 20 * len(lines)), "white")
    sheet.paste(picture, (0, 0))
    draw = ImageDraw.Draw(sheet)
    for row, members in enumerate(lines):
        x, y = 4, picture.height + 5 + 20 * row
        for k in members:
            colour, name = entries[k]
            draw.rectangle((x, y + 2, x + 16, y + 14), fill=colour, outline=(120, 120, 120))
            draw.text((x + 21, y), name, fill="black", font=font)
            x += widths[k]
    out = io.BytesIO()
    sheet.save(out, format="PNG", compress_level=6)
    return out.getvalue()


def panels_png(panels: Sequence[tuple[str, np.ndarray]], *, scale: int | None = None) -> bytes:
    """Panels side by side, each with its label above it."""
    from PIL import Image, ImageDraw, ImageFont

    factor = scale_for(panels[0][1].shape) if scale is None else scale
    height, width = panels[0][1].shape[:2]
    w, h = width * factor, height * factor
    sheet = Image.new("RGB", (len(panels) * (w + PANEL_GAP) - PANEL_GAP, h + LABEL_HEIGHT), "white")
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default(size=14)
    for k, (label, rgb) in enumerate(panels):
        x = k * (w + PANEL_GAP)
        tile = Image.fromarray(np.ascontiguousarray(rgb), mode="RGB").resize((w, h), Image.Resampling.NEAREST)
        sheet.paste(tile, (x, LABEL_HEIGHT))
        draw.text((x + 2, 3), label, fill="black", font=font)
    out = io.BytesIO()
    sheet.save(out, format="PNG", compress_level=6)  # optimize=True: 5% smaller, 3x slower
    return out.getvalue()


def as_written(values: np.ndarray) -> np.ndarray:
    """``values`` at the levels the map's PGM files hold them: a preview drawn from them is the
    picture of the written map, so two runs whose map files agree (one process and time slices
    merged in another order, say) draw it byte for byte alike."""
    from .pgm import MAXVAL

    return np.clip(np.rint(np.asarray(values, dtype=np.float64) * MAXVAL), 0, MAXVAL) / MAXVAL


def map_png(theory: object, layers: Mapping[str, np.ndarray], observed: np.ndarray) -> bytes:
    """The preview `gridmap compute` writes: the score, and each preview layer of a multi-layer theory,
    at the levels of the written map."""
    layers = {name: as_written(values) for name, values in layers.items()}
    score = as_written(theory.score(layers))  # type: ignore[attr-defined]
    preview: tuple[str, ...] = theory.preview  # type: ignore[attr-defined]
    if not preview:
        return encode_png(preview_rgb(score, observed))
    wall_high = set(getattr(theory, "preview_high_at_walls", ()))
    panels = [("score (black = occupied)", preview_rgb(score, observed))]
    for name in preview:
        if name in wall_high:
            dark_high = 1.0 - np.asarray(layers[name], dtype=np.float64)
            panels.append((f"{name} (black = 1)", brightness_rgb(dark_high, observed)))
        else:
            panels.append((f"{name} (white = 1)", brightness_rgb(layers[name], observed)))
    return panels_png(panels)
