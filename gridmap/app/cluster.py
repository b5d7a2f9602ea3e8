"""Beyond one machine: recordings, sweep combinations and time slices of one log as tasks on a
Dask cluster (``--scheduler ADDRESS``, or ``local`` for a LocalCluster on this machine).

The client resolves every path before it sends a task, so a worker whose working folder differs
(another process, another machine with the same shared file system) opens the file the user
named, not one of its own; ``--ship-inputs`` sends the recordings' bytes instead, for workers
that do not share the client's file system. The maps come back to the client as file bytes and
are written under ``-o`` exactly as a local run writes them, unless ``--shared-output`` lets the
workers write into (the resolved) ``-o`` themselves. A task whose worker dies is run again by
Dask elsewhere; one whose workers keep dying is one failed recording, not a lost batch.
"""

from __future__ import annotations

import ctypes
import functools
import math
import socket
import struct
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..errors import GridmapError, InputError, ParameterError
from ..models.base import maps_whole_log, theory_label
from ..models.registry import THEORIES
from .batch import Job, Outcome, default_jobs, failed_outcome, run_job, written_outcome
from .compute import Mapped, map_slice, merge_slices
from .options import ComputeOptions
from .written import check_overwrite, map_files, write_maps

CONNECT_TIMEOUT = 10.0  # seconds to reach a scheduler before saying it cannot be reached
HANDSHAKE_TIMEOUT = 4.0  # seconds for a peer that accepted the connection to greet as Dask does
WORKER_WAIT = 10.0  # seconds for a scheduler without workers to get one
# A Dask TCP message starts with its length as 8 little-endian bytes; a handshake is a few hundred
# bytes, so a length past this is a peer speaking some other protocol (an HTTP reply read as a length
# asks for exabytes).
HANDSHAKE_MAX_BYTES = 1 << 24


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
    _probe(scheduler)
    try:
        client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise InputError(
            f"cannot reach a Dask scheduler at {scheduler[:200]} within {CONNECT_TIMEOUT:g} s ({reason})"
        ) from None
    try:
        try:
            client.wait_for_workers(1, timeout=WORKER_WAIT)
        except TimeoutError:
            raise InputError(
                f"the Dask scheduler at {scheduler[:200]} has no workers (none joined within {WORKER_WAIT:g} s); "
                f"start some with: dask worker {scheduler[:200]}"
            ) from None
        yield client
    finally:
        client.close()


def _tcp_address(scheduler: str) -> tuple[str, int] | None:
    """Host and port of a plain TCP address (``tcp://host:port`` or ``host:port``); None for the
    other protocols (TLS, websockets, in-process), which Dask alone can check."""
    rest = scheduler.removeprefix("tcp://")
    if "://" in rest:
        return None
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit():
        return None  # Dask says what is wrong with it
    return host.strip("[]") or "127.0.0.1", int(port)


def _probe(scheduler: str) -> None:
    """Refuse, in one line and a few seconds, an address where nothing listens or where the peer is
    not a Dask scheduler: Dask itself would wait for a handshake that never comes (an HTTP server)
    or read an HTTP reply as a frame length and try to allocate it."""
    address = _tcp_address(scheduler)
    if address is None:
        return
    where = scheduler[:200]
    try:
        peer = socket.create_connection(address, timeout=CONNECT_TIMEOUT)
    except ConnectionRefusedError:
        raise InputError(f"no Dask scheduler at {where}: nothing listens there (connection refused)") from None
    except (TimeoutError, OSError) as exc:
        reason = "no answer" if isinstance(exc, TimeoutError) else (exc.strerror or type(exc).__name__)
        raise InputError(f"cannot reach a Dask scheduler at {where} within {CONNECT_TIMEOUT:g} s ({reason})") from None
    with peer:
        peer.settimeout(HANDSHAKE_TIMEOUT)
        greeting, closed = b"", False
        try:
            while len(greeting) < 8 and not closed:
                part = peer.recv(8 - len(greeting))
                closed = not part
                greeting += part
        except (TimeoutError, OSError):
            pass
    if len(greeting) < 8:
        said = "closed the connection" if closed else "said nothing"
        raise InputError(
            f"{where} is not a Dask scheduler: it accepted the connection but {said} within "
            f"{HANDSHAKE_TIMEOUT:g} s where a scheduler greets at once (an HTTP port, such as the dashboard's?)"
        )
    (length,) = struct.unpack("<Q", greeting)
    if not 0 < length <= HANDSHAKE_MAX_BYTES:
        shown = greeting.decode("ascii", "replace").encode("unicode_escape").decode()
        raise InputError(f"{where} is not a Dask scheduler: it answers with other bytes (they begin {shown!r})")


