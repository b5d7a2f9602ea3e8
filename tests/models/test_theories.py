"""The theories beyond the report's: Dempster-Shafer, ROS range_sensor_layer, clamped log-odds, rays."""

import json
import math
import re

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given
from hypothesis import strategies as st

from gridmap.cli import main
from gridmap.engine.accumulate import build_map
from gridmap.errors import ParameterError
from gridmap.grid import GridSpec
from gridmap.models import build_model
from gridmap.models.registry import THEORIES
from tests.helpers import engine, readings

GRID = GridSpec(-0.05, -0.15, 0.1, 3, 40)  # cell centres on the x axis at 0.1 * col (row 1)
AXIS = 1


def one(r=2.0, n=1, max_range=3.0, scan=None):
    return readings(
        x=np.zeros(n),
        y=np.zeros(n),
        theta=np.zeros(n),
        range=np.full(n, r),
        max_range=np.full(n, max_range),
        **({"scan": scan} if scan is not None else {}),
    )


# ---- Dempster-Shafer ------------------------------------------------------------------


def test_dempster_two_hits_by_hand():
    layers = engine(one(n=2), GRID, build_model("ds", "dempster"), "use").layers
    # m1 = m2 = (occ 0.825, ept 0.025, unk 0.15): conjunctive, then normalised by 1 - K.
    occ = 0.825**2 + 2 * 0.825 * 0.15
    ept = 0.025**2 + 2 * 0.025 * 0.15
    unk = 0.15**2
    conflict = 2 * 0.825 * 0.025
    cell = np.s_[AXIS, 20]  # rho 2.0: the echo band
    assert layers["occ"][cell] == pytest.approx(occ / (1 - conflict))
    assert layers["ept"][cell] == pytest.approx(ept / (1 - conflict))
    assert layers["unk"][cell] == pytest.approx(unk / (1 - conflict))
    assert layers["conflict"][cell] == pytest.approx(conflict)
    assert layers["score"][cell] == pytest.approx((occ + unk / 2) / (1 - conflict))
    free = np.s_[AXIS, 10]
    assert layers["score"][free] == pytest.approx((0.025**2 + 2 * 0.025 * 0.15 + 0.15**2 / 2) / (1 - conflict))
    assert layers["unk"][AXIS, 30] == 1.0 and layers["score"][AXIS, 30] == 0.5  # unseen: all unknown


def test_yager_hit_then_free_by_hand():
    rd = readings(x=np.zeros(2), y=np.zeros(2), theta=np.zeros(2), range=np.array([2.0, 2.6]), scan=np.arange(2))
    layers = engine(rd, GRID, build_model("ds", "yager"), "use").layers
    hit, free = (0.825, 0.025, 0.15), (0.025, 0.825, 0.15)  # (occ, ept, unk)
    conflict = hit[0] * free[1] + hit[1] * free[0]
    want = {
        "occ": hit[0] * free[0] + hit[0] * free[2] + hit[2] * free[0],
        "ept": hit[1] * free[1] + hit[1] * free[2] + hit[2] * free[1],
        "unk": hit[2] * free[2] + conflict,  # Yager: the conflict goes to unknown, nothing is normalised
        "conflict": conflict,
    }
    want["score"] = want["occ"] + want["unk"] / 2
    for name, value in want.items():
        assert layers[name][AXIS, 20] == pytest.approx(value, abs=1e-12), name


def test_ds_masses_shaped_by_the_reports_confidence():
    from gridmap.models.base import confidence

    layers = engine(one(), GRID, build_model("ds", "dempster", values={"shape": "f"}), "use").layers
    for col, (occ, ept) in ((20, (0.825, 0.025)), (10, (0.025, 0.825))):  # echo band, free region
        f = float(confidence(0.1 * col, 0.0, 2.0, 0.2))  # on the axis: rho 0.1 col, phi 0, the default fov 0.4
        assert 0 < f < 1
        cell = layers["occ"][AXIS, col], layers["ept"][AXIS, col], layers["unk"][AXIS, col]
        assert cell == pytest.approx((f * occ, f * ept, 1 - f * (occ + ept)), abs=1e-12)


