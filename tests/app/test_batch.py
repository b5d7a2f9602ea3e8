import csv
import json

import pytest
from click.testing import CliRunner

import gridmap.app.sweep as sweep_module
from gridmap.app.options import ComputeOptions
from gridmap.app.sweep import Combination, combinations, run_sweep
from gridmap.cli import main

MAP_FILES = ("occ.pgm", "ept.pgm", "yaml", "png")


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_run_maps_online_and_its_recording_computes_to_the_same_map(tmp_path):
    out = tmp_path / "online"
    out.mkdir()
    result = run(
        "run",
        "--steps",
        "30",
        "-o",
        out,
        "--record",
        out / "r.mcap",
        "--model",
        "p2",
        "--snapshot-every",
        "10",
        "--max-range",
        "use",
    )
    assert result.exit_code == 0, result.output
    assert "drove 30 steps" in result.output and "360 readings used" in result.output
    offline = run("compute", out / "r.mcap", "-o", tmp_path / "offline", "--model", "p2", "--max-range", "use")
    assert offline.exit_code == 0, offline.output
    for suffix in MAP_FILES:
        assert (out / f"r.{suffix}").read_bytes() == (tmp_path / "offline" / f"r.{suffix}").read_bytes(), suffix


@pytest.mark.parametrize("pose, model", [("encoders", "fuzzy"), ("odom", "p1"), ("ground-truth", "rsl")])
def test_online_equals_offline_for_other_pose_sources(tmp_path, pose, model):
    result = run(
        "default",
        "--steps",
        "12",
        "--seed",
        "3",
        "-o",
        tmp_path / "on",
        "--record",
        tmp_path / "s.mcap",
        "--pose",
        pose,
        "--model",
        model,
    )
    assert result.exit_code == 0, result.output
    assert run("compute", tmp_path / "s.mcap", "-o", tmp_path / "off", "--pose", pose, "--model", model).exit_code == 0
    for suffix in MAP_FILES:
        assert (tmp_path / "on" / f"s.{suffix}").read_bytes() == (tmp_path / "off" / f"s.{suffix}").read_bytes()


def test_run_maps_rsl_as_navigation2s_layer_with_snapshots(tmp_path, monkeypatch):
    # rsl's default runs the costmap layer reading by reading in time order: a run maps it from the
    # readings so far at each snapshot, and ends with the map compute makes of its recording.
    import gridmap.app.online as online

    seen = []
    result_of = online.HeldReadings.result

    def counted(self):
        mapped = result_of(self)
        seen.append(mapped.counts.used)
        return mapped

    monkeypatch.setattr(online.HeldReadings, "result", counted)
    out = tmp_path / "on"
    result = run("run", "--steps", 30, "--model", "rsl", "--snapshot-every", 10, "--record", out / "r.mcap", "-o", out)
    assert result.exit_code == 0, result.output
    assert "rsl/costmap" in result.output
    assert len(seen) >= 3 and seen == sorted(seen) and seen[0] < seen[-1]  # each snapshot maps the readings so far
    assert run("compute", out / "r.mcap", "--model", "rsl", "-o", tmp_path / "off").exit_code == 0
    for suffix in MAP_FILES:
        assert (out / f"r.{suffix}").read_bytes() == (tmp_path / "off" / f"r.{suffix}").read_bytes(), suffix


def test_run_without_recording_writes_maps(tmp_path):
    result = run("run", "--steps", "5", "-o", tmp_path, "--evaluate", "--max-range", "use")
    assert result.exit_code == 0, result.output
    assert "AUC" in result.output and (tmp_path / "run.diff.png").exists()
    assert all((tmp_path / f"run.{suffix}").exists() for suffix in MAP_FILES)
    assert json.loads((tmp_path / "run.json").read_text())["readings"]["used"] == 60


@pytest.fixture
def tree(tmp_path, small_recording):
    root = tmp_path / "tree"
    for rel in ("a/one.mcap", "a/b/two.mcap", "c/three.mcap"):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_bytes(small_recording.read_bytes())
    (root / "c" / "notes.txt").write_text("not a recording")
    return root


