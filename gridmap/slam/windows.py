"""Windows: the groups of readings the corrector matches, each pinned to one pose of the robot.

A lidar scan holds enough echoes to constrain x, y and yaw on its own; one ring of sonars does not
(12 wide cones, a third of them lost), so consecutive scans are chained by odometry, which is
accurate over a few metres, until the window holds ``echoes`` echoes (Tardos et al., IJRR 2002,
match such short odometry-chained windows of sonar readings as local maps). The window's node is
the robot pose at the stamp of its middle echo, so that the odometry drift inside the window is
split both ways. Only echoes are kept (max-range readings say too little about where walls are),
as float32 in the node's frame: what the corrector holds per window, not the readings twice.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..engine.policy import Prepared, ReadingPolicy, prepare
from ..poses import PoseTrack, between, wrap
from ..readings import Readings

WIDE_CONE = math.radians(5.0)  # apertures wider than this are sonar-like
# A lidar's windows begin only this far (m, rad) from the last one's end; a sonar's window spans several
# rings already, and each ring sees new directions however little the robot moved.
NARROW_STEP = (0.2, math.radians(5.0))
ECHO_COLUMNS = ("x", "y", "theta", "r", "half", "max_range")


@dataclass(frozen=True)
class Motion:
    """Odometry between two stamps: the relative pose, and the path and turn it took to get there."""

    delta: tuple[float, float, float]
    travel: float  # metres of path
    turn: float  # radians turned, every turn counted


@dataclass
class Window:
    index: int
    t: float  # the node's stamp (s): the middle echo's
    odometry: tuple[float, float, float]  # the robot's odometry pose at ``t``
    echoes: np.ndarray  # (E, 6) float32: ECHO_COLUMNS, sensor poses in the node's frame
    scans: int
    motion: Motion | None  # odometry from the previous window's node; None for the first window

    def prepared(self, pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Prepared:
        """The echoes as the engine takes them, with the node placed at ``pose``."""
        e = self.echoes.astype(np.float64)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        n = len(e)
        return Prepared(
            t=np.full(n, self.t),
            x=pose[0] + c * e[:, 0] - s * e[:, 1],
            y=pose[1] + s * e[:, 0] + c * e[:, 1],
            theta=wrap(pose[2] + e[:, 2]),
            half=e[:, 4],
            r=e[:, 3],
            max_range=e[:, 5],
            miss=np.zeros(n, dtype=bool),
            scan=np.arange(n, dtype=np.int64),
        )


class OdometryHistory:
    """The odometry samples decoded so far, kept from a given stamp on."""

    def __init__(self) -> None:
        self._pieces: list[PoseTrack] = []
        self._track: PoseTrack | None = None

    def add(self, track: PoseTrack) -> None:
        if len(track):
            self._pieces.append(track)
            self._track = None

    def track(self) -> PoseTrack:
        if self._track is None:
            parts = self._pieces
            self._track = PoseTrack.from_samples(
                np.concatenate([p.t for p in parts]),
                np.concatenate([p.x for p in parts]),
                np.concatenate([p.y for p in parts]),
                np.concatenate([p.theta for p in parts]),
            )
            self._pieces = [self._track]
        return self._track

    def at(self, t: float) -> tuple[float, float, float]:
        x, y, theta = self.track().at(np.array([t]))
        return float(x[0]), float(y[0]), float(theta[0])

    def motion(self, t0: float, t1: float) -> Motion:
        track = self.track()
        a, b = self.at(t0), self.at(t1)
        inside = (track.t > t0) & (track.t < t1)
        xs = np.concatenate([[a[0]], track.x[inside], [b[0]]])
        ys = np.concatenate([[a[1]], track.y[inside], [b[1]]])
        ths = np.concatenate([[a[2]], track.theta[inside], [b[2]]])
        dx, dy, dth = between(a, b)
        return Motion(
            (float(dx), float(dy), float(dth)),
            float(np.hypot(np.diff(xs), np.diff(ys)).sum()),
            float(np.abs(wrap(np.diff(ths))).sum()),
        )

    def forget_before(self, t: float) -> None:
        track = self.track()
        cut = int(np.searchsorted(track.t, t, side="right")) - 1
        if cut > 0:
            self._track = PoseTrack(track.t[cut:], track.x[cut:], track.y[cut:], track.theta[cut:])
            self._pieces = [self._track]


class WindowBuilder:
    """Readings in the odometry frame in, windows out, in time order.

    ``echoes``: echoes a window needs before it closes at the end of a scan; ``max_scans``
    closes it regardless (the odometry inside a window must stay accurate); ``max_range``:
    echoes farther than this (metres) are left out of windows.
    """

    def __init__(
        self,
        *,
        echoes: int,
        max_scans: int,
        max_range: float,
        min_step: float | None = 0.0,
        min_turn: float | None = 0.0,
    ) -> None:
        self.echoes, self.max_scans, self.max_range = echoes, max_scans, max_range
        self.min_step, self.min_turn = min_step, min_turn
        self.history = OdometryHistory()
        self._pending: list[Prepared] = []
        self._count = 0
        self._scans = 0
        self._last_scan: int | None = None
        self._skipped_scan: int | None = None
        self._previous_t: float | None = None
        self._closed_t: float | None = None  # the last echo of the window closed last
        self.windows = 0
        self.readings = 0
        self.skipped_scans = 0

    def add(self, readings: Readings) -> Iterator[Window]:
        """The windows that ``readings`` (the next ones in time, in whole or part scans) close."""
        self.readings += len(readings)
        prepared, _ = prepare(readings, ReadingPolicy())
        prepared = prepared[prepared.r <= self.max_range]
        if not len(prepared):
            return
        if self.min_step is None or self.min_turn is None:  # chosen by the sensor, from its first echoes
            wide = float(np.median(prepared.half)) * 2 > WIDE_CONE
            self.min_step = (0.0 if wide else NARROW_STEP[0]) if self.min_step is None else self.min_step
            self.min_turn = (0.0 if wide else NARROW_STEP[1]) if self.min_turn is None else self.min_turn
        cuts = np.flatnonzero(np.diff(prepared.scan)) + 1
        for begin, end in zip([0, *cuts.tolist()], [*cuts.tolist(), len(prepared)], strict=True):
            scan = prepared[begin:end]
            number = int(scan.scan[0])
            if number == self._skipped_scan:
                continue
            if number != self._last_scan:  # a new scan: the window may close before it
                if self._count >= self.echoes or self._scans >= self.max_scans:
                    window = self._close()
                    if window is not None:
                        yield window
                if not self._pending and not self._moved(float(scan.t.min())):
                    self._skipped_scan = number
                    self.skipped_scans += 1
                    continue
                self._scans += 1
                self._last_scan = number
            self._pending.append(scan)
            self._count += len(scan)

    def _moved(self, t: float) -> bool:
        """The robot has moved ``min_step`` metres or turned ``min_turn`` radians since the last window
        ended: a scan taken standing still, or a scan right after the last window (a lidar's, many a
        second), adds nothing but work (Cartographer's motion filter)."""
        step, turn = self.min_step or 0.0, self.min_turn or 0.0
        if self._closed_t is None or (step <= 0 and turn <= 0):
            return True
        motion = self.history.motion(self._closed_t, t)
        return motion.travel >= step or motion.turn >= turn

    def finish(self) -> Iterator[Window]:
        window = self._close()
        if window is not None:
            yield window

    def _close(self) -> Window | None:
        if not self._pending:
            return None
        echoes = Prepared.concatenate(self._pending)
        scans = self._scans
        self._pending, self._count, self._scans = [], 0, 0
        t = float(np.sort(echoes.t)[(len(echoes) - 1) // 2])
        node = self.history.at(t)
        x, y, theta = between(node, (echoes.x, echoes.y, echoes.theta))
        table = np.stack([x, y, theta, echoes.r, echoes.half, echoes.max_range], axis=1).astype(np.float32)
        motion = None if self._previous_t is None else self.history.motion(self._previous_t, t)
        window = Window(self.windows, t, node, table, scans, motion)
        self.windows += 1
        self._previous_t = t
        self._closed_t = float(echoes.t.max())
        self.history.forget_before(t)
        return window
