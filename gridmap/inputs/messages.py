"""The message types gridmap reads, decoded in bulk into compact columns.

Each decoder asks the channel's own schema for the few fields it needs and
returns numpy columns; messages that cannot be decoded are left out and
counted, so that a damaged payload costs that message, not the run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import (
    TYPE_JOINT_STATE,
    TYPE_LASER_SCAN,
    TYPE_ODOMETRY,
    TYPE_POSE_COVARIANCE,
    TYPE_POSE_STAMPED,
    TYPE_RANGE,
)
from ..recording.bags import standard_definition
from ..recording.source import Batch
from ..recording.values import Elements, Sequence, Strings, elements

STAMP = ("header.stamp.sec", "header.stamp.nanosec")
POSE_PATHS = {
    TYPE_ODOMETRY: "pose.pose",
    TYPE_POSE_COVARIANCE: "pose.pose",
    TYPE_POSE_STAMPED: "pose",
}


def _decode(batch: Batch, paths: tuple[str, ...]) -> tuple[dict[str, object], np.ndarray, int]:
    decoder = batch.channel.decoder(paths, standard_definition)
    values, good = decoder.decode(batch.data, batch.start, batch.end)
    return values, good, int((~good).sum())


def _stamp(values: dict[str, object]) -> np.ndarray:
    sec = np.asarray(values["header.stamp.sec"], dtype=np.float64)
    nanosec = np.asarray(values["header.stamp.nanosec"], dtype=np.float64)
    return sec + nanosec * 1e-9


def yaw(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> np.ndarray:
    """Heading (radians) of quaternions, for a robot on the floor."""
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


@dataclass
class Ranges:
    t: np.ndarray
    frames: Strings
    range: np.ndarray
    fov: np.ndarray
    min_range: np.ndarray
    max_range: np.ndarray
    bad: int = 0


def decode_ranges(batch: Batch) -> Ranges:
    paths = (*STAMP, "header.frame_id", "field_of_view", "min_range", "max_range", "range")
    v, good, bad = _decode(batch, paths)
    frames = v["header.frame_id"]
    assert isinstance(frames, Strings)
    return Ranges(
        _stamp(v)[good],
        Strings(frames.values, frames.codes[good]),
        np.asarray(v["range"], np.float64)[good],
        np.asarray(v["field_of_view"], np.float64)[good],
        np.asarray(v["min_range"], np.float64)[good],
        np.asarray(v["max_range"], np.float64)[good],
        bad,
    )


@dataclass
class Scans:
    """LaserScans: one row per scan, their beams in ``ranges`` (a :class:`Sequence`)."""

    t: np.ndarray
    frames: Strings
    angle_min: np.ndarray
    angle_increment: np.ndarray
    time_increment: np.ndarray
    range_min: np.ndarray
    range_max: np.ndarray
    ranges: Sequence
    bad: int = 0


def decode_scans(batch: Batch) -> Scans:
    paths = (
        *STAMP,
        "header.frame_id",
        "angle_min",
        "angle_increment",
        "time_increment",
        "range_min",
        "range_max",
        "ranges",
    )
    v, good, bad = _decode(batch, paths)
    frames, ranges = v["header.frame_id"], v["ranges"]
    assert isinstance(frames, Strings) and isinstance(ranges, Sequence)
    f = lambda key: np.asarray(v[key], np.float64)[good]  # noqa: E731
    return Scans(
        _stamp(v)[good],
        Strings(frames.values, frames.codes[good]),
        f("angle_min"),
        f("angle_increment"),
        f("time_increment"),
        f("range_min"),
        f("range_max"),
        Sequence(ranges.values.astype(np.float64), ranges.starts[good], ranges.counts[good]),
        bad,
    )


@dataclass
class Poses:
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    child: Strings | None  # the body frame (Odometry's child_frame_id)
    bad: int = 0


def decode_poses(batch: Batch) -> Poses:
    base = POSE_PATHS[batch.channel.typename]
    names = ("position.x", "position.y", "orientation.x", "orientation.y", "orientation.z", "orientation.w")
    paths = (*STAMP, *(f"{base}.{n}" for n in names))
    odometry = batch.channel.typename == TYPE_ODOMETRY
    if odometry:
        paths = (*paths, "child_frame_id")
    v, good, bad = _decode(batch, paths)
    f = lambda key: np.asarray(v[f"{base}.{key}"], np.float64)[good]  # noqa: E731
    child = None
    if odometry:
        strings = v["child_frame_id"]
        assert isinstance(strings, Strings)
        child = Strings(strings.values, strings.codes[good])
    return Poses(
        _stamp(v)[good],
        f("position.x"),
        f("position.y"),
        yaw(f("orientation.x"), f("orientation.y"), f("orientation.z"), f("orientation.w")),
        child,
        bad,
    )


@dataclass
class Wheels:
    """Wheel joint angles (rad); NaN where a message lacks a wheel."""

    t: np.ndarray
    left: np.ndarray
    right: np.ndarray
    bad: int = 0


def decode_wheels(batch: Batch, left_name: str, right_name: str) -> Wheels:
    v, good, bad = _decode(batch, (*STAMP, "name[]", "position"))
    names = elements(v.get("name[]"))
    positions = v["position"]
    assert isinstance(positions, Sequence)
    n = len(batch)
    out = {}
    for side, wanted in (("left", left_name), ("right", right_name)):
        angle = np.full(n, np.nan)
        if isinstance(names.values, Strings) and wanted in names.values.values:
            code = names.values.values.index(wanted)
            hits = np.flatnonzero(names.values.codes == code)
            owner = names.owner[hits]
            # the element's index within its message: its rank among that message's names
            first_of = np.searchsorted(names.owner, owner)
            index = hits - first_of
            valid = index < positions.counts[owner]
            where = positions.starts[owner[valid]] + index[valid]
            angle[owner[valid]] = positions.values[where]
        out[side] = angle
    return Wheels(_stamp(v)[good], out["left"][good], out["right"][good], bad)


@dataclass
class Transforms:
    parent: list[str]
    child: list[str]
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    t: np.ndarray  # each transform's own stamp (s)
    bad: int = 0


def decode_transforms(batch: Batch) -> Transforms:
    base = "transforms[]"
    paths = (
        f"{base}.header.frame_id",
        f"{base}.header.stamp.sec",
        f"{base}.header.stamp.nanosec",
        f"{base}.child_frame_id",
        f"{base}.transform.translation.x",
        f"{base}.transform.translation.y",
        f"{base}.transform.rotation.x",
        f"{base}.transform.rotation.y",
        f"{base}.transform.rotation.z",
        f"{base}.transform.rotation.w",
    )
    v, good, bad = _decode(batch, paths)
    cols: dict[str, Elements] = {p: elements(v.get(p)) for p in paths}
    keep = good[cols[paths[0]].owner] if len(cols[paths[0]].owner) else np.zeros(0, bool)

    def names(path: str) -> list[str]:
        strings = cols[path].values
        assert isinstance(strings, Strings)
        return [strings.values[c].lstrip("/") for c in strings.codes[keep]]

    def numbers(path: str) -> np.ndarray:
        return np.asarray(cols[path].values, np.float64)[keep]

    q = [numbers(f"{base}.transform.rotation.{a}") for a in "xyzw"]
    stamps = numbers(f"{base}.header.stamp.sec") + numbers(f"{base}.header.stamp.nanosec") * 1e-9
    return Transforms(
        names(paths[0]),
        names(f"{base}.child_frame_id"),
        numbers(f"{base}.transform.translation.x"),
        numbers(f"{base}.transform.translation.y"),
        yaw(*q),
        stamps,
        bad,
    )


SENSOR_TYPES = (TYPE_RANGE, TYPE_LASER_SCAN)
POSE_TYPES = tuple(POSE_PATHS)
WHEEL_TYPE = TYPE_JOINT_STATE
