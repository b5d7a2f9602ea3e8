"""The pose corrector (--pose slam): maps from odometry alone, its outputs and its trajectory metrics."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given
from hypothesis import strategies as st
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import Writer

from gridmap.app.evaluate import recording_track
from gridmap.app.record import record
from gridmap.cli import main
from gridmap.evaluate.trajectory import alignment, associate, trajectory_errors
from gridmap.inputs.extract import extract_readings
from gridmap.io.trajectory import read_tum, tum_text
from gridmap.poses import PoseTrack, between, compose, wrap
from gridmap.recording import rosmsg
from gridmap.rig import default_rig
from gridmap.sim.drift import OdometryDrift, drifted
from gridmap.sim.motion import Script
from gridmap.sim.simulator import SimConfig, Simulator
from gridmap.slam.correction import Calibration, Correction
from gridmap.slam.graph import Edge, PoseGraph, pose2
from gridmap.slam.matcher import LocalMap, Points, match
from gridmap.slam.options import SlamOptions
from gridmap.world import parse_world
from tests.helpers import ReadBack

CORRIDOR = """
name: long-corridor
walls:
  - {from: [-1, 0], to: [31, 0]}
  - {from: [-1, 2], to: [31, 2]}
  - {from: [-1, 0], to: [-1, 2]}
  - {from: [31, 0], to: [31, 2]}
