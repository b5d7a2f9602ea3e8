"""The pose corrector: odometry and readings in, the corrected poses of the windows' nodes out.

Cartographer's split (Hess et al., ICRA 2016), adapted to sonar. Each window (``windows``) becomes a
node of the pose graph (``graph``), predicted from the node before by odometry. Local matching: the
window is matched against the submap of the last few metres of path; the match is taken only when it
scores clearly above the prediction and places the window sharply (a lidar scan's match does, a
sonar window's seldom), and only along the directions it constrains (not along a corridor). Loop
closure: the window is searched against the local maps of older nodes near where it is predicted to
be, within the pose uncertainty the odometry has gathered since the last closure, and taken only when
no other place in the search fits nearly as well (shelf rows); each closure is a robust edge, and the
graph is optimised as it comes. At the end the first windows are tied to the later ones too and the
whole graph is optimised once more. A log where no window ever meets an older part of the path is
left as odometry, never made worse.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..poses import PoseTrack, between, compose
from ..readings import Readings
from .correction import Calibration, Correction, heading_drift
from .graph import PoseGraph, in_axes, odometry_sigmas
from .matcher import Match, Points, match
from .options import SlamOptions
from .submaps import Drawn, LocalMaps, Submap
from .windows import WIDE_CONE, Window, WindowBuilder

FREE_RATIO = 4.0  # free points kept per occupied one in a window (lidar's long beams)
START_SIGMAS = np.array([1e-3, 1e-3, 1e-4])  # the first node is where the odometry says: the map's frame
# The loop search spans 3 sigma of the pose uncertainty, at least MIN_SEARCH and at most the options'
# limit, which by default depends on the sensor: sonar cones are so wide that a window also fits
# places a metre away that merely look alike, where narrow lidar beams tell such places apart.
MIN_SEARCH = (0.2, math.radians(2.0))
# Nodes iSAM2 holds at most (see graph): a sonar window closes loops with several older ones, so on a
# long log that passes every place again and again a whole-log iSAM2 is most of the time and memory;
# a lidar scan closes about one, and holding old nodes fixed costs more there than it saves.
WIDE_HORIZON, NARROW_HORIZON = 800, 1_000_000
WIDE_SEARCH = (0.5, math.radians(5.0))  # metres, radians: windows of wide cones (sonar)
NARROW_SEARCH = (2.0, math.radians(15.0))  # windows of narrow beams (lidar)
LOCAL_XY, LOCAL_THETA = 0.15, math.radians(2.0)
SHARP = (0.1, math.radians(1.0))  # metres, radians: a local match must place the window better than this
# A loop closure is not taken when another place in its search scores this share of the best match or
# more: in shelf rows or along a row of like doors the best of two look-alikes is a coin toss, and a
# wrong closure taken with confidence bends all that comes after it.
RIVAL = 0.8
UPDATE_EVERY = 4  # nodes the graph takes in at once when no loop closes
REFRESH = 8  # nodes at least between reading every estimate back after loop closures
SETTLED = (0.05**2, math.radians(0.5) ** 2)  # variances right after a loop closure


@dataclass
class Figures:
    """What the corrector did, for summaries and manifests."""

    windows: int = 0
    readings: int = 0
    local_matches: int = 0
    local_tried: int = 0
    loop_closures: int = 0
    loop_tried: int = 0
    maps_drawn: int = 0
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)


class Corrector:
    """One pass over a log: ``odometry`` and ``readings`` as they are decoded, then ``finish``."""

    def __init__(self, options: SlamOptions) -> None:
        self.options = options
        self.builder = WindowBuilder(
            echoes=options.echoes,
            max_scans=options.max_scans,
            max_range=options.max_range,
            min_step=options.min_step,
            min_turn=math.radians(options.min_turn) if options.min_turn is not None else None,
        )
        self.windows: list[Window] = []
        self.graph = PoseGraph()
        self.maps = LocalMaps(self.windows, span=options.span, resolution=options.resolution, clip=options.clip)
        self.path = [0.0]  # odometry path length (m) up to each node
        self.uncertainty = SETTLED  # (xy, theta) variance gathered since the last loop closure
        self.search: tuple[float, float] | None = None  # the loop search's largest half widths, set by the sensor
        self.active: list[Submap] = []  # the submaps being filled, oldest first
        self._searched = 0  # the last node searched for loop closures
        self._refreshed = 0  # the last node after which every estimate was read back
        self._updated = 0  # the last node the graph took in
        self.figures = Figures()
        self._seconds = 0.0

    def odometry(self, track: PoseTrack) -> None:
        self.builder.history.add(track)

    def readings(self, readings: Readings) -> None:
        started = time.perf_counter()
        for window in self.builder.add(readings):
            self._add(window)
        self._seconds += time.perf_counter() - started

    def finish(self) -> Correction:
        started = time.perf_counter()
        for window in self.builder.finish():
            self._add(window)
        figures = self.figures
        figures.windows, figures.readings = len(self.windows), self.builder.readings
        times = np.array([w.t for w in self.windows])
        odometry = np.array([w.odometry for w in self.windows]).reshape(-1, 3)
        if not figures.loop_closures:
            figures.notes.append(
                "no window met an older part of the path (the robot never came back), so the poses are the "
                "odometry's, uncorrected"
            )
            corrected = odometry.copy()
        else:
            self.graph.update(full=True)
            self._tie_start()
            corrected = self.graph.polish()
        figures.maps_drawn = self.maps.drawn
        figures.seconds = self._seconds + time.perf_counter() - started
        return Correction(times, odometry, corrected, report=self.report())

    @property
    def travel(self) -> np.ndarray:
        """Odometry path (m) between consecutive nodes."""
        return np.diff(np.asarray(self.path))

    def report(self) -> dict[str, Any]:
        f = self.figures
        return {
            "windows": f.windows,
            "readings": f.readings,
            "local_matches": f.local_matches,
            "local_tried": f.local_tried,
            "loop_closures": f.loop_closures,
            "loop_tried": f.loop_tried,
            "maps_drawn": f.maps_drawn,
            "seconds": round(f.seconds, 3),
            "notes": list(f.notes),
        }

    # ---- one window ------------------------------------------------------------------

    def _add(self, window: Window) -> None:
        o = self.options
        k = len(self.windows)
        self.windows.append(window)
        if k == 0:
            wide = bool(len(window.echoes)) and float(np.median(window.echoes[:, 4])) * 2 > WIDE_CONE
            default = WIDE_SEARCH if wide else NARROW_SEARCH
            self.search = (
                o.search_xy if o.search_xy is not None else default[0],
                math.radians(o.search_theta) if o.search_theta is not None else default[1],
            )
            self.graph.horizon = o.horizon if o.horizon is not None else (WIDE_HORIZON if wide else NARROW_HORIZON)
            self.graph.add_node(0, window.odometry, prior=START_SIGMAS)
            self.graph.update()
            self._insert(0, Drawn.of(window, resolution=o.resolution, clip=o.clip, free_ratio=FREE_RATIO))
            return
        motion = window.motion
        assert motion is not None
        self.path.append(self.path[-1] + motion.travel)
        px, py, pth = compose(tuple(self.graph.poses[k - 1]), motion.delta)
        prediction = (float(px), float(py), float(pth))
        sigmas = odometry_sigmas(motion, per_metre=o.odometry_per_metre, per_radian=o.odometry_per_radian)
        self.graph.add_node(k, prediction)
        self.graph.add_odometry(k - 1, k, motion.delta, sigmas)
        var_xy, var_theta = self.uncertainty
        var_theta += sigmas[2] ** 2
        var_xy += sigmas[0] ** 2 + var_theta * motion.travel**2
        self.uncertainty = (var_xy, var_theta)
        drawn = Drawn.of(window, resolution=o.resolution, clip=o.clip, free_ratio=FREE_RATIO)
        points = drawn.points if drawn is not None else None
        closed = False
        if points is not None:
            self._local(k, points, prediction)
            if self.path[k] - self.path[self._searched] >= o.loop_every:
                self._searched = k
                closed = self._loops(k, points)
        # The graph takes new nodes a few at a time, and at once after a closure; every estimate is read
        # back after a closure, but not after every one when they come thick.
        refresh = closed and k - self._refreshed >= REFRESH
        if closed or k - self._updated >= UPDATE_EVERY:
            self.graph.update(full=refresh)
            self._updated = k
        if refresh:
            self._refreshed = k
        self._insert(k, drawn)

    def _in_frame(self, submap: Submap, pose: tuple[float, float, float]) -> tuple[float, float, float]:
        """A pose of the graph's current estimate in the frame of ``submap``."""
        a = self.graph.pose(submap.anchor)
        x, y, th = compose(submap.frame, between((a[0], a[1], a[2]), pose))
        return float(x), float(y), float(th)

    def _insert(self, k: int, drawn: Drawn | None) -> None:
        """Window ``k`` into the active submaps, a new submap begun every half submap of path."""
        o = self.options
        here = self.graph.poses[k]
        pose = (float(here[0]), float(here[1]), float(here[2]))
        step = self.path[k] - (self.path[k - 1] if k else 0.0)
        if not self.active or self.path[k] - self.path[self.active[-1].anchor] >= o.submap / 2:
            self.active.append(Submap(k, pose, resolution=o.resolution, clip=o.clip))
        for submap in self.active:
            if drawn is not None:
                submap.insert(drawn, self._in_frame(submap, pose))
            submap.path += step
        while len(self.active) > 1 and self.active[0].path >= o.submap:
            self.active.pop(0)

    def _matched(
        self,
        anchor: int,
        points: Points,
        guess: tuple[float, float, float],
        xy: float,
        theta: float,
        limit: int,
        rival_below: float | None = None,
    ) -> Match | None:
        """``points`` matched against the local map of ``anchor`` (of windows before ``limit``), searched
        within ``xy`` metres and ``theta`` radians of ``guess`` (in the map frame); None when there is no
        such map or another place fits ``rival_below`` as well."""
        local = self.maps.get(anchor, self.graph.poses, limit)
        if local is None:
            return None
        a = self.graph.poses[anchor]
        rx, ry, rth = between((a[0], a[1], a[2]), guess)
        relative = (float(rx), float(ry), float(rth))
        return match(
            points,
            local,
            relative,
            half_xy=xy,
            half_theta=theta,
            tau_per_weight=self.options.tau,
            rival_below=rival_below,
        )

    def _local(self, k: int, points: Points, prediction: tuple[float, float, float]) -> None:
        """Match against the oldest active submap, the path just before. The match is taken only when it
        scores clearly above the prediction and places the window sharply (within SHARP): a sonar
        window seldom does (its cones are too wide to place it as well as a few metres of odometry
        can), a lidar scan does."""
        o = self.options
        submap = self.active[0] if self.active else None
        local = submap.local_map() if submap is not None else None
        if submap is None or local is None:
            return
        self.figures.local_tried += 1
        guess = self._in_frame(submap, prediction)
        found = match(
            points,
            local,
            guess,
            half_xy=LOCAL_XY,
            half_theta=LOCAL_THETA,
            tau_per_weight=self.options.tau,
            sharper_than=SHARP,
        )
        if found is None or found.score < o.min_score or found.gain < o.local_gain:
            return
        relative = between(submap.frame, found.pose)
        pose = (float(relative[0]), float(relative[1]), float(relative[2]))
        self.graph.add_match(submap.anchor, k, pose, in_axes(submap.frame, found.covariance), robust=True)
        self.figures.local_matches += 1

    def _tie_start(self) -> None:
        """Match the first windows against the local maps of later ones that pass by them.

        The map's frame is where the first node is: nothing else says where the map is turned to, so
        the first windows must sit firmly in the map the later ones make. Searching only backwards in
        time ties them in only as well as the later windows happen to pick them as anchors.
        """
        o = self.options
        poses = self.graph.poses
        path = np.asarray(self.path)
        for j in np.flatnonzero(path <= o.loop_gap).tolist():
            drawn = Drawn.of(self.windows[j], resolution=o.resolution, clip=o.clip, free_ratio=FREE_RATIO)
            points = drawn.points if drawn is not None else None
            if points is None:
                continue
            later = np.flatnonzero(path >= path[j] + o.loop_gap)
            distance = np.hypot(poses[later, 0] - poses[j, 0], poses[later, 1] - poses[j, 1])
            order = later[np.argsort(distance, kind="stable")][: 4 * o.loops]
            anchors: list[int] = []
            for anchor in order[distance[np.argsort(distance, kind="stable")][: 4 * o.loops] <= o.loop_radius].tolist():
                if len(anchors) >= o.loops or any(abs(anchor - a) <= o.span for a in anchors):
                    continue
                anchors.append(anchor)
                guess = (float(poses[j, 0]), float(poses[j, 1]), float(poses[j, 2]))
                found = self._matched(anchor, points, guess, *MIN_SEARCH, limit=len(self.windows))
                if found is not None and found.score >= o.min_score:
                    self.graph.add_match(anchor, j, found.pose, found.covariance, robust=True)
                    self.figures.loop_closures += 1

    def _loops(self, k: int, points: Points) -> bool:
        """Search older local maps near the node; add each closure found. Whether any was. A match
        that another place in the search fits nearly as well is not taken (see RIVAL)."""
        o = self.options
        poses = self.graph.poses
        here = poses[k]
        old = np.flatnonzero(np.asarray(self.path[:k]) <= self.path[k] - o.loop_gap)
        if not len(old):
            return False
        var_xy, var_theta = self.uncertainty
        assert self.search is not None
        half_xy = float(np.clip(3 * math.sqrt(var_xy), MIN_SEARCH[0], max(self.search[0], MIN_SEARCH[0])))
        half_theta = float(np.clip(3 * math.sqrt(var_theta), MIN_SEARCH[1], max(self.search[1], MIN_SEARCH[1])))
        distance = np.hypot(poses[old, 0] - here[0], poses[old, 1] - here[1])
        near = old[distance <= o.loop_radius + half_xy]
        order = near[np.argsort(distance[distance <= o.loop_radius + half_xy], kind="stable")]
        limit = int(old[-1]) + 1
        anchors: list[int] = []
        found_any = False
        for anchor in order.tolist():
            if len(anchors) >= o.loops:
                break
            if any(abs(anchor - a) <= o.span for a in anchors):
                continue
            anchors.append(anchor)
            self.figures.loop_tried += 1
            guess = (float(here[0]), float(here[1]), float(here[2]))
            found = self._matched(anchor, points, guess, half_xy, half_theta, limit=limit, rival_below=RIVAL)
            if found is None or found.score < o.min_score:
                continue
            self.graph.add_match(anchor, k, found.pose, found.covariance, robust=True)
            self.figures.loop_closures += 1
            found_any = True
        if found_any:
            self.uncertainty = SETTLED
        return found_any