def test_compute_over_a_tree_mirrors_it_and_reports_junk(tree, tmp_path):
    out = tmp_path / "out"
    result = run("compute", tree, "-o", out, "--jobs", "2")
    assert result.exit_code == 0, result.output
    for rel in ("a/one", "a/b/two", "c/three"):
        assert all((out / f"{rel}.{suffix}").exists() for suffix in MAP_FILES), rel
    assert "skipping" in result.output and "notes.txt: not a recording" in result.output
    table = result.output[result.output.index("recording ") :]
    assert table.count(" ok ") == 3 and "skipped" in table


def test_a_corrupt_recording_does_not_stop_the_others(tree, tmp_path):
    (tree / "a" / "bad.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 50)
    out = tmp_path / "out"
    result = run("compute", tree, "-o", out)
    assert result.exit_code == 1
    assert (out / "a" / "one.occ.pgm").exists() and (out / "c" / "three.occ.pgm").exists()
    assert not list(out.rglob("bad.*"))
    assert "FAILED" in result.output and "1 of 4 recordings failed" in result.output


def test_jobs_1_and_2_give_identical_maps(tree, tmp_path):
    assert run("compute", tree, "-o", tmp_path / "j1", "--jobs", "1").exit_code == 0
    assert run("compute", tree, "-o", tmp_path / "j2", "--jobs", "2").exit_code == 0
    files = sorted(
        p.relative_to(tmp_path / "j1") for p in (tmp_path / "j1").rglob("*") if p.suffix in (".pgm", ".png", ".yaml")
    )
    assert len(files) == 12
    for rel in files:
        assert (tmp_path / "j1" / rel).read_bytes() == (tmp_path / "j2" / rel).read_bytes()


def test_sweep_writes_every_map_a_contact_sheet_and_a_table(bundled, tmp_path):
    out = tmp_path / "sweep"
    result = run("sweep", bundled, "--model", "p1", "--eps", "0.02,0.1,0.8", "--delta", "0.02,0.05,0.15", "-o", out)
    assert result.exit_code == 0, result.output
    assert len(list(out.glob("*.occ.pgm"))) == 9
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert len(rows) == 9 and {r["eps"] for r in rows} == {"0.02", "0.1", "0.8"}
    assert all(r["readings_used"] == "4369" and r["max_range"] == "skip" for r in rows)
    f1 = [float(r["f1"]) for r in rows]
    assert f1 == sorted(f1, reverse=True) and all(0 <= v <= 1 for v in f1)  # scored and sorted, best first
    from PIL import Image

    sheet = Image.open(out / "contact-sheet.png")
    assert sheet.width > 3 * 300 and sheet.height > 3 * 200


def test_sweep_lists_models_and_fusions_and_refuses_bad_combinations(small_recording, tmp_path):
    result = run(
        "sweep", small_recording, "--model", "p1,fuzzy", "--fuse", "bayes,product", "-o", tmp_path, "--jobs", "1"
    )
    assert result.exit_code == 0, result.output
    assert "skipping fuzzy/bayes" in result.output
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert sorted((r["model"], r["fuse"]) for r in rows) == [("fuzzy", "product"), ("p1", "bayes"), ("p1", "product")]
    assert run("sweep", small_recording, "--model", "fuzzy", "--fuse", "bayes", "-o", tmp_path).exit_code == 1


def test_a_sheet_of_models_and_fusions_lays_out_what_was_swept_not_the_defaults_that_follow():
    """delta's default differs by fusion; as a row variable it would only add rows of empty cells."""
    combos, refused = combinations(
        ["p1", "p2", "fuzzy"], ["bayes", "min", "product"], [0.05, 0.1], [None], ["skip"], ["auto"]
    )
    assert refused and len({c.delta for c in combos}) > 1
    vary = sweep_module.varying(combos)
    assert "delta" in vary and sweep_module.laid_out(combos, vary) == ("model", "fuse", "eps")
    swept, _ = combinations(["p1"], [None], [0.05, 0.1], [0.02, 0.05], ["skip"], ["auto"])
    assert set(sweep_module.laid_out(swept, sweep_module.varying(swept))) == {"eps", "delta"}  # swept: laid out


def test_a_sheet_says_how_far_clear_clears():
    assert sweep_module._value_text("max_range", "clear", 1.5) == "max-range = clear to 1.5 m"
    assert sweep_module._value_text("max_range", "clear") == "max-range = clear to the max range"
    assert sweep_module._value_text("max_range", "skip", 1.5) == "max-range = skip"


def test_sweep_reads_the_recording_once_per_pose_source(small_recording, tmp_path, monkeypatch):
    calls = {"extract": 0}
    real_extract = sweep_module.extract_readings

    def counting_extract(*args, **kwargs):
        calls["extract"] += 1
        return real_extract(*args, **kwargs)

    monkeypatch.setattr(sweep_module, "extract_readings", counting_extract)
    combos, _ = combinations(["p1", "p2"], [None], [0.1, 0.2], [0.05], ["use"], ["ground-truth", "odom"])
    result = run_sweep(small_recording, combos, [], ComputeOptions(), tmp_path, workers=1)
    assert len(result.rows) == 8 and calls == {"extract": 2}


def test_sweep_bad_values(small_recording, tmp_path):
    result = run("sweep", small_recording, "--eps", "0.1,abc", "-o", tmp_path)
    assert result.exit_code == 1 and "--eps: 'abc' is not a valid value" in result.output
    result = run("sweep", small_recording, "--model", "p1,p9", "-o", tmp_path)
    assert result.exit_code == 1 and "'p9' is not one of" in result.output


def test_ctrl_c_ends_a_run_with_its_maps_and_recording(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    record_path = tmp_path / "r.mcap"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gridmap.cli",
            "run",
            "--steps",
            "100000",
            "-o",
            str(tmp_path),
            "--record",
            str(record_path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    part = tmp_path / "r.mcap.part"
    deadline = time.time() + 30
    while time.time() < deadline and (not part.exists() or part.stat().st_size < 30_000):
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    output, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130 and b"interrupted after" in output
    from tests.helpers import ReadBack

    assert ReadBack(record_path).complete
    assert all((tmp_path / f"r.{suffix}").exists() for suffix in MAP_FILES)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--shared-output"], "--shared-output needs --scheduler"),
        (["--max-range", "skip,drop"], "--max-range: 'drop' is not one of"),
        (["--max-range", "skip", "--clear-range", "1.0"], "--clear-range applies to --max-range clear only"),
        (["--pose", "odom,compass"], "--pose: 'compass' is not one of"),
        (["--eps", "0.1,abc"], "--eps"),
        (["--model", "p1,nope"], "nope"),
        (["--eps", " , "], "--eps: give at least one value"),
    ],
)
def test_bad_sweep_options_are_one_line(bundled, tmp_path, args, message):
    result = CliRunner().invoke(main, ["sweep", str(bundled), "-o", str(tmp_path / "s"), *args])
    assert result.exit_code != 0 and message in result.output and "Traceback" not in result.output, result.output
    assert len(result.output.strip().splitlines()) == 1 and not (tmp_path / "s").exists()


def test_a_sweep_of_clear_ranges(bundled, tmp_path):
    result = CliRunner().invoke(main, ["sweep", str(bundled), "-o", str(tmp_path / "s"), "--clear-range", "1.0"])
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader((tmp_path / "s" / "sweep.csv").open()))
    assert len(rows) == 1 and rows[0]["max_range"].startswith("clear")


