"""Real libraries of the field on the other side: bags written by rosbags, read by gridmap."""

import math

import numpy as np
import pytest
from click.testing import CliRunner

from gridmap.app.compute import map_recording
from gridmap.app.options import ComputeOptions
from gridmap.cli import main
from gridmap.constants import TYPE_LASER_SCAN, TYPE_RANGE
from gridmap.engine import ReadingPolicy
from gridmap.inputs.extract import extract_readings
from gridmap.recording import rosmsg
from tests.bagtools import bad_metadata, copy_recording, sonar_messages, write_mcap
from tests.helpers import engine

SLICE_NS = 60 * 10**9  # the first 60 s of the bundled tour


@pytest.fixture(scope="module")
def bundled_slice(bundled, tmp_path_factory):
    folder = tmp_path_factory.mktemp("slice")
    return copy_recording(bundled, folder / "slice", "mcap", keep=lambda topic, ns: ns < SLICE_NS), folder


@pytest.mark.parametrize("kind", ["bag", "sqlite3", "mcap"])
def test_rosbags_written_bags_map_like_the_mcap(bundled, bundled_slice, kind):
    reference_bag, folder = bundled_slice
    target = folder / ("copy.bag" if kind == "bag" else f"copy-{kind}")
    if not target.exists():
        copy_recording(bundled, target, kind, keep=lambda topic, ns: ns < SLICE_NS)
    options = ComputeOptions(model="p2", policy=ReadingPolicy("use"))
    ours = map_recording(bundled, options)
    theirs = map_recording(target, options)
    # Same readings as the bundled recording's first 60 s, hence the same map on the same grid.
    readings = extract_readings(bundled).readings
    head = readings[readings.t < 60.0]
    read = extract_readings(target).readings
    assert len(read) == len(head)
    np.testing.assert_allclose(read.x, head.x, atol=1e-9)
    np.testing.assert_allclose(read.theta, head.theta, atol=1e-9)
    same_grid = engine(head, theirs.result.grid, options.theory(), "use")
    for name in theirs.result.layers:
        np.testing.assert_allclose(theirs.result.layers[name], same_grid.layers[name], atol=1e-9, rtol=0)
    assert ours.result.readings_used == 6000


def test_compute_and_info_take_a_ros1_bag_and_a_rosbag2_folder(bundled, bundled_slice, tmp_path):
    rosbag2, folder = bundled_slice
    ros1 = folder / "copy.bag"
    if not ros1.exists():
        copy_recording(bundled, ros1, "bag", keep=lambda topic, ns: ns < SLICE_NS)
    for k, bag in enumerate((rosbag2, ros1)):
        out = tmp_path / str(k)
        result = CliRunner().invoke(main, ["compute", str(bag), "-o", str(out), "--max-range", "use"])
        assert result.exit_code == 0, result.output
        assert "720 readings used" in result.output
        info = CliRunner().invoke(main, ["info", str(bag)])
        assert info.exit_code == 0 and "/sonar_base" in info.output
        assert ("ROS 1 bag" if bag.suffix == ".bag" else "rosbag2 folder") in info.output