def test_one_reading_matches_p1_by_pignistic_probability():
    ds = engine(one(), GRID, build_model("ds", "dempster"), "use").layers["score"][AXIS]
    p1 = engine(one(), GRID, build_model("p1", "bayes"), "use").layers["occ"][AXIS]
    np.testing.assert_allclose(ds, p1, atol=1e-12)


@pytest.mark.parametrize("fuse", ["dempster", "yager"])
@given(data=st.data())
def test_masses_sum_to_one_in_every_cell(fuse, data):
    n = data.draw(st.integers(1, 12))
    floats = lambda lo, hi: np.array(data.draw(st.lists(st.floats(lo, hi), min_size=n, max_size=n)))  # noqa: E731
    rd = readings(
        x=floats(-0.5, 3.5),
        y=floats(-0.2, 0.2),
        theta=floats(-np.pi, np.pi),
        range=floats(0.1, 3.2),
        scan=np.arange(n),
    )
    shape = data.draw(st.sampled_from(["const", "f"]))
    layers = engine(rd, GRID, build_model("ds", fuse, values={"shape": shape}), "use").layers
    total = layers["occ"] + layers["ept"] + layers["unk"]
    np.testing.assert_allclose(total, 1.0, atol=1e-9)
    for name in ("occ", "ept", "unk", "conflict", "score"):
        assert (layers[name] >= -1e-12).all() and (layers[name] <= 1 + 1e-12).all()


def test_yager_depends_on_the_order_and_dempster_does_not():
    # Three readings on one cell, as three scans: two hits and a miss (the cell in a longer reading's free region).
    ranges = {"hit": 2.0, "miss": 2.6}

    def fused(order, fuse):
        rd = readings(
            x=np.zeros(3),
            y=np.zeros(3),
            theta=np.zeros(3),
            range=np.array([ranges[k] for k in order]),
            scan=np.arange(3),
        )
        return engine(rd, GRID, build_model("ds", fuse), "use").layers["occ"][AXIS, 20]

    a, b = ("hit", "hit", "miss"), ("hit", "miss", "hit")  # (H + H) + M against (H + M) + H
    assert fused(a, "dempster") == pytest.approx(fused(b, "dempster"), abs=1e-12)
    assert abs(fused(a, "yager") - fused(b, "yager")) > 1e-3


@pytest.mark.parametrize(
    "values, message",
    [
        ({"hit_occ": -0.1}, "ds/dempster: hit_occ must be in [0, 1); got -0.1"),
        ({"hit_occ": 1.0}, "ds/dempster: hit_occ must be in [0, 1); got 1"),
        ({"free_ept": 1.2}, "ds/dempster: free_ept must be in [0, 1); got 1.2"),
    ],
)
def test_each_ds_mass_lies_in_zero_to_one(values, message):
    with pytest.raises(ParameterError) as caught:
        build_model("ds", values=values)
    assert str(caught.value) == message
    none = build_model("ds", values={"free_occ": 0.0, "hit_ept": 0.0}).options  # zero is a mass
    assert (none.free_occ, none.hit_ept) == (0.0, 0.0)
    listing = CliRunner().invoke(main, ["models"]).output
    assert "      hit_occ = 0.825  in [0, 1): m(occ) an echo gives the cells of its echo band\n" in listing


def test_the_engine_package_names_what_it_lacks():
    import gridmap.engine

    with pytest.raises(AttributeError) as caught:
        gridmap.engine.nothing_of_that_name  # noqa: B018
    assert str(caught.value) == "module 'gridmap.engine' has no attribute 'nothing_of_that_name'"
    assert gridmap.engine.build_map is build_map


def test_ds_mass_bounds_are_checked():
    with pytest.raises(Exception, match="hit_occ \\+ hit_ept must stay below 1"):
        build_model("ds", values={"hit_occ": 0.9, "hit_ept": 0.2})
    with pytest.raises(ParameterError) as caught:  # no room left for m(unknown)
        build_model("ds", values={"free_occ": 0.25, "free_ept": 0.75})
    assert str(caught.value).endswith("got 1")
    assert build_model("ds", values={"free_occ": 0.25, "free_ept": 0.74}).options.free_ept == 0.74
    with pytest.raises(Exception, match="shape must be one of const, f"):
        build_model("ds", values={"shape": "square"})


# ---- ROS range_sensor_layer ------------------------------------------------------------


