"""Writing a mapped recording: its map set and manifest, the check against clobbering an older set, and
the summary line that names what was written."""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import InputError, ParameterError
from ..inputs.extract import Extraction
from ..io.atomic import write_set
from ..io.mapset import Layers, MapSet, Trajectory
from ..io.writers import set_files
from ..models.base import Theory, options_text
from .compute import Mapped, evaluation, has_truth
from .options import ComputeOptions


@dataclass
class Written:
    mapped: Mapped
    stem: str
    files: list[Path]
    manifest: dict[str, Any]


def identity(theory: Theory, options: ComputeOptions) -> dict[str, Any]:
    """What makes one map differ from another made from the same recording."""
    policy = options.policy
    return {
        "model": theory.name,
        "fuse": theory.fusion.name,
        "options": theory.options.as_dict(),
        "max_range": policy.max_range,
        "clear_range": policy.clear_range,
        "range_cap": policy.range_cap,
        "pose": options.pose,
        "pose_topic": options.pose_topic,
        "resolution": options.grid.resolution,
        # The corrector's settings make a map differ only where it corrects: named then.
        **({"slam": options.slam.as_dict()} if options.pose == "slam" or options.slam.changed else {}),
    }


def manifest_for(mapped: Mapped, files: dict[str, str]) -> dict[str, Any]:
    theory, result, grid, options = mapped.theory, mapped.result, mapped.result.grid, mapped.options
    counts = result.counts
    return {
        "generator": f"gridmap {__version__}",
        "input": str(mapped.path.resolve()) if mapped.path.exists() else str(mapped.path),
        "input_given": str(mapped.given or mapped.path),
        **identity(theory, options),
        "map_layer": theory.map_layer,
        "layers": list(result.layers),
        "pose_source": mapped.extraction.pose_source,
        "pose_used": mapped.extraction.pose_topic,
        **({"pose_correction": mapped.extraction.correction} if mapped.extraction.correction else {}),
        "sonar_topics": mapped.extraction.sensor_topics,
        "grid": {
            "origin": [grid.origin_x, grid.origin_y],
            "resolution": grid.resolution,
            "rows": grid.rows,
            "cols": grid.cols,
        },
        "readings": {
            "used": counts.used,
            "only_clearing": counts.misses,
            "skipped_invalid": counts.skipped_invalid,
            "skipped_max_range": counts.skipped_max_range,
            "capped": counts.capped,
            "outside_pose_span": mapped.extraction.outside_pose_span,
        },
        "cells_touched": result.cells_touched,
        "cell_updates": result.cell_updates,
        **({"search": result.details} if result.details else {}),
        "seconds": {"read": round(mapped.seconds_read, 4), "engine": round(result.seconds, 4)},
        "files": files,
        "warnings": mapped.extraction.warnings,
    }


def map_set(mapped: Mapped) -> MapSet:
    """The mapped recording as the writers take it."""
    result, options, extraction = mapped.result, mapped.options, mapped.extraction
    layers = result.layers
    wanted = options.layers or tuple(layers)
    unknown = [name for name in wanted if name not in layers]
    if unknown:
        raise ParameterError(f"--layers: {', '.join(unknown)} not made by {mapped.label}; it makes {', '.join(layers)}")
    trajectory = None
    if extraction.robot_path is not None:
        trajectory = Trajectory(
            extraction.robot_path,
            corrected=extraction.correction is not None,
            odometry=extraction.odometry_path,
            truth=extraction.truth_path,
        )
    return MapSet(
        mapped.theory,
        mapped.label,
        Layers(layers, result.observed, result.grid),
        tuple(wanted),
        trajectory,
        [(t, Layers(s.layers, s.observed, s.grid)) for t, s in mapped.snapshots],
        ascii=options.ascii,
    )


