import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridmap.errors import InputError
from gridmap.grid import GridSpec
from gridmap.world import load_world, parse_world

BOX_WORLD = """
name: box
walls:
  - {from: [0, 0], to: [4, 0], thickness: 0.2}
  - {from: [4, 0], to: [4, 3], thickness: 0.2}
  - {from: [4, 3], to: [0, 3], thickness: 0.2}
  - {from: [0, 3], to: [0, 0], thickness: 0.2}
circles:
  - {center: [2.0, 1.5], radius: 0.25}
"""


def test_default_world_is_an_apartment():
    world = load_world("default")
    xmin, ymin, xmax, ymax = world.bounds()
    assert 11.5 < xmax - xmin < 12.5 and 7.5 < ymax - ymin < 8.5
    assert len(world.circle_radius) == 1 and len(world.rect_half) >= 15


def test_raycast_distance_and_incidence():
    world = parse_world(BOX_WORLD)
    origin = np.array([1.0, 1.5])
    dirs = np.array([[-1.0, 0.0], [1.0, 0.0], [math.cos(1.2), math.sin(1.2)]])
    dist, cos_inc = world.raycast(origin, dirs)
    assert dist[0] == pytest.approx(0.9)  # inner face of the wall at x = 0 (thickness 0.2)
    assert cos_inc[0] == pytest.approx(1.0)
    assert dist[1] == pytest.approx(0.75)  # the circle: 2.0 - 0.25 - 1.0
    assert cos_inc[1] == pytest.approx(1.0)
    # Up to the wall at y = 2.9 at 1.2 rad from the x axis: incidence 90 deg - 1.2 rad from its normal.
    assert dist[2] == pytest.approx(1.4 / math.sin(1.2))
    assert cos_inc[2] == pytest.approx(math.cos(math.pi / 2 - 1.2))


def test_clearance_is_zero_inside_and_distance_outside():
    world = parse_world(BOX_WORLD)
    c = world.clearance(np.array([0.0, 1.0, 2.0]), np.array([1.0, 1.5, 1.0]))
    assert c[0] == 0.0
    assert c[1] == pytest.approx(0.75)
    assert c[2] == pytest.approx(0.25)


def test_rasterise_marks_any_covered_part_of_a_cell():
    world = parse_world("walls: [{from: [0.05, 0.0], to: [0.05, 1.0], thickness: 0.01}]")
    grid = GridSpec(0.0, 0.0, 0.1, 10, 3)
    occ = world.rasterise(grid)
    # The thin wall at x = 0.05 lies inside column 0 only, but over all rows it spans.
    assert occ[:, 0].all() and not occ[:, 1:].any()


def test_rasterise_matches_the_box_walls():
    world = parse_world(BOX_WORLD)
    grid = GridSpec.around(-0.5, -0.5, 4.5, 3.5, 0.1)
    occ = world.rasterise(grid)
    row, col = grid.world_to_cell(np.array([2.0, 2.0, 1.0]), np.array([0.0, 1.5, 1.0]))
    assert occ[row[0], col[0]] and occ[row[1], col[1]] and not occ[row[2], col[2]]


@pytest.mark.parametrize(
    "text, message",
    [
        ("walls: [{from: [0, 0]}]", "walls[0]: needs 'from' and 'to'"),
        ("walls: [{from: [0, 0], to: [1, x]}]", "expected a number"),
        ("boxes: [{center: [0, 0], size: [1, -1]}]", "boxes[0].size: must be positive"),
        ("circles: [{center: [0, 0], radius: 0}]", "radius: must be positive"),
        ("walls: [", "not valid YAML"),
        ("- 1\n- 2", "must be a YAML mapping"),
        ("name: empty", "no walls, boxes or circles"),
        ("wals: []", "unknown key(s) wals"),
        ("walls: {from: [0, 0]}", "'walls' must be a list"),
        ("walls: [3]", "walls[0] must be a mapping, got 3"),
        ("walls: [{from: [1, 1], to: [1, 1]}]", "walls[0]: 'from' and 'to' are the same point"),
        ("boxes: [{center: [0, 0]}]", "boxes[0]: needs 'center' and 'size'"),
        ("circles: [{radius: 1}]", "circles[0]: needs 'center' and 'radius'"),
        ("walls: [{from: [0, 0], to: [4, 0]}]\nstart: [1, 1]", "start must be [x, y, theta]"),
        ("x" * (1 << 20 + 1), "over 1 MB, not a world file"),
        ("circles:\n" + "  - {center: [0, 0], radius: 0.1}\n" * 5001, "a world holds at most 5000"),
    ],
)
def test_bad_world_files_name_the_problem(text, message):
    with pytest.raises(
        InputError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[").replace("]", r"\]")
    ):
        parse_world(text, "w.yaml")


