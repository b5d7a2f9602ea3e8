import json
import math
import warnings

import numpy as np
import pytest
from click.testing import CliRunner

from gridmap.app.compute import map_recording, truth_for
from gridmap.app.options import ComputeOptions
from gridmap.cli import main
from gridmap.evaluate import Truth, metrics, roc_auc, truth_from_map, truth_from_world
from gridmap.grid import GridSpec
from gridmap.io.mapyaml import map_yaml
from gridmap.io.pgm import encode_pgm
from gridmap.models.registry import THEORIES
from gridmap.world import parse_world

ROOM = (
    "walls: [{from: [0, 0], to: [3, 0], thickness: 0.2}, {from: [3, 0], to: [3, 2], thickness: 0.2}, "
    "{from: [3, 2], to: [0, 2], thickness: 0.2}, {from: [0, 2], to: [0, 0], thickness: 0.2}]"
)
GRID = GridSpec(-0.5, -0.5, 0.1, 30, 40)


@pytest.fixture
def truth():
    return truth_from_world(parse_world(ROOM), GRID)


def perfect(truth):
    return np.where(truth.occupied, 1.0, 0.0), np.ones(GRID.shape, dtype=bool)


def test_truth_has_walls_free_inside_and_nothing_outside(truth):
    x, y = GRID.cell_centres()
    assert truth.occupied[(np.abs(x - 1.5) < 0.05) & (np.abs(y) < 0.05)].all()
    inside = (x > 0.2) & (x < 2.8) & (y > 0.2) & (y < 1.8)
    assert truth.free[inside].all() and not truth.free[(x < -0.2) | (y > 2.2)].any()


def test_a_perfect_map_scores_auc_1_and_f1_1(truth):
    score, observed = perfect(truth)
    m = metrics(score, observed, truth)
    assert m["auc"] == 1.0 and m["f1"] == 1.0 and m["precision"] == 1.0 and m["recall"] == 1.0
    assert m["free_accuracy"] == 1.0 and m["coverage"] == 1.0 and m["brier"] == 0.0
    assert m["map_score"] == truth.labelled.sum()  # one bit per labelled cell


def test_an_all_unknown_map_has_coverage_0(truth):
    m = metrics(np.full(GRID.shape, 0.5), np.zeros(GRID.shape, dtype=bool), truth)
    assert m["coverage"] == 0.0 and m["f1"] == 0.0 and m["map_score"] == 0.0
    assert math.isnan(m["auc"]) and math.isnan(m["brier"])


def test_shifting_walls_lowers_f1(truth):
    score, observed = perfect(truth)
    one = metrics(np.roll(score, 1, axis=1), observed, truth)
    two = metrics(np.roll(score, 2, axis=1), observed, truth)
    assert one["f1"] > 0.9  # one cell off is within tolerance
    assert two["f1"] < one["f1"] - 0.1 and two["auc"] < 1.0  # the walls across the shift are lost
    diagonal = metrics(np.roll(np.roll(score, 2, axis=1), 2, axis=0), observed, truth)
    assert diagonal["f1"] < two["f1"] - 0.1


def test_roc_auc_counts_ties_half():
    assert roc_auc(np.array([0.2, 0.8]), np.array([False, True])) == 1.0
    assert roc_auc(np.array([0.5, 0.5]), np.array([False, True])) == 0.5
    assert roc_auc(np.array([0.9, 0.1, 0.5, 0.5]), np.array([True, False, True, False])) == 0.875


def test_truth_from_a_map_server_map_is_resampled(tmp_path, truth):
    score, _ = perfect(truth)
    (tmp_path / "t.occ.pgm").write_bytes(encode_pgm(np.where(truth.free, 0.0, np.where(truth.occupied, 1.0, 0.5))))
    (tmp_path / "t.yaml").write_bytes(map_yaml("t.occ.pgm", GRID))
    same = truth_from_map(tmp_path / "t.yaml", GRID)
    assert np.array_equal(same.occupied, truth.occupied) and np.array_equal(same.free, truth.free)
    coarse = GridSpec(-0.5, -0.5, 0.2, 15, 20)
    resampled = truth_from_map(tmp_path / "t.yaml", coarse)
    assert resampled.occupied.shape == (15, 20) and resampled.occupied.any() and resampled.free.any()


