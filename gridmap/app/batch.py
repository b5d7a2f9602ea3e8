"""Many recordings at once: folder trees mirrored under the output folder, in parallel processes."""

from __future__ import annotations

import json
import multiprocessing
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..errors import GridmapError, InputError
from ..recording import RECORDING_SUFFIXES, is_rosbag2
from .compute import map_recording
from .options import ComputeOptions
from .written import summary_line, write_maps


@dataclass(frozen=True)
class Job:
    path: Path
    outdir: Path
    label: str  # how the summary names it: the path relative to the folder given
    given: Path | None = None  # the path as the user gave it, when ``path`` was resolved for a worker


@dataclass
class Outcome:
    job: Job
    ok: bool
    line: str  # the summary line, or the error
    readings: int = 0
    cells: int = 0
    seconds: float = 0.0
    warnings: tuple[str, ...] = ()
    files: dict[Path, bytes] | None = None  # the files' bytes, when a remote worker sends them back
    mapped: Any = None  # with ``files``: the map they hold, for the summary line


def is_recording(path: Path) -> bool:
    return (path.is_file() and path.suffix.lower() in RECORDING_SUFFIXES) or is_rosbag2(path)


def _walk(folder: Path, follow: bool) -> Iterator[Path]:
    """Files under ``folder``, and rosbag2 folders as one item each (their insides are the bag's).
    Followed links never lead into a folder already walked (a link to a parent would never end)."""
    walked: set[str] = set()
    for root, dirs, files in os.walk(folder, followlinks=follow):
        here = Path(root)
        walked.add(os.path.realpath(root))
        bags = [d for d in dirs if is_rosbag2(here / d)]
        for d in sorted(bags):
            yield here / d
        dirs[:] = sorted(
            d for d in dirs if d not in bags and not d.startswith(".") and os.path.realpath(here / d) not in walked
        )
        for name in sorted(files):
            yield here / name


def _target(link: Path) -> Path | None:
    """Where a link leads; None when it leads nowhere (broken, or round in a loop)."""
    try:
        return link.resolve(strict=True)
    except (OSError, RuntimeError):  # RuntimeError: a loop, before Python 3.13
        return None


def _outside(target: Path, tree: Path) -> bool:
    return target != tree and tree not in target.parents


MANIFEST_BYTES = 4 << 20  # a map set's manifest is a few kilobytes; anything larger is not one


def _map_sets(folder: Path) -> dict[str, set[str]]:
    """The files of each map set gridmap wrote in ``folder``, by stem, as their manifests list them."""
    sets: dict[str, set[str]] = {}
    for manifest in folder.glob("*.json"):
        try:
            if manifest.stat().st_size > MANIFEST_BYTES:
                continue
            doc = json.loads(manifest.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError):
            continue
        files = doc.get("files") if isinstance(doc, dict) else None
        if str(doc.get("generator", "")).startswith("gridmap") and isinstance(files, dict):
            sets[manifest.stem] = {str(name) for name in files.values()} | {manifest.name}
    return sets


def plan(paths: list[Path], outdir: Path, *, follow_symlinks: bool = False) -> tuple[list[Job], list[str]]:
    """Jobs for every recording named or found in folders, and a note for each file skipped.

    A single folder's tree is mirrored directly under ``outdir``; with several
    paths, each folder's tree goes under ``outdir/FOLDER_NAME``. Links that
    lead out of a folder are not followed unless ``follow_symlinks``.
    """
    jobs: list[Job] = []
    notes: list[str] = []
    taken: set[Path] = set()
    for path in paths:
        if path.is_dir() and not is_rosbag2(path):
            base = outdir if len(paths) == 1 else outdir / path.resolve().name
            tree = path.resolve()
            found = 0
            sets: dict[Path, dict[str, set[str]]] = {}
            for file in sorted(_walk(path, follow_symlinks)):
                rel = file.relative_to(path)
                if any(part.startswith(".") for part in rel.parts):
                    continue  # hidden files: editor and OS leftovers
                own = sets.setdefault(file.parent, _map_sets(file.parent))
                stem = next((s for s, names in own.items() if file.name in names), None)
                if stem is not None:  # gridmap's own output, never an input (a map MCAP holds no sonar)
                    if file.name == f"{stem}.json":
                        notes.append(f"skipping {path / rel.parent / stem}.*: a map set gridmap wrote")
                    continue
                if file.is_symlink():
                    target = _target(file)
                    if target is None:
                        notes.append(f"skipping {path / rel}: a link that leads nowhere (broken, or round in a loop)")
                        continue
                    if not follow_symlinks and _outside(target, tree):
                        notes.append(f"skipping {path / rel}: a link out of {path} (give --follow-symlinks to map it)")
                        continue
                if is_recording(file):
                    if _first(file, taken, notes, str(path / rel)):
                        jobs.append(Job(file, base / rel.parent, str(path / rel)))
                    found += 1
                else:
                    notes.append(f"skipping {path / rel}: not a recording")
            if not found:
                raise InputError(f"no recordings (*.mcap, *.bag, rosbag2 folders) in folder {path}")
        elif path.exists():
            if _first(path, taken, notes, str(path)):
                jobs.append(Job(path, outdir, str(path)))  # a file, or a rosbag2 folder
        else:
            raise InputError(f"recording not found: {path}")
    return jobs, notes


