"""Parameter sweeps: every combination of theories, fusions and parameters on one recording.

The recording is read and its readings extracted once per pose source; the
combinations then run in parallel processes on one shared grid, each writing
its maps as `gridmap compute` does, and the sweep adds a contact sheet and a
CSV table.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import textwrap
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..engine import build_map, extent_of, fitted_grid, prepare
from ..errors import GridmapError, InputError, ParameterError
from ..evaluate import HEADLINE, METRIC_NAMES, Truth, metrics
from ..grid import GridSpec
from ..inputs.extract import Extraction, extract_readings
from ..io.atomic import write_atomic
from ..io.png import preview_rgb
from ..models.registry import build_model, default_fusion, spec_of
from .batch import process_pool
from .compute import Mapped, truth_for
from .options import ComputeOptions
from .written import map_files, write_maps

PARAMETERS = ("model", "fuse", "eps", "delta", "max_range", "pose")
NAMES = {"model": "model", "fuse": "fusion", "eps": "eps", "delta": "delta", "max_range": "max-range", "pose": "pose"}


@dataclass(frozen=True)
class Combination:
    model: str
    fuse: str
    eps: float | None
    delta: float | None
    max_range: str
    pose: str

    def label(self) -> str:
        parts = [self.model, self.fuse]
        parts += [f"eps{self.eps:g}"] if self.eps is not None else []
        parts += [f"delta{self.delta:g}"] if self.delta is not None else []
        return "-".join([*parts, self.max_range, self.pose])

    def caption(self, varying: tuple[str, ...], clear_range: float | None = None) -> str:
        parts = [f"{self.model}/{self.fuse}"]
        if self.eps is not None:
            parts.append(f"eps {self.eps:g}")
        if self.delta is not None:
            parts.append(f"delta {self.delta:g}")
        if "max_range" in varying or self.max_range != "skip":
            reach = ""
            if self.max_range == "clear":
                reach = f" to {clear_range:g} m" if clear_range is not None else " to the max range"
            parts.append(f"max-range {self.max_range}{reach}")
        if "pose" in varying or self.pose not in ("ground-truth", "auto"):
            parts.append(f"pose {self.pose}")
        return ", ".join(parts)

    def options(self, base: ComputeOptions) -> ComputeOptions:
        return replace(
            base,
            model=self.model,
            fuse=self.fuse,
            eps=self.eps,
            delta=self.delta,
            policy=replace(
                base.policy,
                max_range=self.max_range,
                clear_range=base.policy.clear_range if self.max_range == "clear" else None,
            ),
            pose=None if self.pose == "auto" else self.pose,
        )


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
            raise ParameterError(f"{option}: {item[:40]!r} is not a valid value") from None
    if not values:
        raise ParameterError(f"{option}: give at least one value")
    if len(values) > 1000:
        raise ParameterError(f"{option}: at most 1000 values")
    return list(dict.fromkeys(values))


def combinations(
    models: list[str],
    fuses: list[str | None],
    eps: list[float | None],
    deltas: list[float | None],
    max_ranges: list[str | None],
    poses: list[str],
) -> tuple[list[Combination], list[str]]:
    """Every valid combination, and one note per refused pairing (with the reason)."""
    valid: list[Combination] = []
    refused: dict[str, str] = {}
    for model, fuse, e, d, mode, pose in itertools.product(models, fuses, eps, deltas, max_ranges, poses):
        fuse = fuse or default_fusion(model)
        mode = mode or spec_of(model).max_range
        try:
            built = build_model(model, fuse, eps=e, delta=d)
        except GridmapError as exc:
            key = f"{model}/{fuse}" + (f" eps {e:g}" if e is not None and "eps" in str(exc) else "")
            refused.setdefault(key, str(exc))
            continue
        values = built.options.as_dict()
        combo = Combination(model, fuse, values.get("eps"), values.get("delta"), mode, pose)
        if combo not in valid:
            valid.append(combo)
    return valid, [f"{key}: {why}" for key, why in refused.items()]


def varying(combos: list[Combination]) -> tuple[str, ...]:
    """Parameters with more than one value, most values first."""
    counts = {p: len({getattr(c, p) for c in combos}) for p in PARAMETERS}
    return tuple(sorted((p for p in PARAMETERS if counts[p] > 1), key=lambda p: (-counts[p], PARAMETERS.index(p))))


def laid_out(combos: list[Combination], vary: tuple[str, ...]) -> tuple[str, ...]:
    """The varying parameters a contact sheet lays out as columns and rows: one whose value follows
    from the others' (delta, whose default differs by fusion, in a sweep of fusions) would only add
    rows of empty cells, so it is left to the captions."""
    kept = list(vary)
    for parameter in reversed(vary):  # the one with the fewest values first
        others = [k for k in kept if k != parameter]
        if not others:
            continue
        value_of: dict[tuple[Any, ...], Any] = {}
        if all(
            value_of.setdefault(tuple(getattr(c, k) for k in others), getattr(c, parameter)) == getattr(c, parameter)
            for c in combos
        ):
            kept.remove(parameter)
    return tuple(kept)


# Worker state: set once per process by the pool's initializer, so each
# combination does not ship the readings again.
_SHARED: dict[str, Any] = {}


def _init(**state: Any) -> None:
    _SHARED.clear()
    _SHARED.update(state)


def _run(combo: Combination) -> dict[str, Any]:
    return run_combination(combo, _SHARED)


def run_combination(combo: Combination, s: dict[str, Any], *, write: bool = True) -> dict[str, Any]:
    """One combination mapped (and its files written, or with ``write`` False returned as
    ``files``: path -> bytes), its table row and its contact-sheet tile."""
    extraction: Extraction = s["extractions"][combo.pose]
    options = combo.options(s["base"])
    theory = options.theory()
    assert extraction.readings is not None
    prepared, counts = prepare(extraction.readings, options.policy)
    result = build_map(prepared, s["grid"], theory, counts=counts)
    mapped = Mapped(s["path"], theory, options, extraction, result, 0.0, s["world_text"], given=s["given"])
    stem = f"{s['stem']}.{combo.label()}"
    files: dict[str, bytes] | None = None
    if write:
        written_stem = write_maps(mapped, s["outdir"], stem).stem
    else:
        made, _manifest = map_files(mapped, s["outdir"], stem)
        files, written_stem = {str(p): data for p, data in made.items()}, stem
    row = {
        **asdict(combo),
        "readings_used": result.readings_used,
        "readings_skipped": result.readings_skipped,
        "cells_touched": result.cells_touched,
        "seconds": round(result.seconds, 4),
        "stem": written_stem,
    }
    truth: Truth | None = s["truth"]
    score = theory.score(result.layers)
    if truth is not None:
        values = metrics(score, result.observed, truth, margin=options.margin, resolution=result.grid.resolution)
        row.update({name: round(values[name], 6) for name in METRIC_NAMES})
    out = {
        "combo": combo,
        "row": row,
        "tile": preview_rgb(score, result.observed),
        "clear_range": options.policy.clear_range,
    }
    if files is not None:
        out["files"] = files
    return out


@dataclass
class SweepResult:
    rows: list[dict[str, Any]]
    sheet: Path
    table: Path
    refused: list[str]


def shared_grid(extractions: dict[str, Extraction], combos: list[Combination], base: ComputeOptions) -> GridSpec:
    """One grid for every map, so that tiles and metrics compare cell by cell: it holds what any
    combination's readings reach."""
    fixed = base.grid.fixed()
    if fixed is not None:
        return fixed
    box: list[float] | None = None
    for combo in combos:
        readings = extractions[combo.pose].readings
        assert readings is not None
        options = combo.options(base)
        prepared, _ = prepare(readings, options.policy)
        if not len(prepared):
            continue
        extent = extent_of(options.theory(), prepared, base.grid.resolution)
        if extent is not None:
            box = (
                list(extent)
                if box is None
                else [min(box[0], extent[0]), min(box[1], extent[1]), max(box[2], extent[2]), max(box[3], extent[3])]
            )
    if box is None:
        raise ParameterError("no readings to map under any of the combinations")
    return fitted_grid((box[0], box[1], box[2], box[3]), base.grid.resolution)