def test_ground_truth_poses_beat_odometry_for_p1(bundled):
    scores = {}
    for pose in ("ground-truth", "odom"):
        mapped = map_recording(bundled, ComputeOptions(pose=pose))
        t = truth_for(mapped.result.grid, ComputeOptions(), mapped.world_text, "bundled")
        scores[pose] = metrics(mapped.theory.score(mapped.result.layers), mapped.result.observed, t)
    for name in ("f1", "auc", "map_score"):
        assert scores["ground-truth"][name] > scores["odom"][name], name
    assert scores["ground-truth"]["brier"] < scores["odom"]["brier"]


def test_compute_evaluate_adds_metrics_and_a_difference_picture(small_recording, tmp_path):
    result = CliRunner().invoke(main, ["compute", str(small_recording), "-o", str(tmp_path), "--evaluate"])
    assert result.exit_code == 0, result.output
    assert "AUC" in result.output and "F1" in result.output
    manifest = json.loads((tmp_path / "small.json").read_text())
    assert 0.5 < manifest["metrics"]["auc"] <= 1 and (tmp_path / "small.diff.png").exists()


def test_evaluate_written_maps_and_a_smaller_grid(small_recording, tmp_path):
    # The 40-step map covers only part of the apartment: the truth still knows what is indoors.
    assert CliRunner().invoke(main, ["compute", str(small_recording), "-o", str(tmp_path)]).exit_code == 0
    result = CliRunner().invoke(main, ["evaluate", str(tmp_path / "small.json")])
    assert result.exit_code == 0, result.output
    line = result.output.splitlines()[1]
    assert line.startswith(str(tmp_path / "small")) and " p1/bayes " in line
    assert "n/a" not in line


def test_the_evaluate_table_in_every_format_with_full_names_sorted_best_first(small_recording, tmp_path):
    import csv
    import io

    runner = CliRunner()
    for model in ("p1", "ray", "p2"):
        out = tmp_path / model
        assert runner.invoke(main, ["compute", str(small_recording), "-o", str(out), "--model", model]).exit_code == 0
    maps = [str(tmp_path / m) for m in ("p1", "ray", "p2")]
    table = runner.invoke(main, ["evaluate", *maps]).output.splitlines()
    header = table[0].split()
    assert header[:3] == ["map", "theory", "f1"]
    for title in ("free_accuracy", "continuity", "bits_per_cell", "wall_distance_mean", "wall_distance_p95"):
        assert title in header
    rows = list(csv.DictReader(io.StringIO(runner.invoke(main, ["evaluate", *maps, "--format", "csv"]).output)))
    f1 = [float(r["f1"]) for r in rows]
    assert len(rows) == 3 and f1 == sorted(f1, reverse=True)  # best first
    assert {r["theory"].split()[0] for r in rows} == {"p1/bayes", "ray/clamped", "p2/bayes"}
    assert "eps 0.1 delta 0.05" in next(r["theory"] for r in rows if r["theory"].startswith("p1/"))
    assert -5 < float(rows[0]["bits_per_cell"]) < 5  # per cell, not the map's total
    by_brier = list(
        csv.DictReader(
            io.StringIO(runner.invoke(main, ["evaluate", *maps, "--format", "csv", "--sort", "brier"]).output)
        )
    )
    brier = [float(r["brier"]) for r in by_brier]
    assert brier == sorted(brier)  # smaller is better
    by_name = json.loads(runner.invoke(main, ["evaluate", *maps, "--format", "json", "--sort", "map"]).output)
    assert [r["map"] for r in by_name] == sorted(r["map"] for r in by_name) and "wall_distance_p95" in by_name[0]
    markdown = runner.invoke(main, ["evaluate", *maps, "--format", "markdown"]).output.splitlines()
    assert markdown[0].startswith("| map | theory | f1 |") and markdown[1].startswith("|---|") and len(markdown) == 5


def test_evaluate_a_map_without_manifest_needs_model(small_recording, tmp_path):
    assert CliRunner().invoke(main, ["compute", str(small_recording), "-o", str(tmp_path)]).exit_code == 0
    (tmp_path / "small.json").unlink()
    result = CliRunner().invoke(main, ["evaluate", str(tmp_path / "small.yaml")])
    assert result.exit_code == 1 and "give --model" in result.output
    result = CliRunner().invoke(main, ["evaluate", str(tmp_path / "small.yaml"), "--model", "p1", "--world", "default"])
    assert result.exit_code == 0, result.output


