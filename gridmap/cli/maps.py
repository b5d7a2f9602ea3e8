"""Commands that make and judge maps: compute (COMP_GRID_FROM_DATA), evaluate, sweep."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from ..constants import POSE_SOURCES
from ..errors import InputError, ParameterError
from ..models import FUSIONS, MAX_RANGE_MODES, MODELS
from . import _error, _progress, add_alias, main, warn
from .options import (
    ASCII_OPTION,
    LAYERS_OPTION,
    compute_options,
    grid_options,
    model_options,
    outdir_option,
    truth_options,
)


@main.command()
@click.argument("paths", nargs=-1, type=click.Path(path_type=Path))
@model_options
@outdir_option("maps")
@ASCII_OPTION
@LAYERS_OPTION
@click.option(
    "-j",
    "--jobs",
    type=click.IntRange(min=1),
    help="Recordings mapped in parallel, in processes [default: the number of cores].",
)
@truth_options
@click.option(
    "--evaluate",
    is_flag=True,
    help="Score each map against ground truth (metrics in the manifest and summary, STEM.diff.png).",
)
def compute(
    paths: tuple[Path, ...],
    outdir: Path,
    jobs: int | None,
    evaluate: bool,
    truth_world: str | None,
    truth_map: Path | None,
    margin: float,
    **kwargs: Any,
) -> None:
    """Map recordings (files or folders) with a sensor model (COMP_GRID_FROM_DATA).

    With no PATH, maps the bundled recording. Folders are searched recursively
    and their tree is mirrored under the output folder; a recording that fails
    does not stop the others, and the exit status says whether any failed.
    """
    from dataclasses import replace

    from ..batch import default_jobs, plan, run_jobs, summary_table
    from ..compute import bundled_recording

    options = replace(
        compute_options(**kwargs),
        evaluate=evaluate or truth_world is not None or truth_map is not None,
        truth_world=truth_world,
        truth_map=truth_map,
        margin=margin,
    )
    inputs = list(paths) if paths else [bundled_recording()]
    planned, notes = plan(inputs, outdir)
    for note in notes:
        click.echo(f"gridmap: note: {note}", err=True)
    if len(planned) == 1 and not notes:
        # One recording: its errors are the command's errors.
        from ..compute import map_recording, summary_line, write_maps

        mapped = map_recording(planned[0].path, options)
        for warning in mapped.extraction.warnings:
            warn(warning)
        written = write_maps(mapped, options, planned[0].outdir)
        click.echo(f"{summary_line(written)} -> {planned[0].outdir / written.stem}.*")
        return
    outcomes = []
    with _progress(len(planned), "mapping") as bar:
        for outcome in run_jobs(planned, options, jobs or default_jobs()):
            outcomes.append(outcome)
            bar.update(1)
            if outcome.ok:
                click.echo(outcome.line)
            else:
                _error(outcome.line)
    click.echo("\n".join(summary_table(outcomes, notes)))
    failed = sum(not o.ok for o in outcomes)
    if failed:
        _error(f"{failed} of {len(outcomes)} recordings failed")
        sys.exit(1)


add_alias(compute, "compute-grid")


# ---- evaluate -----------------------------------------------------------------


@main.command()
@click.argument("maps", nargs=-1, required=True, type=click.Path(path_type=Path))
@truth_options
@click.option("--model", type=click.Choice(MODELS), help="How to read a map that has no manifest.")
@click.option("--fuse", type=click.Choice(tuple(FUSIONS)), help="Fusion of a map that has no manifest.")
def evaluate(
    maps: tuple[Path, ...],
    truth_world: str | None,
    truth_map: Path | None,
    margin: float,
    model: str | None,
    fuse: str | None,
) -> None:
    """Score maps already written against ground truth: a metrics table.

    MAPS are manifests (STEM.json), map YAMLs or layer images, or folders of
    them. The truth is --truth, else --world, else the world attached to each
    map's input recording.
    """
    import math

    from ..compute import ComputeOptions, truth_for
    from ..evaluate import METRIC_NAMES, metrics
    from ..io.maps import load_map
    from ..recording import read_recording

    paths: list[Path] = []
    for path in maps:
        if path.is_dir():
            found = sorted(path.rglob("*.json")) or sorted(path.rglob("*.yaml"))
            if not found:
                raise InputError(f"no maps (*.json manifests or *.yaml) in folder {path}")
            paths.extend(found)
        elif path.exists():
            paths.append(path)
        else:
            raise InputError(f"map not found: {path}")
    truth_options = ComputeOptions(truth_world=truth_world, truth_map=truth_map)
    rows = []
    for path in paths:
        loaded = load_map(path, model=model, fuse=fuse)
        world_text = None
        if truth_map is None and truth_world is None:
            source = Path(loaded.manifest["input"]) if loaded.manifest else None
            world_text = read_recording(source).world_text if source is not None and source.is_file() else None
            if world_text is None:
                raise InputError(
                    f"{path}: no ground truth (its recording has no world, or is not here); give --world or --truth"
                )
        truth = truth_for(
            loaded.grid, truth_options, world_text, loaded.manifest["input"] if loaded.manifest else str(path)
        )
        rows.append((loaded.name, loaded.label, metrics(loaded.score, loaded.observed, truth, margin=margin)))
    width = max(len(r[0]) for r in rows)
    header = f"{'map':{width}s}  {'model':16s} " + " ".join(
        f"{m:>9s}" for m in ("auc", "precision", "recall", "f1", "free_acc", "coverage", "brier", "map_score")
    )
    click.echo(header)
    for name, label, values in rows:
        cells = [values[m] for m in METRIC_NAMES if m != "map_score_per_cell"]
        click.echo(
            f"{name:{width}s}  {label:16s} "
            + " ".join(
                "      n/a" if math.isnan(v) else (f"{v:9.0f}" if i == 7 else f"{v:9.3f}") for i, v in enumerate(cells)
            )
        )


# ---- sweep --------------------------------------------------------------------


@main.command()
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--model", "models", default="p1", show_default=True, help="Comma list of models.")
@click.option("--fuse", "fuses", help="Comma list of fusions [default: each model's].")
@click.option("--eps", "eps_list", help="Comma list of eps values [default: the report's].")
@click.option("--delta", "delta_list", help="Comma list of delta values, metres [default: the report's].")
@click.option(
    "--max-range", "max_ranges", default="use", show_default=True, help="Comma list of use, skip-occupied, skip."
)
@click.option(
    "--pose",
    "poses",
    default="auto",
    show_default=True,
    help="Comma list of pose sources (ground-truth, odom, encoders; auto: as compute chooses).",
)
@grid_options
@outdir_option("sweep")
@click.option(
    "-j", "--jobs", type=click.IntRange(min=1), help="Maps computed in parallel [default: the number of cores]."
)
@truth_options
def sweep(
    recording: Path,
    models: str,
    fuses: str | None,
    eps_list: str | None,
    delta_list: str | None,
    max_ranges: str,
    poses: str,
    rig_path: Path | None,
    resolution: float,
    origin: tuple[float, float] | None,
    size: tuple[int, int] | None,
    outdir: Path,
    jobs: int | None,
    truth_world: str | None,
    truth_map: Path | None,
    margin: float,
) -> None:
    """Map one recording with every combination of the listed models and parameters.

    Writes each map as `compute` does, plus contact-sheet.png (the maps in a
    labelled grid) and sweep.csv (one row per combination) in the output folder.
    """
    from ..batch import default_jobs
    from ..compute import ComputeOptions, GridOptions
    from ..rig import load_rig
    from ..sweep import combinations, parse_list, run_sweep

    def choice(allowed: tuple[str, ...], option: str) -> Any:
        def convert(item: str) -> str:
            if item not in allowed:
                raise ParameterError(f"{option}: {item!r} is not one of {', '.join(allowed)}")
            return item

        return convert

    combos, refused = combinations(
        parse_list(models, choice(MODELS, "--model"), "--model"),
        parse_list(fuses, choice(tuple(FUSIONS), "--fuse"), "--fuse"),
        parse_list(eps_list, float, "--eps"),
        parse_list(delta_list, float, "--delta"),
        parse_list(max_ranges, choice(MAX_RANGE_MODES, "--max-range"), "--max-range"),
        parse_list(poses, choice((*POSE_SOURCES, "auto"), "--pose"), "--pose"),
    )
    for note in refused:
        click.echo(f"gridmap: note: skipping {note}", err=True)
    if not combos:
        raise ParameterError("no valid combination of the listed models and parameters")
    base = ComputeOptions(
        grid=GridOptions(resolution=resolution, origin=origin, size=size),
        rig=load_rig(rig_path) if rig_path is not None else None,
        truth_world=truth_world,
        truth_map=truth_map,
        margin=margin,
    )
    with _progress(len(combos), "sweeping") as bar:
        result = run_sweep(
            recording, combos, refused, base, outdir, jobs or default_jobs(), on_done=lambda _r: bar.update(1)
        )
    for row in result.rows:
        scored = f", AUC {row['auc']:.3f}, F1 {row['f1']:.3f}" if "auc" in row else ""
        click.echo(
            f"{row['stem']}: {row['readings_used']} readings used, {row['cells_touched']} cells touched, "
            f"{row['seconds']:.2f} s{scored}"
        )
    click.echo(f"{len(result.rows)} maps -> {outdir}; contact sheet {result.sheet}; table {result.table}")