def sweep_state(path: Path, combos: list[Combination], base: ComputeOptions, outdir: Path) -> dict[str, Any]:
    """What every combination shares: the recording decoded once per pose source, the grid, the truth."""
    extractions = {
        pose: extract_readings(
            path,
            pose=None if pose == "auto" else pose,
            pose_topic=base.pose_topic,
            rig=base.rig,
            beam_fov=base.beam_fov,
            slam=base.slam,
            keep_path=base.mcap,
        )
        for pose in dict.fromkeys(c.pose for c in combos)
    }
    from ..recording import attached_world

    world_text = attached_world(path)
    if not any(len(e.readings) for e in extractions.values() if e.readings is not None):
        raise ParameterError(f"{path}: no sonar readings inside the pose track")
    grid = shared_grid(extractions, combos, base)
    truth = truth_for(grid, base, world_text, str(path)) if (base.wants_truth or world_text is not None) else None
    return dict(
        extractions=extractions,
        grid=grid,
        path=path.resolve(),
        given=path,
        outdir=outdir,
        stem=path.stem,
        base=base,
        truth=truth,
        world_text=world_text,
    )


def check_earlier_sweep(outdir: Path, recording: Path, combos: list[Combination], *, force: bool) -> None:
    """Refuse, before any work, to write a sweep's table and contact sheet over those of a sweep of
    other maps: its map sets would stay beside a table that no longer lists them."""
    table = outdir / "sweep.csv"
    if force or not table.is_file():
        return
    try:
        with open(table, newline="", encoding="utf-8") as f:
            earlier = {row.get("stem", "") for row in csv.DictReader(f)}
    except (OSError, UnicodeDecodeError, csv.Error):
        earlier = {"?"}
    wanted = {f"{recording.stem}.{combo.label()}" for combo in combos}
    if earlier != wanted:
        raise InputError(
            f"{outdir} holds a sweep of other maps ({len(earlier)} in its sweep.csv); give --force to replace "
            "its table and contact sheet, or choose another -o"
        )