def test_evaluate_without_any_truth(tmp_path):
    from tests.bagtools import straight_line_messages, write_mcap

    path = write_mcap(tmp_path / "plain.mcap", straight_line_messages([1.0, 2.0, 3.0]))
    result = CliRunner().invoke(main, ["compute", str(path), "-o", str(tmp_path / "out"), "--evaluate"])
    # The map is written all the same, with a warning that it could not be scored.
    assert result.exit_code == 0, result.output
    assert "gridmap: warning:" in result.output and "no ground truth" in result.output
    assert (tmp_path / "out" / "plain.yaml").exists() and not (tmp_path / "out" / "plain.diff.png").exists()


def test_truth_type():
    t = Truth(np.array([[True, False]]), np.array([[False, True]]))
    assert t.surface().tolist() == [[True, False]]


def test_within_sight_marks_only_the_walls_a_cone_reached():
    from gridmap.evaluate import within_sight

    room = parse_world(ROOM)
    one = lambda v: np.array([v])  # noqa: E731
    # From the room's centre, a 10 deg cone facing +x: the right wall (x = 2.9 inside face) only.
    seen = within_sight(room, GRID, one(1.5), one(1.0), one(0.0), one(math.radians(5)), one(3.0))
    rows, cols = np.nonzero(seen)
    assert len(rows) and GRID.centre_x(cols).min() > 2.85 and GRID.centre_x(cols).max() < 3.0
    assert np.abs(GRID.centre_y(rows) - 1.0).max() < 0.25  # within the cone's spread at 1.4 m
    assert truth_from_world(room, GRID).occupied[seen].all()
    # A max range short of the wall sees nothing; readings off the grid are ignored.
    assert not within_sight(room, GRID, one(1.5), one(1.0), one(0.0), one(0.1), one(1.0)).any()
    assert not within_sight(room, GRID, one(50.0), one(50.0), one(0.0), one(0.1), one(3.0)).any()
    # The walls seen count for recall; walls the robot never faced do not.
    truth = truth_from_world(room, GRID)
    limited = Truth(truth.occupied, truth.free, seen)
    assert limited.surface().sum() < truth.surface().sum() and (limited.surface() <= seen).all()


def test_the_difference_picture_colours_each_cell_by_what_the_map_made_of_it():
    from gridmap.evaluate.difference import (
        FALSE_RGB,
        FOUND_RGB,
        FREE_RGB,
        MISSED_RGB,
        OUTSIDE_RGB,
        TRUE_WALL_RGB,
        difference_rgb,
    )

    # Rows bottom up: outside, a wall of 7 cells, free floor, free floor, free floor.
    occupied = np.zeros((5, 7), dtype=bool)
    occupied[1] = True
    free = np.zeros((5, 7), dtype=bool)
    free[2:] = True
    truth = Truth(occupied, free)
    score = np.full((5, 7), 0.2)
    observed = np.ones((5, 7), dtype=bool)
    score[1, :2] = 0.9  # the wall found at its left end...
    score[1, 2] = 0.6  # ... not called at the margin itself (found anyway: beside a called cell)
    score[2, 3] = 0.61  # just above the margin, a cell off the wall: found within the tolerance
    score[4, 6] = 0.95  # a wall invented in open floor
    observed[4, 0], score[4, 0] = False, 0.99  # never observed: not called whatever its score
    want = np.empty((5, 7, 3), dtype=np.uint8)
    want[0], want[1], want[2:] = OUTSIDE_RGB, MISSED_RGB, FREE_RGB
    want[1, :5] = TRUE_WALL_RGB  # walls within a cell of a called cell are not missed
    want[1, :2] = want[2, 3] = FOUND_RGB
    want[4, 6] = FALSE_RGB
    np.testing.assert_array_equal(difference_rgb(score, observed, truth), want[::-1])  # top row first
    assert (difference_rgb(score, observed, truth, margin=0.35)[::-1][2, 3] == FREE_RGB).all()


def _cells(mask: np.ndarray) -> set[tuple[int, int]]:
    return {(int(r), int(c)) for r, c in zip(*np.nonzero(mask), strict=True)}