def test_twelve_sonar_topics_and_tf_only_on_tf(tmp_path):
    path = write_mcap(tmp_path / "twelve.mcap", sonar_messages())
    extraction = extract_readings(path, pose=None)
    # Odometry is the only pose source, so it is corrected by default; a straight drive never comes back
    # to where it was, so the correction leaves it as it is.
    assert len(extraction.sensor_topics) == 12 and extraction.pose_topic == "/odom" and extraction.pose_source == "slam"
    assert extraction.correction is not None and extraction.correction["loop_closures"] == 0
    assert extraction.mounts["sonar_02"] == pytest.approx(
        (0.25 * math.cos(math.pi / 3), 0.25 * math.sin(math.pi / 3), math.pi / 3)
    )
    r = extraction.readings
    first = r.t == 0.0  # sonar 00 at t = 0: robot at (1, 2), mount (0.25, 0)
    assert r.x[first][0] == pytest.approx(1.25) and r.y[first][0] == pytest.approx(2.0)
    result = CliRunner().invoke(main, ["compute", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    assert "pose slam (/odom left as recorded: no window met an older part of the path" in result.output
    assert "240 readings used" in result.output


def test_info_says_what_it_will_use_and_why(tmp_path):
    path = write_mcap(tmp_path / "twelve.mcap", sonar_messages())
    result = CliRunner().invoke(main, ["info", str(path)])
    assert result.exit_code == 0, result.output
    out = result.output
    assert "will use" in out and "/odom" in out and "the default: odometry is the only pose source" in out
    assert "12 sonar topics" in out and "12 of 12 sensor frames from TF (/tf)" in out


def _without_base_motion(message):
    """A /tf message with the mounts only: the odom -> base_link transforms left out."""
    topic, typename, t, msg = message
    if topic != "/tf":
        return message
    kept = [tr for tr in msg.transforms if tr.child_frame_id != "base_link"]
    return topic, typename, t, rosmsg.tf_msg(kept)


def test_a_log_whose_poses_are_only_in_tf_maps_as_the_odometry_would(tmp_path):
    with_odom = write_mcap(tmp_path / "odom.mcap", sonar_messages())
    tf_only = write_mcap(tmp_path / "tf.mcap", [m for m in sonar_messages() if m[0] != "/odom"])
    want = extract_readings(with_odom, pose="odom").readings
    got = extract_readings(tf_only).readings
    np.testing.assert_allclose(got.x, want.x, atol=1e-9)
    np.testing.assert_allclose(got.theta, want.theta, atol=1e-9)


def test_missing_inputs_name_what_is_missing(tmp_path):
    messages = [_without_base_motion(m) for m in sonar_messages() if m[0] != "/odom"]
    no_pose = write_mcap(tmp_path / "np.mcap", messages)
    result = CliRunner().invoke(main, ["compute", str(no_pose), "-o", str(tmp_path / "o")])
    assert result.exit_code == 1
    assert "no pose source" in result.output and "topics seen: /tf" in result.output and "/sonar/00" in result.output
    no_range = write_mcap(tmp_path / "nr.mcap", [m for m in sonar_messages() if m[1] != TYPE_RANGE])
    result = CliRunner().invoke(main, ["compute", str(no_range), "-o", str(tmp_path / "o")])
    assert result.exit_code == 1 and "no sensor_msgs/Range or LaserScan" in result.output and "/odom" in result.output
    info = CliRunner().invoke(main, ["info", str(no_pose)])
    assert info.exit_code == 0 and "missing" in info.output


def test_pose_stamped_and_amcl_pose(tmp_path):
    types = rosmsg.typestore().types
    msgs = [m for m in sonar_messages() if m[0] != "/odom"]
    for k in range(201):
        t = k * 0.1
        pose = types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=1.0 + 0.05 * t, y=2.0, z=0.0),
            orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        header = types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round((t % 1) * 1e9))), frame_id="map"
        )
        cov = types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36))
        msgs.append(
            (
                "/amcl_pose",
                "geometry_msgs/msg/PoseWithCovarianceStamped",
                t,
                types["geometry_msgs/msg/PoseWithCovarianceStamped"](header=header, pose=cov),
            )
        )
        msgs.append(
            (
                "/slam_pose",
                "geometry_msgs/msg/PoseStamped",
                t,
                types["geometry_msgs/msg/PoseStamped"](header=header, pose=pose),
            )
        )
    path = write_mcap(tmp_path / "poses.mcap", sorted(msgs, key=lambda m: m[2]))
    auto = extract_readings(path, pose=None)
    assert auto.pose_topic == "/amcl_pose" and auto.pose_source == "pose"
    chosen = extract_readings(path, pose=None, pose_topic="/slam_pose")
    np.testing.assert_allclose(chosen.readings.x, auto.readings.x, atol=1e-6)


def test_laser_scan_beams_become_readings(tmp_path):
    msgs = [m for m in sonar_messages(5) if m[1] != TYPE_RANGE]
    scan = rosmsg.laser_scan_msg(1.0, "sonar_00", -0.2, 0.1, 0.05, 4.0, [1.0, np.inf, np.nan, 0.01, 2.0])
    msgs.append(("/scan", TYPE_LASER_SCAN, 1.0, scan))
    path = write_mcap(tmp_path / "scan.mcap", sorted(msgs, key=lambda m: m[2]))
    r = extract_readings(path, pose=None).readings
    assert len(r) == 5
    np.testing.assert_allclose(r.theta, [-0.2, -0.1, 0.0, 0.1, 0.2], atol=1e-6)  # mount yaw 0, robot heading 0
    assert (
        r.range[1] == 4.0 and math.isnan(r.range[2]) and math.isnan(r.range[3])
    )  # inf: no return; NaN, too close: invalid
    np.testing.assert_allclose(r.fov, 0.1, atol=1e-7)
    wide = extract_readings(path, pose=None, beam_fov=0.3).readings
    np.testing.assert_allclose(wide.fov, 0.3)


def test_info_on_a_laser_log_and_on_damaged_worlds(small_recording, tmp_path):

    msgs = [m for m in sonar_messages(3) if m[1] != TYPE_RANGE]
    scan = rosmsg.laser_scan_msg(1.0, "lidar", -0.1, 0.1, 0.05, 4.0, [1.0, 2.0, 3.0])
    msgs.append(("/scan", TYPE_LASER_SCAN, 1.0, scan))
    laser = write_mcap(tmp_path / "laser.mcap", sorted(msgs, key=lambda m: m[2]))
    info = CliRunner().invoke(main, ["info", str(laser)])
    assert info.exit_code == 0, info.output
    assert "scans: /scan (sensor_msgs/msg/LaserScan): every beam is a reading" in info.output
    assert "lidar: no transform (give --rig)" in info.output and "sensor frames have no transform" in info.output
    damaged = bad_metadata(tmp_path, small_recording, "seed", "1", bad_world=True)
    assert "ground truth: world attached but not UTF-8 text" in CliRunner().invoke(main, ["info", str(damaged)]).output