def run_sweep(
    path: Path,
    combos: list[Combination],
    refused: list[str],
    base: ComputeOptions,
    outdir: Path,
    workers: int,
    on_done: Callable[[dict[str, Any]], None] | None = None,
) -> SweepResult:
    state = sweep_state(path, combos, base, outdir)
    truth = state["truth"]
    results: list[dict[str, Any]] = []
    outputs: Iterator[dict[str, Any]]
    if workers <= 1 or len(combos) <= 1:
        _init(**state)
        outputs = map(_run, combos)
        for out in outputs:
            results.append(out)
            if on_done:
                on_done(out)
    else:
        with process_pool(min(workers, len(combos)), initializer=_init_with, initargs=(state,)) as pool:
            for out in pool.map(_run, combos):
                results.append(out)
                if on_done:
                    on_done(out)
    return finish_sweep(path, results, combos, refused, outdir, truth is not None)


def _init_with(state: dict[str, Any]) -> None:
    _init(**state)


def finish_sweep(
    path: Path,
    results: list[dict[str, Any]],
    combos: list[Combination],
    refused: list[str],
    outdir: Path,
    scored: bool,
) -> SweepResult:
    rows = [r["row"] for r in results]
    if scored:
        # Captions carry the headline metric and its rank among the maps.
        ranked = sorted(range(len(results)), key=lambda i: -_sortable(rows[i][HEADLINE]))
        for rank, i in enumerate(ranked, start=1):
            value = rows[i][HEADLINE]
            results[i]["caption"] = (
                results[i]["combo"].caption(varying(combos), results[i].get("clear_range"))
                + f", {HEADLINE.upper()} {value:.3f} (#{rank})"
            )
        rows = sorted(rows, key=lambda row: -_sortable(row[HEADLINE]))  # best map first
    table = outdir / "sweep.csv"
    write_atomic(table, csv_bytes(rows))
    sheet = outdir / "contact-sheet.png"
    write_atomic(sheet, contact_sheet(results, varying(combos), title=f"{path.name}: {len(results)} maps"))
    return SweepResult(rows, sheet, table, refused)