def test_truth_from_a_map_takes_its_thresholds_strictly_and_its_negate_either_way(tmp_path):
    occ = np.array([[0.65, 0.66, 0.2, 0.19], [0.9, 0.5, 0.1, 1.0], [0.0, 0.7, 0.3, 0.05]])  # row 0 at the bottom
    (tmp_path / "n1.pgm").write_bytes(encode_pgm(occ))  # brightness = P(occ): negate 1
    (tmp_path / "n0.pgm").write_bytes(encode_pgm(1.0 - occ))  # brightness = P(free): negate 0
    map_grid = GridSpec(0.0, 0.0, 0.1, 3, 4)
    (tmp_path / "n1.yaml").write_bytes(map_yaml("n1.pgm", map_grid, occupied_thresh=0.65, free_thresh=0.2))
    (tmp_path / "n0.yaml").write_bytes(map_yaml("n0.pgm", map_grid, negate=0, occupied_thresh=0.6, free_thresh=0.25))
    wider = GridSpec(-0.1, -0.1, 0.1, 5, 6)  # one cell more than the map on every side: neither there
    occupied = np.zeros(wider.shape, dtype=bool)
    free = np.zeros(wider.shape, dtype=bool)
    occupied[1:4, 1:5] = occ > 0.65
    free[1:4, 1:5] = occ < 0.2
    exact = truth_from_map(tmp_path / "n1.yaml", wider)
    np.testing.assert_array_equal(exact.occupied, occupied)  # 0.65 itself is not occupied, 0.66 is
    np.testing.assert_array_equal(exact.free, free)  # 0.2 itself is not free, 0.19 is
    occupied[1:4, 1:5], free[1:4, 1:5] = occ > 0.6, occ < 0.25
    negated = truth_from_map(tmp_path / "n0.yaml", wider)
    np.testing.assert_array_equal(negated.occupied, occupied)
    np.testing.assert_array_equal(negated.free, free)


def test_within_sight_casts_each_cone_as_rays_spread_evenly_across_it():
    from gridmap.evaluate import within_sight

    room = parse_world(ROOM)
    one = lambda v: np.array([v])  # noqa: E731
    for x, y, facing, half, face in [(1.5, 1.0, 0.0, 30.0, "right"), (1.0, 0.5, 60.0, 10.0, "top")]:
        seen = within_sight(room, GRID, one(x), one(y), one(math.radians(facing)), one(math.radians(half)), one(5.0))
        want = set()
        for a in np.radians(facing + half * np.linspace(-1, 1, 17)):  # 17 rays, edge to edge
            # Where the ray meets the inside face (x = 2.9 or y = 1.9), then 1 mm on.
            reach = (2.9 - x) / math.cos(a) if face == "right" else (1.9 - y) / math.sin(a)
            px, py = x + (reach + 1e-3) * math.cos(a), y + (reach + 1e-3) * math.sin(a)
            want.add((math.floor((py + 0.5) / 0.1), math.floor((px + 0.5) / 0.1)))
        assert _cells(seen) == want and len(want) >= 7
    # Rays that land more than a cell apart: one seen cell each, 17 to a cone.
    far = within_sight(room, GRID, one(0.2), one(1.0), one(0.0), one(math.radians(18)), one(5.0))
    assert far.sum() == 17


def test_within_sight_keeps_hits_on_the_grids_edge_cells_and_drops_those_past_them():
    from gridmap.evaluate import within_sight

    room = parse_world(ROOM)
    four = lambda v: np.full(4, v)  # noqa: E731
    facing = np.radians([0.0, 90.0, 180.0, 270.0])  # one ray each to the four inside faces
    cast = lambda grid: within_sight(room, grid, four(1.55), four(1.05), facing, four(0.0), four(5.0))  # noqa: E731
    # Faces at x = 0.1, 2.9 and y = 0.1, 1.9: on a grid from 0 to 3 x 2 m they fall in its edge cells...
    assert _cells(cast(GridSpec(0.0, 0.0, 0.1, 20, 30))) == {(10, 29), (19, 15), (10, 0), (0, 15)}
    # ... and on one from 0.1 to 2.9 x 1.9 m just past them, on every side.
    assert not cast(GridSpec(0.1, 0.1, 0.1, 18, 28)).any()


def test_within_sight_reaches_exactly_the_max_range_and_reads_every_reading():
    from gridmap.evaluate import within_sight

    room = parse_world(ROOM)
    grid = GridSpec(0.0, 0.0, 0.1, 20, 30)
    two = lambda a, b: np.array([a, b])  # noqa: E731
    distance = float(room.raycast(np.array([0.9, 1.0]), np.array([[1.0, 0.0]]))[0][0])  # to the right face
    # The first reading sees nothing (too short); the second reaches the face at exactly its max range.
    seen = within_sight(room, grid, two(1.5, 0.9), two(1.0, 1.0), two(0.0, 0.0), two(0.0, 0.0), two(1.0, distance))
    assert _cells(seen) == {(10, 29)}
    short = within_sight(room, grid, two(0.9, 0.9), two(1.0, 1.0), two(0.0, 0.0), two(0.0, 0.0), two(1.0, 1.0) * 1.99)
    assert not short.any()


