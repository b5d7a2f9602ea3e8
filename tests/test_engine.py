import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gridmap.engine import build_map
from gridmap.extract import extract_readings
from gridmap.grid import GridSpec, fit_grid
from gridmap.models import build_model
from gridmap.readings import Readings
from gridmap.recording import read_recording
from gridmap.reference import reference_map

COMBINATIONS = [("p1", "bayes"), ("p2", "bayes"), ("p2-literal", "bayes")] + [
    (m, f) for f in ("min", "product") for m in ("p1", "p2", "p2-literal", "fuzzy")
]


@st.composite
def cases(draw, fuse):
    resolution = draw(st.sampled_from([0.05, 0.1, 0.2]))
    rows, cols = draw(st.integers(3, 25)), draw(st.integers(3, 25))
    grid = GridSpec(draw(st.floats(-1, 1)), draw(st.floats(-1, 1)), resolution, rows, cols)
    n = draw(st.integers(1, 6))
    width, height = cols * resolution, rows * resolution
    max_range = draw(st.floats(0.3, 1.2))
    floats = lambda lo, hi: st.lists(st.floats(lo, hi), min_size=n, max_size=n)  # noqa: E731
    readings = Readings(
        t=np.arange(n, dtype=float),
        x=grid.origin_x + np.array(draw(floats(-0.3, width + 0.3))),
        y=grid.origin_y + np.array(draw(floats(-0.3, height + 0.3))),
        theta=np.array(draw(floats(-np.pi, np.pi))),
        range=np.array(
            draw(st.lists(st.one_of(st.floats(0.05, max_range * 1.1), st.just(max_range)), min_size=n, max_size=n))
        ),
        fov=np.array(draw(st.lists(st.one_of(st.floats(0.05, 1.2), st.floats(3.0, 6.2)), min_size=n, max_size=n))),
        max_range=np.full(n, max_range),
    )
    eps = draw(st.floats(0.01, 0.49)) if fuse == "bayes" else draw(st.floats(0.0, 1.0))
    delta = draw(st.floats(0.0, 0.3))
    mode = draw(st.sampled_from(["use", "skip-occupied", "skip"]))
    return grid, readings, eps, delta, mode


@pytest.mark.parametrize("model_name, fuse", COMBINATIONS)
@given(data=st.data())
def test_engine_equals_the_naive_reference(model_name, fuse, data):
    grid, readings, eps, delta, mode = data.draw(cases(fuse))
    model = build_model(model_name, fuse, eps=eps, delta=delta, max_range=mode)
    engine = build_map(readings, grid, model).layers
    reference = reference_map(readings, grid, model)
    assert engine.keys() == reference.keys()
    for name in engine:
        np.testing.assert_allclose(engine[name], reference[name], rtol=0, atol=1e-9)


@pytest.mark.parametrize("model_name, fuse", [("p1", "bayes"), ("p2", "bayes"), ("fuzzy", "product"), ("fuzzy", "min")])
@given(data=st.data())
def test_fusion_does_not_depend_on_reading_order(model_name, fuse, data):
    grid, readings, eps, delta, mode = data.draw(cases(fuse))
    order = np.array(data.draw(st.permutations(range(len(readings)))))
    model = build_model(model_name, fuse, eps=eps, delta=delta, max_range=mode)
    a = build_map(readings, grid, model).layers
    b = build_map(readings[order], grid, model).layers
    for name in a:
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-12)


@given(data=st.data())
def test_chunking_does_not_change_the_map(data):
    grid, readings, eps, delta, mode = data.draw(cases("bayes"))
    model = build_model("p2", "bayes", eps=eps, delta=delta, max_range=mode)
    whole = build_map(readings, grid, model)
    tiny = build_map(readings, grid, model, chunk_cells=1)
    np.testing.assert_allclose(whole.layers["occ"], tiny.layers["occ"], rtol=0, atol=1e-12)
    assert np.array_equal(whole.observed, tiny.observed)


@pytest.fixture(scope="module")
def bundled_slice(bundled):
    readings = extract_readings(read_recording(bundled)).readings
    grid = fit_grid(readings.x, readings.y, readings.max_range)
    return readings[::400], grid


@pytest.mark.parametrize("model_name, fuse", COMBINATIONS)
def test_engine_equals_the_reference_on_the_bundled_recording(bundled_slice, model_name, fuse):
    readings, grid = bundled_slice
    model = build_model(model_name, fuse)
    engine = build_map(readings, grid, model).layers
    reference = reference_map(readings, grid, model)
    for name in engine:
        np.testing.assert_allclose(engine[name], reference[name], rtol=0, atol=1e-9)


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
    result = build_map(readings, grid, build_model("p1"))
    assert result.readings_used == 2 and 0 < result.cells_touched < 25


@given(data=st.data())
def test_long_narrow_beams_cut_into_pieces_equal_the_reference(data):
    """Lidar-like beams: 0.5-2 deg wide and long, so the engine cuts each into radial pieces."""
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
    model = build_model("p2", "bayes", delta=data.draw(st.floats(0.0, 0.2)))
    engine = build_map(readings, grid, model).layers
    reference = reference_map(readings, grid, model)
    np.testing.assert_allclose(engine["occ"], reference["occ"], rtol=0, atol=1e-9)
