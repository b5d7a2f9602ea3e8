import math
import re

import numpy as np
import pytest
from click.testing import CliRunner

from gridmap.cli import main
from gridmap.importers.common import MAX_LINE
from gridmap.inputs.extract import extract_readings
from tests.helpers import ReadBack


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def flaser(t, x, y, theta, ranges):
    readings = " ".join(f"{r:.3f}" for r in ranges)
    return f"FLASER {len(ranges)} {readings} {x} {y} {theta} {x + 0.5} {y} {theta} {t} host {t}"


CARMEN = (
    "\n".join(
        [
            "# a corrected CARMEN log",
            "PARAM robot_width 0.5",
            "",
            flaser(1.0, 1.0, 2.0, 0.0, [2.0, 3.0, 4.0]),
            "ODOM 1.5 2.0 0.0 0.1 0.0 0.0 1.0 host 1.0",
            flaser(2.0, 1.5, 2.0, 0.0, [1.0, 81.83, 4.0]),
            "ODOM 2.0 2.0 0.0 0.1 0.0 0.0 2.0 host 2.0",
            "TRUEPOS 1.0 2.0 0.0 1.5 2.0 0.0 1.0 host 1.0",
            "TRUEPOS 1.5 2.0 0.0 2.0 2.0 0.0 2.0 host 2.0",
            "ROBOTLASER1 0 -1.5708 3.1416 1.5708 50.0 0.1 0 3 2.0 2.5 3.0 0 "
            "1.2 2.0 0.0 1.0 2.0 0.0 0 0 0 0 0 1.5 host 1.5",
        ]
    )
    + "\n"
)


def test_carmen_log_imports_and_maps(tmp_path):
    log = tmp_path / "run.clf"
    log.write_text(CARMEN)
    result = run("import", log, "-o", tmp_path / "c.mcap")
    assert result.exit_code == 0, result.output
    assert "(carmen): 3 laser scans, 2 odometry poses, 2 true poses" in result.output
    recording = ReadBack(tmp_path / "c.mcap")
    assert {"/scan", "/corrected_odom", "/mobile_base_controller/odom", "/ground_truth_odom"} <= set(recording.raw)
    corrected = extract_readings(tmp_path / "c.mcap", pose=None, pose_topic="/corrected_odom")
    info = run("info", tmp_path / "c.mcap").output
    assert "/corrected_odom (nav_msgs/msg/Odometry" in info and "a dataset's corrected poses" in info
    assert "/ground_truth_odom (nav_msgs/msg/Odometry" in info and "named like ground truth" in info
    r = corrected.readings
    # FLASER: 180 deg right to left, the laser's own pose; the 81.83 m "no return" is a max-range reading.
    first = r.t == 1.0
    np.testing.assert_allclose(r.theta[first], [-math.pi / 2, 0.0, math.pi / 2], atol=1e-6)
    np.testing.assert_allclose(r.x[first], 1.0, atol=1e-6)
    assert r.range[(r.t == 2.0)][1] == pytest.approx(81.0)
    # ROBOTLASER1: the laser's own pose, 0.2 m ahead of the robot's.
    np.testing.assert_allclose(r.x[r.t == 1.5], 1.2, atol=1e-6)
    tf = recording.messages("/tf_static")[0].transforms
    assert any(t.child_frame_id == "laser" and abs(t.transform.translation.x - 0.2) < 1e-9 for t in tf)
    mapped = run("compute", tmp_path / "c.mcap", "-o", tmp_path / "maps", "--resolution", "0.2")
    assert mapped.exit_code == 0, mapped.output
    assert "pose /ground_truth_odom (ground-truth)" in mapped.output


def test_carmen_malformed_row_stops_or_is_skipped(tmp_path):
    log = tmp_path / "bad.log"
    log.write_text(CARMEN.replace("ODOM 2.0 2.0 0.0 0.1", "ODOM 2.0 oops 0.0 0.1"))
    result = run("import", log, "-o", tmp_path / "c.mcap")
    assert result.exit_code == 1 and f"{log}:7: 'oops' is not a number" in result.output
    assert "--skip-bad-rows" in result.output and not (tmp_path / "c.mcap").exists()
    result = run("import", log, "-o", tmp_path / "c.mcap", "--skip-bad-rows")
    assert result.exit_code == 0 and "skipped 1 bad rows" in result.output and "1 odometry poses" in result.output


