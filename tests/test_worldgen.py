"""Generated worlds: seeded, varied, and every room of them within the tour's reach."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from gridmap.cli import main
from gridmap.errors import InputError
from gridmap.sim.planner import FreeSpace, plan_tour
from gridmap.sim.simulator import TOUR_CLEARANCE
from gridmap.world import load_world, parse_world
from gridmap.worldgen import KINDS, POCKET, _inside, random_world_text, unreachable_area
from tests.helpers import ReadBack


def test_a_seed_gives_the_same_floor_every_time_and_seeds_differ():
    assert random_world_text(12) == random_world_text(12)
    assert random_world_text(12) != random_world_text(13)
    assert load_world("random:12").source_text == random_world_text(12)


def test_the_first_seeds_draw_every_character():
    kinds = {random_world_text(seed).split(" a ", 1)[1].split(" floor")[0] for seed in range(16)}
    assert kinds == set(KINDS)


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10**9))
def test_every_generated_floor_is_toured_from_its_start(seed):
    world = load_world(f"random:{seed}")
    space = FreeSpace(world, TOUR_CLEARANCE)
    assert world.start is not None and space.free[space.cell_of(world.start[0], world.start[1])]
    xmin, ymin, xmax, ymax = world.bounds()
    outline = [(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)]
    # Within the outer walls' box, only the corners cut off by a wall at an angle may be out of reach.
    assert unreachable_area(world, outline) <= POCKET + 0.5 * 3.0 * 3.0
    tour = np.array(plan_tour(world, world.start[:2], TOUR_CLEARANCE))
    assert len(tour) > 10
    assert world.clearance(tour[:, 0], tour[:, 1]).min() >= TOUR_CLEARANCE - 0.1


def test_the_reach_check_counts_only_the_floor_inside_the_outline():
    square = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]
    cut = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 2.0), (0.0, 2.0)]
    x, y = np.array([1.0, 1.9, 3.0]), np.array([1.0, 1.9, 1.0])
    assert _inside(square, x, y).tolist() == [True, True, False]
    assert _inside(cut, x, y).tolist() == [True, False, False]


def test_a_shut_room_is_out_of_reach():
    shut = """
walls:
  - {from: [0, 0], to: [8, 0], thickness: 0.2}
  - {from: [8, 0], to: [8, 4], thickness: 0.2}
  - {from: [8, 4], to: [0, 4], thickness: 0.2}
  - {from: [0, 4], to: [0, 0], thickness: 0.2}
  - {from: [4, 0], to: [4, 4]}
start: [1.5, 2.0, 0.0]
"""
    lost = unreachable_area(parse_world(shut), [(0.0, 0.0), (8.0, 0.0), (8.0, 4.0), (0.0, 4.0)])
    assert 5.0 < lost < 12.0  # the east room, less the robot's clearance from its walls


def test_the_world_command_keeps_a_floor_that_records_as_the_seed_does(tmp_path):
    runner = CliRunner()
    out = tmp_path / "floor.yaml"
    result = runner.invoke(main, ["world", "21", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "random:21" in result.output and out.read_text() == random_world_text(21)
    again = runner.invoke(main, ["world", "21", "-o", str(out)])
    assert again.exit_code == 1 and "already exists" in again.output
    printed = runner.invoke(main, ["world", "21"])
    assert printed.output == random_world_text(21)
    recordings = []
    for world in (str(out), "random:21"):
        path = tmp_path / f"{len(recordings)}.mcap"
        done = runner.invoke(main, ["record", "--world", world, "--steps", "40", "--seed", "2", "-o", str(path)])
        assert done.exit_code == 0, done.output
        recordings.append(ReadBack(path))
    a, b = recordings
    sonar = [topic for topic, kind in a.types.items() if kind == "sensor_msgs/msg/Range"]
    assert sonar and all(a.raw[topic] == b.raw[topic] for topic in sonar)
    assert a.world_text == b.world_text == random_world_text(21)


@pytest.mark.parametrize("spec", ["random:", "random:-1", "random:x", "random:1.5", f"random:{2**64}"])
def test_bad_seeds_are_one_line(spec):
    with pytest.raises(InputError, match="seed"):
        load_world(spec)
    result = CliRunner().invoke(main, ["record", "--world", spec, "--steps", "3", "-o", "x.mcap"])
    assert result.exit_code == 1 and "seed" in result.output and "Traceback" not in result.output


def test_a_world_file_that_cannot_be_written_is_one_line(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    result = CliRunner().invoke(main, ["world", "3", "-o", str(blocker / "floor.yaml")])
    assert result.exit_code == 1 and "cannot write" in result.output and "Traceback" not in result.output
