"""Bad input and faults: one error line and a non-zero exit, never a traceback, a hang or lost data."""

import json
import os
import random
import resource
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gridmap.cli import main
from gridmap.constants import TYPE_ODOMETRY, TYPE_RANGE
from gridmap.recording import rosmsg
from tests.bagtools import bad_metadata, straight_line_messages, write_mcap
from tests.helpers import ReadBack, rewrite_recording

BOMB = """a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]
b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]
c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]
d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]
e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]
f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]
g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]
h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]
"""


def one_error(result, *, code=None):
    """The run ended in exactly one `gridmap: error:` line, a non-zero exit and no traceback."""
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    assert result.exit_code != 0 and (code is None or result.exit_code == code), result.output
    errors = [line for line in result.output.splitlines() if line.startswith("gridmap: error:")]
    assert len(errors) == 1, result.output
    assert "Traceback" not in result.output
    return errors[0]


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def files_in(folder: Path) -> set[str]:
    return {p.name for p in folder.rglob("*")} if folder.exists() else set()


# ---- a corpus of bad files and options -------------------------------------------------------


def nan_poses(tmp: Path) -> Path:
    msgs = straight_line_messages([1.0, 2.0, 3.0])
    msgs = [
        m
        if m[0] != "/ground_truth_odom"
        else (m[0], m[1], m[2], rosmsg.odometry_msg(m[2], "map", "base_footprint", (float("nan"), 2.0, 0.0), (0, 0)))
        for m in msgs
    ]
    return write_mcap(tmp / "nanpose.mcap", msgs)


def nan_ranges(tmp: Path) -> Path:
    msgs = [m for m in straight_line_messages([1.0]) if m[1] != TYPE_RANGE]
    msgs.append(("/sonar_base", TYPE_RANGE, 1.0, rosmsg.range_msg(1.0, "sonar_0", 0.4, 0.05, float("nan"), 1.0)))
    return write_mcap(tmp / "nanrange.mcap", msgs)