def _first(path: Path, taken: set[Path], notes: list[str], shown: str) -> bool:
    """Whether ``path`` is named for the first time (the same file twice would be mapped twice at
    once into the same files); a note when it is not."""
    try:
        key = path.resolve()
    except (OSError, RuntimeError):
        key = path.absolute()
    if key in taken:
        notes.append(f"skipping {shown}: given more than once, mapped once")
        return False
    taken.add(key)
    return True


def run_job(job: Job, options: ComputeOptions, recorded_as: Path | None = None) -> Outcome:
    """Map and write one recording; any failure becomes an outcome, never an exception.
    ``recorded_as``: the path the map names, when ``job.path`` is a copy of it (shipped to a worker)."""
    try:
        mapped = map_recording(job.path, replace(options, jobs=1))
        mapped.path, mapped.given = recorded_as or mapped.path, job.given
        return written_outcome(job, write_maps(mapped, job.outdir))
    except Exception as exc:  # one broken recording must not stop the batch
        return failed_outcome(job, exc)


def written_outcome(job: Job, written: Any, note: str = "") -> Outcome:
    """The outcome of a recording whose map set is written: its summary line and figures."""
    mapped = written.mapped
    r = mapped.result
    return Outcome(
        job,
        True,
        f"{summary_line(written)} -> {job.outdir / written.stem}.*{note}",
        r.readings_used,
        r.cells_touched,
        mapped.seconds_read + r.seconds,
        tuple(mapped.extraction.warnings),
    )


def failed_outcome(job: Job, exc: Exception) -> Outcome:
    """Our own errors say what is wrong; anything else is named with the recording it broke on."""
    if isinstance(exc, GridmapError):
        return Outcome(job, False, str(exc))
    return Outcome(job, False, f"{job.path}: cannot be mapped ({type(exc).__name__}: {str(exc)[:200]})")


def default_jobs() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def process_pool(
    workers: int, initializer: Callable[..., object] | None = None, initargs: tuple[Any, ...] = ()
) -> ProcessPoolExecutor:
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    context = multiprocessing.get_context(method)
    if initializer is None:
        return ProcessPoolExecutor(max_workers=workers, mp_context=context)
    return ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=initializer, initargs=initargs)


def run_jobs(jobs: list[Job], options: ComputeOptions, workers: int) -> Iterator[Outcome]:
    """Outcomes in the order of ``jobs``; ``workers`` processes when more than one is useful."""
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            yield run_job(job, options)
        return
    with process_pool(min(workers, len(jobs))) as pool:
        yield from pool.map(run_job, jobs, [options] * len(jobs))


def summary_table(outcomes: list[Outcome], notes: list[str]) -> list[str]:
    width = max([len(o.job.label) for o in outcomes] + [9])
    lines = [f"{'recording':{width}s}  {'status':7s} {'readings':>8s} {'cells':>7s} {'seconds':>7s}"]
    for o in outcomes:
        if o.ok:
            lines.append(f"{o.job.label:{width}s}  {'ok':7s} {o.readings:8d} {o.cells:7d} {o.seconds:7.2f}")
        else:
            lines.append(f"{o.job.label:{width}s}  {'FAILED':7s} {o.line}")
    for note in notes:
        lines.append(
            f"{note.removeprefix('skipping ').split(': ')[0]:{width}s}  {'skipped':7s} {note.split(': ', 1)[-1]}"
        )
    return lines