# ---- tasks (run on the workers) ------------------------------------------------------

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters


@functools.cache
def _worker_allocation() -> None:
    """Let glibc keep freed memory for reuse in this worker, as it does in a process of its own. Dask's
    nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which also stops glibc from raising its
    mmap threshold: every buffer a chunk of a recording is decoded into then comes as fresh pages,
    and a slice takes 1.5 times as long as in a plain process."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(M_MMAP_THRESHOLD, 32 << 20)
        libc.mallopt(M_TRIM_THRESHOLD, 64 << 20)
    except (OSError, AttributeError):  # not glibc: its allocator has its own ways
        return


def _remote_job(job: Job, options: ComputeOptions, shared_output: bool, shipped: Any = None) -> Outcome:
    """A recording mapped on a worker: written there (shared output), or its files sent back."""
    _worker_allocation()
    if shipped is None and not job.path.exists():
        return Outcome(job, False, unreachable(job.path))
    with _opened(job.path, shipped) as local:
        if shared_output:
            return run_job(replace(job, path=local), options, recorded_as=job.path)
        try:
            from .compute import map_recording

            mapped = map_recording(local, replace(options, jobs=1))
            mapped.path, mapped.given = job.path, job.given
            files, manifest = map_files(mapped, job.outdir, mapped.path.stem)
        except Exception as exc:  # one broken recording must not stop the batch
            return failed_outcome(job, exc)
    return Outcome(job, True, "", files=files, warnings=tuple(mapped.extraction.warnings), mapped=mapped)


def _remote_slice(path: Path, options: ComputeOptions, window: tuple[float, float], shipped: Any = None) -> Any:
    _worker_allocation()
    if shipped is None and not path.exists():
        raise InputError(unreachable(path))
    with _opened(path, shipped) as local:
        return map_slice(local, replace(options, jobs=1), window)


def unreachable(path: Path) -> str:
    return (
        f"{path}: the Dask worker on {socket.gethostname()} cannot open it; workers open the recordings at the "
        "paths the client resolved, so share their folder at the same path on every machine, or give --ship-inputs"
    )


@contextmanager
def _opened(path: Path, shipped: dict[str, bytes] | None) -> Iterator[Path]:
    """The recording a task maps: the client's path itself, or its shipped bytes put back together
    under the same name in a folder of the worker's own, removed when the task ends."""
    if shipped is None:
        yield path
        return
    import tempfile

    with tempfile.TemporaryDirectory(prefix="gridmap-shipped-") as folder:
        for relative, data in shipped.items():
            target = Path(folder, relative)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        yield Path(folder, path.name)


def _pack(path: Path) -> dict[str, bytes]:
    """A recording's bytes for a worker that cannot open the client's files: the file, or every file
    of a rosbag2 folder, named relative to the recording's parent."""
    try:
        if path.is_dir():
            return {str(f.relative_to(path.parent)): f.read_bytes() for f in sorted(path.rglob("*")) if f.is_file()}
        return {path.name: path.read_bytes()}
    except OSError as exc:
        raise InputError(f"{path}: cannot be read to ship to the workers: {exc.strerror or exc}") from None


# ---- the client ------------------------------------------------------------------------


def for_workers(job: Job, shared_output: bool) -> Job:
    """``job`` with the paths a worker in another working folder (or on another machine that sees
    the same files) reaches: the recording resolved by the client, and ``-o`` too when the workers
    write it; the path as given is kept for the summary and the manifest."""
    return replace(
        job,
        path=job.path.resolve(),
        outdir=job.outdir.resolve() if shared_output else job.outdir,
        given=job.given or job.path,
    )