def test_missing_world_file(tmp_path):
    with pytest.raises(InputError, match="world file not found"):
        load_world(tmp_path / "nope.yaml")
    with pytest.raises(InputError, match="is a folder"):
        load_world(tmp_path)
    big = tmp_path / "big.yaml"
    big.write_text("#" * ((1 << 20) + 10))
    with pytest.raises(InputError, match="is over 1 MB"):
        load_world(big)


def test_clearance_of_many_points_equals_point_by_point():
    world = load_world("default")
    rng = np.random.default_rng(1)
    points = rng.uniform([0, 0], [12, 8], (20_000, 2))
    many = world.clearance(points[:, 0], points[:, 1])
    few = np.concatenate([world.clearance(points[k : k + 7, 0], points[k : k + 7, 1]) for k in range(0, 20_000, 7)])
    np.testing.assert_array_equal(many, few)


def array_raycast(world, origin, directions):
    """The ray cast as whole-array expressions, as the simulator computed it before its loop."""
    d = directions
    a, b, _, normals = world._edges
    e = b - a
    ao = a - origin
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ao[None, :, 0] * e[None, :, 1] - ao[None, :, 1] * e[None, :, 0]) / den
        u = (ao[None, :, 0] * d[:, None, 1] - ao[None, :, 1] * d[:, None, 0]) / den
    hit = (np.abs(den) > 1e-12) & (t > 1e-9) & (u >= 0.0) & (u <= 1.0)
    t = np.where(hit, t, np.inf)
    best = np.argmin(t, axis=1) if t.shape[1] else np.zeros(len(d), dtype=int)
    dist = t[np.arange(len(d)), best] if t.shape[1] else np.full(len(d), np.inf)
    cos_inc = np.abs(np.einsum("rk,rk->r", d, normals[best])) if len(e) else np.zeros(len(d))
    if len(world.circle_radius):
        oc = origin - world.circle_centre
        bq = d @ oc.T
        cq = np.einsum("ck,ck->c", oc, oc) - world.circle_radius**2
        disc = bq**2 - cq[None]
        with np.errstate(invalid="ignore"):
            tc = -bq - np.sqrt(disc)
        tc = np.where((disc >= 0) & (tc > 1e-9), tc, np.inf)
        cbest = np.argmin(tc, axis=1)
        cdist = tc[np.arange(len(d)), cbest]
        closer = cdist < dist
        if closer.any():
            hitp = origin + cdist[closer, None] * d[closer]
            n = (hitp - world.circle_centre[cbest[closer]]) / world.circle_radius[cbest[closer], None]
            cos_inc[closer] = np.abs(np.einsum("rk,rk->r", d[closer], n))
            dist = np.where(closer, cdist, dist)
    return dist, cos_inc


@settings(max_examples=40, deadline=None)
@given(
    world=st.sampled_from(["default", "office", "random:5003", "random:5002"]),
    where=st.tuples(st.floats(0, 1), st.floats(0, 1)),
    heading=st.floats(-4, 4),
    spread=st.floats(0, 0.6),
)
def test_the_compiled_ray_cast_is_the_array_computation_bit_for_bit(world, where, heading, spread):
    """A seed records the same readings as before the loop: every distance and incidence the same."""
    w = load_world(world)
    x0, y0, x1, y1 = w.bounds()
    origin = np.array([x0 + where[0] * (x1 - x0), y0 + where[1] * (y1 - y0)])
    angles = heading + np.linspace(-spread, spread, 9)
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    got, want = w.raycast(origin, directions), array_raycast(w, origin, directions)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
