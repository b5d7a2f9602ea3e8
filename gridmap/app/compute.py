"""COMP_GRID_FROM_DATA: a recording in, a map set out.

A recording is mapped as it is decoded (:class:`~gridmap.inputs.extract.InputStream`
into a growing :class:`~gridmap.engine.MapAccumulator`), so memory stays at
the grid plus a batch of messages however long the log. The map set
(layers, YAML, PNG, manifest, and on request the difference picture, the
Nav2 files and the MCAP) is written as a whole, and never over a map made
with other settings unless the user asks.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..engine import MapAccumulator, MapResult, Prepared, build_map, extent_of, fitted_grid, prepare
from ..engine.policy import Counts
from ..errors import InputError, ParameterError
from ..grid import GridSpec
from ..inputs.extract import Extraction, InputStream
from ..io.png import legend_png
from ..models.base import Theory, UpdateRule, maps_whole_log, theory_label
from ..readings import Readings
from ..world import load_world, parse_world
from .options import ComputeOptions

if TYPE_CHECKING:
    from ..evaluate import Truth

BUNDLED_NAME = "tour-default-seed0.mcap"
PARALLEL_MIN_UPDATES = 5_000_000  # below this many expected cell updates, threads cost more than they save


@dataclass
class Mapped:
    """One recording mapped, not yet written."""

    path: Path
    theory: Theory
    options: ComputeOptions
    extraction: Extraction
    result: MapResult
    seconds_read: float
    world_text: str | None = None  # the recording's attached world, if any
    snapshots: list[tuple[float, MapResult]] = field(default_factory=list)  # (stamp, map so far)
    given: Path | None = None  # the recording's path as the user gave it, when ``path`` is another spelling

    @property
    def label(self) -> str:
        return theory_label(self.theory)


def bundled_recording() -> Path:
    """The recording that ships in ``recordings/`` of the source tree."""
    candidates = [
        Path(__file__).resolve().parents[2] / "recordings" / BUNDLED_NAME,
        Path.cwd() / "recordings" / BUNDLED_NAME,
    ]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise InputError(f"the bundled recording recordings/{BUNDLED_NAME} is not here; give a recording PATH")


def fit_partial(extent: tuple[float, float, float, float], options: ComputeOptions) -> GridSpec:
    """The grid when only one of --origin and --size is given: the other fitted to ``extent``."""
    g = options.grid
    res = g.resolution
    fitted = GridSpec.around(extent[0] - res, extent[1] - res, extent[2] + res, extent[3] + res, res)
    if g.origin is not None:
        ox, oy = g.origin
        cols = max(1, math.ceil((extent[2] + res - ox) / res - 1e-9))
        rows = max(1, math.ceil((extent[3] + res - oy) / res - 1e-9))
        return GridSpec(ox, oy, res, rows, cols)
    assert g.size is not None
    return GridSpec(fitted.origin_x, fitted.origin_y, res, g.size[0], g.size[1])


PIECE_READINGS = 1 << 14


def piece_end(scan: np.ndarray, size: int = PIECE_READINGS) -> int:
    """Where the first piece of about ``size`` readings ends without cutting a scan (a scan
    larger than ``size`` is a piece of its own)."""
    if len(scan) <= size:
        return len(scan)
    end = int(np.searchsorted(scan, scan[size], side="left"))
    return end if end > 0 else int(np.searchsorted(scan, scan[0], side="right"))


@dataclass
class _Read:
    """A recording read through the engine: the stream, and what was folded or held."""

    stream: InputStream
    extraction: Extraction
    accumulator: MapAccumulator | None
    parts: list[Prepared]
    counts: Counts
    snapshots: list[tuple[float, MapResult]]
    world_text: str | None


def _read(
    path: Path,
    options: ComputeOptions,
    theory: Theory,
    *,
    window: tuple[float, float] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> _Read:
    stream = InputStream(
        path,
        pose=options.pose,
        pose_topic=options.pose_topic,
        rig=options.rig,
        beam_fov=options.beam_fov,
        keep_path=options.mcap,
        window=window,
        slam=options.slam,
    )
    fixed = options.grid.fixed()
    accumulator = None  # readings held whole: a whole-log mapper's, or to fit a grid given only in part
    if isinstance(theory, UpdateRule) and not options.grid.partial:
        accumulator = MapAccumulator(theory, fixed, resolution=options.grid.resolution, jobs=options.jobs)
    parts: list[Prepared] = []
    counts = Counts()
    snapshots: list[tuple[float, MapResult]] = []
    total = sum(max(c.count, 0) for c in stream.sensors) * stream.passes
    if on_progress is not None:  # a corrector's passes over the file come before the first readings
        stream.progress = lambda: on_progress(stream.sensor_messages, total)
    next_snapshot = options.snapshot_every
    last_stamp = math.nan

    def fold(batch: Readings) -> None:
        nonlocal counts, next_snapshot, last_stamp
        while len(batch):
            snapshotting = bool(options.snapshot_every) and accumulator is not None
            if snapshotting and batch.scan[0] >= next_snapshot:
                assert accumulator is not None
                if accumulator.grid is not None:
                    snapshots.append((last_stamp, accumulator.result()))
                behind = (int(batch.scan[0]) - next_snapshot) // options.snapshot_every
                next_snapshot += options.snapshot_every * (behind + 1)
                continue
            # Readings go to the engine in pieces of whole scans (memory stays flat however long
            # the log), and with snapshots a piece ends where a snapshot falls due (every N scans).
            cut = piece_end(batch.scan)
            if snapshotting:
                cut = min(cut, int(np.searchsorted(batch.scan, next_snapshot)))
            readings, batch = batch[:cut], batch[cut:]
            last_stamp = float(readings.t[-1])
            prepared, batch_counts = prepare(readings, options.policy)
            if accumulator is None:
                parts.append(prepared)
                counts += batch_counts
            else:
                accumulator.add(prepared, batch_counts)

    try:
        # The stream's batches are joined up to a piece: enough work per kernel call for threads.
        held: list[Readings] = []
        for batch in stream:
            held.append(batch)
            if sum(len(b) for b in held) >= PIECE_READINGS:
                fold(Readings.concatenate(held))
                held = []
        if held:
            fold(Readings.concatenate(held))
        world_text = stream.source.world_text  # attachments are read on the way
    finally:
        stream.source.close()
    return _Read(stream, stream.extraction(), accumulator, parts, counts, snapshots, world_text)


def map_recording(
    path: Path,
    options: ComputeOptions,
    theory: Theory | None = None,
    *,
    on_progress: Callable[[int, int], None] | None = None,
    on_iteration: Callable[[int, float], None] | None = None,
) -> Mapped:
    """Read, extract and map one recording; nothing is written.

    ``on_progress(done, total)`` is told the messages read so far (total: the
    recording's message count where known, else 0); a theory that searches for its map
    (``--model forward``) tells ``on_iteration(iteration, log_posterior)`` after each sweep.
    """
    theory = theory or options.theory()
    started = time.perf_counter()
    read = _read(path, options, theory, on_progress=on_progress)
    extraction, accumulator = read.extraction, read.accumulator
    if accumulator is None:
        whole_log = Prepared.concatenate(read.parts) if read.parts else None
        result = map_whole(whole_log, read.counts, theory, options, str(path), extraction.pose_topic, on_iteration)
    else:
        if accumulator.grid is None:
            raise InputError(_nothing_to_map(str(path), accumulator.counts, extraction.pose_topic))
        result = accumulator.result()
    seconds = time.perf_counter() - started - result.seconds
    return Mapped(path, theory, options, extraction, result, seconds, read.world_text, read.snapshots)


@dataclass
class Slice:
    """One time slice of a recording mapped, to be merged with the others (see merge_slices)."""

    state: dict[str, Any]
    extraction: Extraction
    world_text: str | None
    seconds: float


def map_slice(path: Path, options: ComputeOptions, window: tuple[float, float]) -> Slice:
    """The readings of ``path`` stamped in ``window`` (seconds, lo <= t < hi), folded into layers
    (an order-free theory on a growing or the given grid)."""
    theory = options.theory()
    if maps_whole_log(theory) or not theory.fusion.order_free or options.grid.partial:
        raise ParameterError(
            f"--split needs an order-free fusion on a whole grid: {theory_label(theory)} "
            + ("maps all readings at once" if maps_whole_log(theory) else "applies its updates in time order")
        )
    started = time.perf_counter()
    read = _read(path, options, theory, window=window)
    assert read.accumulator is not None
    return Slice(read.accumulator.state(), read.extraction, read.world_text, time.perf_counter() - started)


def merge_slices(path: Path, options: ComputeOptions, slices: list[Slice]) -> Mapped:
    """The map of the whole recording from its slices (equal to the one-process map to rounding)."""
    theory = options.theory()
    assert isinstance(theory, UpdateRule), "map_slice maps update rules only"
    merged = MapAccumulator.merged(theory, options.grid.resolution, [s.state for s in slices])
    extraction = slices[0].extraction
    if merged.grid is None:
        raise InputError(_nothing_to_map(str(path), merged.counts, extraction.pose_topic))
    warnings = list(dict.fromkeys(w for s in slices for w in s.extraction.warnings))
    outside = sum(s.extraction.outside_pose_span for s in slices)
    extraction = replace(extraction, warnings=warnings, outside_pose_span=outside, readings=None)
    result = merged.result()
    seconds = sum(s.seconds for s in slices) - result.seconds
    return Mapped(path, theory, options, extraction, result, seconds, slices[0].world_text)


def _nothing_to_map(source: str, counts: Counts, pose_topic: str) -> str:
    if counts.skipped_max_range and not counts.used:
        return (
            f"{source}: all {counts.skipped_max_range} readings are max-range readings, which --max-range skip "
            "leaves out; try --max-range clear or use"
        )
    if counts.skipped_invalid and not counts.used:
        return f"{source}: none of the {counts.skipped_invalid} readings is usable (range, pose or aperture not finite)"
    return f"{source}: no sonar readings inside the time span of the poses ({pose_topic})"


def map_whole(
    prepared: Prepared | None,
    counts: Counts,
    theory: Theory,
    options: ComputeOptions,
    source: str,
    pose_topic: str,
    on_iteration: Callable[[int, float], None] | None = None,
) -> MapResult:
    """Map readings held in memory: grids fitted only in part, row bands in threads, whole-log theories."""
    if prepared is None or not len(prepared):
        raise InputError(_nothing_to_map(source, counts, pose_topic))
    grid = options.grid.fixed()
    if grid is None:
        extent = extent_of(theory, prepared, options.grid.resolution)
        assert extent is not None
        grid = fit_partial(extent, options) if options.grid.partial else fitted_grid(extent, options.grid.resolution)
    return build_map(prepared, grid, theory, counts=counts, jobs=options.jobs, on_iteration=on_iteration)


def map_readings(readings: Readings, grid: GridSpec | None, theory: Theory, options: ComputeOptions) -> MapResult:
    """Map a readings table held in memory (sweeps, tests)."""
    prepared, counts = prepare(readings, options.policy)
    return build_map(prepared, grid, theory, counts=counts, resolution=options.grid.resolution)


# ---- evaluation ----------------------------------------------------------------------


def truth_for(grid: GridSpec, options: ComputeOptions, world_text: str | None, source: str) -> Truth:
    """Ground truth on ``grid``: --truth, else --world, else the world attached to the recording."""
    from ..evaluate import truth_from_map, truth_from_world  # evaluation only: not loaded for plain maps

    if options.truth_map is not None:
        return truth_from_map(options.truth_map, grid)
    if options.truth_world is not None:
        return truth_from_world(load_world(options.truth_world), grid)
    if world_text is not None:
        return truth_from_world(parse_world(world_text, f"{source} (attached world)"), grid)
    raise InputError(f"{source}: no ground truth (no world attached); give --world or --truth")


def has_truth(options: ComputeOptions, world_text: str | None) -> bool:
    return options.truth_map is not None or options.truth_world is not None or world_text is not None


def evaluation(mapped: Mapped, options: ComputeOptions) -> tuple[dict[str, float], bytes]:
    """The metrics of a mapped recording and its difference picture."""
    result = mapped.result
    from ..evaluate import difference_rgb, metrics
    from ..evaluate.difference import LEGEND

    truth = truth_for(result.grid, options, mapped.world_text, str(mapped.path))
    score, observed = scored_as_written(mapped)
    values = metrics(score, observed, truth, margin=options.margin, resolution=result.grid.resolution)
    picture = legend_png(difference_rgb(score, observed, truth, margin=options.margin), LEGEND)
    return values, picture


def scored_as_written(mapped: Mapped) -> tuple[np.ndarray, np.ndarray]:
    """The score and observed cells of the map as its files hold it (each layer in 100 levels), so
    that ``compute --evaluate`` and ``gridmap evaluate`` of the written set give the same figures; the
    unrounded map when the layers written (``--layers``) do not hold all the score needs."""
    from ..io.maps import scored_as_written as written

    theory, result = mapped.theory, mapped.result
    try:
        return written(theory, result.layers, mapped.options.layers)
    except KeyError:
        return np.asarray(theory.score(result.layers), dtype=np.float64), result.observed
