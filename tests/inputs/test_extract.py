import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gridmap.constants import TYPE_JOINT_STATE, TYPE_RANGE, TYPE_TF
from gridmap.errors import RecordingError
from gridmap.inputs.extract import extract_readings
from gridmap.poses import PoseTrack, WheelOdometry
from gridmap.recording import rosmsg
from gridmap.rig import parse_rig
from tests.bagtools import MOUNT, straight_line_messages, tf_only_messages, write_mcap


@given(st.lists(st.floats(0.0, 10.0), min_size=1, max_size=20))
def test_interpolation_is_exact_on_straight_line_motion(tmp_path_factory, stamps):
    stamps = [round(t, 6) for t in stamps]
    path = write_mcap(tmp_path_factory.mktemp("line") / "l.mcap", straight_line_messages(stamps))
    readings = extract_readings(path).readings
    t = readings.t
    assert len(t) == len(stamps)
    theta = 0.3
    mx, my, myaw = MOUNT
    np.testing.assert_allclose(readings.x, 1 + 0.5 * t + math.cos(theta) * mx - math.sin(theta) * my, atol=1e-9)
    np.testing.assert_allclose(readings.y, 2 - 0.25 * t + math.sin(theta) * mx + math.cos(theta) * my, atol=1e-9)
    np.testing.assert_allclose(readings.theta, theta + myaw, atol=1e-9)
    np.testing.assert_allclose(readings.fov, 0.4, atol=1e-6)


def test_heading_interpolates_the_short_way_across_pi():
    track = PoseTrack.from_samples(np.array([0.0, 1.0]), np.zeros(2), np.zeros(2), np.array([3.1, -3.1]))
    _, _, theta = track.at(np.array([0.5, 0.25]))
    assert abs(abs(theta[0]) - math.pi) < 1e-12
    assert theta[1] == pytest.approx(3.1 + (2 * math.pi - 6.2) / 4)


def test_sonars_on_several_topics_are_all_read(tmp_path):
    topics = ("/sonar_front", "/sonar_left", "/sonar_back")
    path = write_mcap(tmp_path / "m.mcap", straight_line_messages([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], topics=topics))
    extraction = extract_readings(path)
    assert sorted(extraction.sensor_topics) == sorted(topics)
    assert len(extraction.readings) == 6 and list(extraction.readings.t) == [1, 2, 3, 4, 5, 6]


def test_rig_file_gives_the_mounts_when_there_is_no_tf(tmp_path):
    msgs = [m for m in straight_line_messages([1.0, 2.0]) if m[0] != "/tf_static"]
    path = write_mcap(tmp_path / "notf.mcap", msgs)
    with pytest.raises(RecordingError, match="no transform from sonar_0 to base_footprint.*--rig"):
        extract_readings(path)
    rig = parse_rig("sonars:\n  - {name: sonar_0, x: 0.3, y: 0.0, yaw_deg: 0}\n")
    readings = extract_readings(path, rig=rig).readings
    assert readings.x[0] == pytest.approx(1.5 + 0.3 * math.cos(0.3))
    assert readings.theta[0] == pytest.approx(0.3)
    wrong = parse_rig("sonars:\n  - {name: other, x: 0.3, y: 0.0, yaw: 0}\n")
    with pytest.raises(RecordingError, match="--rig has no sonar named sonar_0"):
        extract_readings(path, rig=wrong)


def test_chained_transforms_reach_the_base(tmp_path):
    msgs = [m for m in straight_line_messages([1.0]) if m[0] != "/tf_static"]
    msgs.insert(
        0,
        (
            "/tf_static",
            TYPE_TF,
            0.0,
            rosmsg.tf_msg(
                [
                    rosmsg.transform_stamped(0.0, "base_footprint", "base_link", 0.1, 0.0, math.pi / 2),
                    rosmsg.transform_stamped(0.0, "base_link", "sonar_0", 0.2, 0.0, 0.0),
                ]
            ),
        ),
    )
    path = write_mcap(tmp_path / "chain.mcap", msgs)
    assert extract_readings(path).mounts["sonar_0"] == pytest.approx((0.1, 0.2, math.pi / 2))