def test_the_summary_line_of_metrics_reads_as_documented():
    from gridmap.evaluate.metrics import format_metrics

    values = {
        "auc": 0.91234,
        "f1": 0.5,
        "precision": 0.25,
        "recall": 1.0,
        "f1_strict": 0.375,
        "free_accuracy": 0.9,
        "free_outside": 0.02,
        "coverage": 0.75,
        "brier": 0.0625,
        "map_score": -12.6,
        "speckle": 0.125,
        "continuity": 0.5,
    }
    assert format_metrics(values) == (
        "AUC 0.912, F1 0.500 (P 0.250 R 1.000; exact 0.375), free 0.900, free outside 0.020, coverage 0.750, "
        "Brier 0.062, map score -13 bits, speckle 0.12/m2, continuity 0.500"
    )
    unknown = {**values, "f1_strict": math.nan, "continuity": None}  # undefined metrics read n/a
    assert "exact n/a" in format_metrics(unknown) and format_metrics(unknown).endswith("continuity n/a")


def test_evaluate_finds_maps_and_their_recordings_or_says_why_not(small_recording, tmp_path):
    import shutil

    (tmp_path / "empty").mkdir()
    run = lambda *a: CliRunner().invoke(main, [str(x) for x in a])  # noqa: E731
    assert "no maps (*.json manifests or *.yaml) in folder" in run("evaluate", tmp_path / "empty").output
    assert "map not found" in run("evaluate", tmp_path / "none.json").output
    moved = tmp_path / "rec" / "small.mcap"
    moved.parent.mkdir()
    shutil.copy(small_recording, moved)
    assert run("compute", moved, "-o", tmp_path / "maps").exit_code == 0
    found = run("evaluate", tmp_path / "maps")  # a folder: every manifest in it, truth from the recording
    assert found.exit_code == 0 and "small" in found.output, found.output
    moved.unlink()  # the recording is gone: the truth has to be given
    gone = run("evaluate", tmp_path / "maps" / "small.json")
    assert gone.exit_code == 1 and "no ground truth (its recording has no world, or is not here)" in gone.output
    given = run("evaluate", tmp_path / "maps" / "small.json", "--world", "default")
    assert given.exit_code == 0, given.output


def _row(pattern: str) -> np.ndarray:
    return np.array([[c == "#" for c in pattern]])


@pytest.mark.parametrize(
    "pattern, kept",
    [
        ("..###..", "..###.."),  # three in a row: a run
        ("..##...", "......."),  # two: not yet
        ("#.#.#..", "#.#.#.."),  # one-cell gaps are bridged
        ("#..#..#", "......."),  # two-cell gaps are not
    ],
)
def test_runs_are_three_cells_with_one_cell_gaps_bridged(pattern, kept):
    from gridmap.evaluate.metrics import runs

    np.testing.assert_array_equal(runs(_row(pattern)), _row(kept))


@pytest.mark.parametrize("pattern, kept", [("#.#.#..", "#.#.#.."), ("#..#..#", ".......")])
def test_runs_bridge_one_cell_gaps_down_a_column_as_along_a_row(pattern, kept):
    from gridmap.evaluate.metrics import runs

    np.testing.assert_array_equal(runs(_row(pattern).T), _row(kept).T)


def test_diagonal_runs_count_and_runs_never_add_cells():
    from gridmap.evaluate.metrics import runs

    diagonal = np.eye(4, dtype=bool)
    np.testing.assert_array_equal(runs(diagonal), diagonal)
    lone = np.zeros((5, 5), dtype=bool)
    lone[2, 2] = True
    assert not runs(lone).any() and not runs(np.zeros((3, 3), dtype=bool)).any()


def test_cells_exactly_at_the_margin_are_not_called(truth):
    score = np.where(truth.occupied, 0.6, 0.4)  # exactly 0.5 + margin and 0.5 - margin
    values = metrics(score, np.ones(GRID.shape, dtype=bool), truth, margin=0.1)
    assert values["precision"] == 0.0 and values["free_accuracy"] == 0.0
    assert metrics(score + 1e-9, np.ones(GRID.shape, dtype=bool), truth)["precision"] == 1.0


