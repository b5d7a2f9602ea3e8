import math
import re

import numpy as np
import pytest

from gridmap.inputs.extract import extract_readings
from gridmap.rig import default_rig, parse_rig
from gridmap.sim.motion import Script, Tour, Wander
from gridmap.sim.simulator import BODY_RADIUS, SimConfig, Simulator, world_start
from gridmap.sim.sonar import SonarPhysics, echo_range
from gridmap.sim.teleop import Teleop, parse_keys
from gridmap.world import load_world, parse_world

CORRIDOR = (
    "walls: [{from: [0, -2], to: [0, 2], thickness: 0.2}, {from: [0, -2], to: [8, -2]}, {from: [0, 2], to: [8, 2]}]"
)


EXACT = SonarPhysics(range_noise=0.0, spurious_rate=0.0)


def ping(world, origin, heading, physics=EXACT):
    return echo_range(world, np.array(origin), heading, math.radians(25), 0.05, 3.0, physics, np.random.default_rng(0))


def test_sonar_facing_a_wall_sees_it():
    world = parse_world(CORRIDOR)
    assert ping(world, (1.5, 0.0), math.pi) == pytest.approx(1.4)


def test_sonar_at_a_grazing_angle_loses_the_echo():
    world = parse_world("walls: [{from: [0, -5], to: [0, 5], thickness: 0.2}]")
    # 70 deg from the wall's normal: every ray of the cone is beyond the critical angle.
    assert ping(world, (1.0, 0.0), math.pi - math.radians(70)) == 3.0


def test_sonar_beyond_max_range_reports_max_range():
    world = parse_world(CORRIDOR)
    assert ping(world, (5.0, 0.0), 0.0) == 3.0


def test_noise_is_seeded_and_bounded():
    world = parse_world(CORRIDOR)
    physics = SonarPhysics(range_noise=0.02, spurious_rate=0.0)
    rng = np.random.default_rng(3)
    values = [echo_range(world, np.array([1.5, 0.0]), math.pi, 0.436, 0.05, 3.0, physics, rng) for _ in range(200)]
    assert abs(np.mean(values) - 1.4) < 0.01 and 0.01 < np.std(values) < 0.03


def test_robot_never_passes_through_a_wall():
    world = parse_world(CORRIDOR)
    # Drive at full speed backwards into the wall at x = 0 for 30 s.
    sim = Simulator(world, default_rig(), Script([(30.0, -0.5, 0.0)]), start=(1.5, 0.0, 0.0))
    for _ in sim.steps(30):
        assert world.clearance(np.array([sim.pose[0]]), np.array([sim.pose[1]]))[0] >= BODY_RADIUS - 1e-9
    assert sim.collisions > 0 and sim.pose[0] > 0.1 + BODY_RADIUS - 1e-6


def test_the_clearance_shortcut_decides_as_the_world_would(monkeypatch):
    # A move is clear when the last clearance computed, less the distance from it, says so without a
    # look at the world; every decision must be the one the world's own clearance gives.
    world = load_world("default")
    decided = []
    shortcut = Simulator._clear

    def checked(self, x, y, radius):
        clear = shortcut(self, x, y, radius)
        decided.append(clear == (world.clearance(np.array([x]), np.array([y]))[0] >= radius))
        return clear

    monkeypatch.setattr(Simulator, "_clear", checked)
    sim = Simulator(world, default_rig(), Wander(np.random.default_rng(3)))
    for _ in sim.steps(150):
        pass
    assert len(decided) > 1000 and all(decided) and sim.collisions > 0


def test_each_sonar_fires_at_its_own_time_within_the_step():
    world = load_world("default")
    start = world_start(world, BODY_RADIUS)
    sim = Simulator(world, default_rig(), Tour(world, start[:2], 0.4), SimConfig(period=1.2), start=start)
    step = next(sim.steps(1))
    stamps = [e.t for e in step.echoes]
    assert [e.sonar for e in step.echoes] == list(range(12))
    assert stamps == sorted(stamps) and len(set(stamps)) == 12 and stamps[-1] < 1.2


