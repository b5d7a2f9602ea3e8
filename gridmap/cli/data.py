"""Commands about recordings themselves: info, import and repair."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import InputError
from .group import main, warn
from .options import POSE_TOPIC_OPTION, POSITIVE, REPLACE_OPTION, RIG_OPTION, Finite


@main.command(short_help="Describe a recording: topics, rig, poses, what is missing.")
@click.argument("path", type=click.Path(path_type=Path))
@POSE_TOPIC_OPTION
@RIG_OPTION
@click.option(
    "--full",
    is_flag=True,
    help="Read every message and check every chunk, even when the file's summary indexes them "
    "(by default such a file is described from its summary and its first seconds).",
)
def info(path: Path, pose_topic: str | None, rig_path: Path | None, full: bool) -> None:
    """Describe a recording: duration, topics, sonar rig, pose sources and why, ground truth."""
    from ..app.info import describe
    from ..rig import load_rig

    rig = load_rig(rig_path) if rig_path is not None else None
    lines, warnings = describe(path, pose_topic=pose_topic, rig=rig, full=full)
    for warning in warnings:
        warn(warning)
    click.echo("\n".join(lines))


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
            for _, line in zip(range(1000), f, strict=False):
                word = line.split(maxsplit=1)[0] if line.strip() else ""
                if word and not word.startswith("#"):
                    return "carmen" if word in CARMEN_WORDS else "text"
    except OSError:
        pass
    return "text"


@main.command(name="import", short_help="Convert a ROS bag, rosbag2, MCAP, CARMEN or text log.")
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
@POSE_TOPIC_OPTION
@click.option("--separator", help="Text logs: column separator [default: whitespace or commas].")
@click.option("--comment", default="#", show_default=True, help="Text logs: comment prefix.")
@click.option(
    "--length-scale",
    type=POSITIVE,
    default=1.0,
    show_default=True,
    help="Text logs: metres per length unit (0.01 for cm).",
)
@click.option(
    "--angle-unit", type=click.Choice(["rad", "deg"]), default="rad", show_default=True, help="Text logs: angle unit."
)
@click.option(
    "--angle-scale",
    type=POSITIVE,
    default=1.0,
    show_default=True,
    help="Text logs: extra factor on angles (0.001 for mrad).",
)
@click.option(
    "--time-scale",
    type=POSITIVE,
    default=1.0,
    show_default=True,
    help="Text logs: seconds per time unit (0.001 for ms).",
)
@click.option("--no-echo", type=Finite(), help="Text logs: the raw range value that means no echo (e.g. 0 or 5110).")
@click.option("--flip-y", is_flag=True, help="Text logs: mirror y and headings (a log in a left-handed frame).")
@click.option("--skip-bad-rows", is_flag=True, help="Skip malformed rows (and say how many) instead of stopping.")
@click.option(
    "--scan-max-range",
    type=POSITIVE,
    default=81.0,
    show_default=True,
    help="CARMEN FLASER/RLASER: the laser's max range, metres.",
)
@REPLACE_OPTION
def import_(
    src: Path,
    output: Path,
    fmt: str,
    poses_path: Path | None,
    rig_path: Path | None,
    pose_topic: str | None,
    separator: str | None,
    comment: str,
    length_scale: float,
    angle_unit: str,
    angle_scale: float,
    time_scale: float,
    no_echo: float | None,
    flip_y: bool,
    skip_bad_rows: bool,
    scan_max_range: float,
    force: bool,
) -> None:
    """Convert a ROS bag, rosbag2, foreign MCAP, CARMEN log or text table into a gridmap recording."""
    from ..importers.common import RowPolicy, write_converted
    from ..recording.writer import check_output
    from ..rig import default_rig, load_rig

    if not src.exists():
        raise InputError(f"not found: {src}")
    inputs = (src,) + ((poses_path,) if poses_path is not None else ())
    check_output(output, force=force, inputs=inputs)
    kind = _guess_format(src) if fmt == "auto" else fmt
    rig = load_rig(rig_path) if rig_path is not None else None
    policy = RowPolicy(skip_bad_rows=skip_bad_rows)
    if kind == "bag":
        from ..importers.bags import read_bag

        converted = read_bag(src, rig=rig, pose_topic=pose_topic)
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
            time_scale=time_scale,
            no_echo=no_echo,
            flip_y=flip_y,
        )
        converted = read_text(src, rig=rig or default_rig(), fmt=text_format, policy=policy, poses=poses_path)
    if policy.skipped:
        warn(f"skipped {len(policy.skipped)} bad rows, first at {policy.skipped[0]}")
    counts = write_converted(converted, output, force=force)
    click.echo(f"imported {src} ({kind}): {'; '.join(converted.notes)}; {sum(counts.values())} messages -> {output}")


# ---- repair -------------------------------------------------------------------


@main.command(short_help="Rewrite a cut or damaged MCAP file as a whole one.")
@click.argument("src", type=click.Path(path_type=Path))
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="The repaired recording to write.",
)
@REPLACE_OPTION
def repair(src: Path, output: Path, force: bool) -> None:
    """Rewrite a cut or damaged MCAP file as a proper one: every complete chunk and message, a summary, a footer."""
    from ..recording.repair import repair as run_repair
    from ..recording.writer import check_output

    check_output(output, force=force, inputs=(src,))
    report = run_repair(src, output, force=force)
    for warning in report.warnings:
        warn(warning)
    click.echo(f"repaired {src}: kept {report.messages} messages on {report.channels} topics -> {output}")
