"""Commands that drive the simulated robot: record (SAVE_DATA) and run (DEFAULT)."""

from __future__ import annotations

import sys
from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path
from typing import Any

import click

from ..errors import InputError
from . import _progress, add_alias, main
from .options import (
    ASCII_OPTION,
    LAYERS_OPTION,
    MARGIN_OPTION,
    compute_options,
    mapping_options,
    motion_options,
    outdir_option,
)


def build_simulation(
    world: str, rig_path: Path | None, motion: str, script_path: Path | None, period: float, seed: int, stack: ExitStack
) -> Any:
    import numpy as np

    from ..rig import default_rig, load_rig
    from ..sim.motion import Tour, Wander, load_script
    from ..sim.simulator import BODY_RADIUS, SimConfig, Simulator, world_start
    from ..sim.teleop import Teleop
    from ..world import load_world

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
    from ..recorder import record as run_record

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


add_alias(record, "save-data")


@main.command()
@motion_options
@mapping_options
@outdir_option("maps")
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
@ASCII_OPTION
@LAYERS_OPTION
@click.option("--evaluate", is_flag=True, help="Score the map against the simulated world (metrics, STEM.diff.png).")
@MARGIN_OPTION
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
    evaluate: bool,
    margin: float,
    **kwargs: Any,
) -> None:
    """Drive the simulated robot and map online, step by step (DEFAULT mode)."""
    from ..compute import summary_line, write_maps, write_preview
    from ..online import OnlineMapper, run_online

    options = replace(compute_options(rig_path=None, **kwargs), evaluate=evaluate, margin=margin)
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


add_alias(run, "default")
