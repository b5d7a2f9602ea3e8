"""The command line: parses options, calls the library, turns errors into one line."""

from __future__ import annotations

import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import click

from . import __version__
from .constants import POSE_SOURCES
from .errors import GridmapError, InputError, ParameterError
from .grid import DEFAULT_RESOLUTION
from .models import FUSIONS, MAX_RANGE_MODES, MODELS

MOTIONS = ("tour", "wander", "teleop", "script")


def _error(message: str) -> None:
    click.echo(f"gridmap: error: {message}", err=True)


def warn(message: str) -> None:
    click.echo(f"gridmap: warning: {message}", err=True)


class GridmapGroup(click.Group):
    """Turns the library's errors and bad usage into one clear line and a non-zero exit."""

    def main(
        self,
        args: Any = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        try:
            status = super().main(args, prog_name, complete_var, False, **extra)
        except click.UsageError as exc:
            _error(f"{exc.format_message()} (see --help)")
            sys.exit(2)
        except click.ClickException as exc:
            _error(exc.format_message())
            sys.exit(exc.exit_code)
        except click.Abort:
            _error("interrupted")
            sys.exit(130)
        sys.exit(status if isinstance(status, int) else 0)

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except GridmapError as exc:
            _error(str(exc))
            ctx.exit(1)


@click.group(cls=GridmapGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="gridmap")
def main() -> None:
    """Occupancy grid maps from sonar recordings of a mobile robot."""


def _progress(length: int, label: str) -> Any:
    """click's progress bar on a terminal; a silent stand-in elsewhere."""
    return click.progressbar(length=length, label=label, file=sys.stderr, hidden=not sys.stderr.isatty())


# ---- record -------------------------------------------------------------------


def motion_options(f: Any) -> Any:
    for decorator in reversed(
        [
            click.option(
                "--world",
                default="default",
                show_default=True,
                help="'default' (the built-in apartment) or a world YAML file.",
            ),
            click.option(
                "--rig",
                "rig_path",
                type=click.Path(dir_okay=False, path_type=Path),
                help="Sonar rig YAML replacing the 12-sonar ring.",
            ),
            click.option(
                "--motion", type=click.Choice(MOTIONS), default="tour", show_default=True, help="How the robot moves."
            ),
            click.option(
                "--script",
                "script_path",
                type=click.Path(dir_okay=False, path_type=Path),
                help="Velocity script for --motion script.",
            ),
            click.option(
                "--steps",
                type=click.IntRange(min=1),
                default=500,
                show_default=True,
                help="Steps; each fires every sonar once.",
            ),
            click.option(
                "--period", type=click.FloatRange(min=0.05), default=1.0, show_default=True, help="Seconds per step."
            ),
            click.option("--seed", type=int, default=0, show_default=True, help="Seed of noise, slip and wander."),
        ]
    ):
        f = decorator(f)
    return f


def build_simulation(
    world: str, rig_path: Path | None, motion: str, script_path: Path | None, period: float, seed: int, stack: ExitStack
) -> Any:
    import numpy as np

    from .rig import default_rig, load_rig
    from .sim.motion import Tour, Wander, load_script
    from .sim.simulator import BODY_RADIUS, SimConfig, Simulator, world_start
    from .sim.teleop import Teleop
    from .world import load_world

    if script_path is not None and motion != "script":
        motion = "script" if motion == "tour" else motion
    if motion == "script" and script_path is None:
        raise InputError("--motion script needs --script PATH (a YAML list of {duration, v, w})")
    loaded_world = load_world(world)
    rig = load_rig(rig_path) if rig_path is not None else default_rig()
    start = world_start(loaded_world, BODY_RADIUS)
    mover: Any
    if motion == "tour":
        mover = Tour(loaded_world, start[:2], clearance=BODY_RADIUS + 0.13)
    elif motion == "wander":
        mover = Wander(np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2]))
    elif motion == "script":
        mover = load_script(script_path)  # type: ignore[arg-type]
    else:
        mover = stack.enter_context(Teleop())
    sim = Simulator(loaded_world, rig, mover, SimConfig(period=period, seed=seed), start=start)
    return sim, motion