def foreign_header(tmp: Path) -> Path:
    """A file whose std_msgs/Header carries an extra field, unlike Humble's."""
    from mcap.writer import Writer

    schema = (
        "std_msgs/Header header\nfloat32 field_of_view\nfloat32 min_range\nfloat32 max_range\nfloat32 range\n"
        "================================================================================\n"
        "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\nuint32 extra\n"
        "================================================================================\n"
        "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    )
    path = tmp / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("sensor_msgs/msg/Range", "ros2msg", schema.encode())
        cid = w.register_channel("/sonar", "cdr", sid)
        odom_schema = w.register_schema(TYPE_ODOMETRY, "ros2msg", rosmsg.msgdef(TYPE_ODOMETRY).encode())
        odom = w.register_channel("/odom", "cdr", odom_schema)
        for k in range(20):
            t = k * 0.1
            w.add_message(
                odom,
                int(t * 1e9),
                rosmsg.serialize(rosmsg.odometry_msg(t, "odom", "sonar_0", (t, 0.0, 0.0), (0, 0)), TYPE_ODOMETRY),
                int(t * 1e9),
            )
            frame = b"sonar_0\x00"
            body = struct.pack("<iI", k // 10, (k % 10) * 100_000_000) + struct.pack("<I", len(frame)) + frame
            body += struct.pack("<I", 7) + struct.pack("<ffff", 0.4, 0.05, 3.0, 1.0 + k * 0.01)
            w.add_message(cid, int(t * 1e9), b"\x00\x01\x00\x00" + body, int(t * 1e9))
        w.finish()
    return path


def garbage_schema(tmp: Path) -> Path:
    from mcap.writer import Writer

    path = tmp / "garbage.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("sensor_msgs/msg/Range", "ros2msg", b"\xff\xfe garbage {{{ [[ 12")
        cid = w.register_channel("/sonar", "cdr", sid)
        odom_schema = w.register_schema(TYPE_ODOMETRY, "ros2msg", rosmsg.msgdef(TYPE_ODOMETRY).encode())
        odom = w.register_channel("/odom", "cdr", odom_schema)
        w.add_message(
            odom, 0, rosmsg.serialize(rosmsg.odometry_msg(0.0, "odom", "b", (0, 0, 0), (0, 0)), TYPE_ODOMETRY), 0
        )
        w.add_message(cid, 1, b"\x00\x01\x00\x00" + b"\x00" * 40, 1)
        w.finish()
    return path


def peak_memory_mb() -> float:
    """This process's peak resident memory so far (Linux reports kilobytes)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def sparse_zeros(tmp: Path) -> Path:
    path = tmp / "sparse.mcap"
    with open(path, "wb") as f:
        f.write(b"\x89MCAP0\r\n")
        f.truncate(512 * 2**20)
    return path


def test_bad_recordings_are_one_line_each(tmp_path, small_recording):
    cases = [
        (["compute", foreign_header(tmp_path), "--evaluate"], None),  # maps; warns there is no truth
        (["compute", garbage_schema(tmp_path)], "schema"),
        (
            ["compute", bad_metadata(tmp_path, small_recording, "start_pose", "{oops"), "--pose", "encoders"],
            "gridmap metadata start_pose must be [x, y, theta], got '{oops'",
        ),
        (
            ["compute", bad_metadata(tmp_path, small_recording, "start_pose", "[1, 2]"), "--pose", "encoders"],
            "gridmap metadata start_pose must be [x, y, theta], got '[1, 2]'",
        ),
        (
            ["compute", bad_metadata(tmp_path, small_recording, "wheel_radius", "abc"), "--pose", "encoders"],
            "gridmap metadata wheel_radius must be a number, got 'abc'",
        ),
        (
            ["compute", bad_metadata(tmp_path, small_recording, "wheel_radius", "nan"), "--pose", "encoders"],
            "gridmap metadata wheel_radius must be a positive number, got nan",
        ),
        (
            ["compute", bad_metadata(tmp_path, small_recording, "wheel_separation", "-1"), "--pose", "encoders"],
            "gridmap metadata wheel_separation must be a positive number, got -1.0",
        ),
        (
            ["compute", bad_metadata(tmp_path, small_recording, "seed", "1", bad_world=True), "--evaluate"],
            "the attached world.yaml is not UTF-8 text",
        ),
        (["compute", sparse_zeros(tmp_path)], "no sensor_msgs/Range"),
        (["info", sparse_zeros(tmp_path)], None),
        (["compute", nan_poses(tmp_path)], "no sonar readings"),
        (["compute", nan_ranges(tmp_path)], "none of the 1 readings is usable"),
    ]
    for k, (args, message) in enumerate(cases):
        out = tmp_path / f"out{k}"
        started = time.monotonic()
        result = run(*args, *(["-o", out] if args[0] == "compute" else []))
        assert time.monotonic() - started < 60
        if message is None:
            assert result.exception is None or isinstance(result.exception, SystemExit), (args, result.exception)
            assert "Traceback" not in result.output
        else:
            assert message in one_error(result), (args, result.output)
            assert not out.exists(), args
    assert peak_memory_mb() < 2048  # the test process's peak so far, so every case stayed below it


def test_foreign_header_maps_with_its_own_schema(tmp_path):
    result = run("compute", foreign_header(tmp_path), "-o", tmp_path / "o")
    assert result.exit_code == 0, result.output
    assert "20 readings used" in result.output or "19 readings used" in result.output


def bad_world(tmp: Path, text: str, name: str = "w.yaml") -> Path:
    path = tmp / name
    path.write_text(text)
    return path


def _nested_aliases(levels: int = 9) -> str:
    """A flow list whose items stand, by nested aliases, for 9 ** levels strings."""
    parts = ['&l0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    parts += [f"&l{k} [" + ",".join([f"*l{k - 1}"] * 9) + "]" for k in range(1, levels)]
    return "[" + ", ".join(parts) + "]"


# Valid files but for a name that is a billion strings by alias: anything printing it would hang.
ALIAS_NAME_WORLD = (
    f"name: {_nested_aliases()}\nwalls:\n  - {{from: [0, 0], to: [4, 0]}}\n  - {{from: [4, 0], to: [4, 4]}}\n"
)
ALIAS_NAME_RIG = f"sonars:\n  - {{name: {_nested_aliases()}, x: 0.2, y: 0.0, yaw_deg: 0}}\n"


def test_a_recording_whose_attached_world_is_an_alias_bomb_is_read_in_moments(tmp_path, small_recording):
    bombed = tmp_path / "bombed.mcap"
    rewrite_recording(small_recording, bombed, attachments=[("world.yaml", ALIAS_NAME_WORLD.encode())])
    started = time.monotonic()
    info = run("info", bombed)
    assert info.exit_code == 0 and "unreadable" in info.output
    evaluated = run("compute", bombed, "--evaluate", "-o", tmp_path / "maps")
    assert evaluated.exit_code == 1 and "by YAML alias" in one_error(evaluated)
    assert time.monotonic() - started < 20 and not (tmp_path / "maps").exists()


def test_bad_options_and_worlds_are_one_line_each(tmp_path):
    many_walls = "walls:\n" + "".join(f"  - {{from: [0, {i}], to: [1, {i}]}}\n" for i in range(5001))
    cases = [
        (["record", "--seed", "-1"], "Invalid value for '--seed'"),
        (["record", "--period", "nan"], "Invalid value for '--period'"),
        (["record", "--period", "1e300"], "Invalid value for '--period'"),
        (
            ["record", "--world", bad_world(tmp_path, "walls: [{from: [0, 0], to: [4, 0]}]\nstart: [9, 9, 0]\n")],
            "lies outside its walls",
        ),
        (["record", "--world", bad_world(tmp_path, many_walls, "many.yaml")], "at most 5000"),
        (["record", "--world", bad_world(tmp_path, BOMB, "bomb.yaml")], "by YAML alias"),
        (
            ["record", "--world", bad_world(tmp_path, "walls: " + BOMB.replace("\n", "\n  "), "bomb2.yaml")],
            "not valid YAML",
        ),
        (["record", "--rig", bad_world(tmp_path, "sonars: *x\n" + BOMB, "rig.yaml")], "not valid YAML"),
        (["record", "--world", bad_world(tmp_path, ALIAS_NAME_WORLD, "bomb3.yaml")], "by YAML alias"),
        (["record", "--rig", bad_world(tmp_path, ALIAS_NAME_RIG, "rig2.yaml")], "by YAML alias"),
        (["compute", "--origin", "-inf", "0"], "Invalid value for '--origin'"),
        (["compute", "--resolution", "1e-300"], "Invalid value for '--resolution'"),
        (["run", "--name", "../../x", "--steps", "2"], "--name must be a file name"),
        (["sweep", "recordings/tour-default-seed0.mcap", "--eps", ",".join(["0.1"] * 1001)], "at most 1000"),
    ]
    for args, message in cases:
        out = tmp_path / "out.mcap"
        started = time.monotonic()
        extra = ["-o", out] if args[0] == "record" else (["-o", tmp_path / "maps"] if args[0] != "sweep" else [])
        result = run(*args, *extra)
        assert time.monotonic() - started < 60
        assert message in one_error(result), (args, result.output)
        assert not out.exists() and not out.with_name("out.mcap.part").exists() and not (tmp_path / "maps").exists()
    assert peak_memory_mb() < 2048


def test_bad_maps_for_evaluate(tmp_path, small_recording):
    assert run("compute", small_recording, "-o", tmp_path).exit_code == 0
    yaml = tmp_path / "small.yaml"
    (tmp_path / "small.json").unlink()
    cases = {
        "maxval 0": (b"P5\n2 2\n0\n\x00\x00\x00\x00", "maxval must be 1..65535"),
        "text pixels": (b"P2\n2 2\n100\n1 2 x 4\n", "not whole numbers"),
        "huge": (b"P5\n100000 100000\n255\n", "empty or too large"),
    }
    for name, (data, message) in cases.items():
        (tmp_path / "small.occ.pgm").write_bytes(data)
        assert message in one_error(run("evaluate", yaml, "--model", "p1", "--world", "default")), name
    yaml.write_text("image: small.occ.pgm\nresolution: 0.1\norigin: [[0, 0], [1]]\n")
    assert "origin must be a list of two or three numbers" in one_error(run("evaluate", yaml, "--model", "p1"))
    yaml.write_text("image: /etc/passwd\nresolution: 0.1\norigin: [0, 0, 0]\n")
    line = one_error(run("evaluate", yaml, "--model", "p1", "--world", "default"))
    assert "must be a file in" in line and "root:" not in line
    (tmp_path / "small.json").write_text(
        json.dumps(
            {
                "grid": {"origin": [0, 0], "resolution": 0.1, "rows": 2, "cols": 2},
                "model": "p1",
                "fuse": "bayes",
                "files": {"occ": "../../etc/passwd"},
            }
        )
    )
    assert "must be a file in" in one_error(run("evaluate", tmp_path / "small.json", "--world", "default"))


def test_outputs_that_are_inputs_are_refused(tmp_path, small_recording):
    from tests.bagtools import copy_recording

    bag = copy_recording(small_recording, tmp_path / "bag2", "sqlite3")
    before = (bag / "metadata.yaml").read_bytes()
    assert "lies inside, the input" in one_error(run("import", bag, "-o", bag / "metadata.yaml", "--force"))
    assert (bag / "metadata.yaml").read_bytes() == before
    assert "is, or lies inside, the input" in one_error(run("repair", small_recording, "-o", small_recording))


def test_batch_does_not_follow_links_out_of_the_tree(tmp_path, small_recording):
    tree = tmp_path / "tree"
    tree.mkdir()
    (tree / "inside.mcap").write_bytes(small_recording.read_bytes())
    os.symlink(small_recording, tree / "outside.mcap")
    result = run("compute", tree, "-o", tmp_path / "out", "--jobs", "1")
    assert result.exit_code == 0, result.output
    assert "a link out of" in result.output and not (tmp_path / "out" / "outside.yaml").exists()
    assert run("compute", tree, "-o", tmp_path / "o2", "--follow-symlinks", "--jobs", "1").exit_code == 0
    assert (tmp_path / "o2" / "outside.yaml").exists()


@pytest.mark.parametrize("follow", [[], ["--follow-symlinks"]])
def test_links_in_loops_are_skipped_with_a_note(tmp_path, small_recording, follow):
    tree = tmp_path / "tree"
    (tree / "sub").mkdir(parents=True)
    (tree / "r.mcap").write_bytes(small_recording.read_bytes())
    os.symlink("self", tree / "self")  # a link to itself
    os.symlink("b", tree / "a")  # two links to each other
    os.symlink("a", tree / "b")
    os.symlink("..", tree / "sub" / "up")  # a folder link back up the tree
    started = time.monotonic()
    result = run("compute", tree, "-o", tmp_path / "out", "--jobs", "1", *follow)
    assert result.exit_code == 0, result.output
    assert "Traceback" not in result.output and time.monotonic() - started < 30
    for name in ("a", "b", "self"):
        assert f"{tree / name}: a link that leads nowhere (broken, or round in a loop)" in result.output
    assert sorted(p.name for p in (tmp_path / "out").rglob("*.yaml")) == ["r.yaml"]


# ---- damaged files ----------------------------------------------------------------------------


def chunk_offsets(path: Path) -> list[int]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [c.chunk_start_offset for c in make_reader(f).get_summary().chunk_indexes]


def test_a_damaged_chunk_in_the_middle_costs_only_its_messages(small_recording, tmp_path):
    data = bytearray(small_recording.read_bytes())
    offsets = chunk_offsets(small_recording)
    middle = offsets[len(offsets) // 2]
    data[middle + 80 : middle + 90] = b"\xaa" * 10  # inside the compressed records
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    full, got = ReadBack(small_recording), ReadBack(damaged)
    warnings = [w for w in got.warnings if f"chunk at offset {middle}" in w]
    assert len(warnings) == 1 and "messages" in warnings[0] and "skipped its" in warnings[0]
    lost = sum(len(v) for v in full.raw.values()) - sum(len(v) for v in got.raw.values())
    assert 0 < lost < 100 and f"its {lost} messages" in warnings[0]
    for topic, held in got.raw.items():
        assert set(held) <= set(full.raw[topic])
    # A length field that claims far more than the file holds: skipped the same way, no allocation.
    data = bytearray(small_recording.read_bytes())
    data[middle + 1 : middle + 9] = struct.pack("<Q", 2**62)
    huge = tmp_path / "huge.mcap"
    huge.write_bytes(bytes(data))
    got = ReadBack(huge)
    assert sum(len(v) for v in got.raw.values()) > sum(len(v) for v in full.raw.values()) - 100


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)), min_size=1, max_size=8))
def test_mutated_recordings_never_crash(small_recording, tmp_path, flips):
    data = bytearray(small_recording.read_bytes())
    for where, value in flips:
        data[int(where * (len(data) - 1))] = value
    path = tmp_path / "mutated.mcap"
    path.write_bytes(bytes(data))
    for command in (["compute", path, "-o", tmp_path / "o", "--force"], ["info", path]):
        result = run(*command)
        assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
        if result.exit_code:
            one_error(result)


# ---- faults while writing ----------------------------------------------------------------------


def test_a_full_disk_half_way_keeps_the_old_set_and_no_temporaries(small_recording, tmp_path, monkeypatch):
    import errno

    import gridmap.io.atomic as atomic

    assert run("compute", small_recording, "-o", tmp_path).exit_code == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    real = atomic._Staged.__init__
    calls = {"n": 0}

    def filling(self, path, data):
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(self, path, data)

    monkeypatch.setattr(atomic._Staged, "__init__", filling)
    result = run("compute", small_recording, "-o", tmp_path, "--model", "p2", "--force")
    assert "No space left on device" in one_error(result)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # the old set, whole, and nothing else


def _compute(out: Path, model: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "gridmap", "compute", "-o", str(out), "--model", model, "--force", "--mcap"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


@pytest.fixture(scope="module")
def reference_sets(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, bytes], dict[str, bytes]]:
    """The bytes of the map set made with p1 and with p2, for comparison (made once: each is a whole run)."""
    sets = []
    for model in ("p1", "p2"):
        folder = tmp_path_factory.mktemp("ref") / model
        assert _compute(folder, model).wait() == 0
        sets.append({p.name: p.read_bytes() for p in folder.iterdir()})
    return sets[0], sets[1]


def _comparable(files: dict[str, bytes]) -> dict[str, object]:
    """File contents, manifests without their timings (which differ from run to run)."""
    out: dict[str, object] = {}
    for name, data in files.items():
        if name.endswith(".json"):
            manifest = json.loads(data)
            manifest.pop("seconds", None)
            out[name] = manifest
        else:
            out[name] = data
    return out


def _consistent(folder: Path, old: dict[str, bytes], new: dict[str, bytes]) -> str:
    now = _comparable({p.name: p.read_bytes() for p in folder.iterdir()})
    old_c, new_c = _comparable(old), _comparable(new)
    for name, reference in (("old", old_c), ("new", new_c)):
        if now == reference:
            return name
    return "mixed: " + ", ".join(sorted(n for n in now if now[n] != old_c.get(n) and now[n] != new_c.get(n)))


def _kill_while_writing(folder: Path, old: dict[str, bytes], signum: int, rng: random.Random) -> tuple[str, bool]:
    """Start compute over the old set, send ``signum`` once its first temporary file appears (a few ms
    later), and say what the folder holds afterwards and whether the kill fell into the writing."""
    folder.mkdir(exist_ok=True)
    for extra in set(p.name for p in folder.iterdir()) - set(old):
        (folder / extra).unlink()
    for name, data in old.items():
        (folder / name).write_bytes(data)
    proc = _compute(folder, "p2")
    writing = False
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline:
        if any(p.name.endswith(".tmp") for p in folder.iterdir()):
            writing = True
            break
        time.sleep(0.0005)
    time.sleep(rng.uniform(0.0, 0.01))
    if proc.poll() is None:
        proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert b"Traceback" not in err
    return "", writing


@pytest.mark.parametrize("signum, kills", [(signal.SIGTERM, 6), (signal.SIGINT, 4)])
def test_killing_compute_while_it_writes_leaves_a_whole_set(tmp_path, reference_sets, signum, kills):
    old, new = reference_sets
    folder = tmp_path / "maps"
    rng = random.Random(signum)
    during = 0
    for _ in range(kills):
        _, writing = _kill_while_writing(folder, old, signum, rng)
        during += writing
        state = _consistent(folder, old, new)
        assert state in ("old", "new"), state
        assert not list(folder.glob(".*.tmp"))
    assert during >= kills // 2  # most kills fell into the writing itself


def test_kill_9_while_writing_leaves_every_file_whole(tmp_path, reference_sets):
    """SIGKILL cannot be held off: between two renames the set can hold old and new files side by side,
    but every file is a whole old or new one, and the next run writes the new set whole."""
    old, new = reference_sets
    old_c, new_c = _comparable(old), _comparable(new)
    folder = tmp_path / "maps"
    rng = random.Random(9)
    for _ in range(5):
        _kill_while_writing(folder, old, signal.SIGKILL, rng)
        now = _comparable({p.name: p.read_bytes() for p in folder.iterdir() if not p.name.endswith(".tmp")})
        assert set(now) == set(old) and all(now[n] in (old_c[n], new_c[n]) for n in now)
    assert _compute(folder, "p2").wait() == 0
    assert _consistent(folder, old, new) == "new" and not list(folder.glob(".*.tmp"))


def test_two_recorders_on_one_path(tmp_path):
    out = tmp_path / "r.mcap"
    first = subprocess.Popen(
        [sys.executable, "-m", "gridmap", "record", "--steps", "100000", "-o", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    part = out.with_name("r.mcap.part")
    deadline = time.time() + 30
    while time.time() < deadline and not (part.exists() and part.stat().st_size > 10_000):
        time.sleep(0.05)
    second = subprocess.run(
        [sys.executable, "-m", "gridmap", "record", "--steps", "5", "-o", str(out), "--force"],
        capture_output=True,
        timeout=60,
    )
    first.send_signal(signal.SIGINT)
    first.wait(timeout=60)
    assert second.returncode == 1 and b"is being recorded by another process" in second.stderr
    assert ReadBack(out).complete and len(ReadBack(out).raw["/sonar_base"]) > 12


def test_sigterm_is_honoured_within_a_step(tmp_path):
    out = tmp_path / "slow.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gridmap", "record", "--steps", "200", "--period", "60", "-o", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    part = out.with_name(out.name + ".part")
    deadline = time.monotonic() + 60
    while not part.exists() and time.monotonic() < deadline:  # started (a loaded machine takes a while)
        time.sleep(0.1)
    time.sleep(1.0)  # inside the long step
    started = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=30)
    assert time.monotonic() - started < 10 and proc.returncode == 130 and ReadBack(out).complete


def test_record_to_a_read_only_folder_and_run_to_one(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    assert "cannot write" in one_error(run("record", "--steps", "2", "-o", locked / "r.mcap"))
    assert "cannot write" in one_error(run("run", "--steps", "2", "-o", locked))


def test_crc_of_the_summary_is_checked(small_recording, tmp_path):
    data = bytearray(small_recording.read_bytes())
    data[-20] ^= 0xFF  # inside the footer's summary checksum
    path = tmp_path / "badsummary.mcap"
    path.write_bytes(bytes(data))
    got = ReadBack(path)
    assert any("summary" in w for w in got.warnings) and sum(len(v) for v in got.raw.values()) > 1000


def _chunk_fields(data: bytes, at: int) -> dict[str, int]:
    """Offsets of a chunk record's header fields (MCAP spec: start, end, size, crc, compression, records)."""
    body = at + 9
    clen = struct.unpack_from("<I", data, body + 28)[0]
    return {"size": body + 16, "crc": body + 24, "compression": body + 32, "records": body + 32 + clen, "clen": clen}


@pytest.mark.parametrize(
    "damage, why",
    [
        ("huge", "bytes uncompressed"),
        ("size", "damaged"),
        ("compression", "its header is damaged"),
        ("records", "damaged"),
    ],
)
def test_each_kind_of_damaged_chunk_header_costs_only_that_chunk(small_recording, tmp_path, damage, why):
    data = bytearray(small_recording.read_bytes())
    middle = chunk_offsets(small_recording)[len(chunk_offsets(small_recording)) // 2]
    fields = _chunk_fields(data, middle)
    if damage == "huge":
        struct.pack_into("<Q", data, fields["size"], 1 << 40)
    elif damage == "size":
        size = struct.unpack_from("<Q", data, fields["size"])[0]
        struct.pack_into("<Q", data, fields["size"], size + 7)
    elif damage == "compression":
        data[fields["compression"] + 4 : fields["compression"] + 4 + fields["clen"]] = b"zzzz"[: fields["clen"]]
    else:
        struct.pack_into("<Q", data, fields["records"], 1 << 33)
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    full, got = ReadBack(small_recording), ReadBack(damaged)
    warnings = [w for w in got.warnings if f"chunk at offset {middle}" in w]
    assert len(warnings) == 1 and why in warnings[0], got.warnings
    lost = sum(len(v) for v in full.raw.values()) - sum(len(v) for v in got.raw.values())
    assert 0 < lost < 100  # one chunk's worth (a step), the rest read
    result = run("compute", damaged, "-o", tmp_path / "m")
    assert result.exit_code == 0 and "gridmap: warning:" in result.output, result.output


def test_run_with_previews_into_a_folder_it_cannot_write_is_one_line_before_the_drive(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    started = time.monotonic()
    result = run("run", "--steps", "2000", "--snapshot-every", "5", "-o", blocker / "maps")
    assert "cannot write to" in one_error(result) and time.monotonic() - started < 10


def test_a_preview_that_cannot_be_written_mid_run_is_a_warning_and_the_run_goes_on(tmp_path, monkeypatch):
    import errno

    import gridmap.io.atomic as atomic

    real = atomic.write_atomic

    def full_disk(path, data):
        if path.suffix == ".png":
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, data)

    monkeypatch.setattr(atomic, "write_atomic", full_disk)
    result = run(
        "run", "--steps", "30", "--snapshot-every", "5", "-o", tmp_path / "maps", "--record", tmp_path / "r.mcap"
    )
    assert result.exit_code == 0, result.output
    assert result.output.count("cannot write the preview") == 1 and "No space left on device" in result.output
    assert (tmp_path / "maps" / "r.yaml").exists() and (tmp_path / "maps" / "r.png").exists()
    assert ReadBack(tmp_path / "r.mcap").complete