start: [2.0, 1.0, 0.0]
"""


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def scripted(path: Path, commands: list[tuple[float, float, float]], steps: int, seed: int = 0) -> Path:
    """The long featureless corridor driven by velocity commands."""
    world = parse_world(CORRIDOR, "long-corridor")
    sim = Simulator(world, default_rig(), Script(commands), SimConfig(seed=seed), start=(2.0, 1.0, 0.0))
    record(path, sim, steps, world_name="long-corridor", motion="script")
    return path


def without_topics(source: Path, out: Path, dropped: set[str]) -> Path:
    """A copy of a recording without some topics (payloads copied as they are)."""
    held = ReadBack(source)
    with open(out, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="tests")
        messages = []
        for topic, rows in held.raw.items():
            if topic in dropped:
                continue
            typename = held.types[topic]
            schema = writer.register_schema(typename, SchemaEncoding.ROS2, rosmsg.msgdef(typename).encode())
            channel = writer.register_channel(topic, MessageEncoding.CDR, schema)
            messages += [(ns, channel, data) for ns, data in rows]
        for ns, channel, data in sorted(messages, key=lambda m: m[0]):
            writer.add_message(channel, ns, data, ns)
        writer.finish()
    return out


@pytest.fixture(scope="session")
def corrected(bundled, tmp_path_factory):
    """The bundled recording mapped with --pose slam and scored: (folder, manifest, CLI output)."""
    out = tmp_path_factory.mktemp("slam") / "maps"
    result = run("compute", bundled, "--pose", "slam", "--evaluate", "-o", out)
    assert result.exit_code == 0, result.output
    return out, json.loads((out / "tour-default-seed0.json").read_text()), result.output


def test_corrected_odometry_maps_nearly_as_well_as_true_poses(corrected, bundled, tmp_path):
    folder, manifest, output = corrected
    # Odometry alone gives F1 0.41 here, true poses 0.90 (README, "Maps from odometry").
    assert manifest["metrics"]["f1"] >= 0.84
    assert manifest["pose_source"] == "slam" and manifest["pose_used"] == "/mobile_base_controller/odom"
    report = manifest["pose_correction"]
    assert report["loop_closures"] > 20 and report["windows"] > 50 and report["settings"]["echoes"] == 64
    assert "pose slam (/mobile_base_controller/odom corrected:" in output and "loop closures" in output
    assert {"trajectory", "paths"} <= set(manifest["files"])
    scored = run("evaluate", "--trajectory", folder / "tour-default-seed0.json")
    assert scored.exit_code == 0, scored.output
    corrected_row, odometry_row = scored.output.splitlines()[1:3]
    assert corrected_row.startswith(str(folder / "tour-default-seed0.tum"))
    assert "(uncorrected)" in odometry_row
    # ATE aligned, then unaligned: the corrected path within 0.15 m, the odometry's over 0.3 m.
    assert float(corrected_row.split()[2]) <= 0.08 and float(corrected_row.split()[5]) <= 0.15
    assert float(odometry_row.split()[4]) > 0.3 and float(odometry_row.split()[7]) > 0.6


def test_a_short_horizon_maps_the_bundled_tour_as_well(corrected, bundled, tmp_path):
    # 65 windows against a horizon of 20: iSAM2 begins again from the newer half three times.
    result = run("compute", bundled, "--pose", "slam", "--slam", "horizon=20", "--evaluate", "-o", tmp_path / "h")
    assert result.exit_code == 0, result.output
    manifest = json.loads((tmp_path / "h" / "tour-default-seed0.json").read_text())
    assert manifest["pose_correction"]["settings"]["horizon"] == 20
    assert manifest["metrics"]["f1"] >= corrected[1]["metrics"]["f1"] - 0.02


def test_the_trajectory_picture_shows_three_paths(corrected):
    from PIL import Image

    folder, manifest, _ = corrected
    image = np.asarray(Image.open(folder / manifest["files"]["paths"]).convert("RGB")).astype(int)
    for colour in ((214, 39, 40), (31, 119, 180), (44, 160, 44)):  # odometry, corrected, truth
        assert (np.abs(image - colour).sum(axis=2) == 0).sum() > 500


def test_odometry_is_corrected_by_default_when_it_is_the_only_pose_source(bundled, tmp_path):
    odometry_only = without_topics(bundled, tmp_path / "odom.mcap", {"/ground_truth_odom"})
    result = run("compute", odometry_only, "-o", tmp_path / "a", "--world", "default", "--evaluate")
    assert result.exit_code == 0, result.output
    assert "the default: odometry is the only pose source" in result.output
    manifest = json.loads((tmp_path / "a" / "odom.json").read_text())
    assert manifest["pose_source"] == "slam" and manifest["metrics"]["f1"] >= 0.84
    assert "truth" not in json.dumps(manifest["files"])  # no ground truth to draw beside the paths
    raw = run("compute", odometry_only, "--pose", "odom", "-o", tmp_path / "b", "--world", "default", "--evaluate")
    assert raw.exit_code == 0 and "pose /mobile_base_controller/odom (odom)" in raw.output
    assert json.loads((tmp_path / "b" / "odom.json").read_text())["metrics"]["f1"] < 0.5
    info = run("info", odometry_only)
    assert "as slam: odometry corrected (the default" in info.output
    assert "--pose odom takes it as recorded, --pose slam corrects it" not in info.output  # it is the chosen one


def test_wheel_encoders_are_corrected_as_odometry_is(bundled, tmp_path):
    result = run("compute", bundled, "--pose", "slam", "--pose-topic", "/joint_states", "--evaluate", "-o", tmp_path)
    assert result.exit_code == 0, result.output
    assert "pose slam (/joint_states corrected:" in result.output
    assert json.loads((tmp_path / "tour-default-seed0.json").read_text())["metrics"]["f1"] >= 0.84


def test_the_corrector_gives_the_same_bytes_twice(bundled, tmp_path):
    first = extract_readings(bundled, pose="slam", keep_path=True)
    second = extract_readings(bundled, pose="slam", keep_path=True)
    assert first.readings is not None and second.readings is not None
    assert np.array_equal(first.readings.x, second.readings.x) and np.array_equal(
        first.readings.theta, second.readings.theta
    )
    assert tum_text(first.robot_path) == tum_text(second.robot_path)


def test_a_drive_that_never_comes_back_is_left_as_odometry(tmp_path):
    path = scripted(tmp_path / "straight.mcap", [(60, 0.25, 0.0)], 60)
    corrected = extract_readings(path, pose="slam")
    odometry = extract_readings(path, pose="odom")
    assert corrected.correction is not None and corrected.correction["loop_closures"] == 0
    assert "never came back" in " ".join(corrected.correction["notes"])
    assert corrected.readings is not None and odometry.readings is not None
    np.testing.assert_allclose(corrected.readings.x, odometry.readings.x, atol=1e-9)
    np.testing.assert_allclose(corrected.readings.y, odometry.readings.y, atol=1e-9)


def test_a_featureless_corridor_does_not_shrink(tmp_path):
    # Up and down a 32 m corridor whose walls look the same everywhere: matching says nothing about
    # how far along it the robot is, so that is left to the odometry.
    turn = math.pi / 0.5
    path = scripted(tmp_path / "corridor.mcap", [(60, 0.25, 0.0), (turn, 0.0, 0.5), (60, 0.25, 0.0)], 130, seed=3)
    result = run("compute", path, "--pose", "slam", "-o", tmp_path / "out")
    assert result.exit_code == 0, result.output
    corrected = read_tum(tmp_path / "out" / "corridor.tum")
    _, truth = recording_track(path)
    _, odometry = recording_track(path, "/mobile_base_controller/odom")
    length = lambda track: track[:, 1].max() - track[:, 1].min()  # noqa: E731
    assert abs(length(corrected) / length(truth) - 1) < 0.02
    assert trajectory_errors(corrected, truth).raw_rmse <= trajectory_errors(odometry, truth).raw_rmse


def test_run_corrects_at_the_end_and_maps_as_compute_does(tmp_path):
    result = run("run", "--steps", "300", "--pose", "slam", "--record", tmp_path / "r.mcap", "-o", tmp_path / "live")
    assert result.exit_code == 0, result.output
    assert "pose slam (/mobile_base_controller/odom corrected:" in result.output
    again = run("compute", tmp_path / "r.mcap", "--pose", "slam", "-o", tmp_path / "again")
    assert again.exit_code == 0, again.output
    for name in ("r.occ.pgm", "r.tum"):
        assert (tmp_path / "live" / name).read_bytes() == (tmp_path / "again" / name).read_bytes()


def test_a_sweep_compares_pose_sources(bundled, tmp_path):
    result = run("sweep", bundled, "--pose", "odom,slam", "-o", tmp_path / "sw", "-j", "1")
    assert result.exit_code == 0, result.output
    rows = (tmp_path / "sw" / "sweep.csv").read_text().splitlines()
    assert rows[1].split(",")[5] == "slam" and rows[2].split(",")[5] == "odom"  # best F1 first


@pytest.mark.parametrize(
    "args, message",
    [
        (["--slam", "echoes=1.5"], "--slam: corrector setting echoes must be a whole number"),
        (["--slam", "bogus=1"], "--slam: unknown corrector setting 'bogus'; the settings are"),
        (["--slam", "tau=-1"], "--slam: corrector setting tau must be positive"),
        (["--slam", "horizon=5"], "--slam: corrector setting horizon must be a whole number from 10 to 1000000"),
        (["--slam", "nonsense"], "'nonsense': give NAME=VALUE"),
    ],
)
def test_bad_corrector_settings_are_one_line(bundled, tmp_path, args, message):
    result = run("compute", bundled, "--pose", "slam", *args, "-o", tmp_path / "x")
    assert result.exit_code != 0 and message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "x").exists()


def test_time_slices_of_a_corrected_log_are_refused(bundled, tmp_path):
    result = run("compute", bundled, "--pose", "slam", "--scheduler", "local", "--split", "2", "-o", tmp_path / "x")
    assert result.exit_code != 0 and "the pose corrector needs the whole log" in result.output


# ---- the parts ------------------------------------------------------------------------------


def _room_map() -> tuple[LocalMap, Points]:
    """A local map of a room's walls (log-odds 3 on the walls, -2 inside) and points that are its
    walls and free space seen from the room's middle."""
    from gridmap.grid import GridSpec

    grid = GridSpec(-3.0, -2.5, 0.05, 100, 120)
    cx, cy = grid.cell_centres()
    inside = (np.abs(cx) < 2.5) & (np.abs(cy) < 2.0)
    wall = ((np.abs(np.abs(cx) - 2.5) < 0.05) & (np.abs(cy) < 2.0)) | (
        (np.abs(np.abs(cy) - 2.0) < 0.05) & (np.abs(cx) < 2.5)
    )
    wall |= np.hypot(cx - 1.0, cy - 0.5) < 0.2  # a pillar: without it the room is symmetric
    values = np.where(wall, 3.0, np.where(inside, -2.0, 0.0))
    return LocalMap.from_logodds(grid, values, clip=3.0), Points.from_grid(grid, values, clip=3.0, free_ratio=4.0)


