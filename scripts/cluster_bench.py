"""A folder of recordings on a Dask LocalCluster against local processes, and Dask's cost per task;
or one long log cut into time slices on a real Dask deployment against one process.

    python scripts/cluster_bench.py [--copies 16] [--workers 2]
    python scripts/cluster_bench.py --split-log LOG.mcap [--split 4] [--workers 2] [--repeat 3]
    python scripts/cluster_bench.py --long-log LOG.mcap [--repeat 3]

Copies the bundled recording COPIES times into a temporary folder and maps it
three ways, each best of three: ``gridmap compute --jobs W`` (local processes,
start to exit), the same batch on a running LocalCluster of W worker processes
(the cluster started before the clock), and ``--scheduler local`` from the
command line (start to exit, cluster start-up included). Then times 200 empty
tasks on the running cluster: the overhead each task adds.

With ``--split-log``: starts ``dask scheduler`` and W ``dask worker`` processes (one thread each, each
in a folder of its own, on 127.0.0.1), then maps LOG with ``gridmap compute --jobs 1`` and with
``--scheduler ... --split N``, the two interleaved REPEAT times (start to exit; the cluster is up, as
a deployment's is), for p1 and ds/dempster, and checks that every map file and preview of the split
runs is the one-process file to the byte.

With ``--long-log``: what a long log costs on one machine, each command its own process (start to exit,
medians of REPEAT; peak memory the process's own high-water mark): ``gridmap info`` on LOG, p1 ``compute``
of LOG and of a 2 000-step tour recorded first (time and peak memory), ``--jobs 2`` against ``--jobs 1``
on LOG, and ``gridmap record`` of 10 000 steps of the default tour (steps a second).
"""

from __future__ import annotations

import argparse
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gridmap.app import cluster
from gridmap.app.batch import plan
from gridmap.app.compute import bundled_recording
from gridmap.app.options import ComputeOptions


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def runs(times: list[float]) -> str:
    return f"{statistics.median(times):.2f} s (of {', '.join(f'{t:.2f}' for t in times)})"


