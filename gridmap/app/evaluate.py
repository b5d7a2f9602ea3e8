"""`gridmap evaluate`: metrics of maps already written, against ground truth, as a table."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..evaluate import LOWER_IS_BETTER, metrics
from ..evaluate.trajectory import TrajectoryErrors, trajectory_errors
from ..io.maps import LoadedMap, load_map
from .columns import COLUMNS
from .compute import truth_for
from .options import ComputeOptions


@dataclass
class Row:
    name: str  # the map's path relative to where it was found
    label: str  # theory, fusion and parameters
    values: dict[str, float]


def find_maps(paths: tuple[Path, ...]) -> list[Path]:
    found: list[Path] = []
    for path in paths:
        if path.is_dir():
            inner = sorted(path.rglob("*.json")) or sorted(p for p in path.rglob("*.yaml") if ".saver." not in p.name)
            if not inner:
                raise InputError(f"no maps (*.json manifests or *.yaml) in folder {path}")
            found.extend(p for p in inner if p.name != "sweep.json")
        elif path.exists():
            found.append(path)
        else:
            raise InputError(f"map not found: {path}")
    return found


def _world_of(loaded: LoadedMap, path: Path) -> str | None:
    from ..recording import attached_world

    source_name = loaded.manifest.get("input") if loaded.manifest else None
    if not isinstance(source_name, str):
        return None
    source = Path(source_name)
    if not source.is_absolute():
        source = (path.parent / source).resolve()
    if not source.exists():
        return None
    return attached_world(source)


def evaluate_maps(
    paths: tuple[Path, ...], options: ComputeOptions, *, model: str | None, fuse: str | None
) -> list[Row]:
    rows = []
    for path in find_maps(paths):
        loaded = load_map(path, model=model, fuse=fuse)
        world_text = None
        if options.truth_map is None and options.truth_world is None:
            world_text = _world_of(loaded, path)
            if world_text is None:
                raise InputError(
                    f"{path}: no ground truth (its recording has no world, or is not here); give --world or --truth"
                )
        source = loaded.manifest.get("input", str(path)) if loaded.manifest else str(path)
        truth = truth_for(loaded.grid, options, world_text, str(source))
        values = metrics(loaded.score, loaded.observed, truth, margin=options.margin, resolution=loaded.grid.resolution)
        rows.append(Row(str(path.parent / loaded.name), loaded.label, values))
    return rows


def sort_rows(rows: list[Row], key: str) -> list[Row]:
    """Best first by ``key`` (a metric; ``map`` sorts by name); maps with no value for it last."""
    if key == "map":
        return sorted(rows, key=lambda r: r.name)
    sign = 1.0 if key in LOWER_IS_BETTER else -1.0

    def order(row: Row) -> tuple[bool, float, str]:
        value = row.values.get(key, math.nan)
        missing = value is None or math.isnan(value)
        return missing, 0.0 if missing else sign * value, row.name

    return sorted(rows, key=order)


def _cell(value: float | None, digits: int) -> str:
    return "n/a" if value is None or math.isnan(value) else f"{value:.{digits}f}"


def _cells(row: Row) -> list[str]:
    return [_cell(row.values.get(key), digits) for key, _, digits in COLUMNS]


def render(rows: list[Row], fmt: str = "table") -> str:
    """The rows as a fixed-width table (the theory as model/fusion), CSV, JSON or Markdown (both with
    the full theory label and every metric)."""
    if fmt == "json":
        import json

        out = [
            {"map": r.name, "theory": r.label, **{k: (None if math.isnan(v) else v) for k, v in r.values.items()}}
            for r in rows
        ]
        return json.dumps(out, indent=2)
    if fmt == "csv":
        import csv
        import io

        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(["map", "theory", *(title for _, title, _ in COLUMNS)])
        for r in rows:
            writer.writerow([r.name, r.label, *_cells(r)])
        return buffer.getvalue().rstrip("\n")
    if fmt == "markdown":
        head = "| map | theory | " + " | ".join(title for _, title, _ in COLUMNS) + " |"
        lines = [head, "|" + "---|" * (len(COLUMNS) + 2)]
        for r in rows:
            lines.append(f"| {r.name} | {r.label} | " + " | ".join(_cells(r)) + " |")
        return "\n".join(lines)
    names = ["map", "theory", *(title for _, title, _ in COLUMNS)]
    body = [[r.name, r.label.split(" ")[0], *_cells(r)] for r in rows]
    widths = [max(len(name), *(len(line[c]) for line in body)) for c, name in enumerate(names)]

    def aligned(cells: list[str]) -> str:  # names to the left, figures to the right
        return "  ".join(
            f"{v:{w}s}" if c < 2 else f"{v:>{w}s}" for c, (v, w) in enumerate(zip(cells, widths, strict=True))
        )

    return "\n".join(aligned(cells) for cells in [names, *body])


# ---- trajectories -------------------------------------------------------------------


@dataclass
class TrackRow:
    name: str  # the trajectory's file, or the recording topic it was read from
    errors: TrajectoryErrors


def recording_track(path: Path, topic: str | None = None) -> tuple[str, np.ndarray]:
    """A pose topic of a recording as ``(M, 4)`` stamp, x, y, theta: ``topic``, else the one named like
    ground truth."""
    from ..inputs.messages import POSE_TYPES, decode_poses
    from ..poses.sources import Catalog
    from ..recording import open_recording

    source = open_recording(path)
    try:
        channels = list(source.channels.values())
        if topic is None:
            truth = Catalog.of(channels).truth
            if not truth:
                raise InputError(f"{path}: no pose topic named like ground truth to compare with; give --reference")
            channel = truth[0]
        else:
            named = [c for c in channels if c.topic == topic and c.typename in POSE_TYPES]
            if not named:
                raise InputError(f"{path}: no pose topic {topic}")
            channel = named[0]
        rows = []
        for batch in source.batches(lambda c: c is channel):
            poses = decode_poses(batch)
            rows.append(np.stack([poses.t, poses.x, poses.y, poses.yaw], axis=1))
    finally:
        source.close()
    table = np.concatenate(rows) if rows else np.zeros((0, 4))
    return channel.topic, table[np.argsort(table[:, 0], kind="stable")]


def _manifest_tracks(path: Path) -> tuple[list[tuple[str, np.ndarray]], Path | None]:
    """The trajectory a map set wrote (and the odometry it was corrected from), and its recording."""
    from ..io.maps import read_manifest, stem_of
    from ..io.trajectory import read_tum

    folder, stem = stem_of(path)
    manifest = read_manifest(folder / f"{stem}.json")
    files = manifest.get("files") if isinstance(manifest.get("files"), dict) else {}
    name = files.get("trajectory") if isinstance(files, dict) else None
    if not isinstance(name, str):
        raise InputError(f"{folder / stem}.json: this map set wrote no trajectory (only --pose slam writes one)")
    tracks = [(str(folder / name), read_tum(folder / Path(name).name))]
    source = manifest.get("input")
    recording = Path(source) if isinstance(source, str) else None
    if recording is not None and not recording.is_absolute():
        recording = (folder / recording).resolve()
    if recording is not None and recording.exists() and isinstance(manifest.get("pose_used"), str):
        topic, odometry = recording_track(recording, manifest["pose_used"])
        tracks.append((f"{recording.name} {topic} (uncorrected)", odometry))
    return tracks, recording if recording is not None and recording.exists() else None


def evaluate_trajectories(paths: tuple[Path, ...], *, reference: Path | None, delta: float) -> list[TrackRow]:
    """Each trajectory (a TUM file, or the one a map set's manifest names) against ``reference`` (a TUM
    file), else against the ground truth of the recording the map set was made from."""
    from ..io.trajectory import read_tum

    fixed = read_tum(reference) if reference is not None else None
    rows = []
    for path in paths:
        if path.suffix == ".tum" or (path.is_file() and path.suffix not in (".json", ".yaml", ".png", ".pgm")):
            tracks, recording = [(str(path), read_tum(path))], None
        elif path.exists():
            tracks, recording = _manifest_tracks(path)
        else:
            raise InputError(f"trajectory not found: {path}")
        if fixed is not None:
            truth = fixed
        elif recording is not None:
            truth = recording_track(recording)[1]
        else:
            raise InputError(f"{path}: no reference to compare with (no recording beside it); give --reference")
        for name, track in tracks:
            rows.append(TrackRow(name, trajectory_errors(track, truth, delta=delta)))
    return rows


TRACK_COLUMNS = (
    ("poses", "poses", "d"),
    ("ate_rmse", "ATE RMSE", ".3f"),
    ("ate_mean", "ATE mean", ".3f"),
    ("ate_max", "ATE max", ".3f"),
    ("raw_rmse", "unaligned RMSE", ".3f"),
    ("raw_max", "unaligned max", ".3f"),
    ("rpe_rmse", "RPE m/Δ", ".4f"),
    ("rpe_angle_rmse", "RPE deg/Δ", ".3f"),
)


def track_table(rows: list[TrackRow]) -> list[str]:
    """Errors in metres (RPE per Δ metres of reference path); ATE after the best turn and shift."""
    name_w = max([len(r.name) for r in rows] + [10])
    widths = [max(len(title), 8) for _, title, _ in TRACK_COLUMNS]
    head = f"{'trajectory':{name_w}s}  " + "  ".join(
        f"{t:>{w}s}" for (_, t, _), w in zip(TRACK_COLUMNS, widths, strict=True)
    )
    lines = [head]
    for row in rows:
        values = row.errors.as_dict()
        cells = []
        for (key, _, form), w in zip(TRACK_COLUMNS, widths, strict=True):
            v = values[key]
            if math.isnan(v):
                cells.append(f"{'n/a':>{w}s}")
            else:
                cells.append(f"{int(v):>{w}d}" if form == "d" else f"{v:>{w}{form}}")
        lines.append(f"{row.name:{name_w}s}  " + "  ".join(cells))
    if rows:
        lines.append(f"(Δ = {rows[0].errors.delta:g} m; ATE after the turn and shift that fit the reference best)")
    return lines