@given(dx=st.floats(-0.25, 0.25), dy=st.floats(-0.25, 0.25), dtheta=st.floats(-math.radians(3), math.radians(3)))
def test_the_matcher_finds_a_window_where_it_was(dx, dy, dtheta):
    local, points = _room_map()
    assert points is not None
    # The window's points are the map itself, so its true pose is the origin; search from a wrong guess.
    found = match(points, local, (dx, dy, dtheta), half_xy=0.35, half_theta=math.radians(4), tau_per_weight=0.1)
    assert abs(found.pose[0]) < 0.03 and abs(found.pose[1]) < 0.03 and abs(found.pose[2]) < math.radians(0.6)
    assert found.score > 0.7 and found.gain >= 0


def test_a_corridor_match_is_uncertain_along_the_corridor():
    from gridmap.grid import GridSpec

    grid = GridSpec(-6.0, -1.5, 0.05, 60, 240)
    cx, cy = grid.cell_centres()
    values = np.where(np.abs(np.abs(cy) - 1.0) < 0.05, 3.0, np.where(np.abs(cy) < 1.0, -2.0, 0.0))
    local = LocalMap.from_logodds(grid, values, clip=3.0)
    part = GridSpec(-2.0, -1.5, 0.05, 60, 80)
    px, py = part.cell_centres()
    window = np.where(np.abs(np.abs(py) - 1.0) < 0.05, 3.0, np.where(np.abs(py) < 1.0, -2.0, 0.0))
    points = Points.from_grid(part, window, clip=3.0, free_ratio=4.0)
    assert points is not None
    found = match(points, local, (0.1, 0.05, 0.0), half_xy=0.5, half_theta=math.radians(3), tau_per_weight=0.1)
    sigma = np.sqrt(np.diag(found.covariance))
    assert abs(found.pose[1]) < 0.03 and sigma[0] > 4 * sigma[1]  # along the corridor: no idea; across: sure
    # A caller that takes only sharp matches gets none here, and the same match where its limit is loose.
    search = {"half_xy": 0.5, "half_theta": math.radians(3), "tau_per_weight": 0.1}
    assert match(points, local, (0.1, 0.05, 0.0), **search, sharper_than=(0.1, math.radians(1))) is None
    loose = match(points, local, (0.1, 0.05, 0.0), **search, sharper_than=(2 * sigma.max(), 2 * sigma.max()))
    assert loose is not None and loose.pose == found.pose and np.array_equal(loose.covariance, found.covariance)