def _killed(exc: BaseException) -> bool:
    return type(exc).__name__ == "KilledWorker"


def _task_failure(what: object, exc: BaseException) -> str:
    """``what`` (a recording, or a sweep's combination of it) could not be mapped on the cluster."""
    if _killed(exc):
        return (
            f"{what}: every Dask worker that mapped it died before it finished (out of memory, or killed); "
            "give the workers more memory"
        )
    if isinstance(exc, GridmapError):
        return str(exc)
    reason = str(exc).splitlines()[0][:200] if str(exc) else ""
    return f"{what}: the cluster could not map it ({type(exc).__name__}: {reason})"


def run_on_cluster(
    scheduler: str,
    jobs: list[Job],
    options: ComputeOptions,
    *,
    split: int | None = None,
    shared_output: bool = False,
    ship_inputs: bool = False,
    workers: int | None = None,
    on_done: Callable[[Outcome], None] | None = None,
    on_slice: Callable[[], None] | None = None,
) -> list[Outcome]:
    """Map ``jobs`` on the cluster, one task each (or ``split`` time slices of the one recording,
    ``on_slice`` called as each comes back); outcomes in the order of ``jobs``."""
    if split is not None:
        if len(jobs) != 1:
            raise ParameterError(f"--split maps one recording in slices; {len(jobs)} recordings were given")
        if split < 1:
            raise ParameterError("--split needs a number of slices of at least 1")
        options.theory()  # refuse bad parameters before any task
        slice_check(options)
    with connected(scheduler, workers) as client:
        if split is not None:
            outcome = _split_job(client, jobs[0], options, split, ship_inputs, on_slice)
            if on_done:
                on_done(outcome)
            return [outcome]
        replaced = {}
        if not shared_output:
            for job in jobs:  # refuse to replace other maps before any work is sent
                replaced[job] = check_overwrite(job.outdir, job.path.stem, options.theory(), options)
        sent = [for_workers(job, shared_output) for job in jobs]
        shipped = [client.scatter(_pack(job.path), hash=False) if ship_inputs else None for job in sent]

        def submitted(indices: list[int]) -> list[Any]:
            return list(
                client.map(
                    _remote_job,
                    [sent[i] for i in indices],
                    [options] * len(indices),
                    [shared_output] * len(indices),
                    [shipped[i] for i in indices],
                    pure=False,
                    retries=2,
                )
            )

        outcomes: list[Outcome | None] = [None] * len(jobs)

        def finish(i: int, outcome: Outcome) -> None:
            outcome.job = jobs[i]  # the summary names the recording and -o as the user gave them
            if outcome.ok and not shared_output:
                outcome = _write_back(outcome, replaced[jobs[i]])
            outcomes[i] = outcome
            if on_done:
                on_done(outcome)

        def settled(i: int, future: Any, *, may_retry: bool) -> bool:
            """Finish job ``i`` with its task's outcome; False, and nothing finished, when its worker
            died and it may run again."""
            try:
                outcome = future.result()
            except Exception as exc:
                if may_retry and _killed(exc):
                    return False
                outcome = Outcome(jobs[i], False, _task_failure(jobs[i].path, exc))
            finish(i, outcome)
            return True

        # Dask counts a worker's death against every task it held, so a recording that kills its
        # workers can take others down with it; those run again one at a time, so that only the
        # recording that kills every worker it meets fails.
        first = submitted(list(range(len(jobs))))
        again = [i for i, future in enumerate(first) if not settled(i, future, may_retry=True)]
        for i in again:
            settled(i, submitted([i])[0], may_retry=False)
        return [outcome for outcome in outcomes if outcome is not None]


def _splittable(name: str) -> str:
    """A hint naming the theory's fusions that a split can use, if it has any."""
    spec = THEORIES.get(name)
    if spec is None:
        return ""
    usable = [f for f in spec.fusions if not maps_whole_log(m := spec.make(f)) and m.fusion.order_free]
    return f"; --fuse {' or --fuse '.join(usable)} can be" if usable else ""