RIG = (
    "aperture_deg: 25\nmax_range: 3.0\nsonars:\n"
    "  - {name: front, x: 0.2, y: 0, yaw_deg: 0}\n  - {name: left, x: 0, y: 0.2, yaw_deg: 90}\n"
)


def test_text_log_one_file_with_units_and_comments(tmp_path):
    (tmp_path / "rig.yaml").write_text(RIG)
    log = tmp_path / "log.csv"
    log.write_text(
        "# time, x (cm), y (cm), heading (deg), front, left\n"
        "t,x,y,theta,front,left\n"
        "0.0, 100, 200, 0, 150, 400\n"
        "\n"
        "1.0, 150, 200, 90, 120, 90\n"
    )
    result = run(
        "import",
        log,
        "-o",
        tmp_path / "t.mcap",
        "--rig",
        tmp_path / "rig.yaml",
        "--length-scale",
        "0.01",
        "--angle-unit",
        "deg",
    )
    assert result.exit_code == 0, result.output
    assert "2 poses, 2 range rows of 2 sonars (1 no echo or at max range)" in result.output
    assert "went backwards" not in result.output  # a log in time order raises no alarm
    r = extract_readings(tmp_path / "t.mcap", pose=None).readings
    assert len(r) == 4
    np.testing.assert_allclose(r.range, [1.5, 3.0, 1.2, 0.9], atol=1e-6)  # 400 cm is beyond 3 m: max range
    np.testing.assert_allclose(r.x[:2], [1.2, 1.0], atol=1e-6)
    np.testing.assert_allclose(np.cos(r.theta[2:]), [0.0, -1.0], atol=1e-6)  # headings pi/2 and pi


def test_text_log_in_two_files_joined_on_time(tmp_path):
    (tmp_path / "rig.yaml").write_text(RIG)
    (tmp_path / "poses.txt").write_text("0 0 0 0\n2 2 0 0\n")
    (tmp_path / "ranges.txt").write_text("# t front left\n1.0 1.0 1.0\n")
    result = run(
        "import",
        tmp_path / "ranges.txt",
        "--poses",
        tmp_path / "poses.txt",
        "-o",
        tmp_path / "t.mcap",
        "--rig",
        tmp_path / "rig.yaml",
        "--format",
        "text",
    )
    assert result.exit_code == 0, result.output
    r = extract_readings(tmp_path / "t.mcap", pose=None).readings
    np.testing.assert_allclose(r.x, [1.0 + 0.2, 1.0], atol=1e-9)  # the pose at t = 1 is halfway


def test_text_log_malformed_rows(tmp_path):
    log = tmp_path / "log.txt"
    rows = [
        "0 0 0 0 " + " ".join(["1"] * 12),
        "1 0 0 0 1 2",
        "2 0 0 0 " + " ".join(["x"] * 12),
        "3 0 0 0 " + " ".join(["1"] * 12),
    ]
    log.write_text("\n".join(rows) + "\n")
    result = run("import", log, "-o", tmp_path / "t.mcap")
    assert result.exit_code == 1 and f"{log}:2: expected 16 columns, found 6" in result.output
    result = run("import", log, "-o", tmp_path / "t.mcap", "--skip-bad-rows")
    assert result.exit_code == 0 and "skipped 2 bad rows, first at" in result.output and "2 range rows" in result.output


def test_import_a_ros1_bag(bundled, tmp_path):
    from tests.bagtools import copy_recording

    bag = copy_recording(bundled, tmp_path / "b.bag", "bag", keep=lambda topic, ns: ns < 20 * 10**9)
    result = run("import", bag, "-o", tmp_path / "b.mcap")
    assert result.exit_code == 0, result.output
    assert run("compute", tmp_path / "b.mcap", "-o", tmp_path / "m").exit_code == 0
    original = extract_readings(bag).readings
    imported = extract_readings(tmp_path / "b.mcap").readings
    np.testing.assert_allclose(imported.x, original.x, atol=1e-9)


