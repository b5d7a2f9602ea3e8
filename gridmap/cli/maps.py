"""Commands that make and judge maps: compute (COMP_GRID_FROM_DATA), evaluate, sweep, models."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from ..app.columns import FORMATS as EVALUATE_FORMATS
from ..app.columns import SORT_KEYS as EVALUATE_SORT_KEYS
from ..constants import MAX_RANGE_MODES
from ..errors import InputError, ParameterError
from .group import Progress, _error, add_alias, main, note, sensor_messages, warn
from .options import (
    ASCII_OPTION,
    FORCE_OPTION,
    LAYERS_OPTION,
    OUTPUT_OPTIONS,
    POSE_TOPIC_OPTION,
    SLAM_OPTION,
    Finite,
    RegistryChoice,
    WholeNumber,
    compute_options,
    fusion_names,
    grid_options,
    model_names,
    model_options,
    outdir_option,
    pose_names,
    slam_options,
    truth_options,
)


def _outputs(f: Any) -> Any:
    for decorator in reversed([ASCII_OPTION, LAYERS_OPTION, *OUTPUT_OPTIONS, FORCE_OPTION]):
        f = decorator(f)
    return f


def _warn_options(options: Any) -> None:
    for text in options.theory().options.warnings():
        warn(text)


@main.command(short_help="Map recordings, files or folders (COMP_GRID_FROM_DATA).")
@click.argument("paths", nargs=-1, type=click.Path(path_type=Path))
@model_options
@outdir_option("maps")
@_outputs
@click.option(
    "--snapshot-every",
    type=WholeNumber(0, what="a number of scans (a whole number, 0 or more)"),
    default=0,
    help="With --mcap: the map as it grew, every N scans, in the MCAP [default: 0, only the end].",
)
@click.option(
    "-j",
    "--jobs",
    type=WholeNumber(1, 256, what="a number of jobs from 1 to 256"),
    help="Processes for a batch; for one long MCAP log, a time slice per process (order-free theories), "
    "else threads [default: the number of cores].",
)
@truth_options
@click.option(
    "--evaluate",
    is_flag=True,
    help="Score each map against ground truth (metrics in the manifest and summary, STEM.diff.png).",
)
@click.option("--follow-symlinks", is_flag=True, help="In folders, also map links that lead out of the folder.")
@click.option("--scheduler", help="Run on a Dask cluster: its address, or 'local' for a cluster on this machine.")
@click.option(
    "--split",
    type=WholeNumber(1, 4096, what="a number of slices from 1 to 4096"),
    help="With --scheduler: map one recording in N time slices.",
)
@click.option(
    "--shared-output", is_flag=True, help="With --scheduler: workers write into -o themselves (a shared filesystem)."
)
@click.option(
    "--ship-inputs",
    is_flag=True,
    help="With --scheduler: send the recordings' bytes to the workers (for workers that do not share this "
    "machine's files; by default they open them at the paths resolved here).",
)
def compute(
    paths: tuple[Path, ...],
    outdir: Path,
    jobs: int | None,
    evaluate: bool,
    truth_world: str | None,
    truth_map: Path | None,
    margin: float,
    ascii: bool,
    layers: str | None,
    fmt: str,
    mcap: bool,
    snapshot_every: int,
    force: bool,
    follow_symlinks: bool,
    scheduler: str | None,
    split: int | None,
    shared_output: bool,
    ship_inputs: bool,
    **kwargs: Any,
) -> None:
    """Map recordings (files or folders) with a sensor model (COMP_GRID_FROM_DATA).

    With no PATH, maps the bundled recording. Folders are searched recursively
    and their tree is mirrored under the output folder; a recording that fails
    does not stop the others, and the exit status says whether any failed.
    """
    from ..app.batch import default_jobs, plan, run_jobs
    from ..app.compute import bundled_recording

    if split is not None and scheduler is None:
        raise ParameterError("--split needs --scheduler (time slices run on a cluster's workers)")
    if shared_output and scheduler is None:
        raise ParameterError("--shared-output needs --scheduler")
    if ship_inputs and scheduler is None:
        raise ParameterError("--ship-inputs needs --scheduler")
    if snapshot_every and not mcap:
        raise ParameterError("--snapshot-every goes with --mcap (the snapshots are written into it)")
    workers = jobs or default_jobs()
    options = compute_options(
        ascii=ascii,
        layers=tuple(name.strip() for name in layers.split(",") if name.strip()) if layers else None,
        format=fmt,
        mcap=mcap,
        snapshot_every=snapshot_every,
        force=force,
        evaluate=evaluate,
        truth_world=truth_world,
        truth_map=truth_map,
        margin=margin,
        jobs=workers,
        **kwargs,
    )
    _warn_options(options)
    inputs = list(paths) if paths else [bundled_recording()]
    planned, notes = plan(inputs, outdir, follow_symlinks=follow_symlinks)
    for text in notes:
        note(text)
    if scheduler is not None:
        from ..app.cluster import run_on_cluster

        with Progress(len(planned) if split is None else split, "mapping") as bar:

            def done(outcome: Any) -> None:
                if split is None:  # a split run's bar moves per slice
                    bar.update(1)
                for warning in outcome.warnings:
                    bar.echo(f"gridmap: warning: {warning}", err=True)
                bar.echo(outcome.line if outcome.ok else f"gridmap: error: {outcome.line}", err=not outcome.ok)

            outcomes = run_on_cluster(
                scheduler,
                planned,
                options,
                split=split,
                shared_output=shared_output,
                ship_inputs=ship_inputs,
                workers=jobs,
                on_done=done,
                on_slice=lambda: bar.update(1),
            )
        if split is not None and not outcomes[0].ok:
            raise InputError(outcomes[0].line.removeprefix("gridmap: error: "))
        _report(outcomes, notes, echoed=True)
        return
    if len(planned) == 1 and not notes:
        # One recording: its errors are the command's errors.
        from ..app.compute import map_recording
        from ..app.slices import local_slices, map_in_slices
        from ..app.written import check_overwrite, summary_line, write_maps

        job = planned[0]
        windows = local_slices(job.path, options)
        replaced = None
        search = _SearchBar(int(options.theory().options.as_dict().get("iterations", 0)))
        try:
            if windows:  # a long log: its time slices decoded in processes of their own
                replaced = check_overwrite(job.outdir, job.path.stem, options.theory(), options)  # before the work
                with Progress(len(windows), "mapping") as bar:
                    mapped = map_in_slices(job.path, options, windows, on_slice=lambda: bar.update(1))
            else:
                with Progress(sensor_messages(job.path), "reading") as bar:
                    mapped = map_recording(
                        job.path, options, on_progress=lambda done, _total: bar.to(done), on_iteration=search
                    )
        finally:
            search.close()
        written = write_maps(mapped, job.outdir, replaced=replaced)
        for warning in mapped.extraction.warnings:
            warn(warning)
        sliced = f" ({len(windows)} slices in {len(windows)} processes)" if windows else ""
        click.echo(f"{summary_line(written)}{sliced} -> {job.outdir / written.stem}.*")
        return
    outcomes = []
    with Progress(len(planned), "mapping") as bar:
        for outcome in run_jobs(planned, options, workers):
            outcomes.append(outcome)
            bar.update(1)
            for warning in outcome.warnings:
                bar.echo(f"gridmap: warning: {warning}", err=True)
            bar.echo(outcome.line if outcome.ok else f"gridmap: error: {outcome.line}", err=not outcome.ok)
    _report(outcomes, notes, echoed=True)


class _SearchBar:
    """A second bar, over the iterations of a theory that searches for its map, opened when the
    search starts (after the reading bar has closed)."""

    def __init__(self, iterations: int) -> None:
        self.iterations = iterations
        self.bar: Progress | None = None

    def __call__(self, iteration: int, _log_posterior: float) -> None:
        if self.bar is None:
            self.bar = Progress(self.iterations, "searching").__enter__()
        self.bar.to(iteration)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


def _report(outcomes: list[Any], notes: list[str], *, echoed: bool = False) -> None:
    from ..app.batch import summary_table

    if not echoed:
        for outcome in outcomes:
            for warning in outcome.warnings:
                warn(warning)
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


@main.command(short_help="Score written maps, or corrected paths, against the truth.")
@click.argument("maps", nargs=-1, required=True, type=click.Path(path_type=Path))
@truth_options
@click.option("--model", type=RegistryChoice(model_names), help="How to read a map that has no manifest.")
@click.option("--fuse", type=RegistryChoice(fusion_names), help="Fusion of a map that has no manifest.")
@click.option(
    "--trajectory",
    is_flag=True,
    help="Score trajectories instead (STEM.tum of --pose slam, or TUM files): ATE and RPE, as evo computes them.",
)
@click.option(
    "--reference",
    type=click.Path(dir_okay=False, path_type=Path),
    help="With --trajectory: the reference, a TUM file [default: the ground truth of the map's recording].",
)
@click.option(
    "--delta",
    type=Finite(0.0, lo_open=True),
    default=1.0,
    show_default=True,
    help="With --trajectory: metres of reference path between the poses the RPE compares.",
)
@click.option(
    "--sort",
    "sort_key",
    type=click.Choice(EVALUATE_SORT_KEYS),
    default="f1",
    show_default=True,
    help="The metric the maps are sorted by, best first ('map': by name).",
)
@click.option(
    "--format",
    "table_format",
    type=click.Choice(EVALUATE_FORMATS),
    default="table",
    show_default=True,
    help="How the metrics are printed: a table (theories as model/fusion), or CSV, JSON, Markdown (full theories).",
)
def evaluate(
    maps: tuple[Path, ...],
    truth_world: str | None,
    truth_map: Path | None,
    margin: float,
    model: str | None,
    fuse: str | None,
    trajectory: bool,
    reference: Path | None,
    delta: float,
    sort_key: str,
    table_format: str,
) -> None:
    """Score maps already written against ground truth: a metrics table.

    MAPS are manifests (STEM.json), map YAMLs or layer images, or folders of
    them. The truth is --truth, else --world, else the world attached to each
    map's input recording. With --trajectory, MAPS are map sets made with
    --pose slam (their STEM.tum, and the odometry it corrected) or TUM files,
    scored against --reference or the recording's ground-truth topic.
    """
    from ..app.evaluate import evaluate_maps, evaluate_trajectories, render, sort_rows, track_table
    from ..app.options import ComputeOptions

    if trajectory:
        click.echo("\n".join(track_table(evaluate_trajectories(maps, reference=reference, delta=delta))))
        return
    if reference is not None:
        raise ParameterError("--reference goes with --trajectory")
    options = ComputeOptions(truth_world=truth_world, truth_map=truth_map, margin=margin)
    rows = evaluate_maps(maps, options, model=model, fuse=fuse)
    click.echo(render(sort_rows(rows, sort_key), table_format))


# ---- sweep --------------------------------------------------------------------


@main.command(short_help="Map one recording with every combination of parameters.")
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--model", "models", default="p1", show_default=True, help="Comma list of models.")
@click.option("--fuse", "fuses", help="Comma list of fusions [default: each model's].")
@click.option("--eps", "eps_list", help="Comma list of eps values [default: each model's].")
@click.option("--delta", "delta_list", help="Comma list of delta values, metres [default: each model's].")
@click.option(
    "--max-range",
    "max_ranges",
    help=f"Comma list of {', '.join(MAX_RANGE_MODES)} [default: each model's: skip, use for forward].",
)
@click.option("--clear-range", "clear_range", type=float, help="For --max-range clear: clear this far, metres.")
@click.option("--range-cap", "range_cap", type=float, help="Ranges beyond this are max-range readings at the cap.")
@click.option(
    "--pose",
    "poses",
    default="auto",
    show_default=True,
    help="Comma list of pose sources (ground-truth, odom, encoders, slam; auto: as compute chooses).",
)
@POSE_TOPIC_OPTION
@SLAM_OPTION
@grid_options
@outdir_option("sweep")
@FORCE_OPTION
@click.option(
    "-j",
    "--jobs",
    type=WholeNumber(1, 256, what="a number of jobs from 1 to 256"),
    help="Maps computed in parallel [default: the number of cores].",
)
@click.option("--scheduler", help="Run the combinations on a Dask cluster: its address, or 'local'.")
@click.option("--shared-output", is_flag=True, help="With --scheduler: workers write into -o themselves.")
@truth_options
def sweep(
    recording: Path,
    models: str,
    fuses: str | None,
    eps_list: str | None,
    delta_list: str | None,
    max_ranges: str | None,
    clear_range: float | None,
    range_cap: float | None,
    poses: str,
    pose_topic: str | None,
    slam_sets: tuple[str, ...],
    rig_path: Path | None,
    resolution: float,
    origin: tuple[float, float] | None,
    size: tuple[int, int] | None,
    outdir: Path,
    force: bool,
    jobs: int | None,
    scheduler: str | None,
    shared_output: bool,
    truth_world: str | None,
    truth_map: Path | None,
    margin: float,
) -> None:
    """Map one recording with every combination of the listed models and parameters.

    Writes each map as `compute` does, plus contact-sheet.png (the maps in a
    labelled grid) and sweep.csv (one row per combination) in the output folder.
    """
    from ..app.batch import default_jobs
    from ..app.options import ComputeOptions, GridOptions
    from ..app.sweep import check_earlier_sweep, combinations, parse_list, run_sweep
    from ..engine.policy import ReadingPolicy
    from ..rig import load_rig

    if shared_output and scheduler is None:
        raise ParameterError("--shared-output needs --scheduler")

    def choice(allowed: tuple[str, ...], option: str) -> Any:
        def convert(item: str) -> str:
            if item not in allowed:
                raise ParameterError(f"{option}: {item[:40]!r} is not one of {', '.join(allowed)}")
            return item

        return convert

    modes = parse_list(max_ranges, choice(MAX_RANGE_MODES, "--max-range"), "--max-range")
    if clear_range is not None and max_ranges is None:
        modes = ["clear"]
    if clear_range is not None and "clear" not in modes:
        raise ParameterError("--clear-range applies to --max-range clear only")
    combos, refused = combinations(
        parse_list(models, choice(tuple(model_names()), "--model"), "--model"),
        parse_list(fuses, choice(tuple(fusion_names()), "--fuse"), "--fuse"),
        parse_list(eps_list, float, "--eps"),
        parse_list(delta_list, float, "--delta"),
        modes,
        parse_list(poses, choice((*pose_names(), "auto"), "--pose"), "--pose"),
    )
    for text in refused:
        note(f"skipping {text}")
    if not combos:
        raise ParameterError("no valid combination of the listed models and parameters")
    base = ComputeOptions(
        grid=GridOptions(resolution=resolution, origin=origin, size=size),
        policy=ReadingPolicy("clear" if clear_range is not None else modes[0] or "skip", clear_range, range_cap),
        pose_topic=pose_topic,
        slam=slam_options(slam_sets),
        rig=load_rig(rig_path) if rig_path is not None else None,
        truth_world=truth_world,
        truth_map=truth_map,
        margin=margin,
        force=force,
    )
    check_earlier_sweep(outdir, recording, combos, force=force)
    with Progress(len(combos), "sweeping") as bar:
        if scheduler is not None:
            from ..app.cluster import sweep_on_cluster

            result = sweep_on_cluster(
                scheduler,
                recording,
                combos,
                refused,
                base,
                outdir,
                shared_output=shared_output,
                on_done=lambda _r: bar.update(1),
            )
        else:
            result = run_sweep(
                recording, combos, refused, base, outdir, jobs or default_jobs(), on_done=lambda _r: bar.update(1)
            )
    for row in result.rows:
        scored = f", AUC {row['auc']:.3f}, F1 {row['f1']:.3f}" if "auc" in row else ""
        click.echo(
            f"{row['stem']}: {row['readings_used']} readings used, {row['cells_touched']} cells touched, "
            f"{row['seconds']:.2f} s{scored}"
        )
    count = f"{len(result.rows)} map{'' if len(result.rows) == 1 else 's'}"
    click.echo(f"{count} -> {outdir}; contact sheet {result.sheet}; table {result.table}")


# ---- models -----------------------------------------------------------------------


@main.command(short_help="List every theory and fusion with its parameters.")
def models() -> None:
    """List every theory and fusion, their parameters with defaults and bounds, layers and sources."""
    from ..app.models import describe_theories

    click.echo("\n".join(describe_theories()))
