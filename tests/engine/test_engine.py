"""The engine against the naive reference, for every registered theory and fusion."""

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridmap.engine import ReadingPolicy, build_map, prepare
from gridmap.engine.accumulate import MapAccumulator, map_in_rows
from gridmap.engine.policy import Prepared
from gridmap.grid import GridSpec
from gridmap.inputs.extract import extract_readings
from gridmap.models import build_model
from gridmap.readings import Readings
from tests.helpers import PAIRS, engine, readings, reference

MODES = ["use", "skip-occupied", "skip", "clear"]
# Row 5 of its cells is centred on y = 0, so a beam along +x from the origin runs through cell centres.
ALONG_A_ROW = GridSpec(-0.55, -0.55, 0.1, 11, 30)


def theory_for(model, fuse, data):
    """A theory with drawn report parameters where it has them, else its defaults."""
    spec_options = build_model(model, fuse).options.as_dict()
    values = {}
    if "eps" in spec_options:
        values["eps"] = data.draw(st.floats(0.01, 0.49)) if fuse == "bayes" else data.draw(st.floats(0.0, 1.0))
    if "delta" in spec_options:
        values["delta"] = data.draw(st.floats(0.0, 0.3))
    return build_model(model, fuse, values=values)


@st.composite
def cases(draw, *, many=False):
    resolution = draw(st.sampled_from([0.05, 0.1, 0.2]))
    rows, cols = draw(st.integers(3, 25)), draw(st.integers(3, 25))
    grid = GridSpec(draw(st.floats(-1, 1)), draw(st.floats(-1, 1)), resolution, rows, cols)
    n = draw(st.integers(20, 60)) if many else draw(st.integers(1, 8))
    width, height = cols * resolution, rows * resolution
    max_range = np.array(draw(st.lists(st.floats(0.3, 1.2), min_size=n, max_size=n)))
    floats = lambda lo, hi: st.lists(st.floats(lo, hi), min_size=n, max_size=n)  # noqa: E731
    odd = st.sampled_from([np.nan, np.inf, -np.inf, 0.0, -0.5])
    ranges = [
        draw(
            st.one_of(st.floats(0.05, float(m) * 1.1), st.just(float(m)), odd if draw(st.booleans()) else st.just(0.4))
        )
        for m in max_range
    ]
    x = grid.origin_x + np.array(draw(floats(-0.3, width + 0.3)))
    if draw(st.booleans()):
        x[draw(st.integers(0, n - 1))] = draw(odd)  # a non-finite or odd pose
    steps = np.array(draw(st.lists(st.integers(0, 1), min_size=n, max_size=n)))
    readings = Readings(
        t=np.arange(n, dtype=float),
        x=x,
        y=grid.origin_y + np.array(draw(floats(-0.3, height + 0.3))),
        theta=np.array(draw(floats(-np.pi, np.pi))),
        range=np.array(ranges),
        fov=np.array(draw(st.lists(st.one_of(st.floats(0.05, 1.2), st.floats(3.0, 6.2)), min_size=n, max_size=n))),
        max_range=max_range,
        scan=np.cumsum(steps),
    )
    mode = draw(st.sampled_from(MODES))
    clear = draw(st.floats(0.1, 1.0)) if mode == "clear" and draw(st.booleans()) else None
    return grid, readings, mode, clear


# Drawing a case costs more than mapping it, so each drawn case is checked under every theory and fusion
# (each with its own drawn parameters) rather than drawing a fresh case per pair.
@given(data=st.data())
def test_engine_equals_the_naive_reference(data):
    """Odd ranges and poses included; with many readings and a small buffer, across kernel calls."""
    grid, readings, mode, clear = data.draw(cases(many=data.draw(st.booleans())))
    capacity = data.draw(st.sampled_from([7, 100, None]))
    sized = {} if capacity is None else {"capacity": capacity}
    for model, fuse in PAIRS:
        theory = theory_for(model, fuse, data)
        got = engine(readings, grid, theory, mode, clear_range=clear, **sized).layers
        want = reference(readings, grid, theory, mode, clear_range=clear)
        assert got.keys() == want.keys()
        for name in got:
            np.testing.assert_allclose(got[name], want[name], rtol=0, atol=1e-9, err_msg=f"{model}/{fuse} {name}")