SIGNIFICANT = 2.0  # standard errors a heading drift must stand out by to be calibrated away
LOCAL_HOLDS = 0.5  # share of windows placed by local matching past which calibrating is not worth a pass

Pass = Callable[[Corrector, Callable[[PoseTrack], PoseTrack] | None], None]


def correct_log(run_pass: Pass, options: SlamOptions) -> Correction:
    """The corrected poses of a log. ``run_pass(corrector, transform)`` feeds the corrector one pass
    over the log, the odometry samples passed through ``transform`` (when not None) first.

    A first pass corrects the odometry as it is. When its result shows the odometry turning steadily
    one way (the heading it gains per metre stands out of the noise), that drift is calibrated away
    and a second pass corrects the calibrated odometry, whose predictions and loop searches are then
    closer to the truth from the start. That is worth a second pass only where local matching could
    not hold the heading itself: where most windows were placed by it (a lidar's scans), the drift
    between loop closures is already the matcher's, not the odometry's.
    """
    first = Corrector(options)
    run_pass(first, None)
    correction = first.finish()
    report = dict(correction.report)
    figures, travel = first.figures, first.travel
    # Its graph, windows and local maps sit in reference cycles: freed now, a second pass does not hold
    # two passes' worth of them (40 MB at 2000 steps).
    del first
    gc.collect()
    if options.calibrate and figures.loop_closures and figures.local_matches < LOCAL_HOLDS * figures.windows:
        drift, error = heading_drift(correction.times, correction.odometry, correction.corrected, travel)
        report["heading_drift_per_metre"] = drift
        report["heading_drift_error"] = error
        if abs(drift) > SIGNIFICANT * error:
            calibration = Calibration(drift)
            second = Corrector(options)
            run_pass(second, calibration.start())
            correction = replace(second.finish(), calibration=calibration)
            report = {**correction.report, "first_pass": report, "heading_drift_per_metre": drift}
            report["seconds"] = round(report["seconds"] + report["first_pass"]["seconds"], 3)
    return replace(correction, report=report)
