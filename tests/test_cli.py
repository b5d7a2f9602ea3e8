import json

import numpy as np
import pytest
from click.testing import CliRunner

from gridmap.cli import main
from gridmap.io.pgm import decode_pgm
from tests.bagtools import write_mcap
from tests.test_extract import straight_line_messages


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_compute_writes_every_output(small_recording, tmp_path):
    result = run("compute", small_recording, "-o", tmp_path, "--model", "p2")
    assert result.exit_code == 0, result.output
    line = result.output.strip().splitlines()[-1]
    assert line.startswith(
        "small.mcap: p2/bayes eps 0.1 delta 0.15, max-range skip, pose /ground_truth_odom (ground-truth): "
    )
    assert " readings used, " in line
    assert "cells touched" in line and line.endswith(f"-> {tmp_path / 'small'}.*")
    manifest = json.loads((tmp_path / "small.json").read_text())
    used = manifest["readings"]["used"]
    assert used + manifest["readings"]["skipped_max_range"] == 480 and f"{used} readings used" in line
    assert manifest["fuse"] == "bayes" and manifest["options"] == {"eps": 0.1, "delta": 0.15}
    assert manifest["pose_used"] == "/ground_truth_odom" and manifest["max_range"] == "skip"
    assert set(manifest["files"]) == {"occ", "ept", "yaml", "png", "manifest"}


def test_fuzzy_maps_write_mu_layers_and_a_score_for_map_server(small_recording, tmp_path):
    result = run("compute-grid", small_recording, "-o", tmp_path, "--model", "fuzzy", "--fuse", "min", "--ascii")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "small.ept.pgm",
        "small.json",
        "small.occ.pgm",
        "small.png",
        "small.score.pgm",
        "small.yaml",
    ]
    assert (tmp_path / "small.occ.pgm").read_bytes().startswith(b"P2")
    assert "image: small.score.pgm" in (tmp_path / "small.yaml").read_text()


def test_layers_option_limits_the_images(small_recording, tmp_path):
    result = run("compute", small_recording, "-o", tmp_path, "--model", "fuzzy", "--layers", "ept")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.glob("*.pgm")) == [
        "small.ept.pgm",
        "small.score.pgm",
    ]  # score feeds the YAML
    assert set(json.loads((tmp_path / "small.json").read_text())["files"]) == {
        "ept",
        "score",
        "yaml",
        "png",
        "manifest",
    }


def test_compute_without_a_path_maps_the_bundled_recording(tmp_path):
    result = run("compute", "-o", tmp_path)
    assert result.exit_code == 0, result.output
    assert "tour-default-seed0.mcap: p1/bayes" in result.output and "4369 readings used" in result.output


def test_compute_a_folder_recursively(small_recording, tmp_path):
    nested = tmp_path / "in" / "deep"
    nested.mkdir(parents=True)
    (nested / "a.mcap").write_bytes(small_recording.read_bytes())
    (tmp_path / "in" / "b.mcap").write_bytes(small_recording.read_bytes())
    result = run("compute", tmp_path / "in", "-o", tmp_path / "out")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "out" / "deep" / "a.occ.pgm").exists() and (tmp_path / "out" / "b.occ.pgm").exists()


def test_grid_options(small_recording, tmp_path):
    result = run(
        "compute", small_recording, "-o", tmp_path, "--resolution", "0.2", "--origin", "-1", "-2", "--size", "30", "40"
    )
    assert result.exit_code == 0, result.output
    levels, _ = decode_pgm((tmp_path / "small.occ.pgm").read_bytes())
    assert levels.shape == (30, 40)
    assert json.loads((tmp_path / "small.json").read_text())["grid"] == {
        "origin": [-1.0, -2.0],
        "resolution": 0.2,
        "rows": 30,
        "cols": 40,
    }


def test_odometry_poses_smear_the_map(bundled, tmp_path):
    from gridmap.app.compute import map_recording
    from gridmap.app.options import ComputeOptions
    from gridmap.world import load_world

    def wall_precision(pose):
        mapped = map_recording(bundled, ComputeOptions(pose=pose))
        truth = load_world("default").rasterise(mapped.result.grid)
        near = truth.copy()
        for axis in (0, 1):
            near |= np.roll(near, 1, axis) | np.roll(near, -1, axis)
        dark = mapped.result.layers["occ"] > 0.65
        return (dark & near).sum() / dark.sum()

    assert wall_precision("ground-truth") > wall_precision("odom") + 0.2


@pytest.mark.parametrize(
    "args, message, code",
    [
        (["--model", "p9"], "Invalid value for '--model'", 2),
        (["--model", "fuzzy", "--fuse", "bayes"], "cannot use --fuse bayes", 1),
        (["--eps", "0"], "p1/bayes: eps must be in (0, 1); got 0", 1),
        (["--fuse", "min", "--eps", "2"], "p1/min: eps must be in [0, 1]", 1),
        (["--delta", "-1"], "Invalid value for '--delta': -1 is not >= 0", 2),
        (["--eps", "nan"], "Invalid value for '--eps': nan is not a finite number", 2),
        (["--set", "hit=0.7"], "p1/bayes has no parameter 'hit'", 1),
        (["--max-range", "use", "--clear-range", "2"], "--clear-range applies to --max-range clear only", 1),
        (["--range-cap", "-3"], "Invalid value for '--range-cap'", 2),
        (["--max-range", "drop"], "Invalid value for '--max-range'", 2),
        (["--origin", "-inf", "0"], "Invalid value for '--origin'", 2),
        (["--resolution", "0.0005"], "use a coarser --resolution", 1),
        (["--layers", "nope"], "--layers: nope not made by p1/bayes", 1),
    ],
)
def test_bad_options_are_one_line_and_write_nothing(small_recording, tmp_path, args, message, code):
    out = tmp_path / "out"
    result = run("compute", small_recording, "-o", out, *args)
    assert result.exit_code == code
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and lines[0].startswith("gridmap: error:")
    assert not out.exists() or not any(out.iterdir())


def test_bad_inputs_are_one_line(tmp_path):
    (tmp_path / "empty").mkdir()
    gt_only = write_mcap(tmp_path / "gt.mcap", straight_line_messages([1.0, 2.0]))
    no_sonar = write_mcap(tmp_path / "ns.mcap", [m for m in straight_line_messages([1.0]) if m[0] != "/sonar_base"])
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 20)
    cases = [
        ([tmp_path / "empty"], "no recordings (*.mcap, *.bag, rosbag2 folders) in folder"),
        ([tmp_path / "missing.mcap"], "recording not found"),
        ([gt_only, "--pose", "odom"], "no odometry topic for --pose odom; pose topics present: /ground_truth_odom"),
        ([no_sonar], "no sensor_msgs/Range or LaserScan messages"),
        ([junk], "no sensor_msgs/Range or LaserScan messages"),
    ]
    for args, message in cases:
        out = tmp_path / "out"
        result = run("compute", *args, "-o", out)
        assert result.exit_code == 1, result.output
        errors = [line for line in result.output.splitlines() if line.startswith("gridmap: error:")]
        assert len(errors) == 1 and message in errors[0] and "Traceback" not in result.output
        assert not out.exists()
