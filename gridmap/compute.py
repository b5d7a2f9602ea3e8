"""COMP_GRID_FROM_DATA: recordings in, map files out (DESIGN section 8)."""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import __version__
from .engine import MapResult, build_map
from .errors import InputError, ParameterError
from .evaluate import DEFAULT_MARGIN, Truth, difference_rgb, format_metrics, metrics, truth_from_map, truth_from_world
from .extract import Extraction, extract_readings
from .grid import DEFAULT_RESOLUTION, GridSpec, fit_grid
from .io.atomic import write_all_atomic, write_atomic
from .io.mapyaml import map_yaml
from .io.pgm import encode_pgm
from .io.png import encode_png, preview_rgb
from .models import SensorModel, build_model
from .readings import Readings
from .recording import read_recording
from .rig import SonarRig
from .world import load_world, parse_world

RECORDING_SUFFIXES = (".mcap", ".bag")
BUNDLED_NAME = "tour-default-seed0.mcap"


@dataclass(frozen=True)
class GridOptions:
    resolution: float = DEFAULT_RESOLUTION
    origin: tuple[float, float] | None = None
    size: tuple[int, int] | None = None

    def fixed(self) -> GridSpec | None:
        """The grid itself when origin and size are both given; else it is fitted to the readings."""
        if self.origin is None or self.size is None:
            return None
        return GridSpec(self.origin[0], self.origin[1], self.resolution, self.size[0], self.size[1])


@dataclass(frozen=True)
class ComputeOptions:
    model: str = "p1"
    fuse: str | None = None
    eps: float | None = None
    delta: float | None = None
    max_range: str = "use"
    pose: str | None = "ground-truth"  # None: ground truth if named so, else odometry, else any pose topic
    pose_topic: str | None = None
    beam_fov: float | None = None  # radians; aperture of a LaserScan beam, default its spacing
    grid: GridOptions = field(default_factory=GridOptions)
    ascii: bool = False
    layers: tuple[str, ...] | None = None
    rig: SonarRig | None = None
    evaluate: bool = False
    truth_world: str | None = None  # "default" or a world file
    truth_map: Path | None = None  # a map_server YAML
    margin: float = DEFAULT_MARGIN

    def sensor_model(self) -> SensorModel:
        return build_model(self.model, self.fuse, eps=self.eps, delta=self.delta, max_range=self.max_range)


@dataclass
class Mapped:
    """One recording mapped, not yet written."""

    path: Path
    model: SensorModel
    extraction: Extraction
    result: MapResult
    seconds_read: float
    world_text: str | None = None  # the recording's attached world, if any


@dataclass
class Written:
    mapped: Mapped
    stem: str
    files: list[Path]
    manifest: dict[str, Any]


def bundled_recording() -> Path:
    """The recording that ships in ``recordings/`` of the source tree."""
    candidates = [
        Path(__file__).resolve().parents[1] / "recordings" / BUNDLED_NAME,
        Path.cwd() / "recordings" / BUNDLED_NAME,
    ]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise InputError(f"the bundled recording recordings/{BUNDLED_NAME} is not here; give a recording PATH")


def grid_for(readings: Readings, options: GridOptions) -> GridSpec:
    """The grid of the options, or the one fitted to ``readings`` (sensor positions plus max range)."""
    fixed = options.fixed()
    if fixed is not None:
        return fixed
    return fit_grid(
        readings.x,
        readings.y,
        readings.max_range,
        resolution=options.resolution,
        origin=options.origin,
        size=options.size,
    )


def map_recording(path: Path, options: ComputeOptions, model: SensorModel | None = None) -> Mapped:
    """Read, extract and map one recording; nothing is written."""
    model = model or options.sensor_model()
    started = time.perf_counter()
    recording = read_recording(path)
    extraction = extract_readings(
        recording, pose=options.pose, rig=options.rig, pose_topic=options.pose_topic, beam_fov=options.beam_fov
    )
    seconds_read = time.perf_counter() - started
    if len(extraction.readings) == 0:
        raise InputError(f"{path}: no sonar readings inside the pose track")
    grid = grid_for(extraction.readings, options.grid)
    result = build_map(extraction.readings, grid, model)
    return Mapped(path, model, extraction, result, seconds_read, recording.world_text)


def truth_for(grid: GridSpec, options: ComputeOptions, world_text: str | None, source: str) -> Truth:
    """Ground truth on ``grid``: --truth, else --world, else the world attached to the recording."""
    if options.truth_map is not None:
        return truth_from_map(options.truth_map, grid)
    if options.truth_world is not None:
        return truth_from_world(load_world(options.truth_world), grid)
    if world_text is not None:
        return truth_from_world(parse_world(world_text, f"{source} (attached world)"), grid)
    raise InputError(f"{source}: no ground truth (no world attached); give --world or --truth")


