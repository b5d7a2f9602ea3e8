"""Dask: folder batches, sweeps and time slices of one log on a LocalCluster of two worker
processes, and on a cluster of separate `dask scheduler` and `dask worker` processes in folders of
their own, give the bytes one process gives; a worker killed mid-batch costs nothing, and every
address that is not a working scheduler is one line within seconds. Every address is loopback."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import socketserver
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from http.server import BaseHTTPRequestHandler, HTTPServer
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gridmap.app import cluster
from gridmap.app.batch import plan
from gridmap.app.compute import map_recording, map_slice, merge_slices
from gridmap.app.options import ComputeOptions
from gridmap.cli import main
from tests.helpers import simulate

distributed = pytest.importorskip("dask.distributed")
import dask  # noqa: E402 (after the skip: the extra may be missing)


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


def test_a_split_dempster_map_and_its_picture_are_the_one_process_bytes(scheduler, bundled, tmp_path):
    """Slices merged in another order move a layer by 1e-16; the files, the preview included, do not move."""
    far = run("compute", bundled, "--model", "ds", "--scheduler", scheduler, "--split", "3", "-o", tmp_path / "far")
    assert far.exit_code == 0, far.output
    one = run("compute", bundled, "--model", "ds", "-o", tmp_path / "one")
    assert one.exit_code == 0, one.output
    written = sorted(p.name for p in (tmp_path / "one").iterdir() if p.suffix != ".json")
    assert "tour-default-seed0.png" in written
    for name in written:
        assert (tmp_path / "far" / name).read_bytes() == (tmp_path / "one" / name).read_bytes(), name


def test_a_split_run_reports_each_slice_as_it_comes_back(scheduler, bundled, tmp_path):
    jobs, _ = plan([bundled], tmp_path / "o")
    finished = []
    outcomes = cluster.run_on_cluster(
        scheduler, jobs, ComputeOptions(), split=3, on_slice=lambda: finished.append(time.monotonic())
    )
    assert outcomes[0].ok and len(finished) == 3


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
        (["--ship-inputs"], "--ship-inputs needs --scheduler"),
    ],
)
def test_bad_cluster_options(bundled, tmp_path, args, message):
    result = run("compute", bundled, *args, "-o", tmp_path / "o")
    assert result.exit_code != 0 and message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "o").exists()


def _free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextmanager
def _serving(handler_class):
    server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), handler_class)
    server.daemon_threads = True
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


class _Quiet(BaseHTTPRequestHandler):
    def do_GET(self):  # noqa: N802 (the standard library's name)
        self.send_response(200)
        self.end_headers()

    def log_message(self, *_args):
        pass


class _AnswersAtOnce(socketserver.BaseRequestHandler):
    """A peer that greets a connection with an HTTP error, as some proxies and servers do."""

    def handle(self):
        self.request.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")


def _refused(bundled, tmp_path, address):
    started = time.monotonic()
    result = run("compute", bundled, "--scheduler", address, "-o", tmp_path / "o")
    took = time.monotonic() - started
    assert result.exit_code == 1 and "Traceback" not in result.output, result.output
    assert len(result.output.strip().splitlines()) == 1 and not (tmp_path / "o").exists()
    assert took < 15
    return result.output


def test_a_port_where_nothing_listens_is_one_line_at_once(bundled, tmp_path):
    address = f"tcp://127.0.0.1:{_free_port()}"
    assert f"no Dask scheduler at {address}: nothing listens there (connection refused)" in _refused(
        bundled, tmp_path, address
    )


def test_an_http_server_is_not_taken_for_a_scheduler(bundled, tmp_path, monkeypatch):
    monkeypatch.setattr(cluster, "HANDSHAKE_TIMEOUT", 1.0)
    server = HTTPServer(("127.0.0.1", 0), _Quiet)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        address = f"tcp://127.0.0.1:{server.server_address[1]}"
        said = _refused(bundled, tmp_path, address)
    finally:
        server.shutdown()
        server.server_close()
    assert f"{address} is not a Dask scheduler: it accepted the connection but said nothing" in said
    assert "HTTP port" in said


def test_a_peer_that_answers_with_http_bytes_is_not_out_of_memory(bundled, tmp_path):
    with _serving(_AnswersAtOnce) as address:
        said = _refused(bundled, tmp_path, address)
    assert "is not a Dask scheduler: it answers with other bytes (they begin 'HTTP/1.1')" in said
    assert "memory" not in said


def test_a_scheduler_without_workers_is_one_line(bundled, tmp_path, monkeypatch):
    monkeypatch.setattr(cluster, "WORKER_WAIT", 1.0)
    with distributed.LocalCluster(n_workers=0, dashboard_address=None, host="127.0.0.1") as empty:
        said = _refused(bundled, tmp_path, empty.scheduler_address)
    assert f"the Dask scheduler at {empty.scheduler_address} has no workers (none joined within 1 s)" in said
    assert f"dask worker {empty.scheduler_address}" in said


def test_an_address_dask_cannot_reach_in_time_is_one_line(bundled, tmp_path, monkeypatch):
    """Past the probe (a listener that greets as Dask does but is not one), Dask's own timeout holds."""
    monkeypatch.setattr(cluster, "_probe", lambda _address: None)
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 1.0)
    address = f"tcp://127.0.0.1:{_free_port()}"
    assert f"cannot reach a Dask scheduler at {address} within 1 s" in _refused(bundled, tmp_path, address)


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


