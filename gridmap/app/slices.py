"""One long recording on every core: time slices mapped in processes and merged (``--jobs``).

Decoding a recording runs on one core, and it is most of the time a long log takes, so threads that
share the fold do not pay. A long MCAP file is cut into as many time slices as there are jobs, as
``--split`` cuts it for a cluster; each slice is read (the summary's chunk index lets it skip the
others' chunks) and folded in a process of its own, and the layers are merged. Only order-free
fusions on a whole grid can be merged so: the maps are then the one-process maps to the byte.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from ..errors import GridmapError
from .batch import process_pool
from .cluster import slice_check, time_slices
from .compute import Mapped, map_recording, map_slice, merge_slices
from .options import ComputeOptions

# Below this a recording maps in about a second: the processes' start-up would cost more than
# they save.
MIN_SPLIT_BYTES = 16 << 20


def local_slices(path: Path, options: ComputeOptions) -> list[tuple[float, float]]:
    """The time windows to map ``path`` in, a process each (none: map it in one, as always)."""
    if options.jobs < 2 or options.mcap or options.pose in ("slam", "encoders"):
        return []
    try:
        if not path.is_file() or path.suffix.lower() != ".mcap" or path.stat().st_size < MIN_SPLIT_BYTES:
            return []
        slice_check(options)
        return _windows(path, options)
    except (GridmapError, OSError):  # the one-process run will say what is wrong
        return []


def _windows(path: Path, options: ComputeOptions) -> list[tuple[float, float]]:
    """``options.jobs`` windows over the recording's span, unless its poses need the whole log: corrected
    (its only poses are odometry) or integrated from its wheel encoders."""
    from ..poses.sources import choose_pose
    from ..recording import open_recording

    source = open_recording(path)
    try:
        has_wheels = "wheel_radius" in source.info
        choice = choose_pose(
            list(source.channels.values()),
            options.pose,
            options.pose_topic,
            has_wheel_parameters=has_wheels,
            source=str(path),
        )
        if choice.corrected or choice.wheels:
            return []
        return time_slices(path, options.jobs, source=source)
    finally:
        source.close()


def map_in_slices(
    path: Path, options: ComputeOptions, windows: list[tuple[float, float]], on_slice: Callable[[], None] | None = None
) -> Mapped:
    """The map of ``path`` from its time ``windows``, each mapped in a process of its own."""
    one = replace(options, jobs=1)
    try:
        with process_pool(len(windows)) as pool:
            futures = [pool.submit(map_slice, path, one, window) for window in windows]
            slices = []
            for future in futures:
                slices.append(future.result())
                if on_slice is not None:
                    on_slice()
    except GridmapError:
        raise
    except Exception:  # a process that could not start or died (out of memory, say): one process then
        return map_recording(path, options)
    return merge_slices(path, options, slices)
