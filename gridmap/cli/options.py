"""Options that several commands share."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from ..constants import POSE_SOURCES
from ..grid import DEFAULT_RESOLUTION
from ..models import FUSIONS, MAX_RANGE_MODES, MODELS

MOTIONS = ("tour", "wander", "teleop", "script")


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


MARGIN_OPTION = click.option(
    "--margin",
    type=click.FloatRange(0.0, 0.5, max_open=True),
    default=0.1,
    show_default=True,
    help="Cells are called occupied above 0.5 + margin and free below 0.5 - margin.",
)
ASCII_OPTION = click.option("--ascii", is_flag=True, help="Write PGM as ASCII (P2) instead of binary (P5).")
LAYERS_OPTION = click.option(
    "--layers", help="Comma list of layers to write (occ, ept, score) [default: all of the model's]."
)


def outdir_option(default: str) -> Any:
    return click.option(
        "-o",
        "--outdir",
        type=click.Path(file_okay=False, path_type=Path),
        default=Path(default),
        show_default=True,
        help="Output folder.",
    )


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
            MARGIN_OPTION,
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

    from ..compute import ComputeOptions, GridOptions
    from ..rig import load_rig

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