def test_f1_is_the_harmonic_mean_even_when_both_are_small():
    from gridmap.evaluate.metrics import _f1

    assert _f1(0.25, 0.25) == pytest.approx(0.25)
    assert _f1(0.0, 0.0) == 0.0 and math.isnan(_f1(0.5, math.nan))


def test_speckle_is_per_square_metre_at_the_grid_resolution(truth):
    score = np.where(truth.occupied, 1.0, 0.0)
    score[10, 10] = 1.0  # one lone cell inside the room
    seen = np.ones(GRID.shape, dtype=bool)
    at_default = metrics(score, seen, truth)["speckle"]
    assert at_default == pytest.approx(1 / (truth.free.sum() * 0.1**2))
    assert metrics(score, seen, truth, resolution=0.2)["speckle"] == pytest.approx(at_default / 4)


def test_every_metric_of_a_perfect_map_and_of_a_blank_one(truth):
    score, seen = perfect(truth)
    m = metrics(score, seen, truth)
    assert m["f1_strict"] == 1.0 and m["continuity"] == 1.0 and m["speckle"] == 0.0
    assert m["wall_distance_mean"] == 0.0 and m["wall_distance_p95"] == 0.0 and m["map_score_per_cell"] == 1.0
    blank = metrics(np.full(GRID.shape, 0.5), seen, truth)  # seen everywhere, sure of nothing
    assert blank["precision"] == 0.0 and blank["recall"] == 0.0 and blank["f1_strict"] == 0.0
    assert blank["free_accuracy"] == 0.0 and blank["continuity"] == 0.0 and blank["speckle"] == 0.0
    assert blank["brier"] == 0.25 and blank["map_score_per_cell"] == 0.0 and blank["coverage"] == 1.0
    assert math.isnan(blank["wall_distance_mean"]) and math.isnan(blank["wall_distance_p95"])
    wrong = metrics(1.0 - score, seen, truth)  # sure of everything, all of it wrong
    assert wrong["free_accuracy"] == 0.0 and wrong["brier"] == 1.0 and wrong["f1_strict"] == 0.0
    assert wrong["map_score_per_cell"] < -10  # each certain wrong cell costs many bits
    clipped = metrics(np.where(truth.occupied, 1.5, -0.5), seen, truth)  # scores past [0, 1] count as 1 and 0
    assert clipped["map_score_per_cell"] == 1.0


def test_exact_f1_sees_what_the_tolerance_forgives(truth):
    score, seen = perfect(truth)
    shifted = metrics(np.roll(score, 1, axis=1), seen, truth)
    assert shifted["f1"] == 1.0 and 0.5 < shifted["f1_strict"] < 0.9  # thick walls: part lands one cell off


def test_wall_distances_are_those_of_the_called_cells(truth):
    from gridmap.cells.kernels import distance_to

    score = np.where(truth.occupied, 1.0, 0.0)
    row = 10
    wall = np.flatnonzero(truth.occupied[row])[0]
    score[row, wall + 1 : wall + 13] = 1.0  # a line of cells walking away from the wall
    called = score > 0.6
    distances = distance_to(truth.occupied)[called]
    m = metrics(score, np.ones(GRID.shape, dtype=bool), truth)
    assert m["wall_distance_mean"] == pytest.approx(distances.mean())
    assert m["wall_distance_p95"] == pytest.approx(np.percentile(distances, 95))
    assert distances.max() >= 4 and len(set(distances.tolist())) >= 4 and m["precision"] < 1.0


def test_the_95th_percentile_of_wall_distance_interpolates_between_called_cells(truth):
    score = np.zeros(GRID.shape)
    score[6:15, 15] = 1.0  # up from the lower wall's face: 1, 2, ... 9 cells from it
    m = metrics(score, np.ones(GRID.shape, dtype=bool), truth)
    assert m["wall_distance_mean"] == pytest.approx(5.0)
    assert m["wall_distance_p95"] == pytest.approx(1 + 0.95 * 8)  # linear between the 8th and 9th of 9


