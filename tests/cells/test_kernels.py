"""The compiled loops' wrappers: every bound checked before a loop runs, and the loops as plain Python would be."""

import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gridmap.cells import kernels as K
from gridmap.grid import GridSpec
from gridmap.inputs import builder
from gridmap.inputs.builder import sonar_scans
from gridmap.models.forward_search import GAINS, SWEEP, SensorModel, forward_sweep
from gridmap.recording import gather
from gridmap.recording.gather import gather_bytes
from gridmap.recording.mcap import index as mcap_index
from gridmap.recording.mcap.index import CUT, WALKED, ZEROS, RecordIndex, record_index, segment_index

ROOT = Path(__file__).resolve().parents[2]


def one_reading(**change):
    columns = dict(
        x=np.zeros(1), y=np.zeros(1), theta=np.zeros(1), half=np.full(1, 0.2), r=np.ones(1), d=np.full(1, 0.05),
        reach=np.full(1, 1.2), band_ok=np.ones(1, np.uint8),
    )  # fmt: skip
    columns.update(change)
    return columns


GRID = K.grid_tuple(GridSpec(-2.0, -2.0, 0.1, 40, 40))


def test_the_cone_kernel_refuses_what_it_would_read_out_of_bounds():
    out = K.Buffers(1000, geometry=True)
    nf, nb, resume = K.cone_cells(**one_reading(), start=(0, -1, -1), grid=GRID, out=out)
    assert nf > 0 and nb > 0 and resume == (1, -1, -1)
    with pytest.raises(ValueError, match="cannot resume"):
        K.cone_cells(**one_reading(), start=(-1, -1, -1), grid=GRID, out=out)
    with pytest.raises(ValueError, match="cannot resume"):
        K.cone_cells(**one_reading(), start=(0, 50, 0), grid=GRID, out=out)
    with pytest.raises(ValueError, match="cannot resume"):
        K.cone_cells(**one_reading(), start=(2, -1, -1), grid=GRID, out=out)
    with pytest.raises(ValueError, match="values where 1 are expected"):
        K.cone_cells(**one_reading(r=np.ones(2)), start=(0, -1, -1), grid=GRID, out=out)
    with pytest.raises(TypeError, match="float64"):
        K.cone_cells(**one_reading(x=np.zeros(1, np.float32)), start=(0, -1, -1), grid=GRID, out=out)
    huge = (0.0, 0.0, 0.1, False, 0.0, 0.0, 50_000, 50_000, 0, 50_000)  # past what GridSpec itself allows
    with pytest.raises(ValueError, match="cannot be indexed"):
        K.cone_cells(**one_reading(), start=(0, -1, -1), grid=huge, out=out)
    with pytest.raises(ValueError, match="bad grid"):
        K.cone_cells(**one_reading(), start=(0, -1, -1), grid=(*GRID[:8], 30, 10), out=out)


def test_the_ray_kernel_refuses_a_bad_start_and_a_buffer_too_small_for_one_ray():
    args = dict(x=np.zeros(1), y=np.zeros(1), theta=np.zeros(1), r=np.full(1, 1.55), hit=np.ones(1, np.uint8))
    nm, nh, i = K.ray_cells(**args, start=0, grid=GRID, out=K.Buffers(100, geometry=False))
    assert (nm, nh, i) == (15, 1, 1)
    with pytest.raises(ValueError, match="cannot resume"):
        K.ray_cells(**args, start=-1, grid=GRID, out=K.Buffers(100, geometry=False))
    with pytest.raises(ValueError, match="cannot hold one reading"):
        K.ray_cells(**args, start=0, grid=GRID, out=K.Buffers(8, geometry=False))


def test_folds_and_marks_refuse_cells_outside_the_layer():
    layer, observed = np.zeros(10), np.zeros(10, np.uint8)
    none = np.zeros(0, np.int32)
    fold = dict(free_terms=np.zeros(0), free_constant=1.0, band_cells=none, band_readings=none)
    fold.update(band_terms=np.zeros(0), band_constant=2.0, minimum=False, observed=observed)
    K.fold(layer, free_cells=np.array([3, 3], np.int32), free_readings=np.array([0, 1], np.int32), **fold)
    assert layer[3] == 2.0 and observed.tolist() == [0, 0, 0, 1, 0, 0, 0, 0, 0, 0]
    with pytest.raises(IndexError, match="outside 0..9"):
        K.fold(layer, free_cells=np.array([10], np.int32), free_readings=np.zeros(1, np.int32), **fold)
    with pytest.raises(IndexError, match="outside"):
        K.mark(observed, np.array([-1], np.int32))
    with pytest.raises(ValueError, match="read-only"):
        frozen = np.zeros(10)
        frozen.flags.writeable = False
        K.fold(frozen, free_cells=none, free_readings=none, **fold)
    with pytest.raises(IndexError, match="free_reading"):
        K.scan_winners(np.zeros(1), np.array([5]), none, none, np.zeros(2, np.int64), np.zeros(10, np.int64))


