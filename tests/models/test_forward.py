"""The forward model: its search never loses posterior, finds the best map of a tiny grid, keeps
a wall that grazing readings miss and a door that some readings see through."""

from __future__ import annotations

import itertools
import json
import math
import time

import numpy as np
import pytest
from click.testing import CliRunner

from gridmap.cli import main
from gridmap.engine import ReadingPolicy, build_map, prepare
from gridmap.grid import GridSpec
from gridmap.models.forward import Mixture, cone_lists
from gridmap.models.registry import build_model
from tests.helpers import readings


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def forward_map(rd, grid, **values):
    prepared, counts = prepare(rd, ReadingPolicy("use"))
    return build_model("forward", values=values).map(prepared, grid, counts=counts)


def called(result, margin=0.1):
    return result.observed & (result.layers["occ"] > 0.5 + margin)


def log_posterior(occupied, lists, z, is_max, inv_m, prior, mixture, band):
    """The model's log-posterior of one map, written out plainly (cell by cell, reading by reading)."""
    total = float(np.where(occupied, np.log(prior), np.log1p(-prior))[lists.observed].sum())
    for i in range(len(z)):
        lo, hi = lists.r_ptr[i], lists.r_ptr[i + 1]
        cells = [(lists.r_rho[k], lists.r_cell[k], lists.r_bin[k]) for k in range(lo, hi)]
        hits = [(rho, b) for rho, c, b in cells if occupied[c]]
        if hits:
            d, b = hits[0]
            k = sum(1 for rho, _ in hits if rho <= d + band)
            silent = (1 - mixture.q[b]) ** k
        else:
            d, silent = math.inf, 1.0
        if is_max[i]:
            total += math.log((1 - mixture.w_short) * silent)
        else:
            echo = 0.0
            if hits:
                e = (z[i] - d) / mixture.sigma
                echo = (
                    (1 - mixture.w_short)
                    * (1 - silent)
                    * math.exp(-0.5 * e * e)
                    / (mixture.sigma * math.sqrt(2 * math.pi))
                )
            total += math.log(echo + mixture.w_short * inv_m[i])
    return total


def tiny_scene():
    """A 3 x 5 grid of 0.2 m cells; a wall on the top row, seen by echoes and one max-range reading."""
    grid = GridSpec(0.0, 0.0, 0.2, 3, 5)
    rd = readings(
        x=[0.3, 0.5, 0.7, 0.1, 0.9, 0.5],
        y=[-0.6, -0.6, -0.6, -0.6, -0.6, -0.6],
        theta=[math.pi / 2] * 6,
        range=[1.05, 1.1, 1.05, 3.0, 0.65, 1.1],
        fov=[0.3] * 6,
        max_range=[3.0] * 6,
        scan=list(range(6)),
    )
    return grid, rd


@pytest.mark.parametrize("line", [0.0, 0.4])
def test_the_search_finds_the_best_map_of_a_tiny_grid(line):
    from gridmap.models.forward import lines

    grid, rd = tiny_scene()
    values = {"learn": 0, "inverse": 0.0, "iterations": 50, "line": line}
    result = forward_map(rd, grid, **values)
    prepared, _ = prepare(rd, ReadingPolicy("use"))
    options = build_model("forward", values=values).options
    is_max = prepared.r >= prepared.max_range
    reach = np.where(is_max, prepared.max_range, np.minimum(prepared.r + options.window, prepared.max_range))
    lists = cone_lists(prepared.x, prepared.y, prepared.theta, prepared.half, reach, grid)
    mixture = Mixture((options.q,) * 3, options.w_short, options.sigma)
    prior = np.full(grid.size, options.prior)

    def score(occupied):
        plain = log_posterior(
            occupied, lists, prepared.r, is_max, 1 / prepared.max_range, prior, mixture, options.surface
        )
        return plain + line * lines(occupied.reshape(grid.shape))  # each three in a row gains `line`

    observed = np.flatnonzero(lists.observed)
    best, best_map = -math.inf, None
    for states in itertools.product((False, True), repeat=len(observed)):
        occupied = np.zeros(grid.size, dtype=bool)
        occupied[observed] = states
        value = score(occupied)
        if value > best:
            best, best_map = value, occupied
    found = (result.layers["llr"].ravel() > 0) & lists.observed
    assert best_map is not None and found.any()
    assert np.array_equal(found, best_map)
    assert result.details["log_posterior"][-1] == pytest.approx(best, abs=1e-3)