def test_a_truth_without_walls_or_free_cells_leaves_those_metrics_undefined_quietly():
    shape = (6, 6)
    score = np.full(shape, 0.2)
    score[2, 2:4] = 0.9
    seen = np.ones(shape, dtype=bool)
    none = np.zeros(shape, dtype=bool)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a user would see each numpy warning on stderr
        open_floor = metrics(score, seen, Truth(occupied=none, free=seen))
        unlabelled = metrics(score, seen, Truth(occupied=none, free=none))
    for name in ("recall", "f1", "f1_strict", "continuity", "wall_distance_mean", "wall_distance_p95"):
        assert math.isnan(open_floor[name]), name
    assert open_floor["precision"] == 0.0 and open_floor["free_accuracy"] == pytest.approx(34 / 36)
    assert open_floor["speckle"] == pytest.approx(1 / (36 * 0.1**2))
    for name in ("auc", "free_accuracy", "coverage", "brier", "map_score_per_cell", "speckle"):
        assert math.isnan(unlabelled[name]), name
    assert unlabelled["map_score"] == 0.0


def test_the_map_score_is_martin_and_moravecs_match(truth):
    score = np.full(GRID.shape, 0.8)
    m = metrics(score, np.ones(GRID.shape, dtype=bool), truth)
    occupied, free = int(truth.occupied.sum()), int(truth.free.sum())
    want = occupied * (1 + math.log2(0.8)) + free * (1 + math.log2(0.2))
    assert m["map_score"] == pytest.approx(want) and m["map_score_per_cell"] == pytest.approx(want / (occupied + free))


def test_auc_needs_both_kinds_of_cell():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # undefined, and said so without a division by zero
        assert math.isnan(roc_auc(np.array([0.2, 0.9]), np.array([True, True])))
        assert math.isnan(roc_auc(np.array([0.2, 0.9]), np.array([False, False])))


@pytest.mark.parametrize(
    "cells, speckle",
    [
        ([(10, 10), (10, 11)], 1),  # two cells in the open: one speck
        ([(10, 10), (10, 11), (10, 12)], 0),  # three: a wall the map believes in, not a speck
        ([(6, 12), (7, 12)], 0),  # two cells, one within a cell of a true wall: not a speck
    ],
)
def test_specks_are_small_blobs_away_from_walls(truth, cells, speckle):
    score = np.where(truth.occupied, 1.0, 0.0)
    score[:6, 9:16] = 0.0  # a stretch of the lower wall (rows 4 and 5) the map missed
    for r, c in cells:
        score[r, c] = 1.0
    m = metrics(score, np.ones(GRID.shape, dtype=bool), truth)
    assert m["speckle"] * truth.free.sum() * 0.1**2 == pytest.approx(speckle)


def test_grow_dilates_by_whole_cells_without_wrapping_round():
    from gridmap.evaluate.truth import grow

    mask = np.zeros((5, 7), dtype=bool)
    mask[0, 0] = mask[4, 6] = True  # corners: nothing may wrap to the far side
    rows, cols = np.indices(mask.shape)
    chebyshev = np.minimum(np.maximum(rows, cols), np.maximum(4 - rows, 6 - cols))
    manhattan = np.minimum(rows + cols, (4 - rows) + (6 - cols))
    for cells in (0, 1, 2):
        np.testing.assert_array_equal(grow(mask, cells), chebyshev <= cells)
        np.testing.assert_array_equal(grow(mask, cells, diagonal=False), manhattan <= cells)
    assert grow(mask, 2) is not mask and mask.sum() == 2  # the mask itself is left as it was


# Thin walls (thinner than a cell) around a room away from the origin: the flood fill that tells
# indoors from outdoors must not leak through a one-cell wall, nor round a diagonal one.
THIN = 0.04
SQUARE_ROOM = (  # its walls down the middle of a row or column of cells: each one cell wide
    "walls: [{from: [-5.95, -3.95], to: [-2.05, -3.95]}, {from: [-2.05, -3.95], to: [-2.05, -1.05]}, "
    "{from: [-2.05, -1.05], to: [-5.95, -1.05]}, {from: [-5.95, -1.05], to: [-5.95, -3.95]}]\n"
    f"wall_thickness: {THIN}"
)
DIAMOND_ROOM = (
    "walls: [{from: [-4, -5], to: [-2, -3]}, {from: [-2, -3], to: [-4, -1]}, "
    "{from: [-4, -1], to: [-6, -3]}, {from: [-6, -3], to: [-4, -5]}]\n"
    f"wall_thickness: {THIN}"
)