def records_of(bodies):
    return b"".join(bytes([op]) + struct.pack("<Q", len(body)) + body for op, body in bodies)


def python_walk(data, start, end):
    """The MCAP framing walked in plain Python: (opcode, body start, body length) until the range ends."""
    pos, found = start, []
    while pos < end:
        if end - pos < 9:
            return found, pos, CUT
        if data[pos] == 0:
            return found, pos, ZEROS
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if length > end - pos - 9:
            return found, pos, CUT
        found.append((data[pos], pos + 9, length))
        pos += 9 + length
    return found, pos, WALKED


@pytest.fixture(params=["as Python", "compiled"])
def loops(request, monkeypatch):
    """Small work runs a loop as Python, large work compiles it: both ways, on the same inputs."""
    budgets = [(gather, "AS_PYTHON"), (mcap_index, "AS_PYTHON"), (mcap_index, "AS_PYTHON_SEGMENTS")]
    for module, name in [*budgets, (builder, "SCANS_AS_PYTHON")]:
        monkeypatch.setattr(module, name, -1 if request.param == "compiled" else 1 << 62)
    return request.param


SHARED_FIXTURE = [HealthCheck.function_scoped_fixture]  # the fixture only picks the path: the same for every example


@settings(max_examples=60, deadline=None, suppress_health_check=SHARED_FIXTURE)
@given(
    bodies=st.lists(st.tuples(st.integers(1, 15), st.binary(max_size=40)), max_size=8),
    cut=st.integers(0, 40),
    zeros=st.booleans(),
)
def test_record_walk_is_the_framing_walked_in_python(loops, bodies, cut, zeros):
    data = records_of(bodies) + (b"\0" * 12 if zeros else b"")
    data = data[: max(len(data) - cut, 0)] if not zeros else data
    buf = np.frombuffer(data, dtype=np.uint8)
    index = RecordIndex(len(bodies) + 2)
    count, stop, status = record_index(buf, start=0, end=len(buf), out=index)
    want, want_stop, want_status = python_walk(data, 0, len(data))
    assert (stop, status) == (want_stop, want_status)
    assert (
        list(zip(index.ops[:count].tolist(), index.body[:count].tolist(), index.length[:count].tolist(), strict=True))
        == want
    )
    for k, (op, body) in enumerate(bodies[:count]):  # a message's channel id and log time come from its body
        if op == 5 and len(body) >= 22:
            assert index.channel[k] == int.from_bytes(body[:2], "little")
            assert index.log_time[k] == int.from_bytes(body[6:14], "little", signed=True)
        else:
            assert (index.channel[k], index.log_time[k]) == (-1, 0)


def test_record_walks_refuse_ranges_outside_the_data(loops):
    buf = np.frombuffer(records_of([(1, b"abc"), (5, b"x" * 30)]), dtype=np.uint8)
    with pytest.raises(ValueError, match="not inside"):
        record_index(buf, start=-1, end=len(buf), out=RecordIndex(4))
    with pytest.raises(ValueError, match="not inside"):
        record_index(buf, start=0, end=len(buf) + 1, out=RecordIndex(4))
    status = np.zeros(2, np.uint8)
    ends = np.array([12, len(buf)], np.int64)
    assert segment_index(buf, ends=ends, out=RecordIndex(4), status=status) == 2
    assert segment_index(buf, ends=ends, out=RecordIndex(1), status=status) == -1  # room for one: ask again
    assert segment_index(buf, ends=np.array([10, len(buf)]), out=RecordIndex(4), status=status) == 0
    assert status.tolist() == [1, 1]  # neither chunk's records add up to its length
    with pytest.raises(ValueError, match="out of order"):
        segment_index(buf, ends=np.array([20, 12]), out=RecordIndex(4), status=status)
    with pytest.raises(TypeError, match="uint8"):
        record_index(buf.astype(np.int16), start=0, end=2, out=RecordIndex(4))


@settings(max_examples=60, deadline=None, suppress_health_check=SHARED_FIXTURE)
@given(
    data=st.binary(max_size=30),
    runs=st.lists(st.tuples(st.integers(-5, 35), st.integers(0, 8)), max_size=6),
    width=st.sampled_from([0, 8, 10]),
)
def test_gathered_bytes_are_slices_zero_padded(loops, data, runs, width):
    buf = np.frombuffer(data, dtype=np.uint8) if data else np.zeros(0, np.uint8)
    pos = np.array([p for p, _ in runs], np.int64)
    lengths = np.array([n for _, n in runs], np.int64)
    want = b""
    for p, n in runs:
        piece = data[p : p + n] if 0 <= p < len(data) else b""
        want += piece.ljust(width if width else n, b"\0")
    out = np.empty(len(want), np.uint8)
    gather_bytes(buf, pos, lengths, width=width, out=out)
    assert out.tobytes() == want
    if len(want):
        with pytest.raises(ValueError, match="do not fit"):
            gather_bytes(buf, pos, lengths, width=width, out=np.empty(len(want) - 1, np.uint8))


