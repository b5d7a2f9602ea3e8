"""Commands that drive the simulated robot: record (SAVE_DATA) and run (DEFAULT)."""

from __future__ import annotations

import sys
import tempfile
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import click

from ..errors import InputError, ParameterError
from .group import Progress, add_alias, main, sensor_messages, warn
from .options import (
    ASCII_OPTION,
    FORCE_OPTION,
    LAYERS_OPTION,
    MARGIN_OPTION,
    REPLACE_OPTION,
    WholeNumber,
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
    from ..sim.simulator import BODY_RADIUS, TOUR_CLEARANCE, SimConfig, Simulator, world_start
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
        mover = Tour(loaded_world, start[:2], clearance=TOUR_CLEARANCE)
    elif motion == "wander":
        mover = Wander(np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2]))
    elif motion == "script":
        mover = load_script(script_path)  # type: ignore[arg-type]
    else:
        mover = stack.enter_context(Teleop())
    sim = Simulator(loaded_world, rig, mover, SimConfig(period=period, seed=seed), start=start)
    return sim, motion


@main.command(name="world", short_help="Write the floor plan generated from a seed as world YAML.")
@click.argument("seed", type=WholeNumber(0, 2**63 - 1, what="a seed (a whole number, 0 or more)"))
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False, path_type=Path), help="World YAML to write [default: print it]."
)
@REPLACE_OPTION
def world_command(seed: int, output: Path | None, force: bool) -> None:
    """The floor plan generated from SEED, as world YAML: what `--world random:SEED` drives through,
    kept to edit or to pass on."""
    from ..io.atomic import write_atomic
    from ..worldgen import generate

    floor = generate(seed)
    if output is None:
        click.echo(floor.text, nl=False)
        return
    if output.exists() and not force:
        raise InputError(f"{output} already exists; give --force to replace it, or choose another -o")
    blocker = next((p for p in output.parents if p.exists()), None)
    if blocker is not None and not blocker.is_dir():
        raise InputError(f"cannot write {output}: {blocker} is a file, not a folder")
    try:
        write_atomic(output, floor.text.encode())
    except OSError as exc:  # a file where a folder should be, a read-only folder, a full disk
        raise InputError(f"cannot write {output}: {exc.strerror or exc}") from None
    click.echo(f"random:{seed}: {floor.summary} -> {output}")


def writable_folder(folder: Path) -> None:
    """Make ``folder`` if missing and check a file can be written there; one line if not."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".gridmap-check-"):
            pass
    except OSError as exc:
        raise InputError(f"cannot write to {folder}: {exc.strerror or exc}") from None


def world_stem(world: str) -> str:
    """The world's name as a file name takes it: ``random:7`` -> ``random-7``, ``floors/a.yaml`` -> ``a``."""
    label = world_label(world)
    stem = Path(label).stem if label.endswith((".yaml", ".yml")) else label
    return "".join(c if c.isalnum() or c in "-_." else "-" for c in stem) or "world"


def world_label(world: str) -> str:
    return world if "/" not in world and not world.endswith((".yaml", ".yml")) else Path(world).name


