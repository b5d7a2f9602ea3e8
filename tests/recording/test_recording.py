import contextlib
import os
import resource
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from gridmap.app.record import record
from gridmap.cli import main
from gridmap.inputs.extract import extract_readings
from gridmap.rig import default_rig
from gridmap.sim.motion import Script
from gridmap.sim.simulator import Simulator
from gridmap.world import load_world
from tests.helpers import ReadBack, rewrite_recording, simulate


def test_record_cli_writes_ros2_mcap_that_rosbags_reads(tmp_path):
    out = tmp_path / "r.mcap"
    result = CliRunner().invoke(main, ["record", "--steps", "40", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "recorded 40 steps" in result.output and str(out) in result.output
    with AnyReader([out], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        counts = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        assert counts["/sonar_base"] == ("sensor_msgs/msg/Range", 480)
        assert counts["/ground_truth_odom"][0] == counts["/mobile_base_controller/odom"][0] == "nav_msgs/msg/Odometry"
        assert counts["/joint_states"][0] == "sensor_msgs/msg/JointState"
        # 20 Hz or more of simulated time for odometry and joint states.
        assert counts["/ground_truth_odom"][1] >= 20 * 40 and counts["/joint_states"][1] >= 20 * 40
        tf = [c for c in reader.connections if c.topic == "/tf_static"]
        frames = set()
        for connection, _, raw in reader.messages(connections=tf):
            message = reader.deserialize(raw, connection.msgtype)
            frames |= {t.child_frame_id for t in message.transforms}
        assert frames == {f"base_sonar_{i:02d}_link" for i in range(1, 13)}
        sonar = [c for c in reader.connections if c.topic == "/sonar_base"]
        stamps = [reader.deserialize(raw, c.msgtype).header.stamp for c, _, raw in reader.messages(connections=sonar)]
        assert len({(s.sec, s.nanosec) for s in stamps}) == 480  # every echo has its own stamp
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert {s.name for s in summary.schemas.values()} == {
            "sensor_msgs/msg/Range",
            "nav_msgs/msg/Odometry",
            "tf2_msgs/msg/TFMessage",
            "sensor_msgs/msg/JointState",
        }
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        meta = {m.name: m for m in reader.iter_metadata()}
        assert meta["gridmap"].metadata["wheel_radius"] == "0.0985"
        assert meta["gridmap"].metadata["wheel_separation"] == "0.4044"
        assert [a.name for a in reader.iter_attachments()] == ["world.yaml"]


def test_save_data_is_an_alias(tmp_path):
    out = tmp_path / "a.mcap"
    result = CliRunner().invoke(main, ["save-data", "--steps", "3", "-o", str(out)])
    assert result.exit_code == 0 and out.exists()


def _raw(path):
    return ReadBack(path).raw


def test_same_seed_same_messages_other_seed_other_noise(tmp_path):
    a = _raw(simulate(8, tmp_path / "a.mcap", seed=5))
    b = _raw(simulate(8, tmp_path / "b.mcap", seed=5))
    c = _raw(simulate(8, tmp_path / "c.mcap", seed=6))
    assert a == b
    assert (
        a["/sonar_base"] != c["/sonar_base"] and a["/mobile_base_controller/odom"] != c["/mobile_base_controller/odom"]
    )


@settings(max_examples=12)
@given(fraction=st.floats(0.02, 0.98))
def test_a_cut_recording_yields_every_complete_chunk(small_recording, tmp_path_factory, fraction):
    data = small_recording.read_bytes()
    cut = tmp_path_factory.mktemp("cut") / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    full, part = ReadBack(small_recording), ReadBack(cut)
    assert not part.complete and part.warnings and "ends early" in part.warnings[-1]
    echoes = part.raw.get("/sonar_base")
    # Chunks close at step ends, so a cut loses at most the step in progress.
    if echoes is not None:
        assert echoes == full.raw["/sonar_base"][: len(echoes)]
        assert len(echoes) % 12 == 0
        expected = len(data) * fraction / len(data) * 480
        assert len(echoes) >= expected - 2 * 12 - 60
    result = CliRunner().invoke(main, ["info", str(cut)])
    assert result.exit_code == 0 and "ends early" in result.output


def test_a_cut_recording_still_maps(small_recording, tmp_path):
    data = small_recording.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    readings = extract_readings(cut).readings
    assert 0 < len(readings) < 480


def test_ctrl_c_closes_the_file_with_its_index(tmp_path):
    world = load_world("default")
    sim = Simulator(world, default_rig(), Script([(100.0, 0.1, 0.1)]))

    def interrupt(step):
        if step.index == 4:
            raise KeyboardInterrupt

    summary = record(tmp_path / "i.mcap", sim, 50, world_name="default", motion="script", on_step=interrupt)
    assert summary.interrupted and summary.steps == 5
    recording = ReadBack(tmp_path / "i.mcap")
    assert recording.complete and len(recording.raw["/sonar_base"]) == 5 * 12


def _recording_in_background(out, min_size):
    """A long `gridmap record` in another process, once its file (OUT.part while it records) has grown to
    ``min_size`` bytes."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "gridmap.cli", "record", "--steps", "100000", "-o", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    part = out.with_name(out.name + ".part")
    deadline = time.time() + 30
    while time.time() < deadline and (not part.exists() or part.stat().st_size < min_size):
        time.sleep(0.1)
    return proc


def test_kill_9_loses_at_most_the_step_in_progress(tmp_path):
    out = tmp_path / "k.mcap"
    proc = _recording_in_background(out, 60_000)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    assert not out.exists()  # never a file under the final name that is not whole
    recording = ReadBack(out.with_name("k.mcap.part"))
    assert not recording.complete
    echoes = len(recording.raw["/sonar_base"])
    assert echoes > 0 and echoes % 12 == 0


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_and_sigterm_finish_the_file(tmp_path, signum):
    out = tmp_path / "t.mcap"
    proc = _recording_in_background(out, 30_000)
    proc.send_signal(signum)
    output, _ = proc.communicate(timeout=30)
    assert proc.returncode == 130 and b"closed cleanly" in output
    assert ReadBack(out).complete and not out.with_name("t.mcap.part").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--world", "nope.yaml"], "world file not found: nope.yaml"),
        (["--rig", "nope.yaml"], "rig file not found"),
        (["-o", "{file}/r.mcap"], "cannot create the folder of"),
        (["--motion", "script"], "--motion script needs --script PATH"),
        (["--motion", "teleop"], "needs an interactive terminal"),
    ],
)
def test_record_bad_input_is_one_line(args, message, tmp_path):
    (tmp_path / "file").write_text("a file, not a folder")
    args = [a.replace("{file}", str(tmp_path / "file")) for a in args]
    result = CliRunner().invoke(main, ["record", "--steps", "2", *args])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in result.output


def test_malformed_rig_file_is_one_line(tmp_path):
    bad = tmp_path / "rig.yaml"
    bad.write_text("sonars:\n  - {name: a, x: 0.1, y: zero, yaw: 0}\n")
    result = CliRunner().invoke(main, ["record", "--steps", "2", "--rig", str(bad), "-o", str(tmp_path / "r.mcap")])
    assert result.exit_code == 1 and "sonars[0]: y must be a number" in result.output
    assert len(result.output.strip().splitlines()) == 1 and not (tmp_path / "r.mcap").exists()


def test_malformed_world_file_is_one_line(tmp_path):
    bad = tmp_path / "w.yaml"
    bad.write_text("walls: [{from: [0, 0], to: [1]}]\n")
    result = CliRunner().invoke(main, ["record", "--steps", "2", "--world", str(bad), "-o", str(tmp_path / "r.mcap")])
    assert result.exit_code == 1 and "walls[0]" in result.output and len(result.output.strip().splitlines()) == 1


def test_info_reports_the_recording(small_recording):
    result = CliRunner().invoke(main, ["info", str(small_recording)])
    assert result.exit_code == 0
    out = result.output
    assert "/sonar_base" in out and "1 sonar topic" in out and "12 of 12 sensor frames" in out
    assert "as ground-truth" in out and "--pose encoders" in out and "world 'apartment' attached" in out


def test_info_reads_an_indexed_file_from_its_summary_and_first_seconds(bundled, monkeypatch):
    """The counts and times are the summary's and the message indexes', to the nanosecond; only the
    chunks of the first seconds (and /tf_static's) are opened, so info does not grow with the log."""
    from gridmap.recording.mcap.source import McapSource

    opened = []
    real_chunk = McapSource._chunk

    def counting(self, at, *args):
        opened.append(at)
        return real_chunk(self, at, *args)

    monkeypatch.setattr(McapSource, "_chunk", counting)
    quick = CliRunner().invoke(main, ["info", str(bundled)])
    quick_chunks, opened[:] = len(opened), []
    full = CliRunner().invoke(main, ["info", "--full", str(bundled)])
    assert quick.exit_code == 0 and full.exit_code == 0
    assert 0 < quick_chunks < len(opened) / 4
    lines = quick.output.splitlines()
    assert any(line.startswith("read: counts and times from the file's summary") for line in lines)
    assert [line for line in lines if not line.startswith("read: ")] == full.output.splitlines()


@settings(max_examples=30, deadline=None)
@given(
    messages=st.lists(st.tuples(st.integers(1, 4), st.integers(0, 10**9)), min_size=1, max_size=60),
    chunk=st.sampled_from([64, 256, 1 << 20]),
)
def test_channel_times_from_the_message_indexes_are_those_of_every_message(tmp_path_factory, messages, chunk):
    """Stamps out of order, channels in some chunks only: each channel's first and last log time as
    the summary's message indexes give them, against every message read."""
    from mcap.writer import Writer

    from gridmap.recording import open_recording

    path = tmp_path_factory.mktemp("times") / "log.mcap"
    with path.open("wb") as file:
        writer = Writer(file, chunk_size=chunk)
        writer.start()
        schema = writer.register_schema("std_msgs/msg/Empty", "ros2msg", b"")
        ids = {c: writer.register_channel(f"/c{c}", "cdr", schema) for c in range(1, 5)}
        for channel, stamp in messages:
            writer.add_message(ids[channel], log_time=stamp, data=b"\0\1\0\0", publish_time=stamp)
        writer.finish()
    want: dict[str, list[int]] = {}
    for channel, stamp in messages:
        want.setdefault(f"/c{channel}", []).append(stamp)
    source = open_recording(path)
    try:
        times = source.indexed_times()
        assert times is not None
        got = {source.channels[cid].topic: span for cid, span in times.items()}
    finally:
        source.close()
    assert got == {topic: (min(stamps), max(stamps)) for topic, stamps in want.items()}


def test_info_on_a_summarised_file_does_not_start_the_compiler(bundled):
    """numba's start-up is most of a second, more than the rest of `gridmap info`: the loops it needs
    run as Python on what a summary and the first seconds of messages hold."""
    probe = (
        "import sys; from gridmap.cli import main\n"
        "try:\n    main(['info', sys.argv[1]])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('numba', 'scipy') if m in sys.modules), file=sys.stderr)\n"
    )
    done = subprocess.run([sys.executable, "-c", probe, str(bundled)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "1 sonar topic" in done.stdout and done.stderr.strip().splitlines()[-1] == "[]"


def test_info_reads_every_message_of_a_file_without_an_index(tmp_path, bundled):
    from gridmap.recording import open_recording

    cut = tmp_path / "cut.mcap"
    cut.write_bytes(bundled.read_bytes()[: bundled.stat().st_size // 2])  # no summary
    source = open_recording(cut)
    try:
        assert source.indexed_times() is None
    finally:
        source.close()
    result = CliRunner().invoke(main, ["info", str(cut)])
    assert "read: " not in result.output and "cut or damaged" in result.output


def test_a_summary_that_fails_its_checksum_is_not_trusted_and_the_file_still_maps(tmp_path, small_recording):
    import struct

    from gridmap.recording import open_recording

    data = bytearray(small_recording.read_bytes())
    footer = len(data) - 8 - 29
    summary_start = struct.unpack_from("<Q", data, footer + 9)[0]
    data[summary_start + 20] ^= 0xFF  # inside the summary: its CRC no longer matches
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    source = open_recording(bad)
    try:
        assert not len(source.chunks) and source.indexed_times() is None
        assert any("summary's checksum does not match" in w for w in source.warnings)
    finally:
        source.close()
    good = CliRunner().invoke(main, ["compute", str(small_recording), "-o", str(tmp_path / "good")])
    result = CliRunner().invoke(main, ["compute", str(bad), "-o", str(tmp_path / "bad")])
    assert result.exit_code == 0 and good.exit_code == 0, result.output
    assert (tmp_path / "bad" / "bad.occ.pgm").read_bytes() == (
        tmp_path / "good" / f"{small_recording.stem}.occ.pgm"
    ).read_bytes()


def test_the_chunk_index_knows_each_chunk_as_the_chunks_themselves_do(bundled):
    from gridmap.recording import open_recording

    source = open_recording(bundled)
    try:
        index = source.chunks
        assert len(index) > 10 and list(index.offset) == sorted(index.offset)
        for _ in source.batches(lambda c: True):
            pass
        lo, hi = index.time_range()
        assert lo <= source.first_ns and source.last_ns <= hi
        # A window past every chunk's end passes by all of them but those holding the named channels.
        tf = next(cid for cid, c in source.channels.items() if c.topic == "/tf_static")
        passed = frozenset(index.offset[index.away(hi + 1, hi + 2, frozenset({tf}))].tolist())
        holding = {int(o) for o in index.offset if tf in index.span(int(o))[2]}
        assert passed == frozenset(int(o) for o in index.offset) - holding and holding
        # Each channel's message index record, where the index says it is, is one for that channel.
        offset = int(index.offset[len(index) // 2])
        for cid in index.span(offset)[2]:
            at = index.message_index(source.buf, offset, cid)
            assert source._map[at] == 0x07 and int.from_bytes(source._map[at + 9 : at + 11], "little") == cid
        assert index.message_index(source.buf, offset, 999) is None and index.span(offset + 1) is None
    finally:
        source.close()


def test_the_statistics_give_a_files_time_span_as_its_chunk_index_does(bundled, tmp_path):
    from gridmap.recording import open_recording
    from gridmap.recording.mcap.summary import statistics_span

    source = open_recording(bundled)
    try:
        assert statistics_span(bundled) == source.chunks.time_range() == source.indexed_span()
    finally:
        source.close()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(bundled.read_bytes()[: bundled.stat().st_size // 2])
    assert statistics_span(cut) is None  # no summary: a split reads the file to find its span
    assert statistics_span(tmp_path / "none.mcap") is None


def test_a_time_window_read_jumps_between_the_chunks_it_needs_and_reads_what_a_full_read_does(bundled):
    from gridmap.recording import open_recording

    def stamps(source, **kwargs):
        out = []
        for batch in source.batches(lambda c: c.topic == "/sonar_base", **kwargs):
            out.extend(batch.log_ns.tolist())
        return sorted(out)

    source = open_recording(bundled)
    try:
        every = stamps(source)
        lo, hi = every[len(every) // 3], every[2 * len(every) // 3]
        tf = frozenset(cid for cid, c in source.channels.items() if c.topic == "/tf_static")
        window = stamps(source, between=(lo, hi, tf))
        spans = source._spans(~source.chunks.away(lo, hi, tf))
    finally:
        source.close()
    inside = [t for t in every if lo <= t <= hi]
    assert set(inside) <= set(window) and len(window) < len(every)  # the window's chunks whole, no others
    walked = sum(end - start for start, end in spans)
    assert len(spans) >= 2 and walked < 0.5 * source.data_end  # /tf_static's chunk, then the window's run


def test_info_on_a_file_that_is_not_mcap(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_text("hello")
    result = CliRunner().invoke(main, ["info", str(junk)])
    assert result.exit_code == 1 and "not an MCAP recording" in result.output


def test_metadata_and_world_are_known_from_the_summary_before_any_pass(small_recording, tmp_path):
    from gridmap.inputs.extract import extract_readings
    from gridmap.recording import open_recording
    from tests.bagtools import bad_metadata

    source = open_recording(small_recording)
    assert source.info["wheel_radius"] == "0.0985" and "walls" in (source.world_text or "")
    # The wheels' radius recorded in the metadata is the one --pose encoders integrates with.
    doubled = bad_metadata(tmp_path, small_recording, "wheel_radius", "0.197")
    plain = extract_readings(small_recording, pose="encoders").readings
    wide = extract_readings(doubled, pose="encoders").readings

    def turned_and_travelled(r):
        # Every sonar's heading turns with the base and every sonar moves with it: twice the
        # radius, twice the angle turned and about twice the way travelled.
        return np.abs(np.diff(np.unwrap(r.theta[::12]))).sum(), np.hypot(np.diff(r.x[::12]), np.diff(r.y[::12])).sum()

    (turned, travelled), (turned2, travelled2) = turned_and_travelled(plain), turned_and_travelled(wide)
    assert turned2 == pytest.approx(2 * turned, rel=0.05) and travelled2 == pytest.approx(2 * travelled, rel=0.15)


TOPICS = {"/odom": "nav_msgs/msg/Odometry"}


def _odometry(t):
    from gridmap.recording import rosmsg

    return rosmsg.odometry_msg(t, "odom", "base_link", (t, 0.0, 0.0), (1.0, 0.0))


@contextlib.contextmanager
def files_limited_to(size):
    """Writes that would make any file larger than ``size`` bytes fail (EFBIG), as on a full disk."""
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (size, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, previous)


def test_a_full_disk_while_recording_keeps_what_was_written(tmp_path):
    from gridmap.errors import InputError
    from gridmap.recording.writer import RecordingWriter

    out = tmp_path / "r.mcap"
    writer = RecordingWriter(out, TOPICS, {"steps": "3"})
    writer.write("/odom", 0.0, _odometry(0.0))
    writer.flush()
    kept = writer.part.read_bytes()
    with files_limited_to(len(kept)), pytest.raises(InputError, match="what was written so far is kept"):
        for k in range(1, 20000):  # enough to fill a chunk and make it reach the file
            writer.write("/odom", 0.1 * k, _odometry(0.1 * k))
        writer.flush()
    with files_limited_to(len(kept)), pytest.raises(InputError, match="cannot finish .*r.mcap.part: .*it is kept"):
        writer.close()
    assert writer.part.read_bytes()[: len(kept)] == kept and not out.exists()
    from gridmap.recording.repair import repair
    from tests.helpers import ReadBack

    repair(writer.part, tmp_path / "fixed.mcap")  # the step flushed before the disk filled is there
    assert len(ReadBack(tmp_path / "fixed.mcap").raw["/odom"]) >= 1


def test_a_recording_that_appears_meanwhile_is_not_replaced(tmp_path):
    from gridmap.errors import InputError
    from gridmap.recording.writer import RecordingWriter, check_output

    out = tmp_path / "r.mcap"
    writer = RecordingWriter(out, TOPICS, {"steps": "1"})
    writer.write("/odom", 0.0, _odometry(0.0))
    out.write_bytes(b"someone else's")
    with pytest.raises(InputError, match="appeared while recording; the recording is kept as .*r.mcap.part"):
        writer.close()
    assert out.read_bytes() == b"someone else's" and writer.part.exists()
    with pytest.raises(InputError, match="is a folder; give a file name ending in .mcap"):
        check_output(tmp_path, force=True)
    with pytest.raises(InputError, match="holds an unfinished recording \\(gridmap repair"):
        RecordingWriter(out, TOPICS, {}, force=False)
    with RecordingWriter(out, TOPICS, {"steps": "1"}, force=True) as again:  # --force starts over
        again.write("/odom", 0.0, _odometry(0.0))
    assert not writer.part.exists() and out.read_bytes().startswith(b"\x89MCAP0\r\n")


@pytest.mark.parametrize(
    "options",
    [
        {"use_chunking": False},
        {"compression": "none"},
        {"compression": "lz4", "chunk_size": 4096},
        {"use_summary_offsets": False, "use_statistics": False, "repeat_channels": False},
    ],
)
def test_mcap_files_written_every_way_read_the_same(small_recording, tmp_path, options):
    from mcap.writer import CompressionType

    from gridmap.inputs.extract import extract_readings

    if "compression" in options:
        options = {**options, "compression": CompressionType[options["compression"].upper()]}
    other = rewrite_recording(small_recording, tmp_path / "other.mcap", **options)
    want = extract_readings(small_recording).readings
    got = extract_readings(other).readings
    assert len(got) == len(want)
    np.testing.assert_array_equal(got.range, want.range)
    np.testing.assert_allclose(got.x, want.x, atol=1e-12)


def test_missing_and_unreadable_recordings_are_one_line(tmp_path):
    from gridmap.errors import InputError
    from gridmap.recording import open_recording

    with pytest.raises(InputError, match="recording not found"):
        open_recording(tmp_path / "none.mcap")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(InputError):
        open_recording(empty).close()


def test_big_endian_cdr_and_empty_frame_names_decode_like_little_endian(small_recording, tmp_path):
    """CDR lets a writer pick its byte order per message; some (old DDS vendors) write big-endian."""

    from gridmap.inputs.extract import extract_readings
    from gridmap.recording import rosmsg

    store = rosmsg.typestore()

    def every_other_big_endian(k, typename, data):
        if k % 2 and typename != "tf2_msgs/msg/TFMessage":
            return store.serialize_cdr(store.deserialize_cdr(data, typename), typename, little_endian=False)
        return data

    path = rewrite_recording(small_recording, tmp_path / "big.mcap", payload=every_other_big_endian)
    want = extract_readings(small_recording).readings
    got = extract_readings(path).readings
    assert len(got) == len(want)
    np.testing.assert_array_equal(got.range, want.range)
    np.testing.assert_allclose(got.x, want.x, atol=1e-12)
    np.testing.assert_allclose(got.theta, want.theta, atol=1e-12)


def test_encoders_start_at_the_first_true_pose_when_the_metadata_does_not_say(small_recording, tmp_path):
    from gridmap.inputs.extract import extract_readings
    from tests.helpers import ReadBack

    info = {k: v for k, v in ReadBack(small_recording).info.items() if k != "start_pose"}
    without = rewrite_recording(small_recording, tmp_path / "no-start.mcap", info=info)
    want = extract_readings(small_recording, pose="encoders").readings  # recorded start: the first true pose
    got = extract_readings(without, pose="encoders").readings
    np.testing.assert_allclose(got.x, want.x, atol=1e-6)
    np.testing.assert_allclose(got.y, want.y, atol=1e-6)


def test_a_recording_that_cannot_start_leaves_nothing(tmp_path):
    from gridmap.errors import InputError
    from gridmap.recording.writer import RecordingWriter

    (tmp_path / "file").write_text("not a folder")
    with pytest.raises(InputError, match="cannot create the folder of"):
        RecordingWriter(tmp_path / "file" / "r.mcap", TOPICS, {})
    out = tmp_path / "r.mcap"
    with files_limited_to(0), pytest.raises(InputError, match=r"cannot write .*r\.mcap\.part: File too large"):
        RecordingWriter(out, TOPICS, {"steps": "1"})
    assert not list(tmp_path.glob("r.mcap*"))