def nav2(r, phi, theta, half, res, phi_v=1.2):
    """navigation2's RangeSensorLayer::sensor_model, written out again from the C++ source."""
    delta_phi = 1 - (1 + math.tanh(2 * (phi - phi_v))) / 2
    gamma = 0.0 if abs(theta) > half else 1 - (theta / half) ** 2
    lbda = delta_phi * gamma
    delta = res
    if 0.0 <= phi < r - 2 * delta * r:
        return (1 - lbda) * 0.5
    if phi < r - delta * r:
        return lbda * 0.5 * ((phi - (r - 2 * delta * r)) / (delta * r)) ** 2 + (1 - lbda) * 0.5
    if phi < r + delta * r:
        j = (r - phi) / (delta * r)
        return lbda * ((1 - 0.5 * j**2) - 0.5) + 0.5
    return 0.5


@pytest.mark.parametrize("col", [5, 10, 15, 16, 17, 19, 20, 21, 22])
def test_rsl_matches_navigation2_on_the_axis(col):
    occ = engine(one(), GRID, build_model("rsl", "bayes"), "use").layers["occ"]
    rho = 0.1 * col
    expected = nav2(2.0, rho, 0.0, 0.2, 0.1)  # one Bayes update from 0.5 gives the sensor value itself
    assert occ[AXIS, col] == pytest.approx(expected, abs=1e-12)


def test_rsl_off_axis_cell_and_its_own_band():
    occ = engine(one(), GRID, build_model("rsl", "bayes", values={"resolution": 0.05}), "use").layers["occ"]
    rho, theta = math.hypot(1.0, 0.1), math.atan2(0.1, 1.0)  # cell (row 2, col 10)
    assert occ[2, 10] == pytest.approx(nav2(2.0, rho, theta, 0.2, 0.05), abs=1e-12)
    assert occ[AXIS, 21] == 0.5  # band r +- 0.05 r = 1.9 .. 2.1: rho 2.1 is its edge, where the model gives 0.5


def test_rsl_clears_like_clear_on_max_reading():
    cleared = engine(one(r=3.0), GRID, build_model("rsl", "bayes"), "clear").layers["occ"][AXIS]
    assert cleared[10] == 0.0 and cleared[20] == 0.0  # sensor value 0: P(occ) 0, as nav2 sets it


def nav2_layer(readings_list, grid, res_band, phi_v=1.2, clear=()):
    """navigation2's RangeSensorLayer::updateCostmap and update_cell, written out again from the C++
    source in plain Python: the costs (rows, cols) after the readings (x, y, yaw, range, half fov)."""
    rows, cols, res, x0, y0 = grid.rows, grid.cols, grid.resolution, grid.origin_x, grid.origin_y
    cost = [[127] * cols for _ in range(rows)]

    def world_to_map(wx, wy):
        if wx < x0 or wy < y0:
            return None
        mx, my = int((wx - x0) / res), int((wy - y0) / res)
        return (mx, my) if mx < cols and my < rows else None

    for k, (ox, oy, yaw, r, half) in enumerate(readings_list):
        tx, ty = ox + r * math.cos(yaw), oy + r * math.sin(yaw)
        cell = world_to_map(tx, ty)
        if cell:
            cost[cell[1]][cell[0]] = 233
        xs, ys = [int((ox - x0) / res)], [int((oy - y0) / res)]
        for angle in (yaw - half, yaw + half):
            xs.append(int((ox + math.cos(angle) * r * 1.2 - x0) / res))
            ys.append(int((oy + math.sin(angle) * r * 1.2 - y0) / res))
        for x in range(max(0, min(xs)), min(cols, max(xs)) + 1):
            for y in range(max(0, min(ys)), min(rows, max(ys)) + 1):
                wx, wy = x0 + (x + 0.5) * res, y0 + (y + 0.5) * res
                if world_to_map(wx, wy) is None:
                    continue
                theta = math.fmod(math.atan2(wy - oy, wx - ox) - yaw + math.pi, 2 * math.pi)
                theta = theta + math.pi if theta <= 0.0 else theta - math.pi
                phi = math.hypot(wx - ox, wy - oy)
                sensor = 0.0 if k in clear else nav2(r, phi, theta, half, res_band, phi_v)
                prior = cost[y][x] / 254
                new = sensor * prior / (sensor * prior + (1 - sensor) * (1 - prior))
                cost[y][x] = int(new * 254)
    return np.array(cost)