def test_a_sweep_on_a_fixed_grid_with_rays_and_cones(bundled, tmp_path):
    result = CliRunner().invoke(
        main,
        ["sweep", str(bundled), "-o", str(tmp_path / "s"), "--model", "ray,p1", "--origin", "0", "0"]
        + ["--size", "80", "120"],
    )
    assert result.exit_code == 0, result.output
    grids = {
        json.loads(p.read_text())["grid"]["rows"] for p in (tmp_path / "s").glob("*.json") if p.name != "sweep.json"
    }
    assert grids == {80}
    rows = list(csv.DictReader((tmp_path / "s" / "sweep.csv").open()))
    assert {r["model"] for r in rows} == {"ray", "p1"} and all(float(r["f1"]) > 0.8 for r in rows)


@pytest.mark.parametrize(
    "model, fusion, grid, empty",
    [
        ("p1", "bayes", None, False),
        ("fuzzy", "min", None, True),
        ("ds", "dempster", None, False),
        ("fuzzy", "product", ((-12.0, -12.0), (260, 280)), True),  # wider than the readings reach
    ],
)
def test_time_slices_merged_are_the_one_pass_map(small_recording, model, fusion, grid, empty):
    import math

    import numpy as np

    from gridmap.app.cluster import time_slices
    from gridmap.app.compute import map_recording, map_slice, merge_slices
    from gridmap.app.options import GridOptions

    grid_options = GridOptions(origin=grid[0], size=grid[1]) if grid else GridOptions()
    options = ComputeOptions(model=model, fuse=fusion, grid=grid_options)
    whole = map_recording(small_recording, options).result
    windows = time_slices(small_recording, 3)
    if empty:
        windows.insert(0, (-math.inf, -1.0))  # a slice before the recording starts holds no reading
    slices = [map_slice(small_recording, options, w) for w in windows]
    merged = merge_slices(small_recording, options, slices).result
    assert merged.grid == whole.grid and merged.extent == pytest.approx(whole.extent)
    np.testing.assert_array_equal(merged.observed, whole.observed)
    for name, layer in whole.layers.items():
        np.testing.assert_allclose(merged.layers[name], layer, rtol=0, atol=1e-9, err_msg=name)
    assert vars(merged.counts) == vars(whole.counts) and merged.counts.used > 100
    assert merged.cell_updates == whole.cell_updates
    assert merged.seconds == pytest.approx(sum(s.state["seconds"] for s in slices)) and merged.seconds > 0


