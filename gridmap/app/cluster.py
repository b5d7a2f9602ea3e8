"""Beyond one machine: recordings, sweep combinations and time slices of one log as tasks on a
Dask cluster (``--scheduler ADDRESS``, or ``local`` for a LocalCluster on this machine).

Workers read the recordings at the paths given (a filesystem they all see); the maps they make
come back to the client as file bytes and are written under ``-o`` exactly as a local run
writes them, unless ``--shared-output`` lets the workers write into ``-o`` themselves. A task
whose worker dies is run again by Dask elsewhere.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..errors import GridmapError, InputError, ParameterError
from ..models.base import maps_whole_log, theory_label
from .batch import Job, Outcome, default_jobs, failed_outcome, run_job, written_outcome
from .compute import Mapped, map_slice, merge_slices
from .options import ComputeOptions
from .written import check_overwrite, map_files, write_maps

CONNECT_TIMEOUT = 10.0  # seconds to reach a scheduler before saying it cannot be reached


def _dask() -> Any:
    try:
        import dask.distributed
    except ImportError:
        raise ParameterError("--scheduler needs Dask's distributed scheduler: pip install 'gridmap[dask]'") from None
    return dask.distributed


@contextmanager
def connected(scheduler: str, workers: int | None = None) -> Iterator[Any]:
    """A client of the cluster at ``scheduler`` ("local": a LocalCluster of ``workers`` processes)."""
    distributed = _dask()
    if scheduler == "local":
        with (
            distributed.LocalCluster(
                n_workers=workers or default_jobs(),
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                host="127.0.0.1",
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
            yield client
        return
    try:
        client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise InputError(
            f"cannot reach a Dask scheduler at {scheduler[:200]} within {CONNECT_TIMEOUT:g} s ({reason})"
        ) from None
    try:
        yield client
    finally:
        client.close()


# ---- tasks (run on the workers) ------------------------------------------------------


def _remote_job(job: Job, options: ComputeOptions, shared_output: bool) -> Outcome:
    """A recording mapped on a worker: written there (shared output), or its files sent back."""
    if shared_output:
        return run_job(job, options)
    try:
        from .compute import map_recording

        mapped = map_recording(job.path, replace(options, jobs=1))
        files, manifest = map_files(mapped, job.outdir, mapped.path.stem)
    except Exception as exc:  # one broken recording must not stop the batch
        return failed_outcome(job, exc)
    return Outcome(job, True, "", files=files, warnings=tuple(mapped.extraction.warnings), mapped=mapped)


def _remote_slice(path: Path, options: ComputeOptions, window: tuple[float, float]) -> Any:
    return map_slice(path, replace(options, jobs=1), window)


# ---- the client ------------------------------------------------------------------------


def run_on_cluster(
    scheduler: str,
    jobs: list[Job],
    options: ComputeOptions,
    *,
    split: int | None = None,
    shared_output: bool = False,
    workers: int | None = None,
    on_done: Callable[[Outcome], None] | None = None,
) -> list[Outcome]:
    """Map ``jobs`` on the cluster, one task each (or ``split`` time slices of the one recording);
    outcomes in the order of ``jobs``."""
    if split is not None:
        if len(jobs) != 1:
            raise ParameterError(f"--split maps one recording in slices; {len(jobs)} recordings were given")
        if split < 1:
            raise ParameterError("--split needs a number of slices of at least 1")
        options.theory()  # refuse bad parameters before any task
        slice_check(options)
    with connected(scheduler, workers) as client:
        if split is not None:
            outcome = _split_job(client, jobs[0], options, split)
            if on_done:
                on_done(outcome)
            return [outcome]
        replaced = {}
        if not shared_output:
            for job in jobs:  # refuse to replace other maps before any work is sent
                replaced[job] = check_overwrite(job.outdir, job.path.stem, options.theory(), options)
        futures = client.map(
            _remote_job, jobs, [options] * len(jobs), [shared_output] * len(jobs), pure=False, retries=2
        )
        outcomes = []
        for job, future in zip(jobs, futures, strict=True):
            outcome = future.result()
            if outcome.ok and not shared_output:
                outcome = _write_back(outcome, replaced[job])
            outcomes.append(outcome)
            if on_done:
                on_done(outcome)
        return outcomes


def slice_check(options: ComputeOptions) -> None:
    theory = options.theory()
    if maps_whole_log(theory):
        raise ParameterError(f"--split: {theory_label(theory)} maps all readings at once and cannot be split")
    if not theory.fusion.order_free:
        raise ParameterError(
            f"--split needs an order-free fusion; {theory.name}/{theory.fusion.name} applies its updates scan by "
            "scan in time order (map it without --split)"
        )
    if options.grid.partial:
        raise ParameterError("--split needs a whole grid: give both --origin and --size, or neither")
    if options.pose == "encoders":
        raise ParameterError("--split cannot slice --pose encoders (the wheels are integrated from the start)")
    if options.snapshot_every:
        raise ParameterError("--split cannot write --snapshot-every maps (each slice sees only its own readings)")


def _write_back(outcome: Outcome, replaced: list[Path]) -> Outcome:
    from ..io.atomic import write_set

    assert outcome.files is not None and outcome.mapped is not None
    files = {Path(p): data for p, data in outcome.files.items()}
    try:
        write_set(files, remove=replaced)
    except OSError as exc:
        return Outcome(outcome.job, False, f"cannot write maps to {outcome.job.outdir}: {exc.strerror or exc}")
    from .written import Written

    mapped = outcome.mapped
    return written_outcome(outcome.job, Written(mapped, mapped.path.stem, list(files), _manifest_of(files)))


def _manifest_of(files: dict[Path, bytes]) -> dict[str, Any]:
    import json

    manifest = next(path for path in files if path.suffix == ".json")
    return dict(json.loads(files[manifest]))


def time_slices(path: Path, n: int) -> list[tuple[float, float]]:
    """``n`` windows of equal length over the recording's messages; the first and last are open-ended."""
    from ..recording import open_recording

    source = open_recording(path)
    try:
        spans = getattr(source, "chunk_spans", {})
        if spans:
            first, last = min(s[0] for s in spans.values()), max(s[1] for s in spans.values())
        else:
            for _ in source.batches(lambda _c: False):
                pass
            first, last = source.first_ns or 0, source.last_ns or 0
    finally:
        source.close()
    t0, t1 = first * 1e-9, last * 1e-9
    cuts = [t0 + (t1 - t0) * k / n for k in range(1, n)]
    edges = [-math.inf, *cuts, math.inf]
    return list(zip(edges[:-1], edges[1:], strict=True))