def test_missing_pose_source_and_missing_sonar(tmp_path):
    path = write_mcap(tmp_path / "gt.mcap", straight_line_messages([1.0]))
    with pytest.raises(
        RecordingError, match="no odometry topic for --pose odom; pose topics present: /ground_truth_odom"
    ):
        extract_readings(path, pose="odom")
    no_sonar = write_mcap(
        tmp_path / "ns.mcap", [m for m in straight_line_messages([1.0]) if m[2] is not None and m[1] != TYPE_RANGE]
    )
    with pytest.raises(RecordingError, match="no sensor_msgs/Range or LaserScan messages; topics seen: /tf_static"):
        extract_readings(no_sonar)


def test_echoes_outside_the_pose_track_are_dropped_and_counted(tmp_path):
    path = write_mcap(tmp_path / "o.mcap", straight_line_messages([5.0, 11.0, 12.0]))
    extraction = extract_readings(path)
    assert len(extraction.readings) == 1 and extraction.outside_pose_span == 2
    assert "2 echoes stamped outside" in extraction.warnings[-1]


def integrate(t, left, right, start=(0.0, 0.0, 0.0)):
    return WheelOdometry(wheel_radius=0.1, wheel_separation=0.4, start=start).add(t, left, right)


def test_encoder_integration_straight_and_turning():
    t = np.arange(11) * 0.1
    straight = integrate(t, t * 2.0, t * 2.0, start=(1.0, 1.0, 0.5))
    assert straight.x[0] == 1.0 and straight.x[-1] == pytest.approx(1.0 + 0.2 * math.cos(0.5))
    assert straight.theta[-1] == pytest.approx(0.5)
    spin = integrate(t, -t, t)
    assert spin.x[-1] == pytest.approx(0.0, abs=1e-12)
    assert spin.theta[-1] == pytest.approx(2 * 0.1 / 0.4)


@given(st.integers(1, 30))
def test_encoder_integration_does_not_depend_on_how_the_samples_are_cut(cut):
    t = np.arange(31) * 0.1
    left, right = np.sin(t) * 3, np.cos(t) * 2
    whole = integrate(t, left, right)
    odometry = WheelOdometry(wheel_radius=0.1, wheel_separation=0.4, start=(0.0, 0.0, 0.0))
    a, b = odometry.add(t[:cut], left[:cut], right[:cut]), odometry.add(t[cut:], left[cut:], right[cut:])
    np.testing.assert_array_equal(np.concatenate([a.x, b.x]), whole.x)
    np.testing.assert_array_equal(np.concatenate([a.theta, b.theta]), whole.theta)


def test_encoders_reproduce_the_recorded_odometry(small_recording):
    odom = extract_readings(small_recording, pose="odom").readings
    enc = extract_readings(small_recording, pose="encoders").readings
    # Only the float32 rounding of the published wheel angles separates them.
    assert np.abs(odom.x - enc.x).max() < 1e-3 and np.abs(odom.y - enc.y).max() < 1e-3


def test_joint_states_without_wheels(tmp_path):
    msgs = straight_line_messages([1.0])
    msgs += [
        ("/joint_states", TYPE_JOINT_STATE, t, rosmsg.joint_state_msg(t, ["arm"], [0.0], [0.0]))
        for t in (0.0, 1.0, 2.0)
    ]
    path = write_mcap(tmp_path / "j.mcap", msgs)
    with pytest.raises(RecordingError, match="no wheel_left_joint/wheel_right_joint"):
        extract_readings(path, pose="encoders")


@pytest.mark.parametrize(
    "name, text, message",
    [
        ("pkg/msg/A", "int32\n", "cannot read line 'int32'"),
        ("pkg/msg/A", "int32 9lives\n", "cannot read field"),
        ("pkg/msg/A", "uint8[2000000] data\n", "fixed array of 2000000 elements in data"),
        ("pkg/msg/A", "x" * 4_000_001, "is over 4 MB"),
        ("not a name", "int32 a\n", "is not a message type name"),
        ("pkg/msg/A", "B inner\n", "schema lacks the definition of pkg/msg/B"),
        ("pkg/msg/A", "A again\n", "types nest too deeply or refer to themselves"),
    ],
)
def test_schemas_that_cannot_be_decoded_are_one_line(name, text, message):
    from gridmap.errors import InputError
    from gridmap.recording.schema import parse_schema

    with pytest.raises(InputError, match=re.escape(message)):
        parse_schema(name, text)


