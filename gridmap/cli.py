"""The command line: parses options, calls the library, turns errors into one line."""

from __future__ import annotations

import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import click

from . import __version__
from .constants import POSE_SOURCES
from .errors import GridmapError, InputError
from .grid import DEFAULT_RESOLUTION
from .models import FUSIONS, MAX_RANGE_MODES, MODELS

MOTIONS = ("tour", "wander", "teleop", "script")


def _error(message: str) -> None:
    click.echo(f"gridmap: error: {message}", err=True)


def warn(message: str) -> None:
    click.echo(f"gridmap: warning: {message}", err=True)


class GridmapGroup(click.Group):
    """Turns the library's errors and bad usage into one clear line and a non-zero exit."""

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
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
    for decorator in reversed([
        click.option("--world", default="default", show_default=True, help="'default' (the built-in apartment) or a world YAML file."),
        click.option("--rig", "rig_path", type=click.Path(dir_okay=False, path_type=Path), help="Sonar rig YAML replacing the 12-sonar ring."),
        click.option("--motion", type=click.Choice(MOTIONS), default="tour", show_default=True, help="How the robot moves."),
        click.option("--script", "script_path", type=click.Path(dir_okay=False, path_type=Path), help="Velocity script for --motion script."),
        click.option("--steps", type=click.IntRange(min=1), default=500, show_default=True, help="Steps; each fires every sonar once."),
        click.option("--period", type=click.FloatRange(min=0.05), default=1.0, show_default=True, help="Seconds per step."),
        click.option("--seed", type=int, default=0, show_default=True, help="Seed of noise, slip and wander."),
    ]):
        f = decorator(f)
    return f


def build_simulation(world: str, rig_path: Path | None, motion: str, script_path: Path | None, period: float, seed: int,
                     stack: ExitStack) -> Any:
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
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), help="Recording to write [default: gridmap-MOTION-seedSEED.mcap].")
def record(world: str, rig_path: Path | None, motion: str, script_path: Path | None, steps: int, period: float, seed: int,
           output: Path | None) -> None:
    """Drive the simulated robot and record sonar and poses to MCAP (SAVE_DATA)."""
    from .recorder import record as run_record

    with ExitStack() as stack:
        sim, motion = build_simulation(world, rig_path, motion, script_path, period, seed, stack)
        output = output or Path(f"gridmap-{motion}-seed{seed}.mcap")
        with _progress(steps, "recording") as bar:
            summary = run_record(output, sim, steps, world_name=world if world == "default" else Path(world).name,
                                 motion=motion, on_step=lambda _step: bar.update(1))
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

def model_options(f: Any) -> Any:
    for decorator in reversed([
        click.option("--model", type=click.Choice(MODELS), default="p1", show_default=True, help="Support shape."),
        click.option("--fuse", type=click.Choice(tuple(FUSIONS)), help="bayes (probability) or min / product (fuzzy sets) [default: bayes; product for fuzzy]."),
        click.option("--eps", type=float, help="Support uncertainty [default: the report's for the model and fusion]."),
        click.option("--delta", type=float, help="Half thickness of the echo band, metres [default: the report's]."),
        click.option("--max-range", "max_range", type=click.Choice(MAX_RANGE_MODES), default="use", show_default=True,
                     help="Max-range readings: use, only clear space (skip-occupied), or skip."),
        click.option("--pose", type=click.Choice(POSE_SOURCES), default="ground-truth", show_default=True, help="Pose source."),
        click.option("--rig", "rig_path", type=click.Path(dir_okay=False, path_type=Path), help="Sonar mounts YAML instead of TF."),
        click.option("--resolution", type=float, default=DEFAULT_RESOLUTION, show_default=True, help="Cell size, metres."),
        click.option("--origin", type=(float, float), default=None, metavar="X Y", help="Lower-left corner of the grid, metres."),
        click.option("--size", type=(int, int), default=None, metavar="ROWS COLS", help="Grid size in cells."),
    ]):
        f = decorator(f)
    return f


def compute_options(model: str, fuse: str | None, eps: float | None, delta: float | None, max_range: str, pose: str,
                    rig_path: Path | None, resolution: float, origin: tuple[float, float] | None,
                    size: tuple[int, int] | None, ascii: bool = False, layers: str | None = None) -> Any:
    from .compute import ComputeOptions, GridOptions
    from .rig import load_rig

    options = ComputeOptions(
        model=model, fuse=fuse, eps=eps, delta=delta, max_range=max_range, pose=pose,
        grid=GridOptions(resolution=resolution, origin=origin, size=size), ascii=ascii,
        layers=tuple(name.strip() for name in layers.split(",") if name.strip()) if layers else None,
        rig=load_rig(rig_path) if rig_path is not None else None,
    )
    options.sensor_model()  # refuse bad parameters before reading anything
    return options


@main.command()
@click.argument("paths", nargs=-1, type=click.Path(path_type=Path))
@model_options
@click.option("-o", "--outdir", type=click.Path(file_okay=False, path_type=Path), default=Path("maps"), show_default=True, help="Output folder.")
@click.option("--ascii", is_flag=True, help="Write PGM as ASCII (P2) instead of binary (P5).")
@click.option("--layers", help="Comma list of layers to write (occ, ept, score) [default: all of the model's].")
def compute(paths: tuple[Path, ...], outdir: Path, **kwargs: Any) -> None:
    """Map recordings (files or folders) with a sensor model (COMP_GRID_FROM_DATA).

    With no PATH, maps the bundled recording.
    """
    from .compute import bundled_recording, find_recordings, map_recording, summary_line, write_maps

    options = compute_options(**kwargs)
    recordings = find_recordings(list(paths)) if paths else [bundled_recording()]
    with _progress(len(recordings), "mapping") as bar:
        for path in recordings:
            mapped = map_recording(path, options)
            for warning in mapped.extraction.warnings:
                warn(warning)
            written = write_maps(mapped, options, outdir)
            bar.update(1)
            click.echo(f"{summary_line(written)} -> {outdir / written.stem}.*")


main.add_command(compute, name="compute-grid")


if __name__ == "__main__":  # pragma: no cover
    main()