@given(data=st.data())
def test_small_chunks_and_row_bands_change_nothing(data):
    """Enough readings to cross many kernel calls (a tiny buffer) and threads on bands of rows."""
    grid, readings, mode, clear = data.draw(cases(many=True))
    prepared, counts = prepare(readings, ReadingPolicy(mode, clear))
    for model, fuse in PAIRS:
        theory = theory_for(model, fuse, data)
        whole = engine(readings, grid, theory, mode, clear_range=clear)
        tiny = engine(readings, grid, theory, mode, clear_range=clear, capacity=7)
        banded = map_in_rows(prepared, grid, theory, counts=counts, jobs=3, min_updates=0)
        for other in (tiny, banded):
            for name in whole.layers:
                np.testing.assert_array_equal(whole.layers[name], other.layers[name], err_msg=f"{model}/{fuse} {name}")
            assert np.array_equal(whole.observed, other.observed), f"{model}/{fuse}"


@pytest.mark.parametrize("model, fuse", [p for p in PAIRS if build_model(*p).fusion.order_free])
@given(data=st.data())
def test_order_free_fusions_do_not_depend_on_reading_order(model, fuse, data):
    grid, readings, mode, clear = data.draw(cases())
    order = np.array(data.draw(st.permutations(range(len(readings)))))
    theory = theory_for(model, fuse, data)
    shuffled = readings[order]
    shuffled = Readings(**{**{k: getattr(shuffled, k) for k in ("t", "x", "y", "theta", "range", "fov", "max_range")}})
    a = engine(readings, grid, theory, mode, clear_range=clear).layers
    b = engine(shuffled, grid, theory, mode, clear_range=clear).layers
    for name in a:
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-12)


@given(data=st.data())
def test_a_growing_grid_gives_the_map_of_the_fitted_grid(data):
    grid, readings, mode, clear = data.draw(cases())
    for model, fuse in PAIRS:
        theory = theory_for(model, fuse, data)
        try:
            grown = engine(readings, None, theory, mode, clear_range=clear, resolution=grid.resolution)
        except ValueError:
            return  # nothing usable to map, under any theory
        fixed = engine(readings, grown.grid, theory, mode, clear_range=clear)
        for name in grown.layers:
            np.testing.assert_array_equal(grown.layers[name], fixed.layers[name], err_msg=f"{model}/{fuse} {name}")


@pytest.fixture(scope="module")
def bundled_slice(bundled):
    readings = extract_readings(bundled).readings
    return readings[::400]


@pytest.mark.parametrize("model, fuse", PAIRS)
def test_engine_equals_the_reference_on_the_bundled_recording(bundled_slice, model, fuse):
    theory = build_model(model, fuse)
    got = engine(bundled_slice, None, theory, "use", resolution=0.1)
    want = reference(bundled_slice, got.grid, theory, "use")
    for name in got.layers:
        np.testing.assert_allclose(got.layers[name], want[name], rtol=0, atol=1e-9)


def test_cells_off_the_grid_are_skipped():
    grid = GridSpec(0.0, 0.0, 0.1, 5, 5)
    readings = Readings(
        t=np.zeros(2),
        x=np.array([-10.0, 0.25]),
        y=np.array([-10.0, 0.25]),
        theta=np.array([0.0, np.pi]),
        range=np.array([1.0, 2.0]),
        fov=np.full(2, 0.4),
        max_range=np.full(2, 3.0),
    )
    result = engine(readings, grid, build_model("p1"))
    assert result.readings_used == 2 and 0 < result.cells_touched < 25


@given(data=st.data())
def test_long_narrow_beams_equal_the_reference(data):
    """Lidar-like beams: 0.5-2 deg wide and long."""
    n = data.draw(st.integers(1, 5))
    floats = lambda lo, hi: st.lists(st.floats(lo, hi), min_size=n, max_size=n)  # noqa: E731
    grid = GridSpec(-2.0, -2.0, 0.1, 40, 40)
    readings = Readings(
        t=np.arange(n, dtype=float),
        x=np.array(data.draw(floats(-1.0, 1.0))),
        y=np.array(data.draw(floats(-1.0, 1.0))),
        theta=np.array(data.draw(floats(-np.pi, np.pi))),
        range=np.array(data.draw(floats(0.2, 3.0))),
        fov=np.radians(np.array(data.draw(floats(0.5, 2.0)))),
        max_range=np.full(n, 2.5),
    )
    theory = build_model("p2", "bayes", delta=data.draw(st.floats(0.0, 0.2)))
    np.testing.assert_allclose(
        engine(readings, grid, theory).layers["occ"], reference(readings, grid, theory)["occ"], rtol=0, atol=1e-9
    )