def slice_check(options: ComputeOptions) -> None:
    theory = options.theory()
    if maps_whole_log(theory):
        raise ParameterError(
            f"--split: {theory_label(theory)} maps all readings at once and cannot be split{_splittable(theory.name)}"
        )
    if not theory.fusion.order_free:
        raise ParameterError(
            f"--split needs an order-free fusion; {theory.name}/{theory.fusion.name} applies its updates scan by "
            f"scan in time order (map it without --split{_splittable(theory.name)})"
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


def time_slices(path: Path, n: int, *, source: Any = None) -> list[tuple[float, float]]:
    """``n`` windows of equal length over the recording's messages; the first and last are open-ended.
    ``source``: the recording, already open."""
    from ..recording import open_recording
    from ..recording.mcap.summary import statistics_span

    stated = statistics_span(path) if source is None and path.suffix.lower() == ".mcap" else None
    if stated is not None:
        return _windows_over(stated, n)
    opened = source is None
    source = open_recording(path) if opened else source
    try:
        indexed = source.indexed_span() if hasattr(source, "indexed_span") else None
        if indexed is not None:
            first, last = indexed
        else:
            for _ in source.batches(lambda _c: False):
                pass
            first, last = source.first_ns or 0, source.last_ns or 0
    finally:
        if opened:
            source.close()
    return _windows_over((first, last), n)


def _windows_over(span: tuple[int, int], n: int) -> list[tuple[float, float]]:
    t0, t1 = span[0] * 1e-9, span[1] * 1e-9
    cuts = [t0 + (t1 - t0) * k / n for k in range(1, n)]
    edges = [-math.inf, *cuts, math.inf]
    return list(zip(edges[:-1], edges[1:], strict=True))


def _split_job(
    client: Any, job: Job, options: ComputeOptions, n: int, ship_inputs: bool, on_slice: Callable[[], None] | None
) -> Outcome:
    sent = for_workers(job, shared_output=False)
    try:
        windows = time_slices(job.path, n)
        replaced = check_overwrite(job.outdir, job.path.stem, options.theory(), options)
        shipped = client.scatter(_pack(sent.path), broadcast=True, hash=False) if ship_inputs else None
        futures = client.map(
            _remote_slice, [sent.path] * n, [options] * n, windows, [shipped] * n, pure=False, retries=2
        )
        try:
            for _finished in _dask().as_completed(futures):
                if on_slice:
                    on_slice()
            slices = client.gather(futures)
        except Exception as exc:  # our own errors from a slice, or workers that kept dying
            return Outcome(job, False, _task_failure(job.path, exc))
        mapped: Mapped = merge_slices(sent.path, options, slices)
        mapped.given = job.path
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

    # The workers decode nothing: the client does, once, and sends them the readings. Only -o must be
    # reachable from a worker, when it writes there itself.
    state = sweep_state(recording, combos, base, outdir.resolve() if shared_output else outdir)
    with connected(scheduler, workers) as client:
        # The decoded recording goes to every worker once, not with every combination.
        shared = client.scatter(state, broadcast=True)
        futures = client.map(
            _remote_combo, combos, [shared] * len(combos), [shared_output] * len(combos), pure=False, retries=2
        )
        results = []
        for combo, future in zip(combos, futures, strict=True):
            try:
                out = future.result()
            except Exception as exc:
                raise InputError(_task_failure(f"{recording} ({combo.label()})", exc)) from None
            if not shared_output:
                _write_files(out.pop("files"))
            results.append(out)
            if on_done:
                on_done(out)
    return finish_sweep(recording, results, combos, refused, outdir, state["truth"] is not None)


def _remote_combo(combo: Any, state: dict[str, Any], shared_output: bool) -> dict[str, Any]:
    from .sweep import run_combination

    _worker_allocation()
    return run_combination(combo, state, write=shared_output)


def _write_files(files: dict[str, bytes]) -> None:
    from ..io.atomic import write_set

    write_set({Path(p): data for p, data in files.items()})