def map_files(mapped: Mapped, outdir: Path, stem: str) -> tuple[dict[Path, bytes], dict[str, Any]]:
    """Every output file's bytes (the manifest last), and the manifest."""
    options = mapped.options
    files, names = set_files(map_set(mapped), outdir, stem, map_format=options.format, mcap=options.mcap)
    values = None
    if options.wants_truth:
        if has_truth(options, mapped.world_text):
            values, picture = evaluation(mapped, options)
            files[outdir / f"{stem}.diff.png"] = picture
            names["diff"] = f"{stem}.diff.png"
        else:
            mapped.extraction.warnings.append(
                f"{mapped.path}: no ground truth to evaluate against (no world attached); give --world or --truth"
            )
    manifest = manifest_for(mapped, names)
    if values is not None:
        manifest["metrics"] = {k: (None if math.isnan(v) else v) for k, v in values.items()}
        manifest["metrics_margin"] = options.margin
    files[outdir / f"{stem}.json"] = (json.dumps(manifest, indent=2) + "\n").encode()
    return files, manifest


def _old_set(outdir: Path, stem: str) -> tuple[dict[str, Any] | None, list[Path]]:
    """The manifest and files of a map set already at ``outdir/stem``, if any."""
    path = outdir / f"{stem}.json"
    if not path.is_file():
        return None, []
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
        listed = [outdir / Path(name).name for name in old.get("files", {}).values() if isinstance(name, str)]
    except (OSError, ValueError, AttributeError):
        return {}, []
    return old if isinstance(old, dict) else {}, listed


def check_overwrite(outdir: Path, stem: str, theory: Theory, options: ComputeOptions) -> list[Path]:
    """The files of an old set to replace; refuses a set made with other settings unless --force."""
    old, listed = _old_set(outdir, stem)
    if old is None:
        clash = [p for p in (outdir / f"{stem}.yaml", outdir / f"{stem}.png") if p.exists()]
        if clash and not options.force:
            raise ParameterError(
                f"{clash[0]} is already there and was not written by gridmap; give --force to replace it, or another -o"
            )
        return []
    new = identity(theory, options)
    same = {k: old.get(k) for k in new} == json.loads(json.dumps(new))
    if not same and not options.force:
        made = f"{old.get('model')}/{old.get('fuse')}" if old else "another tool"
        raise ParameterError(
            f"{outdir / stem}.* holds a map made with {made} and other settings; "
            "give --force to replace it, or choose another -o"
        )
    return listed


def write_maps(mapped: Mapped, outdir: Path, stem: str | None = None, *, replaced: list[Path] | None = None) -> Written:
    """Write the map set; ``replaced``: the old set's files, when :func:`check_overwrite` ran before."""
    stem = stem or mapped.path.stem
    started = time.perf_counter()
    if replaced is None:
        replaced = check_overwrite(outdir, stem, mapped.theory, mapped.options)
    files, manifest = map_files(mapped, outdir, stem)
    try:
        write_set(files, remove=replaced)
    except OSError as exc:
        raise InputError(f"cannot write maps to {outdir}: {exc.strerror or exc}") from None
    manifest["seconds"]["write"] = round(time.perf_counter() - started, 4)
    return Written(mapped, stem, list(files), manifest)


def pose_text(extraction: Extraction) -> str:
    """The poses a map was made with, as the summary names them (and what a corrector did)."""
    report = extraction.correction
    if report is None:
        return extraction.pose.label()
    default = "; the default: odometry is the only pose source" if "(the default" in extraction.pose.reason else ""
    name = f"{extraction.pose.source} ({extraction.pose.topic}"
    if not report["loop_closures"]:
        return (
            f"{name} left as recorded: no window met an older part of the path, {report['windows']} windows{default})"
        )
    return (
        f"{name} corrected: {report['windows']} windows, {report['loop_closures']} loop closures, "
        f"{report['local_matches']} local matches, mean correction {report['mean_correction']:.2f} m, "
        f"{report['seconds']:.1f} s{default})"
    )


def summary_line(written: Written) -> str:
    m, r = written.mapped, written.mapped.result
    counts = r.counts
    clearing = f" ({counts.misses} only clearing)" if counts.misses else ""
    line = (
        f"{m.path.name}: {m.label} {options_text(m.theory)}, {m.options.policy.describe()}, "
        f"pose {pose_text(m.extraction)}: {counts.used} readings used{clearing}, {counts.skipped} skipped, "
        f"{r.cells_touched} cells touched, {m.seconds_read + r.seconds:.2f} s"
    )
    if "metrics" in written.manifest:
        from ..evaluate import format_metrics

        line += "; " + format_metrics({k: math.nan if v is None else v for k, v in written.manifest["metrics"].items()})
    return line