def test_import_bad_inputs(tmp_path):
    assert "not found" in run("import", tmp_path / "nope.txt", "-o", tmp_path / "x.mcap").output
    empty = tmp_path / "e.log"
    empty.write_text("PARAM a 1\n")
    result = run("import", empty, "-o", tmp_path / "x.mcap")
    assert result.exit_code == 1 and "not a CARMEN laser log" in result.output


def test_a_cut_ros1_bag_reads_what_it_holds_and_a_garbage_one_is_one_line(bundled, tmp_path):
    from tests.bagtools import copy_recording

    bag = copy_recording(bundled, tmp_path / "b.bag", "bag", keep=lambda topic, ns: ns < 20 * 10**9)
    data = bag.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) * 2 // 3])
    result = run("compute", cut, "-o", tmp_path / "m")
    # rosbags needs the index at the end of a ROS 1 bag: without it, one line says so and how to fix it.
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert f"cannot read {cut} as a ROS 1 bag: Bag index looks damaged" in result.output
    assert "rebuilt by `rosbag reindex`" in result.output
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 300)
    bad = run("compute", junk, "-o", tmp_path / "j")
    assert bad.exit_code == 1 and "cannot read" in bad.output and not (tmp_path / "j").exists()


def test_import_a_bag_with_a_laser_and_one_without_sensors(tmp_path):
    from gridmap.constants import TYPE_LASER_SCAN, TYPE_RANGE
    from gridmap.recording import rosmsg
    from tests.bagtools import sonar_messages, write_mcap

    msgs = [m for m in sonar_messages(5) if m[1] != TYPE_RANGE]
    for k in range(1, 4):
        scan = rosmsg.laser_scan_msg(float(k), "/sonar_00", -0.2, 0.1, 0.05, 4.0, [1.0, np.inf, 1.5, 2.0, 2.5])
        msgs.append(("/scan", TYPE_LASER_SCAN, float(k), scan))
    laser = write_mcap(tmp_path / "laser.mcap", sorted(msgs, key=lambda m: m[2]))
    result = run("import", laser, "-o", tmp_path / "imported.mcap")
    assert result.exit_code == 0, result.output
    before = extract_readings(laser).readings
    after = extract_readings(tmp_path / "imported.mcap").readings
    assert len(after) == len(before) == 15
    np.testing.assert_allclose(after.theta, before.theta, atol=1e-6)
    np.testing.assert_allclose(after.range, before.range, atol=1e-6)
    no_sensors = write_mcap(tmp_path / "poses.mcap", [m for m in msgs if m[1] != TYPE_LASER_SCAN])
    refused = run("import", no_sensors, "-o", tmp_path / "none.mcap")
    assert refused.exit_code == 1 and "no sensor_msgs/Range or LaserScan messages to import" in refused.output
    assert not (tmp_path / "none.mcap").exists()


ROBOTLASER = "ROBOTLASER1 0 -1.5708 3.1416 3.1416 {max} 0.01 0 2 1.0 1.5 0 1 2 0 1 2 0 0 0 0 0 0 {t} host {t}"