def test_schema_constants_time_and_nested_types():
    from gridmap.recording.schema import parse_schema

    text = (
        "uint8 RED=1\nstring NAME = x\nHeader header\ntime stamp\nduration[] lags\nInner[<=3] inner\n"
        "================================================================================\n"
        "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"
        "================================================================================\n"
        "MSG: pkg/Inner\nfloat64 v\n"
    )
    types = parse_schema("pkg/A", text, ros1=True)
    fields = {f.name: (f.type, f.array) for f in types["pkg/msg/A"].fields}
    assert fields == {
        "header": ("std_msgs/msg/Header", None),
        "stamp": ("ros1/time", None),
        "lags": ("ros1/duration", -1),
        "inner": ("pkg/msg/Inner", -1),
    }
    assert [f.name for f in types["pkg/msg/Inner"].fields] == ["v"]


def test_sonar_messages_in_an_encoding_gridmap_does_not_read_are_one_line(tmp_path):
    from click.testing import CliRunner
    from mcap.writer import Writer

    from gridmap.cli import main

    path = tmp_path / "json.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="")
        sid = w.register_schema("sensor_msgs/msg/Range", "jsonschema", b"{}")
        cid = w.register_channel("/sonar", "json", sid)
        odom_sid = w.register_schema("nav_msgs/msg/Odometry", "jsonschema", b"{}")
        odom = w.register_channel("/ground_truth_odom", "json", odom_sid)
        for k in range(3):
            w.add_message(odom, k * 10**8, b"{}", k * 10**8)
            w.add_message(cid, k * 10**8, b'{"range": 1.0}', k * 10**8)
        w.finish()
    result = CliRunner().invoke(main, ["compute", str(path), "-o", str(tmp_path / "o")])
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert "messages encoded as 'json'; gridmap reads ROS 2 (cdr) and ROS 1 messages" in result.output, result.output


def test_readings_columns_are_checked():
    from gridmap.readings import Readings

    one = np.zeros(1)
    with pytest.raises(ValueError, match="must be 1-D"):
        Readings(np.zeros((1, 1)), one, one, one, one, one, one)
    with pytest.raises(ValueError, match="must have the same length"):
        Readings(one, np.zeros(2), one, one, one, one, one)
    assert len(Readings.concatenate([])) == 0


def test_a_log_with_poses_only_in_tf_maps_from_the_chain_above_the_base_frame(tmp_path):
    stamps = [0.05 + 0.37 * k for k in range(25)]
    told = write_mcap(tmp_path / "truth.mcap", straight_line_messages(stamps))
    tf_only = write_mcap(tmp_path / "tf.mcap", tf_only_messages(stamps))
    want = extract_readings(told).readings
    extraction = extract_readings(tf_only)
    assert extraction.pose_source == "tf" and "no pose topic" in extraction.pose.reason
    got = extraction.readings
    for column in ("t", "x", "y", "theta", "range"):
        np.testing.assert_allclose(getattr(got, column), getattr(want, column), atol=1e-9)
    explicit = extract_readings(tf_only, pose="tf", pose_topic="/tf").readings
    np.testing.assert_array_equal(explicit.x, got.x)
    with pytest.raises(RecordingError, match="--pose odom cannot read --pose-topic /tf"):
        extract_readings(tf_only, pose="odom", pose_topic="/tf")
    with pytest.raises(RecordingError, match="no /tf transforms for --pose tf"):
        extract_readings(told, pose="tf")


def test_tf_poses_through_the_command_line_as_they_are_and_corrected(tmp_path):
    from click.testing import CliRunner

    from gridmap.cli import main

    path = write_mcap(tmp_path / "tf.mcap", tf_only_messages([0.05 + 0.37 * k for k in range(25)]))
    info = CliRunner().invoke(main, ["info", str(path)])
    assert info.exit_code == 0 and "/tf (tf2_msgs/msg/TFMessage" in info.output, info.output
    mapped = CliRunner().invoke(main, ["compute", str(path), "-o", str(tmp_path / "maps")])
    assert mapped.exit_code == 0 and "pose /tf (tf)" in mapped.output, mapped.output
    corrected = CliRunner().invoke(main, ["compute", str(path), "-o", str(tmp_path / "slam"), "--pose", "slam"])
    assert corrected.exit_code == 0 and "pose slam (/tf left as recorded" in corrected.output, corrected.output