def test_a_batch_never_reads_gridmaps_own_outputs_and_maps_a_path_once(tmp_path, small_recording):
    recs = tmp_path / "recs"
    recs.mkdir()
    (recs / "a.mcap").write_bytes(small_recording.read_bytes())
    first = CliRunner().invoke(main, ["compute", str(recs), "-o", str(recs / "out"), "--mcap", "--jobs", "1"])
    assert first.exit_code == 0, first.output
    assert (recs / "out" / "a.map.mcap").exists()
    again = CliRunner().invoke(main, ["compute", str(recs), "-o", str(tmp_path / "next"), "--jobs", "1"])
    assert again.exit_code == 0, again.output
    assert "a map set gridmap wrote" in again.output and "not a recording" not in again.output
    assert sorted(p.relative_to(tmp_path / "next").as_posix() for p in (tmp_path / "next").rglob("*.yaml")) == [
        "a.yaml"
    ]
    twice = CliRunner().invoke(
        main, ["compute", str(recs / "a.mcap"), str(recs / "." / "a.mcap"), "-o", str(tmp_path / "t"), "--jobs", "1"]
    )
    assert twice.exit_code == 0, twice.output
    assert "given more than once, mapped once" in twice.output and twice.output.count(" ok ") == 1


def test_a_sweep_does_not_write_its_table_over_a_sweep_of_other_maps(tmp_path, small_recording):
    runner = CliRunner()
    out = tmp_path / "sw"
    first = runner.invoke(main, ["sweep", str(small_recording), "--eps", "0.1,0.2", "-o", str(out), "--jobs", "1"])
    assert first.exit_code == 0, first.output
    table = (out / "sweep.csv").read_bytes()
    other = runner.invoke(main, ["sweep", str(small_recording), "--eps", "0.3", "-o", str(out), "--jobs", "1"])
    assert other.exit_code == 1 and "holds a sweep of other maps (2 in its sweep.csv)" in other.output
    assert (out / "sweep.csv").read_bytes() == table and not list(out.glob("*eps0.3*"))
    same = runner.invoke(main, ["sweep", str(small_recording), "--eps", "0.2,0.1", "-o", str(out), "--jobs", "1"])
    assert same.exit_code == 0, same.output
    forced = runner.invoke(
        main, ["sweep", str(small_recording), "--eps", "0.3", "-o", str(out), "--force", "--jobs", "1"]
    )
    assert forced.exit_code == 0 and "1 map -> " in forced.output


def test_captions_say_how_far_clear_clears():
    clear = Combination("p1", "bayes", None, None, "clear", "auto")
    assert "max-range clear to 1.5 m" in clear.caption(("max_range",), 1.5)
    assert "max-range clear to the max range" in clear.caption(("max_range",), None)
    assert "max-range skip" in Combination("p1", "bayes", None, None, "skip", "auto").caption(("max_range",), 1.5)