@main.command()
@motion_options
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Recording to write [default: gridmap-MOTION-seedSEED.mcap].",
)
def record(
    world: str,
    rig_path: Path | None,
    motion: str,
    script_path: Path | None,
    steps: int,
    period: float,
    seed: int,
    output: Path | None,
) -> None:
    """Drive the simulated robot and record sonar and poses to MCAP (SAVE_DATA)."""
    from .recorder import record as run_record

    with ExitStack() as stack:
        sim, motion = build_simulation(world, rig_path, motion, script_path, period, seed, stack)
        output = output or Path(f"gridmap-{motion}-seed{seed}.mcap")
        with _progress(steps, "recording") as bar:
            summary = run_record(
                output,
                sim,
                steps,
                world_name=world if world == "default" else Path(world).name,
                motion=motion,
                on_step=lambda _step: bar.update(1),
            )
    counts = ", ".join(f"{topic} {n}" for topic, n in summary.messages.items())
    state = "interrupted, closed cleanly after" if summary.interrupted else "recorded"
    click.echo(
        f"{state} {summary.steps} steps ({summary.duration:.1f} s simulated, {summary.distance:.1f} m driven): "
        f"{sum(summary.messages.values())} messages ({counts}), {summary.size / 1e6:.2f} MB -> {summary.path}"
    )
    if summary.interrupted:
        sys.exit(130)


main.add_command(record, name="save-data")


# ---- info ---------------------------------------------------------------------


@main.command()
@click.argument("path", type=click.Path(path_type=Path))
def info(path: Path) -> None:
    """Describe a recording: duration, topics, sonar rig, pose sources, ground truth."""
    from .info import describe
    from .recording import read_recording

    recording = read_recording(path)
    for warning in recording.warnings:
        warn(warning)
    lines = describe(recording)
    click.echo("\n".join(line for line in lines if not line.startswith("warning: ")))


# ---- compute ------------------------------------------------------------------


MOUNTS_RIG_OPTION = click.option(
    "--rig", "rig_path", type=click.Path(dir_okay=False, path_type=Path), help="Sonar mounts YAML instead of TF."
)
GRID_OPTIONS = [
    click.option("--resolution", type=float, default=DEFAULT_RESOLUTION, show_default=True, help="Cell size, metres."),
    click.option(
        "--origin", type=(float, float), default=None, metavar="X Y", help="Lower-left corner of the grid, metres."
    ),
    click.option("--size", type=(int, int), default=None, metavar="ROWS COLS", help="Grid size in cells."),
]


def grid_options(f: Any) -> Any:
    """--rig for the mounts and the grid's resolution, origin and size."""
    for decorator in reversed([MOUNTS_RIG_OPTION, *GRID_OPTIONS]):
        f = decorator(f)
    return f


def model_options(f: Any, *, with_rig: bool = True) -> Any:
    decorators = [
        click.option("--model", type=click.Choice(MODELS), default="p1", show_default=True, help="Support shape."),
        click.option(
            "--fuse",
            type=click.Choice(tuple(FUSIONS)),
            help="bayes (probability) or min / product (fuzzy sets) [default: bayes; product for fuzzy].",
        ),
        click.option("--eps", type=float, help="Support uncertainty [default: the report's for the model and fusion]."),
        click.option("--delta", type=float, help="Half thickness of the echo band, metres [default: the report's]."),
        click.option(
            "--max-range",
            "max_range",
            type=click.Choice(MAX_RANGE_MODES),
            default="use",
            show_default=True,
            help="Max-range readings: use, only clear space (skip-occupied), or skip.",
        ),
        pose_option := click.option(
            "--pose",
            type=click.Choice(POSE_SOURCES),
            help="Pose source [default: a topic named like ground truth, else odometry, else any pose topic].",
        ),
        topic_option := click.option(
            "--pose-topic",
            help="Take the poses from this topic (Odometry, PoseStamped, PoseWithCovarianceStamped or JointState).",
        ),
        beam_option := click.option(
            "--beam-fov",
            type=click.FloatRange(min=0, min_open=True),
            help="Aperture of a LaserScan beam, degrees [default: the beam spacing].",
        ),
        rig_option := MOUNTS_RIG_OPTION,
        *GRID_OPTIONS,
    ]
    if not with_rig:
        # In `run` the rig, the pose topics and the sensors are the simulator's own.
        decorators = [d for d in decorators if d not in (rig_option, pose_option, topic_option, beam_option)]
        decorators.insert(
            0,
            click.option(
                "--pose",
                type=click.Choice(POSE_SOURCES),
                default="ground-truth",
                show_default=True,
                help="Pose source.",
            ),
        )
    for decorator in reversed(decorators):
        f = decorator(f)
    return f


def mapping_options(f: Any) -> Any:
    """The model and grid options without --rig: in `run` the rig is the simulated one."""
    return model_options(f, with_rig=False)


def truth_options(f: Any) -> Any:
    for decorator in reversed(
        [
            click.option(
                "--world",
                "truth_world",
                help="Ground truth: 'default' or a world YAML [default: the world attached to the recording].",
            ),
            click.option(
                "--truth",
                "truth_map",
                type=click.Path(dir_okay=False, path_type=Path),
                help="Ground truth: a map_server map YAML.",
            ),
            click.option(
                "--margin",
                type=click.FloatRange(0.0, 0.5, max_open=True),
                default=0.1,
                show_default=True,
                help="Cells are called occupied above 0.5 + margin and free below 0.5 - margin.",
            ),
        ]
    ):
        f = decorator(f)
    return f