def split_log(log: Path, split: int, workers: int, repeat: int) -> None:
    dask = Path(sys.executable).with_name("dask")
    address = f"tcp://127.0.0.1:{free_port()}"
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        started = [
            subprocess.Popen(
                [str(dask), "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1], "--no-dashboard"],
                cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )
        ]  # fmt: skip
        try:
            time.sleep(3)
            for k in range(workers):
                (root / f"worker{k}").mkdir()
                started.append(
                    subprocess.Popen(
                        [str(dask), "worker", address, "--nthreads", "1", "--no-dashboard"],
                        cwd=root / f"worker{k}", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                    )
                )  # fmt: skip
            time.sleep(5)
            gridmap = [sys.executable, "-m", "gridmap.cli", "compute", str(log.resolve()), "--force"]
            print(f"{log.name}, {workers} workers, --split {split}; start to exit, {repeat} runs each, interleaved")
            for model in (["--model", "p1"], ["--model", "ds"]):
                one, cut = root / "one", root / "split"
                alone: list[float] = []
                spread: list[float] = []
                for _ in range(repeat):
                    for out, extra, times in (
                        (one, ["--jobs", "1"], alone),
                        (cut, ["--scheduler", address, "--split", str(split)], spread),
                    ):
                        start = time.perf_counter()
                        command = [*gridmap, *model, *extra, "-o", str(out)]
                        done = subprocess.run(command, capture_output=True, text=True)
                        if done.returncode:
                            said = done.stderr.strip().splitlines()
                            raise SystemExit(f"gridmap compute failed: {said[-1] if said else done.returncode}")
                        times.append(time.perf_counter() - start)
                files = sorted(f.name for f in one.iterdir() if f.suffix in (".pgm", ".png", ".yaml"))
                same = all((one / f).read_bytes() == (cut / f).read_bytes() for f in files)
                ratio = statistics.median(alone) / statistics.median(spread)
                print(
                    f"  {model[1]}: one process {runs(alone)}, split {runs(spread)}: {ratio:.2f}x; "
                    f"{len(files)} map files and previews {'byte-identical' if same else 'DIFFER'}"
                )
        finally:
            for process in reversed(started):
                process.terminate()
                process.wait(timeout=30)


# Runs one gridmap command in this process and prints its peak resident memory (KiB) last, on stderr.
MEASURED = (
    "import resource, sys\n"
    "from gridmap.cli import run\n"
    "sys.argv = ['gridmap', *sys.argv[1:]]\n"
    "status = 0\n"
    "try:\n    run()\nexcept SystemExit as exc:\n    status = exc.code or 0\n"
    "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n"
    "sys.exit(status)\n"
)


def measured(*args: str) -> tuple[float, float]:
    """Seconds from start to exit and peak memory (MB) of ``gridmap ARGS`` in a process of its own."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", MEASURED, *args], capture_output=True, text=True)
    lines = done.stderr.strip().splitlines()
    if done.returncode:
        raise SystemExit(f"gridmap {' '.join(args)} failed: {lines[0] if lines else done.returncode}")
    return time.perf_counter() - start, int(lines[-1]) / 1024


def long_log(log: Path, repeat: int) -> None:
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        short = root / "tour-2000.mcap"
        measured("record", "--steps", "2000", "--seed", "3", "-o", str(short))
        info = [measured("info", str(log))[0] for _ in range(repeat)]
        print(f"{log.name}: gridmap info {runs(info)}")
        for name, path in (("2 000-step tour", short), (log.name, log)):
            done = [
                measured("compute", str(path), "--jobs", "1", "--force", "-o", str(root / "m")) for _ in range(repeat)
            ]
            peak = max(m for _, m in done)
            print(f"p1 compute of the {name}, --jobs 1: {runs([t for t, _ in done])}, peak {peak:.0f} MB")
        two = [measured("compute", str(log), "--jobs", "2", "--force", "-o", str(root / "m"))[0] for _ in range(repeat)]
        print(f"p1 compute of {log.name}, --jobs 2: {runs(two)}")
        steps = 10_000
        made = []
        for k in range(repeat):
            made.append(measured("record", "--steps", str(steps), "--seed", str(k), "-o", str(root / f"r{k}.mcap"))[0])
        print(
            f"record {steps} steps of the default tour (seeds 0..{repeat - 1}): {runs(made)}, "
            f"{steps / statistics.median(made):.0f} steps a second"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=16)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--split-log", type=Path, help="one long log to map in time slices instead")
    parser.add_argument("--split", type=int, default=4)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--long-log", type=Path, help="a long log: info, memory, --jobs and record figures")
    args = parser.parse_args()
    for log in (args.split_log, args.long_log):
        if log is not None and not log.exists():
            parser.error(f"{log}: no such recording")
    if args.long_log is not None:
        long_log(args.long_log, args.repeat)
        return
    if args.split_log is not None:
        split_log(args.split_log, args.split, args.workers, args.repeat)
        return
    from dask.distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch) / "fleet"
        folder.mkdir()
        for k in range(args.copies):
            shutil.copy(bundled_recording(), folder / f"run{k:02d}.mcap")
        gridmap = [sys.executable, "-m", "gridmap.cli", "compute", str(folder), "--force"]
        w = str(args.workers)

        def local() -> None:
            subprocess.run([*gridmap, "--jobs", w, "-o", f"{scratch}/a"], check=True, capture_output=True)

        def command_line_cluster() -> None:
            cmd = [*gridmap, "--scheduler", "local", "--jobs", w, "-o", f"{scratch}/c"]
            subprocess.run(cmd, check=True, capture_output=True)

        print(f"{args.copies} recordings, {args.workers} workers")
        print(f"  gridmap compute --jobs {w} (start to exit):            {best_of(3, local):6.2f} s")
        with LocalCluster(
            n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
        ) as lc:
            jobs, _ = plan([folder], Path(scratch) / "b")
            options = ComputeOptions(force=True)
            cluster.run_on_cluster(lc.scheduler_address, jobs[: args.workers], options)  # workers warm

            def running() -> None:
                cluster.run_on_cluster(lc.scheduler_address, jobs, options)

            print(f"  on a running LocalCluster (batch only):            {best_of(3, running):6.2f} s")
            with Client(lc) as client:
                futures = [client.submit(int, k, pure=False) for k in range(200)]
                start = time.perf_counter()
                client.gather(futures)
                per_task = (time.perf_counter() - start) / 200
        print(f"  gridmap compute --scheduler local (start to exit): {best_of(3, command_line_cluster):6.2f} s")
        print(f"  Dask's own cost per task (200 empty tasks):        {per_task * 1e3:6.2f} ms")


if __name__ == "__main__":
    main()