def _sortable(value: float) -> float:
    return -math.inf if value is None or math.isnan(value) else value


def csv_bytes(rows: list[dict[str, Any]]) -> bytes:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue().encode()


def _value_text(key: str, value: Any, clear_range: float | None = None) -> str:
    if key == "max_range" and value == "clear":
        reach = f"{clear_range:g} m" if clear_range is not None else "the max range"
        return f"{NAMES[key]} = clear to {reach}"
    return f"{NAMES[key]} = {value:g}" if isinstance(value, float) else f"{NAMES[key]} = {value}"


def contact_sheet(results: list[dict[str, Any]], vary: tuple[str, ...], *, title: str, tile_scale: int = 2) -> bytes:
    """Maps in a labelled grid: columns by the parameter that varies most, rows by the others.

    Captions are wrapped to the tile's width and row labels get the room their
    longest line needs, so the sheet stays legible however many parameters vary.
    """
    from PIL import Image, ImageDraw, ImageFont

    laid = laid_out([r["combo"] for r in results], vary)
    col_key = laid[0] if laid else None
    row_keys = laid[1:]
    col_values = list(dict.fromkeys(getattr(r["combo"], col_key) for r in results)) if col_key else [None]
    row_values = list(dict.fromkeys(tuple(getattr(r["combo"], k) for k in row_keys) for r in results))
    th = max(r["tile"].shape[0] for r in results) * tile_scale
    tw = max(max(r["tile"].shape[1] for r in results) * tile_scale, 160)
    font, small = ImageFont.load_default(size=18), ImageFont.load_default(size=13)
    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    chars = max(12, int(tw / max(probe.textlength("n", font=small), 1)))
    captions = {
        id(r): textwrap.wrap(r.get("caption") or r["combo"].caption(vary, r.get("clear_range")), chars) for r in results
    }
    caption_h = 16 * max(len(c) for c in captions.values()) + 6
    # A sweep clears every "clear" map to one range (--clear-range, or each reading's max range).
    reach = next((r.get("clear_range") for r in results if r["combo"].max_range == "clear"), None)
    row_labels = [
        "\n".join(_value_text(k, v, reach) for k, v in zip(row_keys, values, strict=True)) for values in row_values
    ]
    row_label_w = (
        int(max(probe.textlength(line, font=font) for label in row_labels for line in label.split("\n"))) + 24
        if row_keys
        else 0
    )
    pad, header_h = 12, 30
    width = max(row_label_w + len(col_values) * (tw + pad) + pad, int(probe.textlength(title, font=font)) + 2 * pad)
    height = 40 + header_h + len(row_values) * (th + caption_h + pad) + pad
    sheet = Image.new("RGB", (width, height), "white")
    draw = ImageDraw.Draw(sheet)
    draw.text((pad, 10), title, fill="black", font=font)
    for j, value in enumerate(col_values):
        x = row_label_w + pad + j * (tw + pad)
        if col_key:
            draw.text((x, 40), _value_text(col_key, value, reach), fill="black", font=font)
    for i, values in enumerate(row_values):
        y = 40 + header_h + i * (th + caption_h + pad)
        if row_labels[i]:
            draw.multiline_text((pad, y + th // 2 - 12), row_labels[i], fill="black", font=font)
        for j, value in enumerate(col_values):
            match = [
                r
                for r in results
                if (col_key is None or getattr(r["combo"], col_key) == value)
                and tuple(getattr(r["combo"], k) for k in row_keys) == values
            ]
            if not match:
                continue
            tile = match[0]["tile"]
            image = Image.fromarray(np.ascontiguousarray(tile)).resize(
                (tile.shape[1] * tile_scale, tile.shape[0] * tile_scale), Image.Resampling.NEAREST
            )
            x = row_label_w + pad + j * (tw + pad)
            sheet.paste(image, (x, y))
            draw.multiline_text((x, y + th + 3), "\n".join(captions[id(match[0])]), fill="black", font=small)
    out = io.BytesIO()
    sheet.save(out, format="PNG", optimize=True)
    return out.getvalue()