def compute_options(
    model: str,
    fuse: str | None,
    eps: float | None,
    delta: float | None,
    max_range: str,
    pose: str | None,
    rig_path: Path | None,
    resolution: float,
    origin: tuple[float, float] | None,
    size: tuple[int, int] | None,
    ascii: bool = False,
    layers: str | None = None,
    pose_topic: str | None = None,
    beam_fov: float | None = None,
) -> Any:
    import math

    from .compute import ComputeOptions, GridOptions
    from .rig import load_rig

    options = ComputeOptions(
        model=model,
        fuse=fuse,
        eps=eps,
        delta=delta,
        max_range=max_range,
        pose=pose,
        grid=GridOptions(resolution=resolution, origin=origin, size=size),
        ascii=ascii,
        layers=tuple(name.strip() for name in layers.split(",") if name.strip()) if layers else None,
        rig=load_rig(rig_path) if rig_path is not None else None,
        pose_topic=pose_topic,
        beam_fov=math.radians(beam_fov) if beam_fov is not None else None,
    )
    options.sensor_model()  # refuse bad parameters before reading anything
    return options


@main.command()
@click.argument("paths", nargs=-1, type=click.Path(path_type=Path))
@model_options
@click.option(
    "-o",
    "--outdir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("maps"),
    show_default=True,
    help="Output folder.",
)
@click.option("--ascii", is_flag=True, help="Write PGM as ASCII (P2) instead of binary (P5).")
@click.option("--layers", help="Comma list of layers to write (occ, ept, score) [default: all of the model's].")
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

    from .batch import default_jobs, plan, run_jobs, summary_table
    from .compute import bundled_recording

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
        from .compute import map_recording, summary_line, write_maps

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


main.add_command(compute, name="compute-grid")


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

    from .evaluate import METRIC_NAMES, metrics, truth_from_map, truth_from_world
    from .io.maps import load_map
    from .recording import read_recording
    from .world import load_world, parse_world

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
    rows = []
    for path in paths:
        loaded = load_map(path, model=model, fuse=fuse)
        if truth_map is not None:
            truth = truth_from_map(truth_map, loaded.grid)
        elif truth_world is not None:
            truth = truth_from_world(load_world(truth_world), loaded.grid)
        else:
            source = Path(loaded.manifest["input"]) if loaded.manifest else None
            world_text = read_recording(source).world_text if source is not None and source.is_file() else None
            if world_text is None:
                raise InputError(
                    f"{path}: no ground truth (its recording has no world, or is not here); give --world or --truth"
                )
            truth = truth_from_world(parse_world(world_text, f"{source} (attached world)"), loaded.grid)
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
@click.option(
    "-o",
    "--outdir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("sweep"),
    show_default=True,
    help="Output folder.",
)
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
    from .batch import default_jobs
    from .compute import ComputeOptions, GridOptions
    from .rig import load_rig
    from .sweep import combinations, parse_list, run_sweep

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


# ---- import -------------------------------------------------------------------

IMPORT_FORMATS = ("auto", "bag", "carmen", "text")
CARMEN_WORDS = ("FLASER", "RLASER", "ROBOTLASER1", "ODOM", "PARAM", "SYNC", "TRUEPOS")


def _guess_format(src: Path) -> str:
    if src.is_dir() or src.suffix.lower() in (".bag", ".mcap"):
        return "bag"
    if src.suffix.lower() in (".clf", ".log", ".carmen"):
        return "carmen"
    try:
        with open(src, encoding="utf-8", errors="replace") as f:
            for line in f:
                word = line.split(maxsplit=1)[0] if line.strip() else ""
                if word and not word.startswith("#"):
                    return "carmen" if word in CARMEN_WORDS else "text"
    except OSError:
        pass
    return "text"


