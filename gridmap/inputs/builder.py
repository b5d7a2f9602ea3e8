"""Echoes and pose samples in, readings out, as they come: the same readings however they are cut.

One :class:`ReadingsBuilder` serves a recording decoded chunk by chunk and a
run that maps online, step by step. Each echo gets the pose interpolated at
its own stamp, composed with its sensor's mount. Readings are released once
the pose track covers them, every sensor stream has reached their stamp (so
they come out in time order whatever order the file's topics come in), and
their scan is complete (a sonar scan ends when
one of its sonars fires again; a LaserScan is a scan of its own); pose
samples that no pending echo can need any more are dropped, so memory does
not grow with the log.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..loops import chosen, loop
from ..poses import PoseTrack, WheelOdometry, wrap
from ..readings import Readings
from .messages import Ranges, Scans
from .tf import Mounts

TAKE_EVENTS = 1 << 13  # echoes or beams held before readings are released...
TAKE_POSES = 1 << 14  # ... or pose samples held before the old ones are forgotten
KEEP_SECONDS = 10.0  # pose history kept before the oldest pending echo, for echoes that arrive late
PATH_STEP = 0.1  # seconds between the robot poses kept for a map's path
SCANS_AS_PYTHON = 1 << 14  # echoes a process numbers as Python before the loop is compiled
NO_KEY = -1


@dataclass
class _Events:
    """Pending sensor events: one row per echo or beam."""

    t: np.ndarray
    frame: np.ndarray  # int64 index into ReadingsBuilder.frames
    range: np.ndarray
    fov: np.ndarray
    max_range: np.ndarray
    yaw: np.ndarray  # beam angle within its scan (0 for a sonar)
    key: np.ndarray  # int64: the LaserScan's number, or NO_KEY for a sonar echo

    @classmethod
    def empty(cls) -> _Events:
        z = np.zeros(0)
        return cls(z, z.astype(np.int64), z, z, z, z, z.astype(np.int64))

    @classmethod
    def concatenate(cls, parts: list[_Events]) -> _Events:
        if len(parts) == 1:
            return parts[0]
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in cls.__dataclass_fields__))

    def __getitem__(self, index: np.ndarray) -> _Events:
        return _Events(*(getattr(self, f)[index] for f in self.__dataclass_fields__))

    def __len__(self) -> int:
        return len(self.t)


def thinned(t: np.ndarray, step: float, last: float = -np.inf) -> np.ndarray:
    """Indices of the stamps ``t`` (increasing) kept when each must be ``step`` after the one kept
    before it (``last``: the stamp kept before these)."""
    keep = []
    for k, stamp in enumerate(t.tolist()):
        if stamp >= last + step:
            keep.append(k)
            last = stamp
    return np.array(keep, dtype=np.int64)


def sonar_scans(frames: np.ndarray) -> np.ndarray:
    """Scan number (from 0) of each sonar echo in time order: a scan ends when a sonar fires again."""
    frames = np.ascontiguousarray(frames, dtype=np.int64)
    if len(frames) and frames.min() < 0:
        raise ValueError("sonar_scans: negative frame codes")
    numbers = chosen(_scan_numbers, len(frames), SCANS_AS_PYTHON)
    return numbers(frames, int(frames.max()) + 1 if len(frames) else 0)


@loop(cache=True, nogil=True)
def _scan_numbers(frames: np.ndarray, kinds: int) -> np.ndarray:
    seen = np.full(kinds, -1, dtype=np.int64)  # the last scan each sonar fired in
    out = np.empty(frames.shape[0], dtype=np.int64)
    scan = 0
    for i in range(frames.shape[0]):
        if seen[frames[i]] == scan:
            scan += 1
        seen[frames[i]] = scan
        out[i] = scan
    return out


class ReadingsBuilder:
    """``pose`` is ``"odometry"`` (fed poses) or ``"encoders"`` (fed wheel angles, integrated with
    ``wheel_radius`` and ``wheel_separation`` from ``start``)."""

    def __init__(
        self,
        pose: str,
        mounts: Mounts,
        *,
        wheel_radius: float = 0.0985,
        wheel_separation: float = 0.4044,
        start: tuple[float, float, float] = (0.0, 0.0, 0.0),
        beam_fov: float | None = None,
        keep_path: bool = False,
    ) -> None:
        self.pose, self.mounts, self.beam_fov = pose, mounts, beam_fov
        self.keep_path = keep_path
        self._path: list[np.ndarray] = []
        self._path_last = -np.inf
        self.wheels = WheelOdometry(wheel_radius=wheel_radius, wheel_separation=wheel_separation, start=start)
        self.frames: list[str] = []
        self._frame_ids: dict[str, int] = {}
        self._pending: list[_Events] = []
        self._track: list[PoseTrack] = []
        self._latest: dict[object, float] = {}  # each sensor stream's newest stamp so far
        self._scan_count = 0  # scans released so far
        self._laser_keys = 0
        self.outside = 0  # echoes stamped outside the pose track, dropped
        self.window: tuple[float, float] | None = None  # only echoes stamped lo <= t < hi
        self.pose_samples = 0
        self.bad_wheels = 0
        # The pose samples as decoded go through ``transform`` (a corrector's correction) and are then
        # shown to each of ``observers`` (a corrector that needs the odometry), before they are used.
        self.transform: Callable[[PoseTrack], PoseTrack] | None = None
        self.observers: list[Callable[[PoseTrack], None]] = []

    # ---- input ---------------------------------------------------------------------

    def add_poses(self, t: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray) -> None:
        track = PoseTrack.from_samples(t, x, y, theta)
        if len(track):
            self.pose_samples += len(t)
            self._use(track)

    def _use(self, track: PoseTrack) -> None:
        if self.transform is not None:
            track = self.transform(track)
        for observer in self.observers:
            observer(track)
        self._track.append(track)
        self._keep(track)

    def _keep(self, track: PoseTrack) -> None:
        """Robot poses every PATH_STEP seconds, for the path a map's MCAP shows."""
        if not self.keep_path or not len(track):
            return
        keep = thinned(track.t, PATH_STEP, self._path_last)
        if len(keep):
            self._path_last = float(track.t[keep[-1]])
            self._path.append(np.stack([track.t, track.x, track.y, track.theta], axis=1)[keep])

    def path(self) -> np.ndarray | None:
        if not self.keep_path:
            return None
        return np.concatenate(self._path) if self._path else np.zeros((0, 4))

    def add_wheels(self, t: np.ndarray, left: np.ndarray, right: np.ndarray) -> None:
        order = np.argsort(t, kind="stable")
        t, left, right = t[order], left[order], right[order]
        usable = np.isfinite(t) & np.isfinite(left) & np.isfinite(right)
        if self.wheels.state is not None:
            usable &= t > self.wheels.state[0]
        self.bad_wheels += int((~usable).sum())
        t, left, right = t[usable], left[usable], right[usable]
        if len(t):
            self.pose_samples += len(t)
            self._use(self.wheels.add(t, left, right))

    def _frame_codes(self, names: list[str], codes: np.ndarray) -> np.ndarray:
        lookup = np.array([self._frame(n) for n in names], dtype=np.int64)
        return lookup[codes] if len(codes) else codes.astype(np.int64)

    def _frame(self, name: str) -> int:
        name = name.lstrip("/")
        if name not in self._frame_ids:
            self._frame_ids[name] = len(self.frames)
            self.frames.append(name)
        return self._frame_ids[name]

    def _arrived(self, stream: object, t: np.ndarray) -> None:
        if len(t):
            self._latest[stream] = max(self._latest.get(stream, -np.inf), float(t.max()))

    def expect(self, streams: list[object]) -> None:
        """The sensor streams to wait for: until each has spoken, nothing is released (but at the end)."""
        for stream in streams:
            self._latest.setdefault(stream, -np.inf)

    def due(self) -> bool:
        """Enough is held that :meth:`take` is worth its cost (it bounds what is held, too)."""
        events = sum(len(p) for p in self._pending)
        poses = sum(len(p) for p in self._track)
        return events >= TAKE_EVENTS or poses >= TAKE_POSES

    def watermark(self) -> float:
        """Echoes up to this stamp have all arrived: every sensor stream has reached it."""
        return min(self._latest.values()) if self._latest else -np.inf

    def add_ranges(self, ranges: Ranges, stream: object = "ranges") -> None:
        n = len(ranges.t)
        self._arrived(stream, ranges.t)
        if n:
            frame = self._frame_codes(ranges.frames.values, ranges.frames.codes)
            self._pending.append(
                _Events(
                    ranges.t,
                    frame,
                    ranges.range,
                    ranges.fov,
                    ranges.max_range,
                    np.zeros(n),
                    np.full(n, NO_KEY, dtype=np.int64),
                )
            )

    def add_scans(self, scans: Scans, stream: object = "scans") -> None:
        """Every beam of each LaserScan is a reading: the beam spacing (or ``beam_fov``) is its aperture.

        ``+inf`` is a max-range reading; NaN or closer than ``range_min`` is left for the engine to skip.
        """
        counts = scans.ranges.counts
        n = int(counts.sum())
        self._arrived(stream, scans.t)
        if not n:
            return
        owner = np.repeat(np.arange(len(counts)), counts)
        beam = np.arange(n) - np.repeat(np.cumsum(counts) - counts, counts)
        values = scans.ranges.values[np.repeat(scans.ranges.starts, counts) + beam].astype(np.float64)
        range_max = scans.range_max[owner]
        r = np.where(np.isposinf(values), range_max, values)
        r = np.where(r < scans.range_min[owner], np.nan, np.minimum(r, range_max))
        fov = np.full(n, self.beam_fov) if self.beam_fov is not None else np.abs(scans.angle_increment[owner])
        frame = self._frame_codes(scans.frames.values, scans.frames.codes)[owner]
        keys = self._laser_keys + np.arange(len(counts))
        self._laser_keys += len(counts)
        self._pending.append(
            _Events(
                scans.t[owner] + beam * scans.time_increment[owner],
                frame,
                r,
                fov,
                range_max,
                scans.angle_min[owner] + beam * scans.angle_increment[owner],
                keys[owner],
            )
        )

    # ---- output --------------------------------------------------------------------

    def track(self) -> PoseTrack | None:
        if not self._track:
            return None
        if len(self._track) > 1:
            parts = self._track
            t = np.concatenate([p.t for p in parts])
            if np.all(np.diff(t) > 0):
                self._track = [
                    PoseTrack(t, *(np.concatenate([getattr(p, a) for p in parts]) for a in ("x", "y", "theta")))
                ]
            else:
                self._track = [
                    PoseTrack.from_samples(
                        t, *(np.concatenate([getattr(p, a) for p in parts]) for a in ("x", "y", "theta"))
                    )
                ]
        return self._track[0]

    def take(self, *, final: bool = False) -> Readings:
        """Readings of the echoes that are ready; with ``final``, all of them (the rest counted as outside)."""
        if not self._pending:
            return Readings.empty()
        events = _Events.concatenate(self._pending)
        self._pending = []
        if self.window is not None:  # a time slice of the recording: the rest belongs to other slices
            lo, hi = self.window
            events = events[(events.t >= lo) & (events.t < hi)]
            if not len(events):
                self._prune()
                return Readings.empty()
        order = np.argsort(events.t, kind="stable")
        events = events[order]
        track = self.track()
        if track is None:
            ready = np.full(len(events), final)
        else:
            ready = ((events.t <= track.t[-1]) & (events.t <= self.watermark())) | final
        if not final:
            # Mounts must be known (TF may come later in the file) and laser scans are taken whole.
            frames_ok = np.array([self.mounts.lookup(f) is not None for f in self.frames], dtype=bool)
            ready &= frames_ok[events.frame] if len(frames_ok) else ready
            laser = events.key != NO_KEY
            if laser.any():
                keys = events.key[laser]
                ready[laser] &= ~np.isin(keys, keys[~ready[laser]])
        sonar = np.flatnonzero(ready & (events.key == NO_KEY))
        sonar_scan = sonar_scans(events.frame[sonar]) if len(sonar) else np.zeros(0, np.int64)
        if not final and len(sonar):
            # The last sonar scan may not be complete yet: hold it back.
            open_scan = sonar_scan == sonar_scan[-1]
            ready[sonar[open_scan]] = False
            sonar, sonar_scan = sonar[~open_scan], sonar_scan[~open_scan]
        if not ready.all():
            self._pending.append(events[~ready])
        batch = events[ready]
        scan_key = np.empty(len(events), dtype=np.int64)
        scan_key[sonar] = -1 - sonar_scan  # sonar scans and laser scans, told apart by sign
        laser = ready & (events.key != NO_KEY)
        scan_key[laser] = events.key[laser]
        keys = scan_key[ready]
        if track is not None:
            inside = track.covers(batch.t)
        else:
            inside = np.zeros(len(batch), dtype=bool)
        self.outside += int((~inside).sum())
        self._prune()
        if not len(batch):
            return Readings.empty()
        # Scans numbered by their first echo's time, continuing from the scans already released.
        unique, first_index, inverse = np.unique(keys, return_index=True, return_inverse=True)
        rank = np.empty(len(unique), dtype=np.int64)
        rank[np.argsort(first_index, kind="stable")] = np.arange(len(unique))
        scan = self._scan_count + rank[inverse.reshape(-1)]
        self._scan_count += len(unique)
        batch, scan = batch[inside], scan[inside]
        if not len(batch):
            return Readings.empty()
        assert track is not None
        for frame_id in sorted(set(batch.frame.tolist())):
            self.mounts.require(self.frames[frame_id])
        table = np.array([self.mounts.lookup(f) or (math.nan,) * 3 for f in self.frames], dtype=np.float64)
        mount = table.reshape(-1, 3)[batch.frame]
        rx, ry, rth = track.at(batch.t)
        c, s = np.cos(rth), np.sin(rth)
        return Readings(
            t=batch.t,
            x=rx + c * mount[:, 0] - s * mount[:, 1],
            y=ry + s * mount[:, 0] + c * mount[:, 1],
            theta=wrap(rth + mount[:, 2] + batch.yaw),
            range=batch.range,
            fov=batch.fov,
            max_range=batch.max_range,
            scan=scan,
        )

    def _prune(self) -> None:
        """Forget pose samples no pending echo can need any more."""
        track = self.track()
        if track is None or len(track) < 3:
            return
        pending = _Events.concatenate(self._pending) if self._pending else None
        horizon = min(float(track.t[-1]), self.watermark())
        if pending is not None and len(pending):
            horizon = min(horizon, float(pending.t.min()))
        cut = int(np.searchsorted(track.t, horizon - KEEP_SECONDS, side="right")) - 1
        if cut > 0:
            self._track = [PoseTrack(track.t[cut:], track.x[cut:], track.y[cut:], track.theta[cut:])]