@pytest.mark.parametrize("values", [{}, {"line": 0.3}, {"learn": 0}, {"inverse": 0.0}])
def test_every_iteration_raises_the_log_posterior(bundled, values):
    from gridmap.inputs.extract import extract_readings

    rd = extract_readings(bundled).readings
    prepared, counts = prepare(rd[:2400], ReadingPolicy("use"))
    result = build_map(prepared, None, build_model("forward", values=values), counts=counts)
    history = result.details["log_posterior"]
    assert len(history) >= 3
    assert all(b >= a - 1e-6 * abs(a) for a, b in zip(history, history[1:], strict=False))


def wall_scene(door: bool):
    """A wall along y = 2 m, 4 m long. Sonars 1 m below look straight at it; with ``door`` a 0.8 m gap
    at x = 1.6 .. 2.4 m shows the room behind (echoes at 2.8 m). Other sonars look along the wall
    at a slant and lose their echo (max range), as a grazing wall does."""
    xs, ys, th, r = [], [], [], []
    for x in np.arange(0.2, 4.0, 0.1):
        through = door and 1.7 <= x <= 2.3
        xs.append(x)
        ys.append(1.0)
        th.append(math.pi / 2)
        r.append(1.8 if through else 1.0)
    for x in np.arange(0.0, 3.0, 0.25):
        xs.append(x)
        ys.append(1.75)
        th.append(0.12)
        r.append(3.0)
    n = len(xs)
    return readings(x=xs, y=ys, theta=th, range=r, fov=[0.44] * n, max_range=[3.0] * n, scan=list(range(n)))


def wall_coverage(grid, called_cells, x0, x1, y=2.0):
    """Share of the wall's columns from x0 to x1 with a called cell at the wall (either row the
    surface touches), within one column, as the metrics' one-cell tolerance counts it."""
    near = called_cells[:, :-2] | called_cells[:, 1:-1] | called_cells[:, 2:]
    near = np.pad(near, ((0, 0), (1, 1)))
    rows = [int(math.floor((y - grid.origin_y) / grid.resolution)) + k for k in (-1, 0)]
    at_wall = near[rows].any(axis=0)
    cols = np.arange(grid.cols)
    centres = grid.origin_x + (cols + 0.5) * grid.resolution
    span = (centres >= x0) & (centres <= x1)
    return float(at_wall[span].mean())


def test_a_wall_that_grazing_readings_miss_stays_a_wall():
    grid = GridSpec(-1.0, 0.0, 0.1, 40, 60)
    rd = wall_scene(door=False)
    # With the model's parameters as given: the scene is too clean to learn them from (every
    # echo returns, so EM would find q = 1 and need one cell per reading).
    forward = forward_map(rd, grid, learn=0)
    assert wall_coverage(grid, called(forward), 0.8, 3.6) > 0.9
    # The inverse model, max-range readings used, lets the slanted readings erase the wall.
    prepared, counts = prepare(rd, ReadingPolicy("use"))
    p1 = build_map(prepared, grid, build_model("p1"), counts=counts)
    assert wall_coverage(grid, called(p1), 0.8, 3.6) < 0.6


def test_an_open_door_stays_open():
    grid = GridSpec(-1.0, 0.0, 0.1, 40, 60)
    forward = forward_map(wall_scene(door=True), grid, learn=0)
    found = called(forward)
    assert wall_coverage(grid, found, 1.85, 2.15) == 0.0
    assert wall_coverage(grid, found, 0.8, 1.3) > 0.9 and wall_coverage(grid, found, 2.7, 3.6) > 0.9


def test_compute_forward_writes_its_layers_and_reads_back(bundled, tmp_path):
    result = run("compute", bundled, "--model", "forward", "--evaluate", "-o", tmp_path)
    assert result.exit_code == 0, result.output
    stem = tmp_path / "tour-default-seed0"
    for suffix in (".occ.pgm", ".llr.pgm", ".yaml", ".png", ".json"):
        assert stem.with_name(stem.name + suffix).is_file(), suffix
    manifest = json.loads(stem.with_suffix(".json").read_text())
    assert manifest["model"] == "forward" and manifest["max_range"] == "use"
    history = manifest["search"]["log_posterior"]
    assert history == sorted(history)
    assert manifest["metrics"]["f1"] > 0.9
    back = run("evaluate", stem.with_suffix(".yaml"))
    assert back.exit_code == 0, back.output
    assert "forward/map" in back.output


