"""Dask: folder batches, sweeps and time slices of one log on a LocalCluster of two worker
processes give the bytes one process gives; a worker killed mid-batch costs nothing."""

from __future__ import annotations

import os
import shutil
import signal
import sys
import threading

import numpy as np
import pytest
from click.testing import CliRunner

from gridmap.app import cluster
from gridmap.app.batch import plan
from gridmap.app.compute import map_recording, map_slice, merge_slices
from gridmap.app.options import ComputeOptions
from gridmap.cli import main

from .conftest import simulate

distributed = pytest.importorskip("dask.distributed")


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def scheduler():
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
    ) as local:
        yield local.scheduler_address


@pytest.fixture(scope="module")
def folder(tmp_path_factory, bundled):
    root = tmp_path_factory.mktemp("fleet")
    (root / "day1").mkdir()
    shutil.copy(bundled, root / "day1" / "tour.mcap")
    for seed in (1, 2, 3):
        simulate(30, root / f"run{seed}.mcap", seed=seed)
    return root


def pgms(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*.pgm"))}


def test_a_folder_on_the_cluster_writes_what_one_process_writes(scheduler, folder, tmp_path):
    one = run("compute", folder, "--jobs", "1", "-o", tmp_path / "one")
    assert one.exit_code == 0, one.output
    far = run("compute", folder, "--scheduler", scheduler, "-o", tmp_path / "far")
    assert far.exit_code == 0, far.output
    assert len(pgms(tmp_path / "one")) == 8 and pgms(tmp_path / "one") == pgms(tmp_path / "far")
    assert "day1/tour.mcap" in far.output and "ok" in far.output


def test_workers_can_write_to_a_shared_folder(scheduler, folder, tmp_path):
    result = run("compute", folder, "--scheduler", scheduler, "--shared-output", "-o", tmp_path / "shared")
    assert result.exit_code == 0, result.output
    one = run("compute", folder, "--jobs", "1", "-o", tmp_path / "one")
    assert one.exit_code == 0 and pgms(tmp_path / "one") == pgms(tmp_path / "shared")


def test_a_sweep_on_the_cluster_writes_what_one_process_writes(scheduler, bundled, tmp_path):
    args = ["--model", "p1", "--eps", "0.02,0.1,0.8", "--delta", "0.02,0.05,0.15"]
    far = run("sweep", bundled, *args, "--scheduler", scheduler, "-o", tmp_path / "far")
    assert far.exit_code == 0, far.output
    one = run("sweep", bundled, *args, "--jobs", "1", "-o", tmp_path / "one")
    assert one.exit_code == 0, one.output
    assert len(pgms(tmp_path / "one")) == 18 and pgms(tmp_path / "one") == pgms(tmp_path / "far")
    assert table(tmp_path / "far" / "sweep.csv") == table(tmp_path / "one" / "sweep.csv")


def table(path):
    """The sweep table without its timings."""
    import csv

    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(f)]


@pytest.mark.parametrize("model, fuse", [("p1", "bayes"), ("fuzzy", "min"), ("ds", "dempster")])
def test_time_slices_merge_to_the_one_process_map(bundled, model, fuse):
    options = ComputeOptions(model=model, fuse=fuse)
    whole = map_recording(bundled, options).result
    windows = cluster.time_slices(bundled, 4)
    assert windows[0][0] == -np.inf and windows[-1][1] == np.inf
    slices = [map_slice(bundled, options, w) for w in windows]
    assert sum(s.state["counts"]["used"] for s in slices) == whole.counts.used
    merged = merge_slices(bundled, options, slices).result
    assert merged.grid == whole.grid
    for name in whole.layers:
        assert np.abs(merged.layers[name] - whole.layers[name]).max() < 1e-9
    assert np.array_equal(merged.observed, whole.observed)