@given(
    st.lists(
        st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-math.pi, math.pi), st.floats(0.3, 2.5)),
        min_size=1,
        max_size=8,
    )
)
def test_rsl_costmap_is_navigation2s_layer_cost_for_cost(shots):
    grid = GridSpec(-3.0, -3.0, 0.1, 60, 60)
    n = len(shots)
    rd = readings(
        x=np.array([s[0] for s in shots]),
        y=np.array([s[1] for s in shots]),
        theta=np.array([s[2] for s in shots]),
        range=np.array([s[3] for s in shots]),
    )
    result = engine(rd, grid, build_model("rsl"), "use")  # the default: navigation2's layer
    want = nav2_layer([(*s, 0.2) for s in shots], grid, 0.1)
    got = np.where(result.observed, np.rint(result.layers["occ"] * 254), 127).astype(int)
    np.testing.assert_array_equal(got, want)  # every cost, the 233 targets and the truncation included
    assert result.cell_updates > 0 and n >= 1


def test_rsl_costmap_sets_the_target_before_the_cone_and_clears_like_clear_on_max_reading():
    # Two readings from one place: the second's end cell is set to 233 first, whatever the first left.
    grid = GridSpec(-0.05, -1.05, 0.1, 21, 40)
    rd = readings(x=[0.0, 0.0], y=[0.0, 0.0], theta=[0.0, 0.0], range=[2.0, 1.0], t=[0.0, 1.0])
    result = engine(rd, grid, build_model("rsl", "costmap"), "use")
    want = nav2_layer([(0.0, 0.0, 0.0, 2.0, 0.2), (0.0, 0.0, 0.0, 1.0, 0.2)], grid, 0.1)
    np.testing.assert_array_equal(
        np.rint(result.layers["occ"] * 254).astype(int)[result.observed], want[result.observed]
    )
    assert want[10, 10] != want[10, 9]  # the target cell, set to 233 before its update, stands out
    cleared = engine(one(r=3.0), GRID, build_model("rsl", "costmap"), "clear").layers["occ"][AXIS]
    assert cleared[10] == 0.0 and cleared[25] == 0.0  # the whole cone and its end cell: cost 0
    assert build_model("rsl", "costmap").fusion.order_free is False


def test_rsl_maps_the_bundled_tour_as_navigation2_would(bundled, tmp_path):
    out = CliRunner().invoke(main, ["compute", str(bundled), "--model", "rsl", "--evaluate", "-o", str(tmp_path)])
    assert out.exit_code == 0, out.output
    f1 = float(re.search(r"F1 ([0-9.]+)", out.output).group(1))
    assert 0.85 < f1 < 0.92  # navigation2's layer: below the floating-point fold (0.92), speckled by its 233s
    manifest = json.loads((tmp_path / "tour-default-seed0.json").read_text())
    assert (manifest["model"], manifest["fuse"]) == ("rsl", "costmap")


# ---- clamped log-odds and rays -------------------------------------------------------


def logit(p):
    return math.log(p / (1 - p))


def test_logodds_clamps_after_every_scan():
    lo, hi = 0.12, 0.97
    many = engine(one(n=30, scan=np.arange(30)), GRID, build_model("logodds"), "use").layers["occ"][AXIS]
    assert many[20] == pytest.approx(hi) and many[10] == pytest.approx(lo)
    same_scan = engine(one(n=30, scan=np.zeros(30)), GRID, build_model("logodds"), "use").layers["occ"][AXIS]
    assert same_scan[20] == pytest.approx(0.7) and same_scan[10] == pytest.approx(0.4)  # once per scan
    set_values = build_model("logodds", values={"hit": 0.55, "miss": 0.49})
    two = engine(one(n=2, scan=np.arange(2)), GRID, set_values, "use").layers["occ"][AXIS]
    assert two[20] == pytest.approx(1 / (1 + math.exp(-2 * logit(0.55))))


