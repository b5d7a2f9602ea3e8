"""Real logs map well with no expert flags: CARMEN lidar with no-return values, text sonar logs, pose topics."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gridmap.cli import main
from gridmap.evaluate import Truth, metrics
from gridmap.io.maps import load_map
from gridmap.world import parse_world
from tests.bagtools import sonar_messages, write_mcap
from tests.helpers import ReadBack

ROOM = """
name: room
walls:
  - {from: [0, 0], to: [10, 0]}
  - {from: [10, 0], to: [10, 6]}
  - {from: [10, 6], to: [0, 6]}
  - {from: [0, 6], to: [0, 3.6]}
  - {from: [0, 2.4], to: [0, 0]}
boxes:
  - {center: [6.5, 4.2], size: [1.2, 0.8]}
"""  # the west wall has an open doorway, y = 2.4 .. 3.6: beams through it find nothing


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def carmen_room_log(path, scans=120):
    """FLASER lines of a robot driving a loop in the room; beams that meet nothing read 81.83 (no return)."""
    world = parse_world(ROOM, "room")
    lines = []
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    for k in range(scans):
        a = 2 * math.pi * k / scans
        x, y, theta = 5 + 3 * math.cos(a), 3 + 1.6 * math.sin(a), a + math.pi / 2
        directions = np.stack([np.cos(theta + angles), np.sin(theta + angles)], axis=1)
        distance, _ = world.raycast(np.array([x, y]), directions)
        ranges = np.where(np.isfinite(distance) & (distance < 50), distance, 81.83)
        t = 10.0 + k * 0.5
        body = " ".join(f"{r:.3f}" for r in ranges)
        lines.append(f"FLASER 181 {body} {x:.4f} {y:.4f} {theta:.5f} {x:.4f} {y:.4f} {theta:.5f} {t:.3f} host {t:.3f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def room_truth(grid):
    """The room's own truth: its geometry occupied, the rest of the 10 x 6 m floor free (the doorway opens
    onto nothing, so the flood fill of `--world` would call the whole floor outside)."""
    world = parse_world(ROOM, "room")
    occupied = world.rasterise(grid)
    cx, cy = grid.cell_centres()
    inside = (cx > 0) & (cx < 10) & (cy > 0) & (cy < 6)
    return Truth(occupied, inside & ~occupied)


def test_a_lidar_log_with_no_return_values_maps_to_about_the_room(tmp_path):
    log = carmen_room_log(tmp_path / "room.clf")
    assert run("import", log, "-o", tmp_path / "room.mcap").exit_code == 0
    result = run("compute", tmp_path / "room.mcap", "-o", tmp_path / "maps")
    assert result.exit_code == 0, result.output
    manifest = json.loads((tmp_path / "maps" / "room.json").read_text())
    grid = manifest["grid"]
    assert grid["cols"] * grid["resolution"] <= 14 and grid["rows"] * grid["resolution"] <= 10
    assert manifest["readings"]["skipped_max_range"] > 100  # the doorway's no-return beams
    loaded = load_map(tmp_path / "maps" / "room.json")
    values = metrics(loaded.score, loaded.observed, room_truth(loaded.grid))
    assert values["f1"] >= 0.9, values


def test_clearing_no_return_beams_up_to_a_range(tmp_path):
    log = carmen_room_log(tmp_path / "room.clf", scans=40)
    run("import", log, "-o", tmp_path / "room.mcap")
    result = run(
        "compute",
        tmp_path / "room.mcap",
        "-o",
        tmp_path / "m",
        "--max-range",
        "clear",
        "--clear-range",
        "2",
    )
    assert result.exit_code == 0, result.output
    manifest = json.loads((tmp_path / "m" / "room.json").read_text())
    assert manifest["readings"]["only_clearing"] > 0 and manifest["grid"]["cols"] * 0.1 <= 14.5
    capped = run("compute", tmp_path / "room.mcap", "-o", tmp_path / "c", "--range-cap", "20", "--max-range", "clear")
    assert capped.exit_code == 0, capped.output
    assert json.loads((tmp_path / "c" / "room.json").read_text())["readings"]["capped"] > 0


def test_carmen_negative_and_backwards_stamps(tmp_path):
    body = " ".join(["1.0"] * 5)
    lines = [
        "ODOM 1.0 2.0 0.0 0 0 0 -0.96 host -0.96",  # a stamp before zero, as real logs have
        f"FLASER 5 {body} 1.0 2.0 0.0 1.0 2.0 0.0 1.0 host 1.0",
        f"FLASER 5 {body} 1.1 2.0 0.0 1.1 2.0 0.0 0.5 host 0.5",  # backwards
        f"FLASER 5 {body} 1.2 2.0 0.0 1.2 2.0 0.0 2.0 host 2.0",
    ]
    log = tmp_path / "neg.clf"
    log.write_text("\n".join(lines) + "\n")
    result = run("import", log, "-o", tmp_path / "neg.mcap")
    assert result.exit_code == 0, result.output
    assert "stamps shifted by +0.960 s" in result.output and "went backwards" in result.output
    lines.append("FLASER 5 " + body + " 1.2 2.0 0.0 1.2 2.0 0.0 nan host nan")
    log.write_text("\n".join(lines) + "\n")
    result = run("import", log, "-o", tmp_path / "nan.mcap")
    assert result.exit_code == 1 and f"{log}:5: time stamp nan is not a finite number" in result.output


def test_carmen_odometry_lines_stamped_zero_in_the_middle_are_placeholders(tmp_path):
    """The public corrected logs follow many scans with an ODOM line stamped 0: kept, those poses
    would all sit at the start of the odometry track."""
    body = " ".join(["1.0"] * 5)
    lines = [
        "ODOM 0.0 0.0 0.0 0 0 0 0.0 host 0.0",  # a first stamp of 0 is a time
        f"FLASER 5 {body} 1.0 2.0 0.0 1.0 2.0 0.0 1.0 host 1.0",
        "ODOM 1.0 0.0 0.0 0 0 0 1.0 host 1.0",
        "ODOM 7.0 7.0 0.0 0 0 0 0 host 0",  # the placeholder
        f"FLASER 5 {body} 1.1 2.0 0.0 1.1 2.0 0.0 2.0 host 2.0",
        "ODOM 2.0 0.0 0.0 0 0 0 2.0 host 2.0",
    ]
    log = tmp_path / "zero.clf"
    log.write_text("\n".join(lines) + "\n")
    result = run("import", log, "-o", tmp_path / "zero.mcap")
    assert result.exit_code == 0, result.output
    assert "3 odometry poses" in result.output and "1 ODOM lines stamped 0 after later stamps left out" in result.output
    assert "went backwards" not in result.output
    odometry = ReadBack(tmp_path / "zero.mcap").messages("/mobile_base_controller/odom")
    assert [m.pose.pose.position.x for m in odometry] == [0.0, 1.0, 2.0]


def flaser_line(x: float, stamp: object, *, odometry_x: float | None = None) -> str:
    """A FLASER line of five 2 m readings, the laser at (x, 0) facing +x, its odometry at
    (``odometry_x``, 0) (default: the same), stamped ``stamp`` as written."""
    ox = x if odometry_x is None else odometry_x
    return f"FLASER 5 {' '.join(['2.0'] * 5)} {x} 0.0 0.0 {ox} 0.0 0.0 {stamp} host {stamp}"


@pytest.mark.parametrize("stamp", ["0", "1.13486e+09"])
def test_carmen_log_whose_stamps_cannot_order_its_scans_is_stamped_by_line(tmp_path, stamp):
    """Public logs such as Orebro's stamp every scan 0, and CSAIL's print stamps to six digits, so a
    whole run shares one value: the lines are in time order, and they are stamped by it."""
    lines = ["PARAM robot_width 0.5"]
    for k in range(6):
        lines.append(flaser_line(0.5 * k, stamp, odometry_x=0.5 * k + 0.5))
        lines.append(f"ODOM {0.5 * k} 0.0 0.0 0 0 0 {stamp} host {stamp}")
    log = tmp_path / "flat.clf"
    log.write_text("\n".join(lines) + "\n")
    result = run("import", log, "-o", tmp_path / "flat.mcap")
    assert result.exit_code == 0, result.output
    assert "the log's stamps cannot order its scans (only 0 of 5 rise" in result.output
    recording = ReadBack(tmp_path / "flat.mcap")
    scans = [rosmsg_stamp(m) for m in recording.messages("/scan")]
    assert scans == pytest.approx([0.2 + 0.2 * k for k in range(6)])  # lines 2, 4, ... 0.1 s apart
    poses = recording.messages("/corrected_odom")
    assert [m.pose.pose.position.x for m in poses] == pytest.approx([0.5 * k for k in range(6)])
    # The odometry is each scan's own (its line's odometry fields, here 0.5 m ahead of the scan's pose), at
    # the scan's stamp: the ODOM lines after the scans would sit 0.1 s off them.
    odometry = recording.messages("/mobile_base_controller/odom")
    assert [rosmsg_stamp(m) for m in odometry] == pytest.approx(scans)
    assert [m.pose.pose.position.x for m in odometry] == pytest.approx([0.5 * k + 0.5 for k in range(6)])
    mapped = run("compute", tmp_path / "flat.mcap", "-o", tmp_path / "maps", "--resolution", "0.2")
    assert mapped.exit_code == 0, mapped.output


def test_carmen_stamps_past_2_31_are_an_error_only_where_the_stamps_are_kept(tmp_path):
    """MIT's Infinite Corridor log counts its stamps down from 0 and wraps them past 2^32: stamped by
    line it maps; in a log whose stamps are kept, such a stamp is still a bad row with its line."""
    wrapped = ["ODOM 0 0 0 0 0 0 0 host 0"]
    for k in range(4):
        wrapped.append(flaser_line(0.5 * k, f"-{0.1 * (k + 1):.1f}"))
        wrapped.append(f"ODOM {0.5 * k} 0.0 0.0 0 0 0 4.29497e+09 host 4.29497e+09")
    log = tmp_path / "wrapped.clf"
    log.write_text("\n".join(wrapped) + "\n")
    result = run("import", log, "-o", tmp_path / "wrapped.mcap")
    assert result.exit_code == 0, result.output
    assert "stamped by its place in the log" in result.output
    assert len(ReadBack(tmp_path / "wrapped.mcap").messages("/mobile_base_controller/odom")) == 4  # one a scan
    rising = [flaser_line(0.5 * k, k + 1) for k in range(4)]
    rising.insert(2, "ODOM 0 0 0 0 0 0 4.29497e+09 host 4.29497e+09")
    log.write_text("\n".join(rising) + "\n")
    result = run("import", log, "-o", tmp_path / "kept.mcap")
    assert result.exit_code == 1 and f"{log}:3: time stamp 4294970000.0 is not a finite number" in result.output
    assert not (tmp_path / "kept.mcap").exists()
    result = run("import", log, "-o", tmp_path / "kept.mcap", "--skip-bad-rows")
    assert result.exit_code == 0, result.output
    assert not ReadBack(tmp_path / "kept.mcap").messages("/mobile_base_controller/odom")


def rosmsg_stamp(message):
    return message.header.stamp.sec + message.header.stamp.nanosec * 1e-9


@settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    kind=st.sampled_from(["carmen", "text"]),
    lines=st.lists(
        st.one_of(
            st.text(max_size=60),
            st.builds(
                lambda words, n: " ".join([words] + [str(v) for v in n]),
                st.sampled_from(["FLASER", "RLASER", "ODOM", "TRUEPOS", "ROBOTLASER1", "0.5"]),
                st.lists(
                    st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 400), st.just("x")),
                    max_size=30,
                ),
            ),
        ),
        max_size=12,
    ),
)
def test_importers_never_crash(tmp_path, kind, lines):
    log = tmp_path / f"fuzz.{'clf' if kind == 'carmen' else 'txt'}"
    log.write_text("\n".join(lines) + "\n", encoding="utf-8", errors="replace")
    out = tmp_path / "fuzz.mcap"
    out.unlink(missing_ok=True)
    for extra in ([], ["--skip-bad-rows"]):
        result = CliRunner().invoke(main, ["import", str(log), "-o", str(out), "--format", kind, "--force", *extra])
        assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
        if result.exit_code:
            errors = [line for line in result.output.splitlines() if line.startswith("gridmap: error:")]
            assert len(errors) == 1 and not out.exists()
        else:
            assert out.exists()


def test_a_text_sonar_log_with_a_no_echo_value_in_millimetres(tmp_path):
    """The README's worked example: 8 sonars, ranges in mm, 5110 for no echo, stamps in ms, a left-handed frame."""
    rig = tmp_path / "rig.yaml"
    rig.write_text(
        "aperture_deg: 30\nmax_range: 5.0\nsonars:\n"
        + "".join(f"  - {{name: s{i}, x: 0.2, y: 0, yaw_deg: {i * 45}}}\n" for i in range(8))
    )
    log = tmp_path / "sonar.txt"
    rows = ["# t_ms x_mm y_mm theta_deg s0 .. s7"]
    for k in range(20):
        rows.append(f"{k * 500} {1000 + 50 * k} 2000 0 " + " ".join(["5110", "1200"] * 4))
    log.write_text("\n".join(rows) + "\n")
    result = run(
        "import",
        log,
        "--rig",
        rig,
        "--length-scale",
        "0.001",
        "--angle-unit",
        "deg",
        "--time-scale",
        "0.001",
        "--no-echo",
        "5110",
        "--flip-y",
        "-o",
        tmp_path / "s.mcap",
    )
    assert result.exit_code == 0, result.output
    assert "(80 no echo or at max range)" in result.output
    mapped = run("compute", tmp_path / "s.mcap", "-o", tmp_path / "maps")
    assert mapped.exit_code == 0, mapped.output
    assert "80 skipped" in mapped.output, mapped.output
    manifest = json.loads((tmp_path / "maps" / "s.json").read_text())
    assert manifest["readings"]["used"] == 80 and manifest["grid"]["origin"][1] < -1.5  # y mirrored: about -2 m


