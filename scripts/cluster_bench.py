"""A folder of recordings on a Dask LocalCluster against local processes, and Dask's cost per task.

    python scripts/cluster_bench.py [--copies 16] [--workers 2]

Copies the bundled recording COPIES times into a temporary folder and maps it
three ways, each best of three: ``gridmap compute --jobs W`` (local processes,
start to exit), the same batch on a running LocalCluster of W worker processes
(the cluster started before the clock), and ``--scheduler local`` from the
command line (start to exit, cluster start-up included). Then times 200 empty
tasks on the running cluster: the overhead each task adds.
"""

from __future__ import annotations

import argparse
import shutil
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=16)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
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