def _split_job(client: Any, job: Job, options: ComputeOptions, n: int) -> Outcome:
    try:
        windows = time_slices(job.path, n)
        replaced = check_overwrite(job.outdir, job.path.stem, options.theory(), options)
        futures = client.map(_remote_slice, [job.path] * n, [options] * n, windows, pure=False, retries=2)
        slices = client.gather(futures)
        mapped: Mapped = merge_slices(job.path, options, slices)
        written = write_maps(mapped, job.outdir, replaced=replaced)
    except GridmapError as exc:
        return failed_outcome(job, exc)
    return written_outcome(job, written, f" ({n} slices)")


def sweep_on_cluster(
    scheduler: str,
    recording: Path,
    combos: list[Any],
    refused: list[str],
    base: ComputeOptions,
    outdir: Path,
    *,
    shared_output: bool = False,
    workers: int | None = None,
    on_done: Callable[[dict[str, Any]], None] | None = None,
) -> Any:
    """A sweep with one task per combination; each worker decodes the recording once."""
    from .sweep import finish_sweep, sweep_state

    state = sweep_state(recording, combos, base, outdir)
    with connected(scheduler, workers) as client:
        # The decoded recording goes to every worker once, not with every combination.
        shared = client.scatter(state, broadcast=True)
        futures = client.map(
            _remote_combo, combos, [shared] * len(combos), [shared_output] * len(combos), pure=False, retries=2
        )
        results = []
        for future in futures:
            out = future.result()
            if not shared_output:
                _write_files(out.pop("files"))
            results.append(out)
            if on_done:
                on_done(out)
    return finish_sweep(recording, results, combos, refused, outdir, state["truth"] is not None)


def _remote_combo(combo: Any, state: dict[str, Any], shared_output: bool) -> dict[str, Any]:
    from .sweep import run_combination

    return run_combination(combo, state, write=shared_output)


def _write_files(files: dict[str, bytes]) -> None:
    from ..io.atomic import write_set

    write_set({Path(p): data for p, data in files.items()})