def test_tour_visits_every_room_without_collisions():
    world = load_world("default")
    start = world_start(world, BODY_RADIUS)
    tour = Tour(world, start[:2], BODY_RADIUS + 0.13)
    rooms = {"living": (0, 5, 0, 4.5), "bedroom": (0, 5, 4.5, 8), "hall": (5, 12, 0, 5), "kitchen": (8.5, 12, 5, 8)}
    seen = {name for name, (x0, x1, y0, y1) in rooms.items() for x, y in tour.path if x0 < x < x1 and y0 < y < y1}
    assert seen == set(rooms)
    sim = Simulator(world, default_rig(), tour, start=start)
    for _ in sim.steps(150):
        pass
    assert sim.collisions == 0 and sim.distance > 25


def test_wander_avoids_obstacles():
    world = load_world("default")
    bumps, travelled = [], []
    for seed in (0, 3):  # the two seeds that once got stuck against walls the sonars missed
        sim = Simulator(world, default_rig(), Wander(np.random.default_rng(seed)))
        for _ in sim.steps(150):
            pass
        bumps.append(sim.collisions)
        travelled.append(sim.distance)
    # 3 bumper stops each now; driving blind (sonars ignored, bumper only) gives 18 each.
    assert sum(bumps) <= 12 and min(travelled) > 25, (bumps, travelled)


def test_a_rig_file_replaces_the_ring():
    rig = parse_rig(
        "aperture_deg: 15\nmax_range: 2.0\nsonars:\n"
        "  - {name: front, x: 0.2, y: 0, yaw_deg: 0}\n  - {name: back, x: -0.2, y: 0, yaw: 3.14159}\n"
    )
    world = load_world("default")
    sim = Simulator(world, rig, Script([(10.0, 0.1, 0.0)]))
    step = next(sim.steps(1))
    assert len(step.echoes) == 2 and all(e.range <= 2.0 for e in step.echoes)
    assert rig.aperture[0] == pytest.approx(math.radians(15))


def test_encoder_odometry_drifts_a_plausible_amount(bundled):
    truth = extract_readings(bundled, pose="ground-truth").readings
    odom = extract_readings(bundled, pose="odom").readings
    drift = np.hypot(truth.x - odom.x, truth.y - odom.y)
    # The README states these figures for the bundled tour.
    assert 0.3 < drift.mean() < 2.0
    assert 0.5 < drift.max() < 4.0


def test_teleop_keys_and_terminal_check(monkeypatch):
    assert parse_keys("\x1b[A\x1b[A \x1b[Dxq") == ["up", "up", "stop", "left", "quit"]
    teleop = Teleop()
    for key in ["up", "up", "left"]:
        teleop.apply(key)
    assert teleop.v == pytest.approx(0.1) and teleop.w == pytest.approx(0.2)
    teleop.apply("quit")
    assert teleop.finished
    monkeypatch.setattr("sys.stdin.isatty", lambda: False)
    with pytest.raises(Exception, match="needs an interactive terminal"):
        Teleop().__enter__()


@pytest.mark.parametrize(
    "text, message",
    [
        (None, "motion script not found"),
        ("commands: [unclosed\n", "cannot read motion script"),
        ("commands: []\n", "needs a non-empty 'commands' list"),
        ("- 1\n", "needs a non-empty 'commands' list"),
        ("commands: [{v: 0.2}]\n", "commands[0] needs numbers duration, v and w"),
        ("commands: [{duration: 2}, {duration: fast}]\n", "commands[1] needs numbers duration, v and w"),
        ("commands: [{duration: -1, v: 0.2}]\n", "commands[0] needs a positive duration and finite v, w"),
        ("commands: [{duration: 1, v: .inf}]\n", "commands[0] needs a positive duration and finite v, w"),
    ],
)
def test_bad_motion_scripts_are_one_line(tmp_path, text, message):
    from click.testing import CliRunner

    from gridmap.cli import main

    script = tmp_path / "moves.yaml"
    if text is not None:
        script.write_text(text)
    out = tmp_path / "r.mcap"
    result = CliRunner().invoke(main, ["record", "--motion", "script", "--script", str(script), "-o", str(out)])
    assert result.exit_code == 1 and message in result.output and "Traceback" not in result.output
    assert not out.exists()


def test_a_script_drives_its_commands_then_stops(tmp_path):
    from gridmap.sim.motion import load_script

    path = tmp_path / "moves.yaml"
    path.write_text("commands: [{duration: 2, v: 0.2}, {duration: 1, w: 0.5}]\n")
    script = load_script(path)
    assert script.commands == [(2.0, 0.2, 0.0), (1.0, 0.0, 0.5)]
    world = load_world("default")
    sim = Simulator(world, default_rig(), script, start=world_start(world, BODY_RADIUS))
    for _ in sim.steps(5):
        pass
    assert sim.distance == pytest.approx(0.4, abs=0.03)  # 2 s at 0.2 m/s, then a turn on the spot, then still