@given(st.lists(st.floats(0.1, 3.0), min_size=1, max_size=40))
def test_logodds_values_stay_inside_the_clamp(ranges):
    n = len(ranges)
    rd = readings(x=np.zeros(n), y=np.zeros(n), theta=np.zeros(n), range=np.array(ranges), scan=np.arange(n))
    result = engine(rd, GRID, build_model("logodds"), "use")
    occ = result.layers["occ"][result.observed]
    assert (occ >= 0.12 - 1e-9).all() and (occ <= 0.97 + 1e-9).all()


def test_ray_marks_its_end_cell_and_clears_the_cells_it_crosses():
    grid = GridSpec(0.0, 0.0, 0.1, 5, 30)
    rd = readings(x=[0.05], y=[0.25], theta=[0.0], range=[2.0])
    occ = engine(rd, grid, build_model("ray"), "use").layers["occ"][2]
    assert occ[20] == pytest.approx(0.7) and (occ[:20] == pytest.approx(0.4)) and occ[21] == 0.5
    miss = engine(
        readings(x=[0.05], y=[0.25], theta=[0.0], range=[3.0], max_range=[3.0]),
        grid,
        build_model("ray"),
        "clear",
        clear_range=1.5,
    ).layers["occ"][2]
    assert miss[14] == pytest.approx(0.4) and miss[15] == 0.5  # cleared up to the end cell, which is not marked


def test_ray_cells_equal_octomaps():
    pyoctomap = pytest.importorskip("pyoctomap")
    res = 0.1
    grid = GridSpec(-2.0, -2.0, res, 40, 40)
    cx, cy = grid.cell_centres()
    for seed in range(12):
        rng = np.random.default_rng(seed)
        tree = pyoctomap.OcTree(res)  # OctoMap's defaults: hit 0.7, miss 0.4, clamp 0.1192 / 0.971
        rows = []
        for scan in range(int(rng.integers(1, 4))):
            ox, oy = rng.uniform(-0.8, 0.8, 2)
            n = int(rng.integers(3, 12))
            angle, r = rng.uniform(-np.pi, np.pi, n), rng.uniform(0.3, 1.7, n)
            points = np.stack([ox + r * np.cos(angle), oy + r * np.sin(angle), np.full(n, 0.05)], axis=1)
            tree.insertPointCloud(points, np.array([ox, oy, 0.05]))  # one scan: each cell updated once
            rows += [(scan, ox, oy, a, d) for a, d in zip(angle, r, strict=True)]
        table = np.array(rows)
        rd = readings(
            x=table[:, 1],
            y=table[:, 2],
            theta=table[:, 3],
            range=table[:, 4],
            scan=table[:, 0].astype(int),
            max_range=np.full(len(table), 5.0),
        )
        ours = engine(rd, grid, build_model("ray"), "use")
        for i in range(grid.rows):
            for j in range(grid.cols):
                node = tree.search(np.array([cx[i, j], cy[i, j], 0.05]))
                theirs = "unknown" if node is None else ("occupied" if tree.isNodeOccupied(node) else "free")
                mine = (
                    "unknown" if not ours.observed[i, j] else ("occupied" if ours.layers["occ"][i, j] > 0.5 else "free")
                )
                assert mine == theirs, (seed, i, j)


# ---- through the command line ---------------------------------------------------------


@pytest.mark.parametrize(
    "args, layers",
    [
        (["--model", "ds", "--fuse", "dempster"], {"occ", "ept", "unk", "conflict", "score"}),
        (["--model", "ds", "--fuse", "yager"], {"occ", "ept", "unk", "conflict", "score"}),
        (["--model", "rsl"], {"occ", "ept"}),
        (["--model", "logodds", "--set", "hit=0.7", "--set", "miss=0.4"], {"occ", "ept"}),
        (["--model", "ray"], {"occ", "ept"}),
    ],
)
def test_each_theory_writes_its_set_and_evaluate_reads_it_back(small_recording, tmp_path, args, layers):
    result = CliRunner().invoke(main, ["compute", str(small_recording), "-o", str(tmp_path), *args])
    assert result.exit_code == 0, result.output
    manifest = json.loads((tmp_path / "small.json").read_text())
    assert set(manifest["layers"]) == layers and {f"{name}" for name in layers} <= set(manifest["files"])
    assert all((tmp_path / f"small.{name}.pgm").exists() for name in layers)
    assert (tmp_path / "small.png").exists() and f"image: small.{manifest['map_layer']}.pgm" in (
        tmp_path / "small.yaml"
    ).read_text()
    evaluated = CliRunner().invoke(main, ["evaluate", str(tmp_path / "small.json")])
    assert evaluated.exit_code == 0, evaluated.output
    assert f"{manifest['model']}/{manifest['fuse']}" in evaluated.output


