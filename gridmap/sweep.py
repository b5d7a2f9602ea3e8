"""Parameter sweeps: every combination of models, fusions and parameters on one recording.

The recording is read and its readings extracted once per pose source; the
combinations then run in parallel processes, each writing its maps as
`gridmap compute` does, and the sweep adds a contact sheet and a CSV table.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import multiprocessing
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .compute import ComputeOptions, Mapped, grid_for, truth_for, write_maps
from .engine import build_map
from .errors import GridmapError, ParameterError
from .evaluate import HEADLINE, METRIC_NAMES, Truth, metrics
from .extract import Extraction, extract_readings
from .grid import GridSpec
from .io.atomic import write_atomic
from .io.png import preview_rgb
from .models import DEFAULT_FUSION, build_model
from .readings import Readings
from .recording import read_recording

PARAMETERS = ("model", "fuse", "eps", "delta", "max_range", "pose")


@dataclass(frozen=True)
class Combination:
    model: str
    fuse: str
    eps: float
    delta: float
    max_range: str
    pose: str

    def label(self) -> str:
        return f"{self.model}-{self.fuse}-eps{self.eps:g}-delta{self.delta:g}-{self.max_range}-{self.pose}"

    def caption(self, varying: tuple[str, ...]) -> str:
        parts = [f"{self.model}/{self.fuse}", f"eps {self.eps:g}", f"delta {self.delta:g}"]
        if "max_range" in varying or self.max_range != "use":
            parts.append(f"max-range {self.max_range}")
        if "pose" in varying or self.pose not in ("ground-truth", "auto"):
            parts.append(f"pose {self.pose}")
        return ", ".join(parts)


def parse_list(text: str | None, convert: Callable[[str], Any], option: str) -> list[Any]:
    """``"a,b,c"`` -> values; None -> ``[None]`` (the default)."""
    if text is None:
        return [None]
    values = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        try:
            values.append(convert(item))
        except ValueError:
            raise ParameterError(f"{option}: {item!r} is not a valid value") from None
    if not values:
        raise ParameterError(f"{option}: give at least one value")
    return list(dict.fromkeys(values))


def combinations(
    models: list[str],
    fuses: list[str | None],
    eps: list[float | None],
    deltas: list[float | None],
    max_ranges: list[str],
    poses: list[str],
) -> tuple[list[Combination], list[str]]:
    """Every valid combination, and a note for each one refused (with the reason)."""
    valid: list[Combination] = []
    refused: list[str] = []
    for model, fuse, e, d, mode, pose in itertools.product(models, fuses, eps, deltas, max_ranges, poses):
        fuse = fuse or DEFAULT_FUSION.get(model, "bayes")
        try:
            built = build_model(model, fuse, eps=e, delta=d, max_range=mode)
        except GridmapError as exc:
            refused.append(f"{model}/{fuse} eps {e} delta {d}: {exc}")
            continue
        combo = Combination(model, fuse, built.params.eps, built.params.delta, mode, pose)
        if combo not in valid:
            valid.append(combo)
    return valid, refused


def varying(combos: list[Combination]) -> tuple[str, ...]:
    """Parameters with more than one value, most values first."""
    counts = {p: len({getattr(c, p) for c in combos}) for p in PARAMETERS}
    return tuple(sorted((p for p in PARAMETERS if counts[p] > 1), key=lambda p: (-counts[p], PARAMETERS.index(p))))


# Worker state: set once per process by the pool's initializer, so each
# combination does not ship the readings again.
_SHARED: dict[str, Any] = {}


def _init(
    extractions: dict[str, Extraction],
    grid: GridSpec,
    path: Path,
    outdir: Path,
    stem: str,
    base: ComputeOptions,
    truth: Truth | None,
) -> None:
    _SHARED.update(extractions=extractions, grid=grid, path=path, outdir=outdir, stem=stem, base=base, truth=truth)


def _run(combo: Combination) -> dict[str, Any]:
    s = _SHARED
    extraction: Extraction = s["extractions"][combo.pose]
    model = build_model(combo.model, combo.fuse, eps=combo.eps, delta=combo.delta, max_range=combo.max_range)
    options = replace(
        s["base"],
        model=combo.model,
        fuse=combo.fuse,
        eps=combo.eps,
        delta=combo.delta,
        max_range=combo.max_range,
        pose=None if combo.pose == "auto" else combo.pose,
    )
    result = build_map(extraction.readings, s["grid"], model)
    written = write_maps(
        Mapped(s["path"], model, extraction, result, 0.0), options, s["outdir"], f"{s['stem']}.{combo.label()}"
    )
    row = {
        **asdict(combo),
        "readings_used": result.readings_used,
        "readings_skipped": result.readings_skipped,
        "cells_touched": result.cells_touched,
        "seconds": round(result.seconds, 4),
        "stem": written.stem,
    }
    truth: Truth | None = s["truth"]
    if truth is not None:
        values = metrics(model.score(result.layers), result.observed, truth, margin=options.margin)
        row.update({name: round(values[name], 6) for name in METRIC_NAMES})
    return {"combo": combo, "row": row, "tile": preview_rgb(model.score(result.layers), result.observed)}


@dataclass
class SweepResult:
    rows: list[dict[str, Any]]
    sheet: Path
    table: Path
    refused: list[str]


def run_sweep(
    path: Path,
    combos: list[Combination],
    refused: list[str],
    base: ComputeOptions,
    outdir: Path,
    workers: int,
    on_done: Callable[[dict[str, Any]], None] | None = None,
) -> SweepResult:
    recording = read_recording(path)
    extractions = {
        pose: extract_readings(recording, pose=None if pose == "auto" else pose, rig=base.rig, beam_fov=base.beam_fov)
        for pose in dict.fromkeys(c.pose for c in combos)
    }
    # One grid for every map, so that tiles and metrics compare cell by cell.
    every = Readings.concatenate([e.readings for e in extractions.values()])
    if not len(every):
        raise ParameterError(f"{path}: no sonar readings inside the pose track")
    grid = grid_for(every, base.grid)
    stem = path.stem
    truth = None
    if base.evaluate or base.truth_map is not None or base.truth_world is not None or recording.world_text is not None:
        truth = truth_for(grid, base, recording.world_text, str(path))
    args = (extractions, grid, path, outdir, stem, base, truth)
    results: list[dict[str, Any]] = []
    if workers <= 1 or len(combos) <= 1:
        _init(*args)
        outputs: Iterator[dict[str, Any]] = map(_run, combos)
        for out in outputs:
            results.append(out)
            if on_done:
                on_done(out)
    else:
        context = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
        with ProcessPoolExecutor(
            max_workers=min(workers, len(combos)), mp_context=context, initializer=_init, initargs=args
        ) as pool:
            for out in pool.map(_run, combos):
                results.append(out)
                if on_done:
                    on_done(out)
    rows = [r["row"] for r in results]
    if truth is not None:
        # Captions carry the headline metric and its rank among the maps.
        ranked = sorted(range(len(results)), key=lambda i: -_sortable(rows[i][HEADLINE]))
        for rank, i in enumerate(ranked, start=1):
            value = rows[i][HEADLINE]
            results[i]["caption"] = (
                results[i]["combo"].caption(varying(combos)) + f", {HEADLINE.upper()} {value:.3f} (#{rank})"
            )
    table = outdir / "sweep.csv"
    if truth is not None:
        rows = sorted(rows, key=lambda row: -_sortable(row[HEADLINE]))  # best map first
    write_atomic(table, csv_bytes(rows))
    sheet = outdir / "contact-sheet.png"
    write_atomic(sheet, contact_sheet(results, varying(combos), title=f"{path.name}: {len(results)} maps"))
    return SweepResult(rows, sheet, table, refused)


def _sortable(value: float) -> float:
    return -math.inf if math.isnan(value) else value


def csv_bytes(rows: list[dict[str, Any]]) -> bytes:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue().encode()


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def contact_sheet(results: list[dict[str, Any]], vary: tuple[str, ...], *, title: str, tile_scale: int = 2) -> bytes:
    """Maps in a labelled grid: columns by the parameter that varies most, rows by the others."""
    col_key = vary[0] if vary else None
    row_keys = vary[1:]
    col_values = list(dict.fromkeys(getattr(r["combo"], col_key) for r in results)) if col_key else [None]
    row_values = list(dict.fromkeys(tuple(getattr(r["combo"], k) for k in row_keys) for r in results))
    th = max(r["tile"].shape[0] for r in results) * tile_scale
    tw = max(r["tile"].shape[1] for r in results) * tile_scale
    font, small = _font(18), _font(13)
    pad, caption_h, header_h = 12, 20, 30
    row_label_w = 150 if row_keys else 0
    width = row_label_w + len(col_values) * (tw + pad) + pad
    height = 40 + header_h + len(row_values) * (th + caption_h + pad) + pad
    sheet = Image.new("RGB", (width, height), "white")
    draw = ImageDraw.Draw(sheet)
    draw.text((pad, 10), title, fill="black", font=font)
    names = {
        "model": "model",
        "fuse": "fusion",
        "eps": "eps",
        "delta": "delta",
        "max_range": "max-range",
        "pose": "pose",
    }
    for j, value in enumerate(col_values):
        x = row_label_w + pad + j * (tw + pad)
        if col_key:
            draw.text(
                (x, 40),
                f"{names[col_key]} = {value:g}" if isinstance(value, float) else f"{names[col_key]} = {value}",
                fill="black",
                font=font,
            )
    for i, values in enumerate(row_values):
        y = 40 + header_h + i * (th + caption_h + pad)
        label = "\n".join(
            f"{names[k]} = {v:g}" if isinstance(v, float) else f"{names[k]} = {v}"
            for k, v in zip(row_keys, values, strict=True)
        )
        if label:
            draw.multiline_text((pad, y + th // 2 - 12), label, fill="black", font=font)
        for j, value in enumerate(col_values):
            match = [
                r
                for r in results
                if (col_key is None or getattr(r["combo"], col_key) == value)
                and tuple(getattr(r["combo"], k) for k in row_keys) == values
            ]
            if not match:
                continue
            tile = Image.fromarray(np.ascontiguousarray(match[0]["tile"])).resize(
                (match[0]["tile"].shape[1] * tile_scale, match[0]["tile"].shape[0] * tile_scale),
                Image.Resampling.NEAREST,
            )
            x = row_label_w + pad + j * (tw + pad)
            sheet.paste(tile, (x, y))
            draw.text(
                (x, y + th + 3), match[0].get("caption") or match[0]["combo"].caption(vary), fill="black", font=small
            )
    out = io.BytesIO()
    sheet.save(out, format="PNG", optimize=True)
    return out.getvalue()