def test_split_on_the_cluster_writes_the_same_bytes(scheduler, bundled, tmp_path):
    far = run("compute", bundled, "--scheduler", scheduler, "--split", "4", "-o", tmp_path / "far")
    assert far.exit_code == 0, far.output
    one = run("compute", bundled, "-o", tmp_path / "one")
    assert one.exit_code == 0 and pgms(tmp_path / "far") == pgms(tmp_path / "one")


def test_a_killed_worker_does_not_lose_the_batch(folder, tmp_path):
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
        ) as local,
        distributed.Client(local) as client,
    ):
        pids = list(client.run(os.getpid).values())
        jobs, _ = plan([folder], tmp_path / "far")
        killed = threading.Event()

        def kill_one(_outcome):
            if not killed.is_set():
                killed.set()
                os.kill(pids[0], signal.SIGKILL)

        outcomes = cluster.run_on_cluster(local.scheduler_address, jobs, ComputeOptions(), on_done=kill_one)
    assert killed.is_set() and all(o.ok for o in outcomes) and len(outcomes) == 4
    one = run("compute", folder, "--jobs", "1", "-o", tmp_path / "one")
    assert one.exit_code == 0 and pgms(tmp_path / "one") == pgms(tmp_path / "far")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--scheduler", "local", "--split", "2", "--model", "logodds"], "--split needs an order-free fusion"),
        (["--scheduler", "local", "--split", "2", "--model", "forward"], "forward/map maps all readings"),
        (["--scheduler", "local", "--split", "0"], "Invalid value for '--split'"),
        (["--scheduler", "local", "--split", "2", "--origin", "0", "0"], "--split needs a whole grid"),
        (["--scheduler", "local", "--split", "2", "--pose", "encoders"], "cannot slice --pose encoders"),
        (["--scheduler", "local", "--split", "2", "--mcap", "--snapshot-every", "5"], "cannot write --snapshot-every"),
        (["--split", "2"], "--split needs --scheduler"),
        (["--shared-output"], "--shared-output needs --scheduler"),
    ],
)
def test_bad_cluster_options(bundled, tmp_path, args, message):
    result = run("compute", bundled, *args, "-o", tmp_path / "o")
    assert result.exit_code != 0 and message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "o").exists()


def test_an_unreachable_scheduler_is_one_line_within_the_timeout(bundled, tmp_path, monkeypatch):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 1.0)
    result = run("compute", bundled, "--scheduler", "tcp://127.0.0.1:9", "-o", tmp_path / "o")
    assert result.exit_code == 1
    assert "cannot reach a Dask scheduler at tcp://127.0.0.1:9 within 1 s" in result.output
    assert not (tmp_path / "o").exists()


def test_no_dask_installed_is_one_line(bundled, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    result = run("compute", bundled, "--scheduler", "local", "-o", tmp_path / "o")
    assert result.exit_code != 0 and "pip install 'gridmap[dask]'" in result.output


def test_a_local_cluster_maps_a_batch_with_a_broken_recording_in_it(folder, tmp_path):
    batch = tmp_path / "batch"
    shutil.copytree(folder, batch)
    (batch / "broken.mcap").write_bytes((batch / "run1.mcap").read_bytes()[:3000])  # cut: no sonar yet
    result = run("compute", batch, "--scheduler", "local", "--jobs", "2", "-o", tmp_path / "o")
    assert result.exit_code == 1, result.output  # one recording failed, the others are written
    assert "FAILED" in result.output and "1 of 5 recordings failed" in result.output
    assert len(pgms(tmp_path / "o")) == 8 and not list((tmp_path / "o").glob("broken.*"))


def test_a_split_log_that_cannot_be_mapped_is_one_line(scheduler, tmp_path):
    from tests.bagtools import straight_line_messages, write_mcap

    no_sonar = write_mcap(tmp_path / "ns.mcap", [m for m in straight_line_messages([1.0]) if m[0] != "/sonar_base"])
    result = run("compute", no_sonar, "--scheduler", scheduler, "--split", "2", "-o", tmp_path / "o")
    assert result.exit_code == 1 and "no sensor_msgs/Range or LaserScan messages" in result.output, result.output
    assert not (tmp_path / "o").exists()
