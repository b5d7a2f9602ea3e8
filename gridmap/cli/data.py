"""Commands about recordings themselves: info and import."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import InputError
from . import main, warn


@main.command()
@click.argument("path", type=click.Path(path_type=Path))
def info(path: Path) -> None:
    """Describe a recording: duration, topics, sonar rig, pose sources, ground truth."""
    from ..info import describe
    from ..recording import read_recording

    recording = read_recording(path)
    for warning in recording.warnings:
        warn(warning)
    lines = describe(recording)
    click.echo("\n".join(line for line in lines if not line.startswith("warning: ")))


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
    from ..importers.common import RowPolicy, write_converted
    from ..rig import default_rig, load_rig

    if not src.exists():
        raise InputError(f"not found: {src}")
    if output.resolve() == src.resolve():
        raise InputError("the output would overwrite the input; choose another -o")
    kind = _guess_format(src) if fmt == "auto" else fmt
    rig = load_rig(rig_path) if rig_path is not None else None
    policy = RowPolicy(skip_bad_rows=skip_bad_rows)
    if kind == "bag":
        from ..importers.bags import read_bag

        converted = read_bag(src, rig=rig)
    elif kind == "carmen":
        from ..importers.carmen import read_carmen

        converted = read_carmen(src, policy=policy, max_range=scan_max_range)
    else:
        from ..importers.text import TextFormat, read_text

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