def test_models_lists_every_theory_with_parameters_and_sources():
    result = CliRunner().invoke(main, ["models"])
    assert result.exit_code == 0
    for name, spec in THEORIES.items():
        assert f"{name}: " in result.output and spec.source in result.output
        for fuse in spec.fusions:
            assert f"--fuse {fuse}" in result.output
    assert "hit = 0.7  in (0.5, 1)" in result.output and "hit_occ = 0.825" in result.output
    # The report's first model as a reader sees it, line by line.
    assert result.output.startswith(
        "p1: probability P1: uniform supports in the free region and the echo band\n"
        "  equations: free eps, echo 1 - eps (fuzzy: g = 1 - eps)\n"
        "  source: the AI & Robotics occupancy-grid lab report (docs/theories.md)\n"
        "  --fuse bayes (default): Bayes' rule on P(occ), from 0.5: sums of log-odds, order-free\n"
        "      eps = 0.1  in (0, 1): support uncertainty\n"
        "      delta = 0.05 m  in [0, inf): half thickness of the echo band\n"
        "      layers: occ, ept; map layer occ\n"
        "  --fuse min: minimum t-norm of memberships, from 1: order-free\n"
        "      eps = 0.02  in [0, 1]: support uncertainty\n"
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (["--set", "hit"], "'hit': give NAME=VALUE"),
        (["--set", "9x=1"], "'9x=1': give NAME=VALUE"),
        (["--model", "forward", "--set", "learn=0.5"], "learn must be true or false; got '0.5'"),
        (["--model", "forward", "--set", "iterations=12.5"], "iterations must be a whole number; got 12.5"),
        (["--model", "logodds", "--set", "hit=true"], "hit must be a number; got True"),
        (["--model", "logodds", "--set", "hit=much"], "hit must be a number; got 'much'"),
        (["--model", "ds", "--set", "shape=round"], "shape"),
        (["--model", "ds", "--set", "shape=true"], "shape"),
    ],
)
def test_bad_theory_parameters_are_one_line(small_recording, tmp_path, args, message):
    result = CliRunner().invoke(main, ["compute", str(small_recording), "-o", str(tmp_path / "o"), *args])
    assert result.exit_code != 0 and message in result.output and "Traceback" not in result.output, result.output
    assert not (tmp_path / "o").exists()


def test_forward_parameters_by_set_reach_the_search(small_recording, tmp_path):
    result = CliRunner().invoke(
        main,
        ["compute", str(small_recording), "-o", str(tmp_path), "--model", "forward"]
        + ["--set", "learn=0", "--set", "iterations=3", "--set", "line=0.5"],
    )
    assert result.exit_code == 0, result.output
    search = json.loads((tmp_path / "small.json").read_text())["search"]
    assert search["iterations"] <= 3


def test_the_logodds_fusion_is_named_and_told_with_its_clamp():
    fusion = build_model("logodds").fusion
    assert fusion.name == "clamped"  # the manifest's fuse, read back by evaluate
    assert fusion.summary == "log-odds added and clamped to [0.12, 0.97] after every scan, in time order"


def test_no_output_or_help_cites_a_file_the_repository_does_not_hold():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    texts = [CliRunner().invoke(main, ["models"]).output]
    texts += [CliRunner().invoke(main, [c, "--help"]).output for c in ("compute", "record", "run", "sweep", "evaluate")]
    texts.append((root / "README.md").read_text())
    for text in texts:
        assert "DESIGN" not in text
        for cited in re.findall(r"docs/[\w./-]+\.(?:md|png)", text):
            assert (root / cited).is_file(), cited
    reference = (root / "docs" / "theories.md").read_text()
    for model in ("p1", "p2", "p2-literal", "fuzzy", "ds", "rsl", "logodds", "ray", "forward"):
        assert f"`{model}`" in reference, model
