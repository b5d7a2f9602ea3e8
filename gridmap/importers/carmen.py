"""CARMEN logs, the format of the classic public 2-D laser datasets.

Lines read (others, such as PARAM or SYNC, are ignored)::

    FLASER n r1 .. rn x y theta odom_x odom_y odom_theta ipc_timestamp ipc_hostname logger_timestamp
    RLASER  (the same, rear laser)
    ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode n r1 .. rn
                m e1 .. em laser_x laser_y laser_theta robot_x robot_y robot_theta
                tv rv forward_safety side_safety turn_axis ipc_timestamp ipc_hostname logger_timestamp
    ODOM x y theta tv rv accel ipc_timestamp ipc_hostname logger_timestamp
    TRUEPOS x y theta odom_x odom_y odom_theta ipc_timestamp ipc_hostname logger_timestamp

The pose on a laser line (corrected, in a corrected log) becomes
``/corrected_odom``, ODOM lines ``/mobile_base_controller/odom`` and TRUEPOS
lines (simulator logs) ``/ground_truth_odom``. FLASER and RLASER scans span
180 deg, right to left; their pose is the laser's own, so the laser frame is
the robot base of ``/corrected_odom`` (and of ``/mobile_base_controller/odom``,
taken as the laser's too), and the rear laser faces back from it. ROBOTLASER1
carries both poses, and the laser's mount is taken from the first such line.
Every line either parses or is reported with its line number. A log whose
stamps cannot order its scans is stamped by line order instead, its odometry
taken from the FLASER lines.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

from ..constants import TOPIC_GROUND_TRUTH, TOPIC_ODOM, TOPIC_TF_STATIC, TYPE_LASER_SCAN, TYPE_ODOMETRY, TYPE_TF
from ..errors import InputError
from ..recording import rosmsg
from ..recording.rosmsg import MAX_STAMP
from .common import MAX_LINE, Converted, RowPolicy, float_fields, restamped, stamp_field

TOPIC_CORRECTED = "/corrected_odom"
FLASER_MAX_RANGE = 81.0  # metres: the SICK LMS's "no return" in old CARMEN logs reads 81.83
MAX_BEAMS = 100_000
# Some public logs carry stamps that cannot order their scans (all 0, or printed to six digits so that a
# whole run shares two values); their lines are in time order, so they are stamped by that order.
LINE_TICK = 0.1  # seconds between consecutive lines of such a log
ORDERED_SHARE = 0.5  # of consecutive scans whose stamps increase, below which the stamps cannot order them


def _count(parts: list[str], index: int, source: Path, line: int, policy: RowPolicy, what: str) -> int | None:
    try:
        n = int(parts[index])
    except (IndexError, ValueError):
        policy.bad(source, line, f"{what} needs a whole-number count at field {index + 1}")
        return None
    if not 0 <= n <= MAX_BEAMS:
        policy.bad(source, line, f"{what} count {n} is not in 0..{MAX_BEAMS}")
        return None
    return n


def _finite(values: list[float], source: Path, line: int, policy: RowPolicy, what: str) -> bool:
    if all(math.isfinite(v) for v in values):
        return True
    policy.bad(source, line, f"{what} is not finite")
    return False


def _tail(parts: list[str], source: Path, line: int, policy: RowPolicy, count: int) -> list[float] | None:
    """The ``count`` numbers before the trailing ``ipc_hostname logger_timestamp``."""
    if len(parts) < count + 2:
        policy.bad(source, line, f"expected {count + 2} more fields, found {len(parts)}")
        return None
    return float_fields(parts[-(count + 2) : -2], source, line, policy)


def _stamped_by_line(
    messages: list[tuple[str, float, object]],
    lines: list[int],
    scan_odometry: list[tuple[int, tuple[float, float, float]]],
) -> str | None:
    """Stamp every message by its line, ``LINE_TICK`` apart, when the log's own stamps cannot order its
    scans; what was done, for the notes (None when the stamps were kept). The odometry is then each
    FLASER line's own: an ODOM line's place between two scans says nothing of when it was taken."""
    scans = [t for topic, t, _ in messages if topic.startswith("/scan")]
    if len(scans) < 2:
        return None
    rising = sum(b > a for a, b in itertools.pairwise(scans))
    if rising >= ORDERED_SHARE * (len(scans) - 1):
        return None
    kept = [(topic, message, line) for (topic, _, message), line in zip(messages, lines, strict=True)]
    if scan_odometry:
        kept = [m for m in kept if m[0] != TOPIC_ODOM]
        kept += [
            (TOPIC_ODOM, rosmsg.odometry_msg(0.0, "odom", "base_link", pose, (0.0, 0.0)), line)
            for line, pose in scan_odometry
        ]
    messages[:] = [(topic, line * LINE_TICK, restamped(message, line * LINE_TICK)) for topic, message, line in kept]
    lines[:] = [line for _, _, line in kept]
    odometry = ", and the odometry is each FLASER line's own" if scan_odometry else ""
    return (
        f"the log's stamps cannot order its scans (only {rising} of {len(scans) - 1} rise from the scan before), "
        f"so each line is stamped by its place in the log, {LINE_TICK} s apart{odometry}"
    )


def read_carmen(source: Path, *, policy: RowPolicy, max_range: float = FLASER_MAX_RANGE) -> Converted:
    if not (math.isfinite(max_range) and max_range > 0):
        raise InputError(f"--scan-max-range must be a positive number of metres, got {max_range}")
    try:
        text = source.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InputError(f"cannot read {source}: {exc.strerror or exc}") from None
    messages: list[tuple[str, float, object]] = []
    lines: list[int] = []  # the line each message came from
    scan_odometry: list[tuple[int, tuple[float, float, float]]] = []  # FLASER lines' odometry fields

    raw_stamps: dict[int, float] = {}  # line: a finite stamp a recording cannot hold, kept for now
    # Such stamps (32-bit clocks wrapped past zero) are an error only if the log's stamps are kept.

    def stamped(value: float) -> float | None:
        if math.isfinite(value) and abs(value) > MAX_STAMP:
            raw_stamps[number] = value
            return MAX_STAMP  # a stand-in the messages can hold
        return stamp_field(value, source, number, policy)

    def emit(topic: str, stamp: float, message: object) -> None:
        messages.append((topic, raw_stamps.get(number, stamp), message))
        lines.append(number)

    mounts: dict[str, tuple[str, float, float, float]] = {}  # child: parent, x, y, yaw
    measured = False  # whether the laser's mount came from a ROBOTLASER1 line
    counts = {"laser": 0, "odom": 0, "truepos": 0}
    latest = {"ODOM": 0.0, "TRUEPOS": 0.0}
    placeholders = {"ODOM": 0, "TRUEPOS": 0}
    for number, raw in enumerate(text.splitlines(), start=1):
        if len(raw) > MAX_LINE:
            policy.bad(source, number, f"a line of {len(raw)} characters")
            continue
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        kind = parts[0]
        if kind in ("FLASER", "RLASER"):
            n = _count(parts, 1, source, number, policy, kind)
            if n is None:
                continue
            if len(parts) < 2 + n + 9:
                policy.bad(source, number, f"{kind} with {n} readings needs {2 + n + 9} fields, found {len(parts)}")
                continue
            values = float_fields(parts[2 : 2 + n] + parts[2 + n : 2 + n + 7], source, number, policy)
            if values is None:
                continue
            ranges, (x, y, theta, ox, oy, oth, t) = values[:n], values[n:]
            stamp = stamped(t)
            if stamp is None or not _finite([x, y, theta], source, number, policy, f"the {kind} pose"):
                continue
            increment = math.pi / (n - 1) if n > 1 else 0.0
            if kind == "FLASER":
                emit(
                    "/scan",
                    stamp,
                    rosmsg.laser_scan_msg(stamp, "laser", -math.pi / 2, increment, 0.0, max_range, ranges),
                )
                # The front laser's pose is the track; the rear laser hangs off it, facing back.
                emit(TOPIC_CORRECTED, stamp, rosmsg.odometry_msg(stamp, "map", "laser", (x, y, theta), (0.0, 0.0)))
                if all(math.isfinite(v) for v in (ox, oy, oth)):
                    scan_odometry.append((number, (ox, oy, oth)))
                mounts.setdefault("laser", ("base_link", 0.0, 0.0, 0.0))
            else:
                emit(
                    "/scan_rear",
                    stamp,
                    rosmsg.laser_scan_msg(stamp, "laser_rear", -math.pi / 2, increment, 0.0, max_range, ranges),
                )
                mounts.setdefault("laser_rear", ("laser", 0.0, 0.0, math.pi))
            counts["laser"] += 1
        elif kind == "ROBOTLASER1":
            n = _count(parts, 8, source, number, policy, kind)
            m = _count(parts, 9 + n, source, number, policy, kind + " remission") if n is not None else None
            if n is None or m is None:
                continue
            head = float_fields(parts[2:7], source, number, policy)
            beams = float_fields(parts[9 : 9 + n], source, number, policy)
            tail = _tail(parts[10 + n + m :], source, number, policy, 12)
            if head is None or beams is None or tail is None:
                continue
            start, _fov, resolution, laser_max, _accuracy = head
            lx, ly, lth, rx, ry, rth = tail[:6]
            stamp = stamped(tail[11])
            if stamp is None or not _finite([*head, *tail[:6]], source, number, policy, "the ROBOTLASER1 geometry"):
                continue
            if not laser_max > 0:
                policy.bad(source, number, f"ROBOTLASER1 max range {laser_max} is not positive")
                continue
            emit("/scan", stamp, rosmsg.laser_scan_msg(stamp, "laser", start, resolution, 0.0, laser_max, beams))
            emit(TOPIC_CORRECTED, stamp, rosmsg.odometry_msg(stamp, "map", "laser", (lx, ly, lth), (0.0, 0.0)))
            # The robot pose only tells where the laser sits on the robot, for ODOM-based maps.
            c, s = math.cos(rth), math.sin(rth)
            dx, dy = lx - rx, ly - ry
            if not measured:
                mounts["laser"] = ("base_link", c * dx + s * dy, -s * dx + c * dy, lth - rth)
                measured = True
            counts["laser"] += 1
        elif kind in ("ODOM", "TRUEPOS"):
            values = _tail(parts[1:], source, number, policy, 7)  # six numbers, then the timestamp
            if values is None:
                continue
            x, y, theta = values[:3]
            stamp = stamped(values[-1])
            if stamp is None or not _finite([x, y, theta], source, number, policy, f"the {kind} pose"):
                continue
            # Some corrected logs repeat each scan's pose as an ODOM line stamped 0 right after it: a
            # placeholder, not a time; kept, it would pile those poses up at the start of the track.
            if stamp == 0.0 and latest[kind] > 0.0:
                placeholders[kind] += 1
                continue
            latest[kind] = max(latest[kind], stamp)
            topic = TOPIC_ODOM if kind == "ODOM" else TOPIC_GROUND_TRUTH
            frame = "odom" if kind == "ODOM" else "map"
            emit(topic, stamp, rosmsg.odometry_msg(stamp, frame, "base_link", (x, y, theta), (0.0, 0.0)))
            counts["odom" if kind == "ODOM" else "truepos"] += 1
    if not counts["laser"]:
        raise InputError(f"{source}: no usable FLASER, RLASER or ROBOTLASER1 lines: not a CARMEN laser log")
    restamped_by_line = _stamped_by_line(messages, lines, scan_odometry)
    if raw_stamps and not restamped_by_line:
        for bad_line, value in raw_stamps.items():
            stamp_field(value, source, bad_line, policy)  # stops the import, or the row is skipped
        kept = [k for k, n in enumerate(lines) if n not in raw_stamps]
        messages = [messages[k] for k in kept]
    transforms = [
        rosmsg.transform_stamped(0.0, parent, frame, x, y, yaw) for frame, (parent, x, y, yaw) in mounts.items()
    ]
    messages.append((TOPIC_TF_STATIC, 0.0, rosmsg.tf_msg(transforms)))
    topics = {TOPIC_TF_STATIC: TYPE_TF}
    for topic, _, _ in messages:
        if topic not in topics:
            topics[topic] = TYPE_LASER_SCAN if topic.startswith("/scan") else TYPE_ODOMETRY
    if restamped_by_line and scan_odometry:  # the ODOM lines gave way to the scans' own odometry
        counts["odom"], placeholders["ODOM"] = len(scan_odometry), 0
    notes = [f"{counts['laser']} laser scans, {counts['odom']} odometry poses, {counts['truepos']} true poses"]
    notes += [
        f"{n} {kind} lines stamped 0 after later stamps left out (a placeholder, not a time)"
        for kind, n in placeholders.items()
        if n
    ]
    if restamped_by_line:
        notes.append(restamped_by_line)
    return Converted(topics, messages, {"source": str(source), "source_format": "carmen"}, notes)