def test_a_match_that_another_place_fits_as_well_names_its_rival():
    from gridmap.grid import GridSpec

    # Shelf rows: the same 0.6 m deep row every 2 m, and a window that sees one row and its aisles.
    grid = GridSpec(-4.0, -5.0, 0.05, 200, 160)
    cx, cy = grid.cell_centres()
    row = np.abs(np.remainder(cy + 1.0, 2.0) - 1.0) < 0.3  # rows centred at y = 0, +-2, +-4
    rows = np.where(row & (np.abs(cx) < 3.0), 3.0, np.where(np.abs(cx) < 3.0, -2.0, 0.0))
    local = LocalMap.from_logodds(grid, rows, clip=3.0)
    part = GridSpec(-2.0, -1.0, 0.05, 40, 80)
    px, py = part.cell_centres()
    window = np.where(np.abs(py) < 0.3, 3.0, -2.0)
    points = Points.from_grid(part, window, clip=3.0, free_ratio=4.0)
    assert points is not None
    wide = match(points, local, (0.0, 0.1, 0.0), half_xy=2.5, half_theta=math.radians(2), tau_per_weight=0.1)
    assert wide.rival > 0.9  # the rows 2 m away fit as well
    narrow = match(points, local, (0.0, 0.1, 0.0), half_xy=0.5, half_theta=math.radians(2), tau_per_weight=0.1)
    assert narrow.rival < 0.5 and abs(narrow.pose[1]) < 0.05  # no other row within the search
    search = {"half_theta": math.radians(2), "tau_per_weight": 0.1, "rival_below": 0.8}
    assert match(points, local, (0.0, 0.1, 0.0), half_xy=2.5, **search) is None  # a coin toss: not offered
    kept = match(points, local, (0.0, 0.1, 0.0), half_xy=0.5, **search)
    assert kept is not None and kept.pose == narrow.pose and kept.rival == narrow.rival
    room, room_points = _room_map()
    assert room_points is not None
    alone = match(room_points, room, (0.1, 0.0, 0.0), half_xy=1.0, half_theta=math.radians(3), tau_per_weight=0.1)
    assert alone.rival < 0.6  # a room with a pillar fits only where it is