# ---- a cluster of separate processes, each in a working folder of its own ------------------------


def _dask_process(role, cwd, *args):
    module = {"scheduler": "distributed.cli.dask_scheduler", "worker": "distributed.cli.dask_worker"}[role]
    log = open(cwd / f"{role}.log", "wb")  # noqa: SIM115 (closed with the process, in the fixture)
    return subprocess.Popen(
        [sys.executable, "-m", module, "--host", "127.0.0.1", "--no-dashboard", *args],
        cwd=cwd,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,  # a group of its own: the worker's nanny and its child end together
    ), log


@pytest.fixture(scope="module")
def separate_cluster(tmp_path_factory, folder):
    """`dask scheduler` and two `dask worker` processes, each started in its own folder; each worker's
    folder holds a decoy `fleet/` whose recordings differ from the client's, so that a path sent as
    typed would map the wrong files."""
    root = tmp_path_factory.mktemp("separate")
    started = []
    try:
        (root / "scheduler").mkdir()
        address_file = root / "scheduler" / "address.json"
        started.append(_dask_process("scheduler", root / "scheduler", "--port", "0", "--scheduler-file", address_file))
        deadline = time.monotonic() + 60
        address = None
        while address is None and time.monotonic() < deadline:
            try:  # the scheduler creates the file before it writes it: wait for the whole of it
                address = json.loads(address_file.read_text())["address"]
            except (FileNotFoundError, json.JSONDecodeError, KeyError):
                time.sleep(0.1)
        assert address is not None, "the scheduler wrote no address within 60 s"
        for name in ("worker1", "worker2"):
            decoy = root / name / "fleet"
            shutil.copytree(folder, decoy)
            for copy in decoy.rglob("*.mcap"):
                shutil.copy(folder / "run1.mcap" if copy.name != "run1.mcap" else folder / "run2.mcap", copy)
            started.append(_dask_process("worker", root / name, "--nthreads", "1", "--scheduler-file", address_file))
        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
            assert len({Path(d) for d in client.run(os.getcwd).values()}) == 2
        yield address
    finally:
        for process, log in started:
            os.killpg(process.pid, signal.SIGKILL)  # nothing of theirs is kept, so no need to wait for a clean close
            process.wait()
            log.close()


@pytest.fixture(scope="module")
def one_process_maps(folder, tmp_path_factory):
    out = tmp_path_factory.mktemp("one") / "maps"
    result = run("compute", folder, "--jobs", "1", "-o", out)
    assert result.exit_code == 0, result.output
    return pgms(out)


def test_a_relative_folder_maps_the_clients_files_on_separate_workers(
    separate_cluster, folder, one_process_maps, tmp_path, monkeypatch
):
    client_folder = tmp_path / "client"
    shutil.copytree(folder, client_folder / "fleet")
    monkeypatch.chdir(client_folder)
    result = run("compute", "fleet", "--scheduler", separate_cluster, "-o", "maps")
    assert result.exit_code == 0, result.output
    assert pgms(client_folder / "maps") == one_process_maps
    assert "-> maps/run1.*" in result.output  # the summary names the folders as given
    manifest = json.loads((client_folder / "maps" / "run1.json").read_text())
    assert manifest["input"] == str(client_folder / "fleet" / "run1.mcap")
    assert manifest["input_given"] == "fleet/run1.mcap"


