"""Trajectories: TUM text files (the format ``evo`` and the SLAM benchmarks read) and a picture of
paths over their map.

A TUM line is ``stamp x y z qx qy qz qw`` (seconds, metres, unit quaternion); a planar robot has
z = 0 and turns about z only. Paths ``(M, 4)`` are rows of stamp, x, y, theta.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..grid import GridSpec
from .png import preview_rgb, scale_for

MAX_TUM_BYTES = 1 << 30
TUM_PIECE = 4096  # lines formatted at once
PATH_PIECE = 4096  # points of a path drawn at once
PATH_COLOURS = {"odometry": (214, 39, 40), "corrected": (31, 119, 180), "ground truth": (44, 160, 44)}


def tum_text(path: np.ndarray) -> bytes:
    """``(M, 4)`` stamp, x, y, theta as TUM lines."""
    rows = np.asarray(path, dtype=np.float64)
    out = io.BytesIO()
    # In pieces: a list of every line as a string would hold three times the text (40 MB at 20 000 steps).
    for start in range(0, len(rows), TUM_PIECE):
        piece = rows[start : start + TUM_PIECE].tolist()
        text = "".join(
            f"{t:.9f} {x:.9f} {y:.9f} 0 0 0 {math.sin(th / 2):.12f} {math.cos(th / 2):.12f}\n" for t, x, y, th in piece
        )
        out.write(text.encode())
    return out.getvalue()


def read_tum(path: Path) -> np.ndarray:
    """A TUM file's poses as ``(M, 4)`` stamp, x, y, heading (the turn about z), sorted by stamp.

    Lines starting with ``#`` are comments; every other line must hold eight numbers.
    """
    try:
        if path.stat().st_size > MAX_TUM_BYTES:
            raise InputError(f"{path}: over 1 GB, not a trajectory this tool reads")
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InputError(f"cannot read trajectory {path}: {exc.strerror or exc}") from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        try:
            values = [float(v) for v in parts]
        except ValueError:
            raise InputError(f"{path}, line {number}: not a TUM pose (stamp x y z qx qy qz qw)") from None
        if len(values) != 8 or not all(math.isfinite(v) for v in values):
            raise InputError(f"{path}, line {number}: a TUM pose has eight finite numbers (stamp x y z qx qy qz qw)")
        t, x, y, _z, qx, qy, qz, qw = values
        heading = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        rows.append((t, x, y, heading))
    if len(rows) < 2:
        raise InputError(f"{path}: a trajectory needs at least two poses, found {len(rows)}")
    table = np.array(rows)
    return table[np.argsort(table[:, 0], kind="stable")]


def path_png(score: np.ndarray, observed: np.ndarray, grid: GridSpec, paths: list[tuple[str, np.ndarray]]) -> bytes:
    """The map's preview, faded, with each named path ``(M, 4)`` drawn over it and a legend."""
    from PIL import Image, ImageDraw, ImageFont

    rgb = preview_rgb(score, observed).astype(np.float64)
    faded = (255 - (255 - rgb) * 0.45).astype(np.uint8)  # the map stays readable under the paths
    factor = max(scale_for(faded.shape), 2)
    image = Image.fromarray(faded, mode="RGB").resize(
        (faded.shape[1] * factor, faded.shape[0] * factor), Image.Resampling.NEAREST
    )
    draw = ImageDraw.Draw(image)
    height = image.height

    def pixel(x: np.ndarray, y: np.ndarray) -> list[tuple[float, float]]:
        col = (x - grid.origin_x) / grid.resolution * factor
        row = height - (y - grid.origin_y) / grid.resolution * factor
        return list(zip(col.tolist(), row.tolist(), strict=True))

    font = ImageFont.load_default(size=14)
    for name, track in paths:
        # A piece at a time, each from the last point of the one before: the segments are drawn one by
        # one all the same, and a long log's path is not held as hundreds of thousands of pairs at once.
        for start in range(0, len(track) - 1, PATH_PIECE):
            piece = track[start : start + PATH_PIECE + 1]
            draw.line(pixel(piece[:, 1], piece[:, 2]), fill=PATH_COLOURS.get(name, (0, 0, 0)), width=2)
    # The legend on a white card, so that no path runs through its words.
    width = max(draw.textlength(name, font=font) for name, _ in paths) if paths else 0
    draw.rectangle((4, 4, 38 + width, 10 + 20 * len(paths)), fill="white", outline=(160, 160, 160))
    for k, (name, _) in enumerate(paths):
        draw.rectangle((10, 10 + 20 * k, 28, 24 + 20 * k), fill=PATH_COLOURS.get(name, (0, 0, 0)))
        draw.text((34, 9 + 20 * k), name, fill="black", font=font)
    out = io.BytesIO()
    image.save(out, format="PNG", compress_level=6)
    return out.getvalue()