def test_teleop_drives_in_a_terminal_and_q_ends_the_recording(tmp_path):
    import os
    import subprocess
    import sys
    import termios
    import time

    from tests.helpers import ReadBack

    out = tmp_path / "teleop.mcap"
    controller, terminal = os.openpty()
    before = termios.tcgetattr(terminal)
    child = subprocess.Popen(
        [sys.executable, "-m", "gridmap", "record", "--motion", "teleop", "--steps", "400", "--period", "0.05"]
        + ["-o", str(out)],
        stdin=terminal,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        part, deadline = out.with_name(out.name + ".part"), time.monotonic() + 60
        while not part.exists() and time.monotonic() < deadline:  # started (a loaded machine takes a while)
            time.sleep(0.1)
        time.sleep(0.5)
        os.write(controller, b"\x1b[A\x1b[A\x1b[A\x1b[A")  # four presses of the up arrow: 0.2 m/s
        time.sleep(1.5)
        os.write(controller, b" ")  # stop
        time.sleep(0.3)
        os.write(controller, b"q")
        _, err = child.communicate(timeout=30)
        restored = termios.tcgetattr(terminal)
    finally:
        child.kill()
        os.close(controller)
        os.close(terminal)
    assert child.returncode == 0, err.decode()
    assert b"arrow keys drive, space stops, q quits" in err
    poses = ReadBack(out).raw["/ground_truth_odom"]
    assert 10 < len(poses) < 400 * 20  # it stopped at q, before the 400 steps
    assert restored == before  # the terminal is given back as it was
    from gridmap.inputs.extract import extract_readings

    readings = extract_readings(out).readings
    assert np.ptp(readings.x) > 0.1  # it drove


@pytest.mark.parametrize(
    "text, message",
    [
        ("sonars: [\n", "not valid YAML"),
        ("sonars: []\n", "a rig file needs a non-empty 'sonars' list"),
        ("sonars: [3]\n", "sonars[0]: must be a mapping"),
        ("sonars: [{x: 0, y: 0}]\n", "sonars[0]: missing yaw"),
        ("sonars: [{x: 0, y: 0, yaw: true}]\n", "sonars[0]: yaw must be a number, got True"),
        ("sonars: [{x: 0, y: 0, yaw: 0, aperture_deg: 400}]\n", "aperture must be between 0 and 360 degrees"),
        ("max_range: 0.01\nsonars: [{x: 0, y: 0, yaw: 0}]\n", "need 0 <= min_range < max_range"),
        ("sonars: [{name: a, x: 0, y: 0, yaw: 0}, {name: a, x: 1, y: 0, yaw: 0}]\n", "sonar names must be unique"),
    ],
)
def test_bad_rig_files_name_the_problem(text, message):
    from gridmap.errors import InputError

    with pytest.raises(InputError, match=re.escape(message)):
        parse_rig(text, "rig.yaml")


def test_rig_files_that_cannot_be_read(tmp_path):
    from gridmap.errors import InputError
    from gridmap.rig import load_rig

    with pytest.raises(InputError, match="rig file not found"):
        load_rig(tmp_path / "none.yaml")
    (tmp_path / "bad.yaml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InputError, match="cannot read rig file"):
        load_rig(tmp_path / "bad.yaml")


def test_world_starts_given_or_found():
    from gridmap.errors import InputError

    corners = ([0, 0], [4, 0], [4, 3], [0, 3], [0, 0])
    walls = (
        "walls: [" + ", ".join(f"{{from: {a}, to: {b}}}" for a, b in zip(corners[:-1], corners[1:], strict=True)) + "]"
    )
    with pytest.raises(InputError, match=re.escape("the world's start [0.1, 1.5] is closer than")):
        world_start(parse_world(walls + "\nstart: [0.1, 1.5, 0]"), BODY_RADIUS)
    # Without a start, the robot starts where it is farthest from anything: the room's middle.
    x, y, theta = world_start(parse_world(walls), BODY_RADIUS)
    assert 1.4 <= x <= 2.6 and abs(y - 1.5) < 0.1 and theta == 0.0  # 1.5 m from the long walls
    assert world_start(parse_world(walls + "\nstart: [1, 1, 0.5]"), BODY_RADIUS) == (1.0, 1.0, 0.5)