def evaluation(mapped: Mapped, options: ComputeOptions) -> tuple[dict[str, float], bytes]:
    """The metrics of a mapped recording and its difference picture."""
    truth = truth_for(mapped.result.grid, options, mapped.world_text, str(mapped.path))
    score = mapped.model.score(mapped.result.layers)
    values = metrics(score, mapped.result.observed, truth, margin=options.margin)
    picture = encode_png(difference_rgb(score, mapped.result.observed, truth, margin=options.margin))
    return values, picture


def model_label(model: SensorModel) -> str:
    return f"{model.name}/{model.fusion.name}"


def manifest_for(mapped: Mapped, options: ComputeOptions, files: dict[str, str]) -> dict[str, Any]:
    model, result, grid = mapped.model, mapped.result, mapped.result.grid
    return {
        "generator": f"gridmap {__version__}",
        "input": str(mapped.path),
        "model": model.name,
        "fuse": model.fusion.name,
        "eps": model.params.eps,
        "delta": model.params.delta,
        "max_range": model.params.max_range,
        "pose": mapped.extraction.pose_source,
        "pose_topic": mapped.extraction.pose_topic,
        "sonar_topics": mapped.extraction.sonar_topics,
        "grid": {
            "origin": [grid.origin_x, grid.origin_y],
            "resolution": grid.resolution,
            "rows": grid.rows,
            "cols": grid.cols,
        },
        "readings": {
            "used": result.readings_used,
            "skipped_invalid": result.skipped_invalid,
            "skipped_max_range": result.skipped_max_range,
            "outside_pose_span": mapped.extraction.outside_pose_span,
        },
        "cells_touched": result.cells_touched,
        "seconds": {"read": round(mapped.seconds_read, 4), "engine": round(result.seconds, 4)},
        "files": files,
        "warnings": mapped.extraction.warnings,
    }


def map_files(
    mapped: Mapped, options: ComputeOptions, outdir: Path, stem: str
) -> tuple[dict[Path, bytes], dict[str, Any]]:
    """Every output file's bytes, and the manifest, for one mapped recording."""
    model, result = mapped.model, mapped.result
    layers = result.layers
    wanted = options.layers or tuple(layers)
    unknown = [name for name in wanted if name not in layers]
    if unknown:
        raise ParameterError(
            f"--layers: {', '.join(unknown)} not made by {model_label(model)}; it makes {', '.join(layers)}"
        )
    files: dict[Path, bytes] = {}
    names: dict[str, str] = {}
    for name in wanted:
        path = outdir / f"{stem}.{name}.pgm"
        files[path] = encode_pgm(
            layers[name], ascii=options.ascii, comment=f"gridmap {model_label(model)} layer {name}"
        )
        names[name] = path.name
    # map_server needs one image of P(occ)-like values: the occupancy score.
    score_layer = "score" if "score" in layers else "occ"
    score_image = outdir / f"{stem}.{score_layer}.pgm"
    if score_image not in files:
        files[score_image] = encode_pgm(layers[score_layer], ascii=options.ascii)
        names[score_layer] = score_image.name
    files[outdir / f"{stem}.yaml"] = map_yaml(score_image.name, result.grid)
    files[outdir / f"{stem}.png"] = encode_png(preview_rgb(model.score(layers), result.observed))
    names.update(yaml=f"{stem}.yaml", png=f"{stem}.png", manifest=f"{stem}.json")
    values = None
    if options.evaluate:
        values, picture = evaluation(mapped, options)
        files[outdir / f"{stem}.diff.png"] = picture
        names["diff"] = f"{stem}.diff.png"
    manifest = manifest_for(mapped, options, names)
    if values is not None:
        manifest["metrics"] = {k: (None if math.isnan(v) else v) for k, v in values.items()}
        manifest["metrics_margin"] = options.margin
    files[outdir / f"{stem}.json"] = (json.dumps(manifest, indent=2) + "\n").encode()
    return files, manifest


def write_maps(mapped: Mapped, options: ComputeOptions, outdir: Path, stem: str | None = None) -> Written:
    stem = stem or mapped.path.stem
    started = time.perf_counter()
    files, manifest = map_files(mapped, options, outdir, stem)
    try:
        write_all_atomic(files)
    except OSError as exc:
        raise InputError(f"cannot write maps to {outdir}: {exc.strerror or exc}") from None
    manifest["seconds"]["write"] = round(time.perf_counter() - started, 4)
    return Written(mapped, stem, list(files), manifest)


def write_preview(result: MapResult, model: SensorModel, path: Path) -> None:
    write_atomic(path, encode_png(preview_rgb(model.score(result.layers), result.observed)))


def summary_line(written: Written) -> str:
    m, r = written.mapped, written.mapped.result
    p = m.model.params
    line = (
        f"{m.path.name}: {model_label(m.model)} eps {p.eps:g} delta {p.delta:g} pose {m.extraction.pose_source}: "
        f"{r.readings_used} readings used, {r.readings_skipped} skipped, {r.cells_touched} cells touched, "
        f"{m.seconds_read + r.seconds:.2f} s"
    )
    if "metrics" in written.manifest:
        line += "; " + format_metrics({k: math.nan if v is None else v for k, v in written.manifest["metrics"].items()})
    return line