def test_a_pose_topic_is_named_truthfully_and_survives_import(tmp_path):
    types_msgs = [m for m in sonar_messages() if m[0] != "/odom"]
    from gridmap.recording import rosmsg

    for k in range(201):
        t = k * 0.1
        types_msgs.append(
            (
                "/amcl_pose",
                "geometry_msgs/msg/PoseWithCovarianceStamped",
                t,
                rosmsg.pose_covariance_msg(t, "map", (1.0 + 0.05 * t, 2.0, 0.0)),
            )
        )
        types_msgs.append(
            (
                "/odom",
                "nav_msgs/msg/Odometry",
                t,
                rosmsg.odometry_msg(t, "odom", "base_link", (1.02 + 0.05 * t, 2.0, 0.01), (0.0, 0.0)),
            )
        )
    bag = write_mcap(tmp_path / "amcl.mcap", sorted(types_msgs, key=lambda m: m[2]))
    result = run("compute", bag, "-o", tmp_path / "a", "--pose-topic", "/amcl_pose")
    assert result.exit_code == 0, result.output
    assert "pose /amcl_pose (pose)" in result.output, result.output
    assert json.loads((tmp_path / "a" / "amcl.json").read_text())["pose_used"] == "/amcl_pose"
    info = run("info", bag, "--pose-topic", "/amcl_pose")
    assert "poses: /amcl_pose" in info.output and "/odom (nav_msgs/msg/Odometry, 201 messages): odometry" in info.output
    assert run("import", bag, "-o", tmp_path / "i.mcap").exit_code == 0
    again = run("compute", tmp_path / "i.mcap", "-o", tmp_path / "b", "--pose-topic", "/amcl_pose")
    assert again.exit_code == 0, again.output
    for suffix in ("occ.pgm", "ept.pgm", "png"):
        assert (tmp_path / "a" / f"amcl.{suffix}").read_bytes() == (tmp_path / "b" / f"i.{suffix}").read_bytes()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--range-cap", "-3"], "Invalid value for '--range-cap'"),
        (["--max-range", "skip", "--clear-range", "2"], "--clear-range applies to --max-range clear only"),
        (["--max-range", "sometimes"], "Invalid value for '--max-range'"),
    ],
)
def test_bad_policy_options(small_recording, tmp_path, args, message):
    result = run("compute", small_recording, "-o", tmp_path / "o", *args)
    assert result.exit_code != 0 and message in result.output and not (tmp_path / "o").exists()
    assert len(result.output.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "args, message",
    [
        (["--no-echo", "lots"], "Invalid value for '--no-echo'"),
        (["--time-scale", "0"], "Invalid value for '--time-scale'"),
        (["--time-scale", "nan"], "Invalid value for '--time-scale'"),
    ],
)
def test_bad_text_options(tmp_path, args, message):
    log = tmp_path / "t.txt"
    log.write_text("0 0 0 0 " + " ".join(["1"] * 12) + "\n")
    result = run("import", log, "-o", tmp_path / "t.mcap", *args)
    assert result.exit_code != 0 and message in result.output and not (tmp_path / "t.mcap").exists()
    assert len(result.output.strip().splitlines()) == 1