@given(st.lists(st.integers(1, 60), min_size=1, max_size=6), st.floats(-0.01, 0.01))
def test_calibrating_odometry_does_not_depend_on_how_it_is_cut(cuts, kappa):
    n = 120
    t = np.arange(n, dtype=float)
    x, y = np.cumsum(np.cos(t / 20)) * 0.1, np.cumsum(np.sin(t / 20)) * 0.1
    track = PoseTrack(t, x, y, wrap(t / 20))
    whole = Calibration(kappa).start()(track)
    calibrator = Calibration(kappa).start()
    edges = sorted({0, n, *[min(c, n) for c in np.cumsum(cuts)]})
    pieces = [
        calibrator(PoseTrack(t[a:b], x[a:b], y[a:b], track.theta[a:b]))
        for a, b in zip(edges, edges[1:], strict=False)
        if b > a
    ]
    for axis in ("x", "y", "theta"):  # bit for bit: a reader's batches must not change a corrected map
        np.testing.assert_array_equal(np.concatenate([getattr(p, axis) for p in pieces]), getattr(whole, axis))


def test_a_calibration_turns_the_odometry_by_its_drift_per_metre():
    t = np.arange(101, dtype=float)
    straight = PoseTrack(t, t * 0.1, np.zeros(101), np.zeros(101))  # 10 m straight ahead
    bent = Calibration(0.01).start()(straight)
    assert bent.theta[-1] == pytest.approx(0.1, abs=1e-9) and bent.y[-1] > 0.4


def test_a_correction_moves_nodes_exactly_and_follows_odometry_between():
    times = np.array([0.0, 10.0])
    odometry = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    corrected = np.array([[0.0, 0.0, 0.1], [0.9, 0.2, 0.2]])
    correction = Correction(times, odometry, corrected)
    track = PoseTrack(np.array([0.0, 5.0, 10.0]), np.array([0.0, 0.5, 1.0]), np.zeros(3), np.zeros(3))
    out = correction.apply(track)
    np.testing.assert_allclose([out.x[0], out.y[0], out.theta[0]], corrected[0], atol=1e-12)
    np.testing.assert_allclose([out.x[2], out.y[2], out.theta[2]], corrected[1], atol=1e-12)
    a = compose(tuple(corrected[0]), (0.5, 0.0, 0.0))
    b = compose(tuple(corrected[1]), (-0.5, 0.0, 0.0))
    assert out.x[1] == pytest.approx((a[0] + b[0]) / 2) and out.theta[1] == pytest.approx(0.15)
    same = Correction(times, odometry, odometry.copy())
    assert same.identity and np.allclose(same.apply(track).x, track.x)