def test_run_refuses_the_forward_model(tmp_path):
    result = run("run", "--steps", "3", "--model", "forward", "-o", tmp_path)
    assert result.exit_code != 0
    assert "gridmap compute --model forward" in result.output
    assert "Traceback" not in result.output


def test_em_recovers_the_sensor_model_that_made_the_readings():
    """Readings drawn from the forward model itself, the map held at the truth: EM settles on the
    share of random echoes, the range noise and the q of the incidence bin that made them."""
    from gridmap.models.forward import Search

    rng = np.random.default_rng(7)
    grid = GridSpec(0.0, 0.0, 0.1, 5, 30)
    n, max_range = 12000, 3.0
    x, y, theta, half = np.full(n, 0.05), np.full(n, 0.25), np.zeros(n), np.full(n, math.radians(4))
    theta[-1] = math.pi  # the last reading faces away: no occupied cell in its cone
    lists = cone_lists(x, y, theta, half, np.full(n, max_range), grid)
    occ = np.zeros(grid.shape, dtype=np.uint8)
    occ[:, 20] = 1  # a wall 2 m ahead, across the cone
    z, is_max = np.zeros(n), np.zeros(n, dtype=np.uint8)
    band = build_model("forward").options.surface
    search = Search(lists, z, is_max, np.full(n, 1 / max_range), occ.ravel(), Mixture((0.5,) * 3, 0.3, 0.4),
                    np.full(grid.size, 0.5), grid.shape, band)  # fmt: skip
    assert (search.k1[:-1] > 0).all() and search.k1[-1] == 0
    d = lists.r_rho[np.minimum(search.f1, len(lists.r_rho) - 1)]
    b = int(lists.r_bin[search.f1[0]])
    w_short, sigma, q = 0.2, 0.25, 0.35
    short = rng.random(n) < w_short
    short[-1] = False
    echo = rng.random(n) < 1 - (1 - q) ** search.k1
    z[:] = np.where(short, rng.uniform(0, max_range, n), np.where(echo, d + sigma * rng.standard_normal(n), max_range))
    is_max[:] = ~short & ~echo
    for _ in range(30):
        search.learn(floor_sigma=0.01)
    learnt = search.mixture
    # Each step leaves the readings' likelihoods those of the new sensor model, as a fresh search has them.
    fresh = Search(lists, z, is_max, np.full(n, 1 / max_range), occ.ravel(), learnt, np.full(grid.size, 0.5),
                   grid.shape, band)  # fmt: skip
    np.testing.assert_allclose(search.cur, fresh.cur, rtol=1e-12)
    assert learnt.w_short == pytest.approx(w_short, abs=0.01)
    assert learnt.sigma == pytest.approx(sigma, rel=0.03)
    assert learnt.q[b] == pytest.approx(q, abs=0.015)
    assert [learnt.q[k] for k in range(3) if k != b] == [0.5, 0.5]  # bins no reading fell in keep their q


@pytest.mark.parametrize(
    "pattern, count",
    [
        (["####"], 2),  # along a row: two threes in four
        (["#", "#", "#"], 1),  # down a column
        (["#..", ".#.", "..#"], 1),  # a diagonal
        (["..#", ".#.", "#.."], 1),  # the other diagonal
        (["###", "###", "###"], 3 + 3 + 1 + 1),  # rows, columns, both diagonals
        (["##.", "..#"], 0),
    ],
)
def test_lines_counts_threes_in_a_row_every_way(pattern, count):
    from gridmap.models.forward import lines

    assert lines(np.array([[c == "#" for c in row] for row in pattern])) == count


def test_best_q_is_the_closed_form_where_there_is_one_and_keeps_q_where_nothing_tells():
    from gridmap.models.forward import _best_q

    one = np.ones(3, dtype=np.int64)
    # One cell per cone: maximise W log q + S log(1 - q), so q = W / (W + S).
    assert _best_q(np.full(3, 1.0), one, np.ones(7, dtype=np.int64), 0.5) == pytest.approx(0.3, abs=1e-12)
    assert _best_q(np.array([0.5, 0.25]), one[:2], one[:1], 0.5) == pytest.approx(0.75 / 1.75, abs=1e-12)
    # Echoes and no silence: as sure as q may be; a little weight is still evidence.
    assert _best_q(np.array([0.5]), one[:1], one[:0], 0.5) == pytest.approx(1 - 1e-9)
    # No echo with weight (none, or none the search believes): q stays where it was.
    assert _best_q(np.zeros(0), one[:0], one, 0.4) == 0.4
    assert _best_q(np.zeros(2), one[:2], one, 0.4) == 0.4