def test_workers_write_a_relative_output_folder_where_the_client_means(
    separate_cluster, folder, one_process_maps, tmp_path, monkeypatch
):
    shutil.copytree(folder, tmp_path / "fleet")
    monkeypatch.chdir(tmp_path)
    result = run("compute", "fleet", "--scheduler", separate_cluster, "--shared-output", "-o", "shared")
    assert result.exit_code == 0, result.output
    assert pgms(tmp_path / "shared") == one_process_maps
    assert f"-> {tmp_path / 'shared' / 'run1'}.*" in result.output  # where the workers wrote


def test_shipped_inputs_map_as_the_files_do(separate_cluster, folder, one_process_maps, tmp_path, monkeypatch):
    shutil.copytree(folder, tmp_path / "fleet")
    monkeypatch.chdir(tmp_path)
    result = run("compute", "fleet", "--scheduler", separate_cluster, "--ship-inputs", "-o", "maps")
    assert result.exit_code == 0, result.output
    assert pgms(tmp_path / "maps") == one_process_maps
    manifest = json.loads((tmp_path / "maps" / "day1" / "tour.json").read_text())
    assert manifest["input"] == str(tmp_path / "fleet" / "day1" / "tour.mcap")


def test_a_sweep_on_separate_workers_writes_all_of_a_relative_output_folder(
    separate_cluster, bundled, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    args = ["--model", "p1", "--eps", "0.05,0.2"]
    far = run("sweep", bundled, *args, "--scheduler", separate_cluster, "--shared-output", "-o", "sweep")
    assert far.exit_code == 0, far.output
    one = run("sweep", bundled, *args, "--jobs", "1", "-o", "one")
    assert one.exit_code == 0, one.output
    assert len(pgms(tmp_path / "sweep")) == 4 and pgms(tmp_path / "sweep") == pgms(tmp_path / "one")
    assert (tmp_path / "sweep" / "sweep.csv").exists() and (tmp_path / "sweep" / "contact-sheet.png").exists()


def test_a_split_on_separate_workers_reads_the_clients_file(separate_cluster, folder, tmp_path, monkeypatch):
    shutil.copy(folder / "run1.mcap", tmp_path / "run1.mcap")
    monkeypatch.chdir(tmp_path)
    far = run("compute", "run1.mcap", "--scheduler", separate_cluster, "--split", "2", "-o", "far")
    assert far.exit_code == 0, far.output
    one = run("compute", "run1.mcap", "-o", "one")
    assert one.exit_code == 0 and pgms(tmp_path / "far") == pgms(tmp_path / "one")


def test_a_worker_that_cannot_open_the_file_says_how_to_reach_it(tmp_path):
    from gridmap.app.batch import Job

    gone = tmp_path / "elsewhere" / "r.mcap"
    outcome = cluster._remote_job(Job(gone, tmp_path / "o", "r.mcap"), ComputeOptions(), False)
    assert not outcome.ok and str(gone) in outcome.line
    assert "share their folder at the same path on every machine, or give --ship-inputs" in outcome.line


class _DiesOnDoomed(distributed.WorkerPlugin):
    """Every worker, the ones that replace the dead included, dies when it maps a recording named doomed*."""

    def setup(self, worker):
        from gridmap.app import compute

        mapping = compute.map_recording

        def map_or_die(path, *args, **kwargs):
            if Path(path).name.startswith("doomed"):
                os._exit(1)
            return mapping(path, *args, **kwargs)

        compute.map_recording = map_or_die


def test_a_recording_whose_workers_keep_dying_is_one_failed_row(folder, tmp_path):
    batch = tmp_path / "batch"
    shutil.copytree(folder, batch)
    shutil.copy(batch / "run1.mcap", batch / "doomed.mcap")
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 1}),
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
        ) as local,
        distributed.Client(local) as client,
    ):
        client.register_plugin(_DiesOnDoomed())
        result = run("compute", batch, "--scheduler", local.scheduler_address, "-o", tmp_path / "o")
    assert result.exit_code == 1 and "Traceback" not in result.output, result.output
    assert "1 of 5 recordings failed" in result.output
    assert "every Dask worker that mapped it died before it finished" in result.output
    assert len(pgms(tmp_path / "o")) == 8 and not list((tmp_path / "o").glob("doomed.*"))