def _laps(graph: PoseGraph, laps: int, *, seed: int = 0) -> np.ndarray:
    """A robot driving ``laps`` times round a 4 x 4 m square, one node every half metre, its odometry
    noisy, each node after the first lap tied to the node a lap before by a match: the true poses."""
    rng = np.random.default_rng(seed)
    truth = [(0.0, 0.0, 0.0)]
    for step in range(1, 32 * laps + 1):
        turn = math.pi / 2 if step % 8 == 0 else 0.0
        truth.append(tuple(float(v) for v in compose(truth[-1], (0.5, 0.0, turn))))
    graph.add_node(0, truth[0], prior=np.array([1e-3, 1e-3, 1e-4]))
    estimate = truth[0]
    for k in range(1, len(truth)):
        delta = tuple(float(v) for v in between(truth[k - 1], truth[k]))
        noisy = (delta[0] * 1.02 + rng.normal(0, 0.01), rng.normal(0, 0.01), delta[2] + rng.normal(0, 0.01))
        estimate = tuple(float(v) for v in compose(estimate, noisy))
        graph.add_node(k, estimate)
        graph.add_odometry(k - 1, k, noisy, np.array([0.02, 0.02, 0.02]))
        if k >= 32:
            seen = tuple(float(v) for v in between(truth[k - 32], truth[k]))
            graph.add_match(k - 32, k, seen, np.diag([1e-4, 1e-4, 1e-5]), robust=True)
        graph.update()
        assert len(graph) - graph.frozen <= graph.horizon
    return np.array(truth)


def test_a_graph_with_a_short_horizon_ends_where_the_whole_graph_does():
    whole, short = PoseGraph(), PoseGraph(horizon=40)
    truth = _laps(whole, 6)
    _laps(short, 6)
    assert short.frozen > 100 and whole.frozen == 0  # iSAM2 began again several times
    polished_whole, polished_short = whole.polish(), short.polish()
    np.testing.assert_allclose(polished_short, polished_whole, atol=1e-6)
    assert np.abs(polished_whole[:, :2] - truth[:, :2]).max() < 0.1


def _edge(i: int, j: int, relative: tuple[float, float, float], covariance: np.ndarray) -> Edge:
    import gtsam

    noise = gtsam.noiseModel.Gaussian.Covariance(covariance)
    return Edge(i, j, pose2(relative), covariance, False, gtsam.BetweenFactorPose2(i, j, pose2(relative), noise))


@given(
    relative=st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3)),
    fixed=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-3, 3)),
    live=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-3, 3)),
)
def test_an_edge_to_a_frozen_node_weighs_as_the_edge_does(relative, fixed, live):
    import gtsam

    covariance = np.diag([0.01, 0.02, 0.003])
    noise = gtsam.noiseModel.Gaussian.Covariance(covariance)
    graph = PoseGraph()
    graph.poses, graph.frozen = np.array([fixed, live]), 1  # node 0 held at ``fixed``
    values = gtsam.Values()
    values.insert(0, pose2(fixed))
    values.insert(1, pose2(live))
    # Frozen at its first end, the edge is exactly a prior on the other.
    forward = graph._live(_edge(0, 1, relative, covariance))
    assert forward is not None and list(forward.keys()) == [1]
    exact = gtsam.BetweenFactorPose2(0, 1, pose2(relative), noise).error(values)
    assert forward.error(values) == pytest.approx(exact, rel=1e-9, abs=1e-12)
    # Frozen at its second end, it is the same to first order near where the edge puts the live node.
    backward = graph._live(_edge(1, 0, relative, covariance))
    assert backward is not None and list(backward.keys()) == [1]
    near = gtsam.Values()
    near.insert(0, pose2(fixed))
    near.insert(1, pose2(fixed).compose(pose2(relative).inverse()).compose(gtsam.Pose2(0.003, -0.002, 0.002)))
    exact = gtsam.BetweenFactorPose2(1, 0, pose2(relative), noise).error(near)
    assert backward.error(near) == pytest.approx(exact, rel=0.05)