def test_scan_numbers_start_a_scan_when_a_sonar_fires_again(loops):
    assert sonar_scans(np.array([0, 1, 2, 0, 2, 1, 1])).tolist() == [0, 0, 0, 1, 1, 1, 2]
    assert sonar_scans(np.zeros(0, np.int64)).tolist() == []
    with pytest.raises(ValueError, match="negative"):
        sonar_scans(np.array([0, -1]))


def tiny_search():
    """Two readings over a row of three cells; the second cell is where both echoes come from."""
    lists = (
        np.array([0, 3, 6], np.int64), np.array([0, 1, 2, 0, 1, 2], np.int32), np.array([0.1, 0.2, 0.3] * 2),
        np.zeros(6, np.uint8), np.array([0, 2, 4, 6], np.int64), np.array([0, 1, 0, 1, 0, 1], np.int32),
        np.array([0, 3, 1, 4, 2, 5], np.int64),
    )  # fmt: skip
    state = dict(
        z=np.array([0.2, 0.2]), is_max=np.zeros(2, np.uint8), inv_m=np.full(2, 0.2), occ=np.zeros(3, np.uint8),
        f1=np.zeros(2, np.int64), k1=np.zeros(2, np.int64), cur=np.zeros(2), prior=np.full(3, -1.0),
    )  # fmt: skip
    model = SensorModel((np.log(0.5),) * 3, 0.1, 1 / (0.02 * np.sqrt(2 * np.pi)), 0.02, 0.0, 0.0)
    return lists, state, model


def test_the_forward_search_flips_the_cell_both_echoes_need_and_refuses_lists_that_do_not_point_back():
    lists, state, model = tiny_search()
    forward_sweep(lists, **state, model=model, shape=(1, 3), mode=2)
    gains = np.zeros(3)
    forward_sweep(lists, **state, model=model, shape=(1, 3), mode=GAINS, gains=gains)
    assert gains[1] > 0 > max(gains[0], gains[2])
    flips = forward_sweep(lists, **state, model=model, shape=(1, 3), mode=SWEEP)
    assert flips == 1 and state["occ"].tolist() == [0, 1, 0]
    broken = (*lists[:6], np.array([0, 3, 1, 4, 5, 2], np.int64))
    with pytest.raises(ValueError, match="inconsistent"):
        forward_sweep(broken, **state, model=model, shape=(1, 3), mode=SWEEP)
    with pytest.raises(ValueError, match="inconsistent"):
        forward_sweep(lists, **state, model=model, shape=(3, 1 + 1), mode=SWEEP)


def test_installing_needs_no_compiler(tmp_path):
    """What a machine with no C compiler and no Python headers does: the build must not need them."""
    env = {**os.environ, "CC": "/bin/false", "CXX": "/bin/false", "LDSHARED": "/bin/false"}
    target = tmp_path / "site"
    build = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q",
         "--target", str(target), str(ROOT)],
        capture_output=True, text=True, env=env, timeout=600,
    )  # fmt: skip
    assert build.returncode == 0, build.stderr
    assert not list(target.rglob("*.so")), "the installed package holds compiled code"
    env["PYTHONPATH"] = str(target)
    out = tmp_path / "maps"
    mapped = subprocess.run(
        [sys.executable, "-P", "-c", "import gridmap, sys; print(gridmap.__file__); sys.argv[0] = 'gridmap'; "
         "from gridmap.cli import run; run()", "compute", "-o", str(out)],
        capture_output=True, text=True, env=env, cwd=ROOT, timeout=600,  # where the README's command runs
    )  # fmt: skip
    assert mapped.returncode == 0, mapped.stderr
    assert mapped.stdout.splitlines()[0].startswith(str(target))
    assert (out / "tour-default-seed0.occ.pgm").stat().st_size > 0


def test_a_loop_runs_as_python_until_the_work_given_it_passes_its_budget(monkeypatch):
    from gridmap import loops

    monkeypatch.setattr(loops, "_spent", {})
    loop = gather._gather
    assert loops.chosen(loop, 60, 100) is loop.py_func
    assert loops.chosen(loop, 30, 100) is loop.py_func
    compiled = loops.chosen(loop, 20, 100)  # 110 in all: past the budget, compiled from now on
    assert compiled is not loop.py_func and hasattr(compiled, "signatures")
    assert loops.chosen(gather._gather, 1, 100) is compiled