@main.command(short_help="Drive the simulated robot and record to MCAP (SAVE_DATA).")
@motion_options
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Recording to write [default: gridmap-WORLD-MOTION-seedSEED.mcap]; its folder is made if missing.",
)
@REPLACE_OPTION
def record(
    world: str,
    rig_path: Path | None,
    motion: str,
    script_path: Path | None,
    steps: int,
    period: float,
    seed: int,
    output: Path | None,
    force: bool,
) -> None:
    """Drive the simulated robot and record sonar and poses to MCAP (SAVE_DATA)."""
    from ..app.record import record as run_record
    from ..recording.writer import check_output

    with ExitStack() as stack:
        sim, motion = build_simulation(world, rig_path, motion, script_path, period, seed, stack)
        output = output or Path(f"gridmap-{world_stem(world)}-{motion}-seed{seed}.mcap")
        check_output(output, force=force)
        with Progress(steps, "recording") as bar:
            summary = run_record(
                output,
                sim,
                steps,
                world_name=world_label(world),
                motion=motion,
                force=force,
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


@main.command(short_help="Drive the simulated robot and map online (DEFAULT).")
@motion_options
@mapping_options
@outdir_option("maps")
@click.option(
    "--record", "record_path", type=click.Path(dir_okay=False, path_type=Path), help="Also save the run as a recording."
)
@click.option(
    "--snapshot-every",
    type=WholeNumber(0, what="a number of steps (a whole number, 0 or more)"),
    default=0,
    help="Every N steps: rewrite the PNG preview, and with --mcap add the map so far to the MCAP.",
)
@click.option("--name", help="Stem of the map files (a file name) [default: the recording's stem, else 'run'].")
@ASCII_OPTION
@LAYERS_OPTION
@click.option("--mcap", is_flag=True, help="Also write STEM.map.mcap: the map on /map and the poses on /path.")
@FORCE_OPTION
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
    ascii: bool,
    layers: str | None,
    mcap: bool,
    force: bool,
    evaluate: bool,
    margin: float,
    **kwargs: Any,
) -> None:
    """Drive the simulated robot and map online, step by step (DEFAULT mode)."""
    from ..app.compute import map_recording
    from ..app.online import OnlineMapper, run_online
    from ..app.written import check_overwrite, summary_line, write_maps
    from ..io.atomic import write_atomic
    from ..io.png import map_png
    from ..recording.writer import check_output

    if name is not None and (not name or "/" in name or "\\" in name or name in (".", "..") or name.startswith(".")):
        raise ParameterError(f"--name must be a file name without folders, got {name[:60]!r}")
    options = compute_options(
        ascii=ascii,
        layers=tuple(n.strip() for n in layers.split(",") if n.strip()) if layers else None,
        mcap=mcap,
        snapshot_every=snapshot_every if mcap else 0,
        force=force,
        evaluate=evaluate,
        margin=margin,
        **kwargs,
    )
    for text in options.theory().options.warnings():
        warn(text)
    stem = name or (record_path.stem if record_path is not None else "run")
    if record_path is not None:
        check_output(record_path, force=force)
    replaced = check_overwrite(outdir, stem, options.theory(), options)  # before snapshots write the PNG
    snapshots: list[Any] = []

    if snapshot_every:
        writable_folder(outdir)  # before the drive, not at its first snapshot
    preview_failed: list[str] = []

    def snapshot(mapper: OnlineMapper, _done: int) -> None:
        result = mapper.result()
        if mcap:
            snapshots.append((mapper.last_time, result))
        if preview_failed:
            return
        try:
            write_atomic(outdir / f"{stem}.png", map_png(mapper.theory, result.layers, result.observed))
        except OSError as exc:  # a full disk mid-run: the drive and its recording go on
            preview_failed.append(f"{outdir / stem}.png: {exc.strerror or exc}")
            warn(f"cannot write the preview {preview_failed[0]}; no more previews this run")

    with ExitStack() as stack:
        sim, motion = build_simulation(world, rig_path, motion, script_path, period, seed, stack)
        corrected = options.pose == "slam"
        kept = record_path
        if corrected and kept is None:  # the corrector needs the whole run: kept in a file until it is mapped
            kept = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="gridmap-run-"))) / f"{stem}.mcap"
        mapper = OnlineMapper(sim, options)
        with Progress(steps, "mapping online") as bar:
            summary = run_online(
                sim,
                steps,
                mapper,
                record_path=kept,
                force=force,
                motion=motion,
                world_name=world_label(world),
                on_step=lambda _step: bar.update(1),
                snapshot_every=snapshot_every,
                snapshot=snapshot,
            )
        if not mapper.ready():
            raise InputError("the run ended before any reading reached the map")
        if corrected:
            assert kept is not None
            with Progress(3 * sensor_messages(kept), "correcting") as bar:
                mapped = map_recording(kept, options, on_progress=lambda done, _total: bar.to(done))
            mapped.path = record_path or Path(stem)
        else:
            mapped = mapper.mapped(record_path or Path(stem))
        mapped.snapshots = snapshots
        written = write_maps(mapped, outdir, stem, replaced=replaced)
    state = "interrupted after" if summary.interrupted else "drove"
    saved = f"; recording -> {record_path}" if record_path is not None else ""
    click.echo(f"{state} {summary.steps} steps ({summary.duration:.1f} s simulated){saved}")
    click.echo(f"{summary_line(written)} -> {outdir / stem}.*")
    if summary.interrupted:
        sys.exit(130)


add_alias(run, "default")