def _scattered_readings(n=7):
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-0.5, 2.5, n), rng.uniform(-0.5, 1.5, n)  # some sensors off the grid
    theta, half = rng.uniform(-math.pi, math.pi, n), rng.uniform(0.05, 0.6, n)
    x[0], y[0], theta[0] = 1.0, 0.05, 0.0  # the first cone along the grid's bottom row
    return x, y, theta, half, rng.uniform(0.8, 2.0, n)


def test_cone_lists_hold_each_cones_cells_by_distance_and_each_cells_readings():
    from gridmap.models.forward import BINS, LIST_BUFFER

    grid = GridSpec(0.0, 0.0, 0.1, 12, 22)
    x, y, theta, half, reach = _scattered_readings()
    lists = cone_lists(x, y, theta, half, reach, grid)
    cx, cy = grid.cell_centres()
    for c in range(grid.size):  # each cell's readings in reading order: the same sums on every machine
        assert (np.diff(lists.c_read[lists.c_ptr[c] : lists.c_ptr[c + 1]]) > 0).all()
    for i in range(len(x)):
        dx, dy = cx.ravel() - x[i], cy.ravel() - y[i]
        rho = np.hypot(dx, dy)
        phi = np.abs((np.arctan2(dy, dx) - theta[i] + np.pi) % (2 * np.pi) - np.pi)
        inside = np.flatnonzero((phi <= half[i]) & (rho <= reach[i]))  # the reference's cone
        want = inside[np.lexsort((inside, rho[inside]))]
        got = slice(lists.r_ptr[i], lists.r_ptr[i + 1])
        np.testing.assert_array_equal(lists.r_cell[got], want)
        np.testing.assert_allclose(lists.r_rho[got], rho[want], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(lists.r_bin[got], np.searchsorted(BINS, phi[want] / half[i], side="right"))
    assert lists.r_ptr[-1] > 100 and LIST_BUFFER > lists.r_ptr[-1]
    for c in range(grid.size):
        where = lists.c_pos[lists.c_ptr[c] : lists.c_ptr[c + 1]]
        assert (lists.r_cell[where] == c).all()
        assert (
            np.searchsorted(lists.r_ptr, where, side="right") - 1 == lists.c_read[lists.c_ptr[c] : lists.c_ptr[c + 1]]
        ).all()
    np.testing.assert_array_equal(lists.observed, np.bincount(lists.r_cell, minlength=grid.size) > 0)


def test_cone_lists_built_over_many_kernel_calls_are_the_same_and_bounded(monkeypatch):
    import gridmap.models.forward as forward
    from gridmap.errors import ParameterError

    grid = GridSpec(0.0, 0.0, 0.1, 12, 22)
    cones = _scattered_readings()
    whole = cone_lists(*cones, grid)
    pairs = int(whole.r_ptr[-1])
    monkeypatch.setattr(forward, "LIST_BUFFER", 16)  # many calls, each a part of a cone
    monkeypatch.setattr(forward, "MAX_PAIRS", pairs)  # exactly at the bound: allowed
    parts = cone_lists(*cones, grid)
    for name in ("r_ptr", "r_cell", "r_rho", "r_bin", "c_ptr", "c_read", "c_pos"):
        np.testing.assert_array_equal(getattr(parts, name), getattr(whole, name), err_msg=name)
    monkeypatch.setattr(forward, "MAX_PAIRS", pairs - 1)
    with pytest.raises(ParameterError) as caught:
        cone_lists(*cones, grid)
    assert str(caught.value) == (
        f"the forward model would hold over {pairs - 1} (reading, cell) pairs; "
        "use a coarser --resolution or fewer readings"
    )


def test_the_search_settles_when_no_part_of_the_sensor_model_moves_by_1e6():
    from gridmap.models.forward import _settled

    base = Mixture((0.5, 0.6, 0.7), 0.1, 0.05)
    assert _settled(base, Mixture((0.5, 0.6, 0.7), 0.1, 0.05))
    assert _settled(base, Mixture((0.5, 0.6, 0.7 + 9e-7), 0.1 - 9e-7, 0.05 + 9e-7))
    for moved in (
        Mixture((0.5, 0.6 + 2e-6, 0.7), 0.1, 0.05),
        Mixture(base.q, 0.1 + 2e-6, 0.05),
        Mixture(base.q, 0.1, 0.04),
    ):
        assert not _settled(base, moved)


def test_misses_tell_of_their_clear_range_only():
    rd = readings(
        x=[0.55, 0.55, 2.05],
        y=[0.55, 0.55, 0.55],
        theta=[0.0, math.pi / 2, math.pi],
        range=[3.0, 3.0, 3.0],  # no echo at all
        fov=[0.3] * 3,
        max_range=[3.0] * 3,
        scan=[0, 1, 2],
    )
    grid = GridSpec(0.0, 0.0, 0.1, 40, 40)
    prepared, counts = prepare(rd, ReadingPolicy("clear", 1.0))
    result = build_model("forward").map(prepared, grid, counts=counts)
    cx, cy = grid.cell_centres()
    near = np.zeros(grid.shape, dtype=bool)
    for x, y in zip(rd.x, rd.y, strict=True):
        near |= np.hypot(cx - x, cy - y) <= 1.0 + 1e-9
    assert result.observed.any() and not (result.observed & ~near).any()
    assert (result.layers["occ"][result.observed] < 0.5).all()  # seen empty


def test_a_forward_map_counts_what_it_was_given_and_sweeps_as_often_as_asked():
    grid, rd = tiny_scene()
    prepared, counts = prepare(rd, ReadingPolicy("use"))
    model = build_model("forward", values={"iterations": 1, "learn": 0})
    seen = []
    started = time.perf_counter()
    result = model.map(prepared, grid, counts=counts, on_iteration=lambda k, lp: seen.append((k, round(lp, 3))))
    assert 0 < result.seconds <= time.perf_counter() - started  # the summary line's time
    assert result.counts is counts and seen == [(1, result.details["log_posterior"][-1])]
    assert result.details["iterations"] == 1 and len(result.details["log_posterior"]) == 2
    assert result.details["mixture"]["q"] == [0.5, 0.5, 0.5]  # one q per incidence bin
    assert vars(model.map(prepared, grid).counts) == vars(type(counts)(used=len(prepared)))


def test_a_capped_inverse_prior_of_zero_is_no_inverse_prior():
    grid, rd = tiny_scene()
    off = forward_map(rd, grid, inverse=0.0)
    capped = forward_map(rd, grid, inverse_cap=0.0)
    np.testing.assert_array_equal(off.layers["llr"], capped.layers["llr"])
    assert not np.array_equal(forward_map(rd, grid).layers["llr"], off.layers["llr"])  # the prior does count


def test_the_search_stops_when_settled_and_reports_what_it_learnt():
    from gridmap.models.forward import LLR_CLIP

    grid, rd = tiny_scene()
    result = forward_map(rd, grid)
    details = result.details
    assert 2 <= details["iterations"] < 40  # settled: no flip, the sensor model still
    assert all(round(v, 3) == v for v in details["log_posterior"])  # the manifest's three decimals
    assert details["mixture"]["sigma"] == grid.resolution / 4  # noise learnt down to its floor
    llr = result.layers["llr"]
    assert (result.layers["occ"][~result.observed] == 0.5).all() and (llr[~result.observed] == 0).all()
    assert (~result.observed).any()
    columns = ("x", "y", "theta", "range", "fov", "max_range")
    fourfold = readings(**{c: np.tile(getattr(rd, c), 4) for c in columns}, scan=np.arange(4 * len(rd.x)))
    llr = forward_map(fourfold, grid).layers["llr"]
    assert llr.max() == LLR_CLIP and llr.min() == -LLR_CLIP  # sure cells at the clip, both ways


def test_one_echo_is_enough_to_learn_from():
    grid = GridSpec(0.0, 0.0, 0.1, 6, 10)
    one = readings(x=[0.5], y=[-0.6], theta=[math.pi / 2], range=[1.15], fov=[0.3], max_range=[3.0], scan=[0])
    learnt = forward_map(one, grid, iterations=1).details["mixture"]
    assert learnt["w_short"] < 0.05  # from 0.1: the echo is explained by the wall it found
    assert learnt["sigma"] == grid.resolution / 4  # from 0.05: down to the floor, the echo sits on its cell


def test_the_manifest_tells_the_search_and_the_learnt_sensor_model_in_six_digits():
    grid, rd = tiny_scene()
    prepared, counts = prepare(rd, ReadingPolicy("use"))
    seen = []
    result = build_model("forward", values={"iterations": 3}).map(
        prepared, grid, counts=counts, on_iteration=lambda k, lp: seen.append((k, round(lp, 3)))
    )
    details = result.details
    assert seen == list(enumerate(details["log_posterior"][1:], start=1))  # each sweep's own figure
    assert set(details) == {"iterations", "log_posterior", "mixture", "pairs"}
    from gridmap.models.forward import mixture_details

    learnt = Mixture(tuple(details["mixture"]["q"]), details["mixture"]["w_short"], details["mixture"]["sigma"])
    assert details["mixture"] == mixture_details(learnt)
    assert mixture_details(Mixture((0.12345678, 0.5, 0.987654321), 0.0123456789, 0.0456789123)) == {
        "q": [0.123457, 0.5, 0.987654],
        "w_short": 0.012346,
        "sigma": 0.045679,
        "bins": "inner, middle, edge of the cone: bearing off the axis below 0.5, 0.85, 1 of half the aperture",
    }


def test_the_forward_model_learns_or_does_not():
    from gridmap.errors import ParameterError

    with pytest.raises(ParameterError) as caught:
        build_model("forward", values={"learn": 0.5})
    assert str(caught.value) == "forward/map: learn must be true or false; got '0.5'"
    for given, taken in ((0, False), (1, True), ("off", False), ("yes", True), (True, True)):
        assert build_model("forward", values={"learn": given}).options.learn is taken
    assert build_model("forward", values={"iterations": 12.0}).options.iterations == 12
    with pytest.raises(ParameterError, match="whole number"):
        build_model("forward", values={"iterations": 12.5})


SIGHT_GRID = GridSpec(0.0, 0.0, 0.1, 10, 10)


def _sight(occupied_cells, target, sensor=(0.05, 0.05), grid=SIGHT_GRID):
    """Whether one reading from ``sensor`` whose cone lists only ``target`` (row, col) sees it."""
    from gridmap.models.forward import grown_by_a_cell
    from gridmap.models.forward_search import seen_from_a_sensor

    occ = np.zeros(grid.shape, dtype=np.uint8)
    for row, col in occupied_cells:
        occ[row, col] = 1
    cell = target[0] * grid.cols + target[1]
    seen = seen_from_a_sensor(
        np.array([0, 1]),
        np.array([cell], dtype=np.int32),
        np.array([0.5]),
        np.array([sensor[0]]),
        np.array([sensor[1]]),
        np.array([5.0]),
        occ.ravel(),
        grown_by_a_cell(occ).ravel(),
        grid.rows,
        grid.cols,
        grid.origin_x,
        grid.origin_y,
        grid.resolution,
    )
    return bool(seen[cell])


def test_a_cell_is_seen_only_where_no_wall_stands_between_it_and_the_sensor():
    assert _sight([], (0, 8))
    assert _sight([(5, 5)], (0, 8))  # a wall off the line does not hide it
    assert not _sight([(0, 4)], (0, 8))  # a wall on the line does
    assert not _sight([(r, 4) for r in range(0, 10, 2)], (1, 8))  # nor can the line slip through a dotted wall
    assert not _sight([(4, 4)], (8, 8))  # diagonally
    assert not _sight([(0, 7)], (0, 8))  # right behind a wall cell
    assert _sight([(1, 8)], (0, 8))  # a wall cell beside it, off the line, does not hide it
    assert _sight([(0, 0)], (0, 8))  # the sensor's own cell does not hide what it sees
    assert _sight([], (0, 0))  # the sensor's own cell


def test_forward_calls_nothing_outside_the_building_free(bundled, tmp_path):
    """Grazing cones list cells behind walls and the prior leans free where nothing was explained;
    neither makes free space where no sensor could have seen."""
    result = run("compute", bundled, "--model", "forward", "--evaluate", "-o", tmp_path)
    assert result.exit_code == 0, result.output
    metrics = json.loads((tmp_path / "tour-default-seed0.json").read_text())["metrics"]
    assert metrics["free_outside"] < 0.005 and metrics["free_accuracy"] > 0.97 and metrics["f1"] > 0.96
