"""Long logs: memory that does not grow with the log, and all cores giving the same bytes."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from gridmap.app.measure import measured
from gridmap.cli import main
from gridmap.io.pgm import read_pgm
from tests.synthetic import long_recording


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("long")
    return {steps: long_recording(folder / f"circle-{steps}.mcap", steps) for steps in (2000, 20000)}


def peak_rss_mb(*args) -> float:
    return measured([str(a) for a in args])[1]


def test_peak_memory_does_not_grow_with_the_log(logs, tmp_path):
    short = peak_rss_mb("compute", logs[2000], "-o", tmp_path / "short")
    long = peak_rss_mb("compute", logs[20000], "-o", tmp_path / "long")
    # Ten times the steps; what is held is a few bounded windows (chunks, file pages, echoes
    # waiting for poses), so the longer log may fill them a little more, never ten times more.
    assert long < short + 20, (short, long)
    assert long < 250


@pytest.mark.parametrize("model", ["p1", "rsl --fuse bayes", "ds"])
def test_two_jobs_write_the_same_bytes(logs, tmp_path, model):
    written = {}
    for jobs in (1, 2):
        out = tmp_path / f"jobs{jobs}"
        cmd = ["compute", logs[20000], "--model", *model.split(), "--jobs", jobs, "-o", out]
        result = CliRunner().invoke(main, [str(a) for a in cmd])
        assert result.exit_code == 0, result.output
        written[jobs] = {p.name: p.read_bytes() for p in sorted(out.glob("*.pgm"))}
    assert written[1] and written[1] == written[2]
    layer, _ = read_pgm(next(iter(sorted((tmp_path / "jobs1").glob("*.pgm")))))
    assert (layer != layer.flat[0]).any()  # a map, not a blank


def test_two_jobs_fold_a_long_log_in_two_threads(logs, monkeypatch):
    from gridmap.app.compute import map_recording
    from gridmap.app.options import ComputeOptions
    from gridmap.engine import parallel

    pools = []

    class Counted(parallel.ThreadPoolExecutor):
        def __init__(self, workers, *args, **kwargs):
            pools.append(workers)
            super().__init__(workers, *args, **kwargs)

    monkeypatch.setattr(parallel, "ThreadPoolExecutor", Counted)
    one = map_recording(logs[20000], ComputeOptions(jobs=1)).result
    assert not pools
    two = map_recording(logs[20000], ComputeOptions(jobs=2)).result
    assert pools and set(pools) == {2}
    for a, b in zip(one.layers.values(), two.layers.values(), strict=True):
        assert (a == b).all()


@pytest.mark.parametrize("model", ["p1", "ds"])
def test_two_jobs_map_a_long_log_in_two_processes_to_the_same_bytes(logs, tmp_path, monkeypatch, model):
    from gridmap.app import slices

    monkeypatch.setattr(slices, "MIN_SPLIT_BYTES", 0)  # the 20 000-step log counts as long
    one = CliRunner().invoke(
        main, ["compute", str(logs[20000]), "--model", model, "--jobs", "1", "-o", str(tmp_path / "one")]
    )
    two = CliRunner().invoke(
        main, ["compute", str(logs[20000]), "--model", model, "--jobs", "2", "-o", str(tmp_path / "two")]
    )
    assert one.exit_code == 0 and two.exit_code == 0, two.output
    assert "(2 slices in 2 processes)" in two.output and "slices" not in one.output
    files = sorted(p.name for p in (tmp_path / "one").iterdir() if p.suffix != ".json")
    assert any(name.endswith(".png") for name in files)
    for name in files:  # the preview too
        assert (tmp_path / "two" / name).read_bytes() == (tmp_path / "one" / name).read_bytes(), name


def test_a_long_log_is_mapped_in_one_process_where_its_slices_could_not_be_merged(logs, monkeypatch):
    from gridmap.app import slices
    from gridmap.app.options import ComputeOptions

    monkeypatch.setattr(slices, "MIN_SPLIT_BYTES", 0)
    assert len(slices.local_slices(logs[20000], ComputeOptions(jobs=2))) == 2
    assert slices.local_slices(logs[20000], ComputeOptions(jobs=1)) == []
    assert slices.local_slices(logs[20000], ComputeOptions(jobs=2, mcap=True)) == []  # its path needs every pose
    assert slices.local_slices(logs[20000], ComputeOptions(jobs=2, pose="slam")) == []  # corrected: the whole log
    assert slices.local_slices(logs[20000], ComputeOptions(jobs=2, model="ray", fuse="clamped")) == []  # in order
    assert slices.local_slices(logs[20000], ComputeOptions(jobs=2, model="forward")) == []  # whole log
    monkeypatch.setattr(slices, "MIN_SPLIT_BYTES", 1 << 40)
    assert slices.local_slices(logs[20000], ComputeOptions(jobs=2)) == []  # short: not worth the processes