def test_settings_are_checked_where_they_enter():
    assert SlamOptions.from_values({"echoes": 96.0}).echoes == 96
    assert SlamOptions(echoes=10).changed == {"echoes": 10}
    with pytest.raises(Exception, match="corrector setting calibrate must be true or false"):
        SlamOptions.from_values({"calibrate": "yes"})


def test_drifted_odometry_starts_true_and_drifts_as_told():
    n = 400
    t = np.arange(n) * 0.5
    x, y, theta = np.cos(t / 20) * 5, np.sin(t / 20) * 5, wrap(t / 20 + math.pi / 2)
    ox, oy, oth = drifted(x, y, theta, model=OdometryDrift(), seed=1)
    assert (ox[0], oy[0], oth[0]) == (x[0], y[0], theta[0])
    assert 0.05 < np.hypot(ox - x, oy - y).max() < 5.0
    none = OdometryDrift(turn=0.0, walk=0.0, stretch=0.0, bias=0.0, scale=0.0)
    sx, sy, sth = drifted(x, y, theta, model=none, seed=1)
    np.testing.assert_allclose(sx, x, atol=1e-9)
    np.testing.assert_allclose(sth, theta, atol=1e-9)


# ---- trajectory files and metrics -----------------------------------------------------------


@given(
    st.lists(
        st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-math.pi, math.pi)),
        min_size=2,
        max_size=20,
    )
)
def test_tum_files_round_trip(poses):
    path = np.array([(k * 0.1, x, y, th) for k, (x, y, th) in enumerate(poses)])
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        file = Path(folder) / "t.tum"
        file.write_bytes(tum_text(path))
        back = read_tum(file)
    np.testing.assert_allclose(back[:, :3], path[:, :3], atol=1e-8)
    np.testing.assert_allclose(wrap(back[:, 3] - path[:, 3]), 0.0, atol=1e-9)


@pytest.mark.parametrize(
    "text, message",
    [
        ("1 2 3\n", "line 1: a TUM pose has eight finite numbers"),
        ("0 0 0 0 0 0 0 1\nx 0 0 0 0 0 0 1\n", "line 2: not a TUM pose"),
        ("0 0 0 0 0 0 0 1\n", "at least two poses"),
    ],
)
def test_bad_trajectory_files_are_one_line(tmp_path, bundled, text, message):
    (tmp_path / "bad.tum").write_text(text)
    result = run("evaluate", "--trajectory", tmp_path / "bad.tum", "--reference", tmp_path / "bad.tum")
    assert result.exit_code != 0 and message in result.output and "Traceback" not in result.output