def test_build_map_needs_readings_or_a_grid():
    prepared, counts = prepare(Readings.empty(), ReadingPolicy())
    with pytest.raises(ValueError):
        build_map(prepared, None, build_model("p1"), counts=counts)


def test_the_accumulator_refuses_what_it_cannot_do():
    # Matches are whole messages: a message with more around it is another message.
    from gridmap.engine.accumulate import MapAccumulator, build_map

    p1 = build_model("p1", "bayes")
    with pytest.raises(ValueError, match="^a growing grid needs its resolution$"):
        MapAccumulator(p1, None)
    empty = MapAccumulator(p1, None, resolution=0.1)
    assert empty.fitted() is None
    with pytest.raises(ValueError, match="^no readings reached the grid$"):
        empty.result()
    with pytest.raises(ValueError, match="^only order-free fusions merge$"):
        MapAccumulator.merged(build_model("logodds", "clamped"), 0.1, [])
    nothing = MapAccumulator.merged(p1, 0.1, [empty.state()])
    assert nothing.grid is None and nothing.counts.used == 0
    grid = GridSpec(0.0, 0.0, 0.1, 10, 10)
    fixed = MapAccumulator(p1, grid)
    with pytest.raises(ValueError, match="^window is not a block of the grid's cells$"):
        fixed.result(GridSpec(0.05, 0.0, 0.1, 2, 2))
    from gridmap.readings import Readings

    none = Readings(*(np.zeros(0) for _ in range(7)))
    prepared, _ = prepare(none, ReadingPolicy("use"))
    with pytest.raises(ValueError, match="no readings to map"):
        build_map(prepared, None, build_model("forward"))


@pytest.mark.parametrize("model, fuse", [("ray", None), ("p1", "bayes"), ("logodds", None)])
def test_readings_longer_than_the_buffer_map_as_the_reference_does(model, fuse):
    """A 7-update buffer and readings crossing hundreds of cells each, diagonally and along the axes."""
    from tests.helpers import readings

    grid = GridSpec(-1.0, -1.0, 0.1, 200, 200)
    rd = readings(
        x=[0.05, 18.0, 0.3, 9.0],
        y=[0.05, 0.2, 17.0, 9.0],
        theta=[math.pi / 4, math.pi, -math.pi / 2 + 0.01, 2.0],
        range=[25.0, 17.5, 16.0, 20.0],
        fov=[0.15, 0.1, 0.12, 0.05],
        max_range=[30.0] * 4,
        scan=[0, 0, 1, 2],
    )
    theory = build_model(model, fuse)
    got = engine(rd, grid, theory, capacity=7)
    want = reference(rd, grid, theory)
    assert got.cell_updates > 4 * 150
    for name in want:
        np.testing.assert_allclose(got.layers[name], want[name], rtol=0, atol=1e-9)


@pytest.mark.parametrize("model", ["p1", "ray"])
def test_row_bands_cover_the_grid_and_share_the_work_about_evenly(model):
    from gridmap.cells.geometry import reach_of
    from gridmap.engine.accumulate import MapAccumulator
    from gridmap.engine.parallel import expected_updates, row_bands
    from tests.helpers import readings

    rng = np.random.default_rng(5)
    n = 600
    grid = GridSpec(0.0, 0.0, 0.1, 120, 80)
    rd = readings(
        x=rng.uniform(0.5, 7.5, n),
        y=rng.uniform(0.5, 11.5, n) ** 1.3 / 11.5**0.3,  # denser at the bottom: bands of unequal height
        theta=rng.uniform(-np.pi, np.pi, n),
        range=rng.uniform(0.3, 2.5, n),
        fov=np.full(n, 0.4),
        max_range=np.full(n, 3.0),
        scan=np.arange(n),
    )
    prepared, counts = prepare(rd, ReadingPolicy("use"))
    theory = build_model(model)
    bands = row_bands(prepared, grid, theory, 4)
    assert len(bands) == 4 and bands[0][0] == 0 and bands[-1][1] == grid.rows
    assert all(a[1] == b[0] for a, b in zip(bands, bands[1:], strict=False))
    accumulator = MapAccumulator(theory, grid)
    d, reach = reach_of(theory, prepared, grid.resolution)
    work = []
    for band in bands:
        worker = accumulator.sharing(band)
        worker.fold(prepared, d, reach)
        work.append(worker.cell_updates)
    assert max(work) < 1.3 * min(work), work
    whole = engine(rd, grid, theory)
    assert sum(work) == whole.cell_updates
    assert whole.cell_updates <= expected_updates(prepared, theory, grid.resolution) <= 2.5 * whole.cell_updates
    banded = map_in_rows(prepared, grid, theory, counts=counts, jobs=3, min_updates=0)
    assert banded.cell_updates == whole.cell_updates