@pytest.mark.parametrize("room", [SQUARE_ROOM, DIAMOND_ROOM], ids=["square", "diamond"])
def test_truth_holds_a_room_of_thin_walls_indoors_on_any_window_of_it(room):
    world = parse_world(room)
    whole = GridSpec(-7.0, -6.0, 0.1, 60, 60)
    truth = truth_from_world(world, whole)
    x, y = whole.cell_centres()
    assert truth.free[(np.abs(x + 4) < 0.5) & (np.abs(y + 3) < 0.5)].all()
    assert not truth.free[(x < -6.3) | (y > -0.7)].any()
    # A window of the map, inside the room or across its walls, knows the same of each cell.
    for rows, cols in [(np.s_[25:40], np.s_[25:40]), (np.s_[12:30], np.s_[8:22]), (np.s_[30:55], np.s_[35:52])]:
        window = GridSpec(
            whole.origin_x + cols.start * 0.1,
            whole.origin_y + rows.start * 0.1,
            0.1,
            rows.stop - rows.start,
            cols.stop - cols.start,
        )
        part = truth_from_world(world, window)
        assert np.array_equal(part.free, truth.free[rows, cols])
        assert np.array_equal(part.occupied, truth.occupied[rows, cols])


def test_wall_surface_is_the_wall_cells_beside_free_ones_across_an_edge_not_a_corner():
    free = np.zeros((5, 5), dtype=bool)
    free[2, 2] = True
    occupied = ~free
    surface = Truth(occupied, free).surface()
    expected = np.zeros((5, 5), dtype=bool)
    expected[[1, 3, 2, 2], [2, 2, 1, 3]] = True
    assert np.array_equal(surface, expected)


@pytest.mark.parametrize(
    "model, fuse",
    [(name, fuse) for name, spec in THEORIES.items() for fuse in spec.fusions],
)
def test_compute_and_evaluate_give_one_score_per_map(small_recording, tmp_path, model, fuse):
    out = tmp_path / "maps"
    made = CliRunner().invoke(
        main, ["compute", str(small_recording), "-o", str(out), "--model", model, "--fuse", fuse, "--evaluate"]
    )
    assert made.exit_code == 0, made.output
    manifest = json.loads((out / "small.json").read_text())["metrics"]
    read = json.loads(CliRunner().invoke(main, ["evaluate", str(out), "--format", "json"]).output)[0]
    for key in ("auc", "f1", "precision", "recall", "brier", "map_score_per_cell", "free_accuracy", "coverage"):
        mine, theirs = manifest[key], read[key]
        assert (mine is None or math.isnan(mine)) if theirs is None else round(mine, 3) == round(theirs, 3), key


def test_the_difference_picture_carries_its_legend_below_the_map(small_recording, tmp_path):
    from PIL import Image

    from gridmap.evaluate.difference import LEGEND
    from gridmap.io.png import scale_for

    assert CliRunner().invoke(main, ["compute", str(small_recording), "-o", str(tmp_path), "--evaluate"]).exit_code == 0
    grid = json.loads((tmp_path / "small.json").read_text())["grid"]
    picture = np.asarray(Image.open(tmp_path / "small.diff.png").convert("RGB"))
    factor = scale_for((grid["rows"], grid["cols"]))
    map_rows = grid["rows"] * factor
    assert picture.shape[0] > map_rows + 20  # a legend strip under the map
    strip = {tuple(c) for c in picture[map_rows:].reshape(-1, 3).tolist()}
    assert all(colour in strip for colour, _ in LEGEND)  # every colour has its swatch


def test_free_outside_is_the_share_of_free_calls_beyond_the_building():
    # A 1 x 8 strip: a wall at column 5, indoors to its left, outside to its right.
    occupied = np.zeros((1, 8), dtype=bool)
    occupied[0, 5] = True
    free = np.zeros((1, 8), dtype=bool)
    free[0, :5] = True
    truth = Truth(occupied, free)
    score = np.array([[0.1, 0.1, 0.1, 0.1, 0.5, 0.9, 0.1, 0.5]])  # one outside cell called free, one unsure
    values = metrics(score, np.ones((1, 8), dtype=bool), truth)
    assert values["free_outside"] == pytest.approx(1 / 5)  # 4 free calls indoors, 1 outside
    none_free = metrics(np.full((1, 8), 0.9), np.ones((1, 8), dtype=bool), truth)
    assert math.isnan(none_free["free_outside"])