def test_trajectory_errors_agree_with_evo(corrected, bundled, tmp_path):
    """ATE (aligned and not) and RPE per metre as evo_ape and evo_rpe compute them, on the same files."""
    import copy

    from evo.core import metrics, sync
    from evo.core.metrics import PoseRelation, StatisticsType, Unit
    from evo.tools import file_interface

    folder, manifest, _ = corrected
    estimate = folder / manifest["files"]["trajectory"]
    _, truth = recording_track(bundled)
    (tmp_path / "truth.tum").write_bytes(tum_text(truth))
    result = run("evaluate", "--trajectory", estimate, "--reference", tmp_path / "truth.tum")
    assert result.exit_code == 0, result.output
    ours = trajectory_errors(read_tum(estimate), read_tum(tmp_path / "truth.tum"))
    reference = file_interface.read_tum_trajectory_file(str(tmp_path / "truth.tum"))
    traj = file_interface.read_tum_trajectory_file(str(estimate))
    reference, traj = sync.associate_trajectories(reference, traj, max_diff=0.01)
    aligned = copy.deepcopy(traj)
    aligned.align(reference, correct_scale=False)
    ape, raw = metrics.APE(PoseRelation.translation_part), metrics.APE(PoseRelation.translation_part)
    ape.process_data((reference, aligned))
    raw.process_data((reference, traj))
    rpe = metrics.RPE(PoseRelation.translation_part, 1.0, Unit.meters, all_pairs=False, pairs_from_reference=True)
    angle = metrics.RPE(PoseRelation.rotation_angle_deg, 1.0, Unit.meters, all_pairs=False, pairs_from_reference=True)
    rpe.process_data((reference, traj))
    angle.process_data((reference, traj))
    for value, theirs in (
        (ours.ate_rmse, ape.get_statistic(StatisticsType.rmse)),
        (ours.ate_mean, ape.get_statistic(StatisticsType.mean)),
        (ours.ate_max, ape.get_statistic(StatisticsType.max)),
        (ours.raw_rmse, raw.get_statistic(StatisticsType.rmse)),
        (ours.rpe_rmse, rpe.get_statistic(StatisticsType.rmse)),
    ):
        assert value == pytest.approx(theirs, abs=1e-3)
    assert ours.rpe_angle_rmse == pytest.approx(angle.get_statistic(StatisticsType.rmse), abs=1e-3)
    assert ours.poses == len(reference.timestamps) and ours.rpe_pairs == len(rpe.error)
    assert f"{ours.ate_rmse:.3f}" in result.output


def test_association_pairs_nearest_stamps_within_the_tolerance():
    a = np.array([[0.0, 0, 0, 0], [1.0, 0, 0, 0], [2.0, 0, 0, 0]])
    b = np.array([[0.004, 0, 0, 0], [1.5, 0, 0, 0], [1.995, 0, 0, 0], [3.0, 0, 0, 0]])
    first, second = associate(a, b)
    assert first.tolist() == [0, 2] and second.tolist() == [0, 2]


@given(
    st.floats(-math.pi, math.pi),
    st.floats(-5, 5),
    st.floats(-5, 5),
)
def test_a_moved_correction_moves_the_whole_path_rigidly_and_the_alignment_finds_it(turn, dx, dy):
    times = np.array([0.0, 10.0, 20.0])
    odometry = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.3], [1.5, 1.0, 1.2]])
    corrected = np.array([[0.1, 0.0, 0.05], [0.9, 0.2, 0.4], [1.3, 1.2, 1.1]])
    correction = Correction(times, odometry, corrected)
    t = np.linspace(0.0, 20.0, 9)
    track = PoseTrack(
        t, np.interp(t, times, odometry[:, 0]), np.interp(t, times, odometry[:, 1]), np.interp(t, times, odometry[:, 2])
    )
    before = correction.apply(track)
    after = correction.moved(turn, (dx, dy)).apply(track)
    c, s = math.cos(turn), math.sin(turn)
    np.testing.assert_allclose(after.x, c * before.x - s * before.y + dx, atol=1e-9)
    np.testing.assert_allclose(after.y, s * before.x + c * before.y + dy, atol=1e-9)
    np.testing.assert_allclose(wrap(after.theta - before.theta - turn), 0.0, atol=1e-9)
    # The ATE's alignment of the moved path onto the path before is the inverse motion.
    found_turn, found_shift = alignment(
        np.c_[t, after.x, after.y, after.theta], np.c_[t, before.x, before.y, before.theta]
    )
    assert wrap(found_turn + turn) == pytest.approx(0.0, abs=1e-9)
    back = np.array([[c, s], [-s, c]]) @ -np.array([dx, dy])
    np.testing.assert_allclose(found_shift, back, atol=1e-9)