@pytest.mark.parametrize(
    "line, message",
    [
        ("FLASER x", "FLASER needs a whole-number count at field 2"),
        ("FLASER 999999 1", "FLASER count 999999 is not in 0..100000"),
        ("RLASER 3 1 2", "RLASER with 3 readings needs 14 fields, found 4"),
        ("FLASER 2 1 2 nan 0 0 0 0 0 1.0 host 1.0", "the FLASER pose is not finite"),
        ("FLASER 2 1 2 0 0 0 0 0 0 abc host 1.0", "not a number"),
        ("ROBOTLASER1 0 0 0 0 0 0 0 y", "ROBOTLASER1 needs a whole-number count at field 9"),
        (ROBOTLASER.format(max=0, t=1.0), "ROBOTLASER1 max range 0.0 is not positive"),
        ("ROBOTLASER1 0 -1.5708 3.1416 3.1416 8 0.01 0 2 1.0 1.5 0 1 2", "expected 14 more fields, found 2"),
        ("ODOM 1 2", "expected 9 more fields, found 2"),
        ("FLASER 2 " + "1 " * (MAX_LINE // 2), "a line of"),
    ],
)
def test_bad_carmen_lines_name_their_line(tmp_path, line, message):
    log = tmp_path / "bad.clf"
    good = "FLASER 3 1.0 1.2 1.4 0 0 0 0 0 0 0.5 host 0.5"
    log.write_text(f"{good}\n{line}\n")
    result = run("import", log, "-o", tmp_path / "x.mcap")
    assert result.exit_code == 1, result.output
    assert f"{log}:2: " in result.output and message in result.output and "--skip-bad-rows" in result.output
    assert not (tmp_path / "x.mcap").exists()
    skipped = run("import", log, "-o", tmp_path / "x.mcap", "--skip-bad-rows")
    assert skipped.exit_code == 0 and "skipped 1 bad rows, first at" in skipped.output, skipped.output


def test_robotlaser_lines_give_the_scan_and_its_mount(tmp_path):
    log = tmp_path / "rl.clf"
    log.write_text("\n".join(ROBOTLASER.format(max=8, t=k) for k in range(1, 4)) + "\n")
    result = run("import", log, "-o", tmp_path / "rl.mcap")
    assert result.exit_code == 0, result.output
    readings = extract_readings(tmp_path / "rl.mcap").readings
    assert len(readings) == 6 and set(np.round(readings.range, 3)) == {1.0, 1.5}
    # The laser sits at (1, 2) facing +x while the robot is at (1, 2) as well: beams start there.
    np.testing.assert_allclose(readings.x, 1.0, atol=1e-6)
    np.testing.assert_allclose(readings.y, 2.0, atol=1e-6)
    assert run("import", log, "-o", tmp_path / "z.mcap", "--scan-max-range", "0").exit_code != 0


@pytest.mark.parametrize(
    "args, rows, message",
    [
        (["--length-scale", "0"], "0 1 2 0 1.0 1.0\n", "Invalid value for '--length-scale': 0 is not > 0"),
        (["--no-echo", "nan"], "0 1 2 0 1.0 1.0\n", "Invalid value for '--no-echo': nan is not a finite number"),
        (["--separator", "::::::::::"], "0 1 2 0 1.0 1.0\n", "--separator must be one to eight characters"),
        ([], "0 1 2 0 1.0 1.0\n1 nan 2 0 1.0 1.0\n", "log.txt:2: the pose is not finite"),
        ([], "0 1 2 0 1.0 1.0\n" + "7 " * MAX_LINE + "\n", "log.txt:2: a line of"),
        (["--poses", "missing.txt"], "0 1.0 1.0\n", "text log not found"),
    ],
)
def test_bad_text_logs_and_options(tmp_path, args, rows, message):
    (tmp_path / "rig.yaml").write_text(RIG)
    log = tmp_path / "log.txt"
    log.write_text(rows)
    extra = [str(tmp_path / a) if a.endswith(".txt") else a for a in args]
    result = run("import", log, "-o", tmp_path / "t.mcap", "--rig", tmp_path / "rig.yaml", *extra)
    assert result.exit_code != 0 and message in result.output and "Traceback" not in result.output, result.output
    assert not (tmp_path / "t.mcap").exists()


def test_a_text_log_with_its_own_separator(tmp_path):
    (tmp_path / "rig.yaml").write_text(RIG)
    log = tmp_path / "log.txt"
    log.write_text("0;1;2;0;1.5;2.5\n1;1.5;2;0;1.0;0.5\n")
    result = run("import", log, "-o", tmp_path / "t.mcap", "--rig", tmp_path / "rig.yaml", "--separator", ";")
    assert result.exit_code == 0, result.output
    np.testing.assert_allclose(extract_readings(tmp_path / "t.mcap", pose=None).readings.range, [1.5, 2.5, 1.0, 0.5])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"length_scale": 0.0}, "--length-scale must be a positive number, got 0.0"),
        ({"time_scale": -1.0}, "--time-scale must be a positive number, got -1.0"),
        ({"angle_scale": math.inf}, "--angle-scale must be a positive number, got inf"),
        ({"no_echo": math.nan}, "--no-echo must be a finite number, got nan"),
        ({"separator": ""}, "--separator must be one to eight characters"),
    ],
)
def test_text_formats_asked_for_by_the_library_are_checked(kwargs, message):
    from gridmap.errors import ParameterError
    from gridmap.importers.text import TextFormat

    with pytest.raises(ParameterError, match=re.escape(message)):
        TextFormat(**kwargs)