@settings(max_examples=40, deadline=None)
@given(rows=st.integers(1, 9), cols=st.integers(1, 9), density=st.floats(0.0, 0.7), seed=st.integers(0, 2**16))
def test_distances_and_components_are_those_of_a_brute_force(rows, cols, density, seed):
    from gridmap.cells.kernels import components, distance_to

    mask = np.random.default_rng(seed).random((rows, cols)) < density
    on = np.argwhere(mask)
    grid = np.indices((rows, cols)).transpose(1, 2, 0)
    if len(on):
        want = np.sqrt(((grid[:, :, None, :] - on[None, None]) ** 2).sum(axis=3)).min(axis=2)
    else:
        want = np.full((rows, cols), np.inf)
    np.testing.assert_allclose(distance_to(mask), want, rtol=0, atol=1e-12)
    labels, count = components(mask)
    assert (labels[~mask] == -1).all() and set(np.unique(labels[mask])) == set(range(count))
    for a in map(tuple, on):  # 8-neighbours share a label; a label is one connected piece
        for b in map(tuple, on):
            if max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1:
                assert labels[a] == labels[b]
    seen: dict[int, int] = {}
    for start in map(tuple, on):
        if labels[start] in seen:
            continue
        stack, piece = [start], {start}
        while stack:
            r, c = stack.pop()
            for nb in ((r + i, c + j) for i in (-1, 0, 1) for j in (-1, 0, 1)):
                if nb in piece or not (0 <= nb[0] < rows and 0 <= nb[1] < cols) or not mask[nb]:
                    continue
                piece.add(nb)
                stack.append(nb)
        seen[labels[start]] = len(piece)
        assert (labels == labels[start]).sum() == len(piece)
    assert len(seen) == count


