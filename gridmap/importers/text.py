"""Plain-text tables: one row per step, a time column, a pose and one range per sonar.

One file holds ``t x y theta r1 .. rN``; or two files hold ``t x y theta``
(poses) and ``t r1 .. rN`` (ranges), joined on time (each range row gets the
pose interpolated at its time). N is the rig's sonar count. Separators are
whitespace or commas (or ``--separator``); lines starting with ``#`` (or
``--comment``) and blank lines are skipped, and so is a header row of names.
Lengths are multiplied by ``--length-scale``; angles are in ``--angle-unit``
(rad or deg) times ``--angle-scale``, and stamps by ``--time-scale`` (0.001
for milliseconds). A range at or above the sonar's max range, or equal to the
``--no-echo`` value a logger writes when nothing came back (0, 5110, ...), is a
max-range reading. ``--flip-y`` mirrors y and the heading, for logs written in
a left-handed frame. Every row either parses or is reported with its line
number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..constants import TOPIC_SONAR, TOPIC_TF_STATIC, TYPE_ODOMETRY, TYPE_RANGE, TYPE_TF
from ..errors import InputError, ParameterError
from ..recording import rosmsg
from ..rig import SonarRig
from .common import MAX_LINE, Converted, RowPolicy, float_fields, is_number, stamp_field

TOPIC_POSES = "/odom"


@dataclass(frozen=True)
class TextFormat:
    separator: str | None = None  # None: whitespace or commas
    comment: str = "#"
    length_scale: float = 1.0
    angle_unit: str = "rad"
    angle_scale: float = 1.0
    time_scale: float = 1.0
    no_echo: float | None = None  # the raw value a logger writes for "no echo"
    flip_y: bool = False

    def __post_init__(self) -> None:
        for name, value in (
            ("--length-scale", self.length_scale),
            ("--angle-scale", self.angle_scale),
            ("--time-scale", self.time_scale),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"{name} must be a positive number, got {value}")
        if self.no_echo is not None and not math.isfinite(self.no_echo):
            raise ParameterError(f"--no-echo must be a finite number, got {self.no_echo}")
        if self.separator is not None and (not self.separator or len(self.separator) > 8):
            raise ParameterError("--separator must be one to eight characters")

    @property
    def angle_factor(self) -> float:
        return (math.pi / 180 if self.angle_unit == "deg" else 1.0) * self.angle_scale


def _rows(path: Path, fmt: TextFormat, width: int, policy: RowPolicy) -> list[tuple[int, list[float]]]:
    """Numeric rows of ``width`` columns, with their line numbers."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise InputError(f"text log not found: {path}") from None
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    rows = []
    header_allowed = True
    for number, raw in enumerate(text.splitlines(), start=1):
        if len(raw) > MAX_LINE:
            policy.bad(path, number, f"a line of {len(raw)} characters")
            continue
        line = raw.strip()
        if not line or (fmt.comment and line.startswith(fmt.comment)):
            continue
        if fmt.separator:
            parts = [p.strip() for p in line.split(fmt.separator)]
        else:
            parts = line.replace(",", " ").split()
        if header_allowed and not any(is_number(p) for p in parts):
            header_allowed = False  # a row of names before the data
            continue
        header_allowed = False
        if len(parts) != width:
            policy.bad(path, number, f"expected {width} columns, found {len(parts)}")
            continue
        values = float_fields(parts, path, number, policy)
        if values is None:
            continue
        stamp = stamp_field(values[0] * fmt.time_scale, path, number, policy)
        if stamp is None:
            continue
        values[0] = stamp
        rows.append((number, values))
    if not rows:
        raise InputError(f"{path}: no data rows")
    return rows


def read_text(
    source: Path, *, rig: SonarRig, fmt: TextFormat, policy: RowPolicy, poses: Path | None = None
) -> Converted:
    n = len(rig)
    mounts = [
        rosmsg.transform_stamped(0.0, "base_footprint", name, float(x), float(y), float(yaw))
        for name, x, y, yaw in zip(rig.names, rig.x, rig.y, rig.yaw, strict=True)
    ]
    messages: list[tuple[str, float, object]] = [(TOPIC_TF_STATIC, 0.0, rosmsg.tf_msg(mounts))]
    if poses is None:
        table = _rows(source, fmt, 4 + n, policy)
        pose_rows = [(number, values[0], values[1:4]) for number, values in table]
        range_rows = [(values[0], values[4:]) for _, values in table]
        pose_file = source
    else:
        pose_rows = [(number, values[0], values[1:4]) for number, values in _rows(poses, fmt, 4, policy)]
        range_rows = [(values[0], values[1:]) for _, values in _rows(source, fmt, 1 + n, policy)]
        pose_file = poses
    flip = -1.0 if fmt.flip_y else 1.0
    for number, t, (x, y, theta) in pose_rows:
        if not all(map(math.isfinite, (x, y, theta))):
            policy.bad(pose_file, number, "the pose is not finite")
            continue
        messages.append(
            (
                TOPIC_POSES,
                t,
                rosmsg.odometry_msg(
                    t,
                    "odom",
                    "base_footprint",
                    (x * fmt.length_scale, flip * y * fmt.length_scale, flip * theta * fmt.angle_factor),
                    (0.0, 0.0),
                ),
            )
        )
    at_max = 0
    for t, ranges in range_rows:
        for i, value in enumerate(ranges):
            r = value * fmt.length_scale
            if (fmt.no_echo is not None and value == fmt.no_echo) or r >= rig.max_range[i]:
                r = float(rig.max_range[i])
                at_max += 1
            messages.append(
                (
                    TOPIC_SONAR,
                    t,
                    rosmsg.range_msg(
                        t, rig.names[i], float(rig.aperture[i]), float(rig.min_range[i]), float(rig.max_range[i]), r
                    ),
                )
            )
    notes = [f"{len(pose_rows)} poses, {len(range_rows)} range rows of {n} sonars ({at_max} no echo or at max range)"]
    topics = {TOPIC_TF_STATIC: TYPE_TF, TOPIC_POSES: TYPE_ODOMETRY, TOPIC_SONAR: TYPE_RANGE}
    return Converted(topics, messages, {"source": str(source), "source_format": "text"}, notes)
