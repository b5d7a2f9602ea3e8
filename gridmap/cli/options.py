"""Options that several commands share, and the parameter types that check them where they enter."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import click

from ..constants import DEFAULT_RESOLUTION, MAX_RANGE_MODES
from ..io.writers import FORMATS as MAP_FORMATS

MOTIONS = ("tour", "wander", "teleop", "script")
MAX_PERIOD = 60.0  # seconds per step: longer steps are a typo, and would hold off Ctrl-C for minutes
MAX_STEPS = 10_000_000


class WholeNumber(click.ParamType):
    """A whole number from ``lo`` to ``hi``, its bounds said in words (IntRange's help shows
    ``0<=x<=9223372036854775807`` and calls a stray option "not a valid integer range")."""

    name = "integer"

    def __init__(self, lo: int, hi: int | None = None, *, what: str) -> None:
        self.lo, self.hi, self.what = lo, hi, what

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> int:
        if isinstance(value, int) and not isinstance(value, bool):
            number = value
        else:
            text = str(value).strip()
            if not text.lstrip("-").isdigit():
                self.fail(f"{text[:30]!r} is not {self.what}", param, ctx)
            number = int(text)
        if number < self.lo or (self.hi is not None and number > self.hi):
            self.fail(f"{number} is not {self.what}", param, ctx)
        return number


class Finite(click.ParamType):
    """A finite number (click's FloatRange lets NaN through), optionally bounded."""

    name = "number"

    def __init__(
        self, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False
    ) -> None:
        self.lo, self.hi, self.lo_open, self.hi_open = lo, hi, lo_open, hi_open

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> float:
        if isinstance(value, float) and math.isfinite(value):
            number = value
        else:
            try:
                number = float(value)
            except (TypeError, ValueError):
                self.fail(f"{str(value)[:30]!r} is not a number", param, ctx)
            if not math.isfinite(number):
                self.fail(f"{value} is not a finite number", param, ctx)
        if self.lo is not None and (number <= self.lo if self.lo_open else number < self.lo):
            self.fail(f"{number:g} is not {'>' if self.lo_open else '>='} {self.lo:g}", param, ctx)
        if self.hi is not None and (number >= self.hi if self.hi_open else number > self.hi):
            self.fail(f"{number:g} is not {'<' if self.hi_open else '<='} {self.hi:g}", param, ctx)
        return number


POSITIVE = Finite(0.0, lo_open=True)
CELLS = WholeNumber(1, what="a number of cells (a whole number, 1 or more); --size takes ROWS COLS")


class RegistryChoice(click.Choice):
    """A choice among the theory registry's names, looked up when first needed: the registry
    loads every theory, and with them numpy, which commands like ``info`` and ``--help`` do not need."""

    def __init__(self, names: Callable[[], Iterable[str]]) -> None:
        self._names = names
        self._loaded: tuple[str, ...] | None = None
        self.case_sensitive = True

    @property
    def choices(self) -> tuple[str, ...]:
        if self._loaded is None:
            self._loaded = tuple(self._names())
        return self._loaded

    @choices.setter
    def choices(self, value: Iterable[str]) -> None:
        self._loaded = tuple(value)


def model_names() -> list[str]:
    from ..models.registry import MODELS

    return list(MODELS)


def pose_names() -> list[str]:
    from ..poses.sources import POSE_NAMES

    return list(POSE_NAMES)


def fusion_names() -> list[str]:
    from ..models.registry import FUSIONS

    return list(FUSIONS)


class LazyHelpOption(click.Option):
    """An option whose help text is made when help is shown (it reads the theory registry)."""

    def __init__(self, *args: Any, help_text: Callable[[], str], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._help_text = help_text

    @property
    def help(self) -> str | None:
        return self._help_text() if getattr(self, "_help_text", None) else self._help

    @help.setter
    def help(self, value: str | None) -> None:
        self._help = value


def model_help() -> str:
    from ..models.registry import THEORIES

    parts = []
    for spec in THEORIES.values():
        parts.append(f"{spec.name} ({'/'.join(spec.fusions)})")
    return "Theory: " + ", ".join(parts) + "; `gridmap models` describes each."


def defaults_help() -> str:
    """Each report model's default numbers, for --help."""
    from ..models.report import report_defaults

    items = []
    for fuse in ("bayes", "min", "product"):
        p1, p2 = report_defaults("p1", fuse), report_defaults("p2", fuse)
        if p1 == p2:
            items.append(f"{fuse}: eps {p1['eps']:g}, delta {p1['delta']:g}")
        else:
            items.append(f"{fuse}: eps {p1['eps']:g}, delta {p1['delta']:g} (p1) or {p2['delta']:g} (p2)")
    return "; ".join(items)


def parse_sets(items: tuple[str, ...], *, option: str = "--set") -> tuple[tuple[str, Any], ...]:
    """``--set NAME=VALUE`` items: numbers as floats, true/false as booleans, other words as they are."""
    out = []
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name.isidentifier():
            raise click.BadParameter(f"{item[:40]!r}: give NAME=VALUE", param_hint=option)
        text = text.strip()
        value: Any
        if text.lower() in ("true", "false"):
            value = text.lower() == "true"
        else:
            try:
                value = float(text)
            except ValueError:
                value = text
        out.append((name, value))
    return tuple(out)


def slam_options(items: tuple[str, ...]) -> Any:
    """``--slam NAME=VALUE`` items as the corrector's settings, checked."""
    from ..errors import ParameterError
    from ..slam.options import SlamOptions

    try:
        return SlamOptions.from_values(dict(parse_sets(items, option="--slam")))
    except ParameterError as exc:
        raise ParameterError(f"--slam: {exc}") from None


def motion_options(f: Any) -> Any:
    for decorator in reversed(
        [
            click.option(
                "--world",
                default="default",
                show_default=True,
                help=(
                    "'default' (the apartment), a built-in world (office, corridor), random:SEED (a generated "
                    "floor, see `gridmap world`) or a world YAML file."
                ),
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
                type=WholeNumber(1, MAX_STEPS, what=f"a number of steps from 1 to {MAX_STEPS}"),
                default=500,
                show_default=True,
                help="Steps; each fires every sonar once.",
            ),
            click.option(
                "--period",
                type=Finite(0.05, MAX_PERIOD),
                default=1.0,
                show_default=True,
                help=f"Seconds per step (0.05 to {MAX_PERIOD:g}).",
            ),
            click.option(
                "--seed",
                type=WholeNumber(0, 2**63 - 1, what="a seed (a whole number, 0 or more)"),
                default=0,
                show_default=True,
                help="Seed of noise, slip and wander.",
            ),
        ]
    ):
        f = decorator(f)
    return f


MARGIN_OPTION = click.option(
    "--margin",
    type=Finite(0.0, 0.5, hi_open=True),
    default=0.1,
    show_default=True,
    help="Cells are called occupied above 0.5 + margin and free below 0.5 - margin.",
)
ASCII_OPTION = click.option("--ascii", is_flag=True, help="Write PGM as ASCII (P2) instead of binary (P5).")
LAYERS_OPTION = click.option("--layers", help="Comma list of layers to write [default: all of the theory's].")
FORCE_OPTION = click.option("--force", is_flag=True, help="Replace existing outputs made with other settings.")
REPLACE_OPTION = click.option("--force", is_flag=True, help="Replace the output file if it exists.")
OUTPUT_OPTIONS = [
    click.option(
        "--format",
        "fmt",
        type=click.Choice(tuple(MAP_FORMATS)),
        default="gridmap",
        show_default=True,
        help="How map_server is told of the map: "
        + "; ".join(f"{name}: {writer.summary}" for name, writer in MAP_FORMATS.items())
        + ". The layers are 100-level PGMs in every format.",
    ),
    click.option("--mcap", is_flag=True, help="Also write STEM.map.mcap: the map on /map and the poses on /path."),
]


def outdir_option(default: str) -> Any:
    return click.option(
        "-o",
        "--outdir",
        type=click.Path(file_okay=False, path_type=Path),
        default=Path(default),
        show_default=True,
        help="Output folder (made if missing).",
    )


SLAM_OPTION = click.option(
    "--slam",
    "slam_sets",
    multiple=True,
    metavar="NAME=VALUE",
    help="A setting of the pose corrector (repeatable), such as echoes=96; the manifest lists them all.",
)
RIG_OPTION = click.option(
    "--rig", "rig_path", type=click.Path(dir_okay=False, path_type=Path), help="Sonar mounts YAML instead of TF."
)
POSE_TOPIC_OPTION = click.option(
    "--pose-topic",
    help="Take the poses from this topic (Odometry, PoseStamped, PoseWithCovarianceStamped or JointState).",
)
GRID_OPTIONS = [
    click.option(
        "--resolution", type=Finite(1e-4), default=DEFAULT_RESOLUTION, show_default=True, help="Cell size, metres."
    ),
    click.option(
        "--origin",
        type=(Finite(), Finite()),
        default=None,
        metavar="X Y",
        help="Lower-left corner of the grid, metres [default: fitted to the readings].",
    ),
    click.option(
        "--size",
        type=(CELLS, CELLS),
        default=None,
        metavar="ROWS COLS",
        help="Grid size in cells [default: fitted to the readings].",
    ),
]
POLICY_OPTIONS = [
    click.option(
        "--max-range",
        "max_range",
        type=click.Choice(MAX_RANGE_MODES),
        help="Max-range readings: skip them (best for the inverse models, see README), use them as echoes, let "
        "them only clear (skip-occupied), or clear up to --clear-range [default: skip; use for --model forward, "
        "which explains them].",
    ),
    click.option(
        "--clear-range",
        type=POSITIVE,
        help="With --max-range clear: clear this far, metres [default: the sensor's max range].",
    ),
    click.option(
        "--range-cap",
        type=POSITIVE,
        help="Ranges beyond this (metres) are max-range readings at the cap [default: each sensor's own max range].",
    ),
]


def grid_options(f: Any) -> Any:
    """--rig for the mounts and the grid's resolution, origin and size."""
    for decorator in reversed([RIG_OPTION, *GRID_OPTIONS]):
        f = decorator(f)
    return f


def model_options(f: Any, *, recorded: bool = True) -> Any:
    decorators = [
        click.option(
            "--model",
            type=RegistryChoice(model_names),
            default="p1",
            show_default=True,
            cls=LazyHelpOption,
            help_text=model_help,
        ),
        click.option(
            "--fuse",
            type=RegistryChoice(fusion_names),
            help="Fusion [default: the theory's first: bayes for p1/p2, product for fuzzy, dempster for ds, "
            "costmap for rsl].",
        ),
        click.option(
            "--eps",
            type=Finite(),
            cls=LazyHelpOption,
            help_text=lambda: f"Support uncertainty of the report's models [default: {defaults_help()}].",
        ),
        click.option(
            "--delta", type=Finite(0.0), help="Half thickness of the echo band, metres [default: as --eps says]."
        ),
        click.option(
            "--set",
            "sets",
            multiple=True,
            metavar="NAME=VALUE",
            help="A theory's parameter (repeatable); `gridmap models` lists them.",
        ),
        *POLICY_OPTIONS,
    ]
    if recorded:
        decorators += [
            click.option(
                "--pose",
                type=RegistryChoice(pose_names),
                help="Pose source; slam corrects the odometry [default: a topic named like ground truth, else the "
                "odometry corrected by slam, else any pose topic].",
            ),
            POSE_TOPIC_OPTION,
            SLAM_OPTION,
            click.option(
                "--beam-fov", type=POSITIVE, help="Aperture of a LaserScan beam, degrees [default: the beam spacing]."
            ),
            RIG_OPTION,
        ]
    else:
        # In `run` the rig, the pose topics and the sensors are the simulator's own.
        decorators.insert(
            0,
            click.option(
                "--pose",
                type=RegistryChoice(pose_names),
                default="ground-truth",
                show_default=True,
                help="Pose source; slam corrects the odometry, mapping the whole run again when it ends.",
            ),
        )
        decorators.insert(1, SLAM_OPTION)
    decorators += GRID_OPTIONS
    for decorator in reversed(decorators):
        f = decorator(f)
    return f


def mapping_options(f: Any) -> Any:
    """The model and grid options of `run`: the rig, the poses and the sensors are the simulator's."""
    return model_options(f, recorded=False)


def truth_options(f: Any) -> Any:
    for decorator in reversed(
        [
            click.option(
                "--world",
                "truth_world",
                help="Ground truth: a world name or YAML [default: the world attached to the recording].",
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
    sets: tuple[str, ...],
    max_range: str | None,
    clear_range: float | None,
    range_cap: float | None,
    resolution: float,
    origin: tuple[float, float] | None,
    size: tuple[int, int] | None,
    pose: str | None = None,
    pose_topic: str | None = None,
    beam_fov: float | None = None,
    rig_path: Path | None = None,
    slam_sets: tuple[str, ...] = (),
    **extra: Any,
) -> Any:
    """The library's options from the command line's, checked before anything is read."""
    from ..app.options import ComputeOptions, GridOptions
    from ..engine.policy import ReadingPolicy
    from ..models.registry import spec_of
    from ..rig import load_rig

    if max_range is None:
        max_range = "clear" if clear_range is not None else spec_of(model).max_range
    options = ComputeOptions(
        model=model,
        fuse=fuse,
        eps=eps,
        delta=delta,
        sets=parse_sets(sets),
        policy=ReadingPolicy(max_range, clear_range, range_cap),
        pose=pose,
        pose_topic=pose_topic,
        slam=slam_options(slam_sets),
        beam_fov=math.radians(beam_fov) if beam_fov is not None else None,
        rig=load_rig(rig_path) if rig_path is not None else None,
        grid=GridOptions(resolution=resolution, origin=origin, size=size),
        **extra,
    )
    options.theory()  # refuse bad parameters before reading anything
    return options