@pytest.mark.parametrize("prior", [0.5, 0.3])
def test_accumulators_far_from_the_origin_merge_into_the_map_of_all_their_readings(prior):
    from dataclasses import replace

    from gridmap.engine.accumulate import MapAccumulator
    from tests.helpers import readings

    p1 = build_model("p1", "bayes")
    theory = replace(p1, fusion=replace(p1.fusion, prior=prior))  # a prior whose encoding is not 0, too
    parts = [  # two patches of readings, well above and right of the origin (y beyond x)
        readings(x=[0.5, 0.6], y=[5.5, 5.6], theta=[0.3, 1.2], range=[1.0, 1.4], scan=[0, 1]),
        readings(x=[3.5, 3.4], y=[8.5, 8.7], theta=[-2.0, 2.5], range=[0.8, 1.9], scan=[2, 3]),
    ]
    prepared = [prepare(rd, ReadingPolicy("use"))[0] for rd in parts]
    states = [MapAccumulator(theory, None, resolution=0.1).add(p).state() for p in prepared]
    merged = MapAccumulator.merged(theory, 0.1, states).result()
    whole = MapAccumulator(theory, None, resolution=0.1).add(Prepared.concatenate(prepared)).result()
    assert merged.grid == whole.grid
    np.testing.assert_allclose(merged.layers["occ"], whole.layers["occ"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(merged.observed, whole.observed)


@pytest.mark.parametrize("fov", [0.4, 1.2])
@pytest.mark.parametrize("model, fuse", [("p1", "bayes"), ("ray", None)])
def test_a_grid_grown_reading_by_reading_keeps_every_cell_the_readings_reached(model, fuse, fov):
    # Outward along a spiral, looking outward: the readings creep past each side of the grid,
    # by less than a cell as often as by more, and the grid grows again and again.
    k = np.arange(600)
    angle, radius = k * 0.31, 0.02 * k
    log = readings(
        x=radius * np.cos(angle),
        y=radius * np.sin(angle),
        theta=angle,
        range=np.full(k.size, 2.0),
        fov=np.full(k.size, fov),
    )
    theory = build_model(model, fuse)
    grown = MapAccumulator(theory, None, resolution=0.1)
    grids = set()
    for i in range(len(log)):
        grown.add(prepare(log[i : i + 1], ReadingPolicy("use"))[0])
        grids.add(grown.grid)
    assert len(grids) > 4
    result = grown.result()
    assert result.grid == engine(log, None, theory).grid
    whole = engine(log, result.grid, theory)
    for name in result.layers:
        np.testing.assert_array_equal(result.layers[name], whole.layers[name])
    assert_fitted_with_a_cell_to_spare(log, theory)
    for heading in (0.8, 2.4, 3.9, 5.5):  # one cone between two axes: its box is its sensor and arc ends
        one = readings(x=[0.33], y=[-0.17], theta=[heading], range=[2.0], fov=[fov])
        assert_fitted_with_a_cell_to_spare(one, theory)


def assert_fitted_with_a_cell_to_spare(log, theory):
    """The fitted grid holds every cell the readings reach, with a cell to spare all round (up to
    three on a side where the extent falls across a cell and the arc passes a cell's centre by)."""
    fitted = engine(log, None, theory).grid
    wide = GridSpec(-16.0, -16.0, 0.1, 320, 320)
    rows, cols = np.nonzero(engine(log, wide, theory).observed)
    offset = fitted.offset_in(wide)
    assert offset is not None
    spare = [
        rows.min() - offset[0],
        offset[0] + fitted.rows - 1 - rows.max(),
        cols.min() - offset[1],
        offset[1] + fitted.cols - 1 - cols.max(),
    ]
    assert all(1 <= side <= 3 for side in spare), spare


def test_a_slice_that_no_reading_reached_merges_as_nothing():
    # A time slice can hold no usable reading (all invalid, or none in its span): it adds no
    # cells, and the merged map is the map of the others, on the same fitted grid.
    theory = build_model("p1", "bayes")
    log = readings(x=[0.0, 0.5], y=[0.0, 0.2], theta=[0.3, 2.0], range=[1.5, 1.0])
    full = MapAccumulator(theory, None, resolution=0.1).add(prepare(log, ReadingPolicy("use"))[0])
    empty = MapAccumulator(theory, None, resolution=0.1)
    for states in ([full.state(), empty.state()], [empty.state(), full.state()]):
        merged = MapAccumulator.merged(theory, 0.1, states).result()
        assert merged.grid == full.result().grid and merged.extent == full.extent
        for name, layer in full.result().layers.items():
            np.testing.assert_array_equal(merged.layers[name], layer)


def test_a_scan_of_many_cones_of_one_cell_each_is_folded_whole():
    theory = build_model("logodds", "clamped")

    def folded(log, grid):
        got = engine(log, grid, theory, capacity=7)  # the scan's bound, not the default size, sets the buffer
        want = reference(log, grid, theory)
        for name in got.layers:
            np.testing.assert_allclose(got.layers[name], want[name], rtol=0, atol=1e-9)
        return got

    def scan(n, **columns):
        return readings(**{k: np.broadcast_to(v, n).astype(float) for k, v in columns.items()}, scan=np.zeros(n))

    # The buffer of a scan-ordered fusion must hold a whole scan: the bound on a cone's cells must
    # hold for the smallest cones too, a hundred of them (1.6 cm long, one cell each).
    tiny = scan(100, x=0.769, y=-0.3667, theta=-3.828, range=0.0158, fov=0.13)
    got = folded(tiny, GridSpec(-3.0, -1.0, 0.1, 20, 60))
    assert got.cell_updates == 1  # one update per cell per scan, of the 100 the kernel lists
    # A half disc 2.5 cells across: 11 cells under a bound of 23, and the buffer must hold the
    # bound in full.
    folded(scan(1, x=0.03, y=0.01, theta=0.0, range=0.2, fov=3.2, max_range=6.0), GridSpec(-1.0, -1.0, 0.1, 20, 20))
    # And for the largest: whole discs, whose rim the bound's arc term covers, and long thin
    # wedges, whose cells lie mostly along their two straight edges.
    wide = GridSpec(-5.0, -5.0, 0.1, 100, 100)
    for fov, reach in ((2 * np.pi, 4.0), (0.02, 4.5)):
        spread = dict(x=np.linspace(-0.5, 0.5, 6), y=0.0, theta=np.linspace(0.1, 6.0, 6))
        folded(scan(6, **spread, range=reach, fov=fov, max_range=6.0), wide)
    # A thin wedge along a column of cell centres takes two columns: its edges' term is most of it.
    folded(scan(6, x=0.25, y=0.1737, theta=1.5978, range=4.6, fov=0.0647, max_range=6.0), wide)


def test_a_grid_that_would_pass_the_size_limit_with_its_margin_grows_to_just_what_is_needed(monkeypatch):
    import gridmap.grid

    theory = build_model("p1", "bayes")
    first, second = (
        readings(x=[0.0], y=[0.0], theta=[0.0], range=[2.0]),
        readings(x=[8.0], y=[0.0], theta=[0.0], range=[2.0]),
    )
    grown = MapAccumulator(theory, None, resolution=0.1).add(prepare(first, ReadingPolicy("use"))[0])
    assert grown.grid is not None and grown.grid.size < 15_000
    monkeypatch.setattr(gridmap.grid, "MAX_CELLS", 15_000)  # the margin would take the grid past it
    grown.add(prepare(second, ReadingPolicy("use"))[0])
    assert grown.grid.size <= 15_000
    both = readings(x=[0.0, 8.0], y=[0.0, 0.0], theta=[0.0, 0.0], range=[2.0, 2.0])
    result = grown.result()
    whole = engine(both, result.grid, theory)
    for name in result.layers:
        np.testing.assert_array_equal(result.layers[name], whole.layers[name])


def test_the_counts_and_updates_of_every_path_reach_the_result():
    # The summary line and the manifest tell how many readings were used and skipped, and how many
    # cell updates were made, whichever path (threads, rows, the forward model) made the map.
    log = readings(x=[0.0, 0.4, 0.8], y=[0.0, 0.1, 0.0], theta=[0.0, 1.0, 2.0], range=[1.5, 2.0, 3.0])
    prepared, counts = prepare(log, ReadingPolicy("skip"))
    assert counts.skipped_max_range == 1 and len(prepared) == 2
    grid = GridSpec(-3.0, -3.0, 0.1, 60, 60)
    theory = build_model("p1", "bayes")
    assert vars(map_in_rows(prepared, grid, theory, counts=counts, jobs=2).counts) == vars(counts)
    assert vars(build_map(prepared, None, build_model("forward"), counts=counts).counts) == vars(counts)
    one, two = MapAccumulator(theory, grid), MapAccumulator(theory, grid, jobs=2)
    two.min_parallel_updates = 0  # threads for batches of any size
    for accumulator in (one, two):
        accumulator.add(prepared).add(prepared)
    assert two.cell_updates == one.cell_updates > 0
    empty = prepared[np.zeros(len(prepared), dtype=bool)]
    for model in ("p1", "forward"):
        with pytest.raises(ValueError, match="^no readings to map$"):
            build_map(empty, None, build_model(model))


@pytest.mark.parametrize(("model", "fuse"), [pair for pair in PAIRS if not build_model(*pair).fusion.order_free])
def test_scans_may_be_numbered_from_any_value(model, fuse):
    # A scan-ordered fusion stamps each cell with the last scan that reached it: a scan numbered
    # -1 (or any other value) must be mapped like one numbered from 0.
    theory = build_model(model, fuse)
    grid = GridSpec(-2.0, -2.0, 0.1, 40, 40)
    columns = dict(x=[0.0, 0.1, 0.3], y=[0.0, 0.0, 0.2], theta=[0.3, 1.0, 0.6], range=[1.5, 1.0, 1.2])
    want = engine(readings(**columns, scan=[0, 0, 1]), grid, theory)
    for scan in ([-1, -1, 0], [-7, -7, 5], [-(2**62), -(2**62), 2**62]):
        got = engine(readings(**columns, scan=scan), grid, theory)
        assert got.cell_updates == want.cell_updates
        for name, layer in want.layers.items():
            np.testing.assert_array_equal(got.layers[name], layer)


def test_the_time_taken_adds_up_over_every_fold():
    theory = build_model("p1", "bayes")
    k = np.arange(400)
    log = readings(x=0.01 * k, y=np.zeros(k.size), theta=0.1 * k, range=np.full(k.size, 2.0))
    accumulator = MapAccumulator(theory, None, resolution=0.1)
    started = time.perf_counter()
    accumulator.add(prepare(log, ReadingPolicy("use"))[0])
    first = accumulator.seconds
    accumulator.add(prepare(log[:0], ReadingPolicy("use"))[0])  # folds nothing, in microseconds
    elapsed = time.perf_counter() - started
    assert 0 < first <= accumulator.seconds <= elapsed


@pytest.mark.parametrize(
    ("model", "fuse", "values"),
    [
        ("logodds", "clamped", {"hit": 0.9, "miss": 0.3, "clamp_max": 0.6}),
        ("ray", "clamped", {"hit": 0.9, "miss": 0.3, "clamp_max": 0.6}),
        ("ds", "yager", None),
    ],
)
def test_readings_out_of_scan_order_are_folded_in_scan_order(model, fuse, values):
    # Under a tight clamp, or Yager's rule, the order of scans shows in the map: the engine must
    # fold scan by scan whatever order the readings come in.
    theory = build_model(model, fuse, values=values)
    grid = ALONG_A_ROW
    rng = np.random.default_rng(1)
    n = 8
    log = readings(
        x=np.zeros(n),
        y=rng.uniform(-0.1, 0.1, n),
        theta=rng.uniform(-0.1, 0.1, n),
        range=rng.uniform(0.5, 2.0, n),
        fov=np.full(n, 0.2),
        scan=[0, 0, 1, 1, 1, 2, 3, 3],
    )
    want = engine(log, grid, theory).layers
    backwards = readings(**{c: getattr(log, c) for c in ("x", "y", "theta", "range", "fov")}, scan=3 - log.scan)
    assert any(not np.allclose(engine(backwards, grid, theory).layers[k], want[k]) for k in want)  # order shows
    for _ in range(3):
        got = engine(log[rng.permutation(n)], grid, theory).layers
        for name, layer in want.items():
            np.testing.assert_allclose(got[name], layer, rtol=0, atol=1e-12)


def test_readings_of_one_scan_keep_the_order_they_were_given_in():
    # Under a scan-ordered fusion the first reading of a scan to reach a cell updates it. With ds's
    # f shape its support depends on where the cell lies in that reading's cone, so sorting the
    # readings into scan order must keep the given order within each scan.
    theory = build_model("ds", "yager", values={"shape": "f"})
    grid = ALONG_A_ROW
    rng = np.random.default_rng(2)
    n = 120
    log = readings(
        x=rng.uniform(-0.05, 0.05, n),
        y=rng.uniform(-0.1, 0.1, n),
        theta=rng.uniform(-0.2, 0.2, n),
        range=rng.uniform(0.5, 2.0, n),
        fov=np.full(n, 0.4),
        scan=rng.integers(0, 3, n),
    )
    in_scan_order = log[np.argsort(log.scan, kind="stable")]
    want = engine(in_scan_order, grid, theory).layers
    got = engine(log, grid, theory).layers
    for name, layer in want.items():
        np.testing.assert_array_equal(got[name], layer)


@pytest.mark.parametrize(("model", "fuse"), [pair for pair in PAIRS if build_model(*pair).fusion.order_free])
def test_cell_updates_count_every_cell_of_every_reading(model, fuse):
    # One reading updates each cell of its cone once, free region and echo band alike; the same
    # reading twice, twice over.
    theory = build_model(model, fuse)
    grid = ALONG_A_ROW
    once = readings(x=[0.0], y=[0.0], theta=[0.0], range=[1.5], fov=[0.4])
    mapped = engine(once, grid, theory)
    assert mapped.cell_updates == mapped.observed.sum() > 20
    twice = readings(x=[0.0, 0.0], y=[0.0, 0.0], theta=[0.0, 0.0], range=[1.5, 1.5], fov=[0.4, 0.4])
    assert engine(twice, grid, theory).cell_updates == 2 * mapped.cell_updates