@main.command(name="import")
@click.argument("src", type=click.Path(path_type=Path))
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True, help="Recording to write (.mcap)."
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(IMPORT_FORMATS),
    default="auto",
    show_default=True,
    help="bag (ROS 1, rosbag2, MCAP), carmen or text; auto guesses from the name and the first line.",
)
@click.option(
    "--poses",
    "poses_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Text logs: a second file of t x y theta rows.",
)
@click.option(
    "--rig",
    "rig_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Sonar rig: the columns of a text log, or the mounts of a bag without TF.",
)
@click.option("--separator", help="Text logs: column separator [default: whitespace or commas].")
@click.option("--comment", default="#", show_default=True, help="Text logs: comment prefix.")
@click.option(
    "--length-scale",
    type=float,
    default=1.0,
    show_default=True,
    help="Text logs: metres per length unit (0.01 for cm).",
)
@click.option(
    "--angle-unit", type=click.Choice(["rad", "deg"]), default="rad", show_default=True, help="Text logs: angle unit."
)
@click.option(
    "--angle-scale",
    type=float,
    default=1.0,
    show_default=True,
    help="Text logs: extra factor on angles (0.001 for mrad).",
)
@click.option("--skip-bad-rows", is_flag=True, help="Skip malformed rows (and say how many) instead of stopping.")
@click.option(
    "--scan-max-range",
    type=float,
    default=81.0,
    show_default=True,
    help="CARMEN FLASER/RLASER: the laser's max range, metres.",
)
def import_(
    src: Path,
    output: Path,
    fmt: str,
    poses_path: Path | None,
    rig_path: Path | None,
    separator: str | None,
    comment: str,
    length_scale: float,
    angle_unit: str,
    angle_scale: float,
    skip_bad_rows: bool,
    scan_max_range: float,
) -> None:
    """Convert a ROS bag, rosbag2, foreign MCAP, CARMEN log or text table into a gridmap recording."""
    from .importers.common import RowPolicy, write_converted
    from .rig import default_rig, load_rig

    if not src.exists():
        raise InputError(f"not found: {src}")
    if output.resolve() == src.resolve():
        raise InputError("the output would overwrite the input; choose another -o")
    kind = _guess_format(src) if fmt == "auto" else fmt
    rig = load_rig(rig_path) if rig_path is not None else None
    policy = RowPolicy(skip_bad_rows=skip_bad_rows)
    if kind == "bag":
        from .importers.bags import read_bag

        converted = read_bag(src, rig=rig)
    elif kind == "carmen":
        from .importers.carmen import read_carmen

        converted = read_carmen(src, policy=policy, max_range=scan_max_range)
    else:
        from .importers.text import TextFormat, read_text

        text_format = TextFormat(
            separator=separator,
            comment=comment,
            length_scale=length_scale,
            angle_unit=angle_unit,
            angle_scale=angle_scale,
        )
        converted = read_text(src, rig=rig or default_rig(), fmt=text_format, policy=policy, poses=poses_path)
    if policy.skipped:
        warn(f"skipped {len(policy.skipped)} bad rows, first at {policy.skipped[0]}")
    counts = write_converted(converted, output)
    click.echo(f"imported {src} ({kind}): {'; '.join(converted.notes)}; {sum(counts.values())} messages -> {output}")


# ---- run ----------------------------------------------------------------------


@main.command()
@motion_options
@mapping_options
@click.option(
    "-o",
    "--outdir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("maps"),
    show_default=True,
    help="Output folder.",
)
@click.option(
    "--record", "record_path", type=click.Path(dir_okay=False, path_type=Path), help="Also save the run as a recording."
)
@click.option(
    "--snapshot-every",
    type=click.IntRange(min=0),
    default=0,
    help="Rewrite the PNG preview every N steps (0: only at the end).",
)
@click.option("--name", help="Stem of the map files [default: the recording's stem, else 'run'].")
@click.option("--ascii", is_flag=True, help="Write PGM as ASCII (P2) instead of binary (P5).")
@click.option("--layers", help="Comma list of layers to write (occ, ept, score).")
def run(
    world: str,
    rig_path: Path | None,
    motion: str,
    script_path: Path | None,
    steps: int,
    period: float,
    seed: int,
    outdir: Path,
    record_path: Path | None,
    snapshot_every: int,
    name: str | None,
    **kwargs: Any,
) -> None:
    """Drive the simulated robot and map online, step by step (DEFAULT mode)."""
    from .compute import summary_line, write_maps, write_preview
    from .online import OnlineMapper, run_online

    options = compute_options(rig_path=None, **kwargs)
    stem = name or (record_path.stem if record_path is not None else "run")
    with ExitStack() as stack:
        sim, motion = build_simulation(world, rig_path, motion, script_path, period, seed, stack)
        mapper = OnlineMapper(sim, options)
        with _progress(steps, "mapping online") as bar:
            summary = run_online(
                sim,
                steps,
                mapper,
                record_path=record_path,
                motion=motion,
                world_name=world if world == "default" else Path(world).name,
                on_step=lambda _step: bar.update(1),
                snapshot_every=snapshot_every,
                snapshot=lambda m, _done: write_preview(m.result(), m.model, outdir / f"{stem}.png"),
            )
    written = write_maps(mapper.mapped(record_path or Path(stem)), options, outdir, stem)
    state = "interrupted after" if summary.interrupted else "drove"
    saved = f"; recording -> {record_path}" if record_path is not None else ""
    click.echo(f"{state} {summary.steps} steps ({summary.duration:.1f} s simulated){saved}")
    click.echo(f"{summary_line(written)} -> {outdir / stem}.*")
    if summary.interrupted:
        sys.exit(130)


main.add_command(run, name="default")


if __name__ == "__main__":  # pragma: no cover
    main()
