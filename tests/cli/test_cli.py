import json
import math
import re

import numpy as np
import pytest
from click.testing import CliRunner

from gridmap.app.options import GridOptions
from gridmap.cli import main
from gridmap.errors import ParameterError
from gridmap.grid import GridSpec
from gridmap.io.pgm import decode_pgm
from tests.bagtools import straight_line_messages, write_mcap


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
    for name in ("ept", "score"):  # each image says what it holds, asked for or not
        assert (
            f"\n# gridmap fuzzy/product layer {name}\n".encode() in (tmp_path / f"small.{name}.pgm").read_bytes()[:80]
        )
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
        (["--resolution", "0"], "Invalid value for '--resolution': 0 is not >= 0.0001", 2),
        (["--size", "0", "5"], "Invalid value for '--size': 0 is not a number of cells", 2),
        (["--size", "200000", "200000"], "grid of 200000 x 200000 cells needs about 1220703 MB", 1),
        (["--origin", "2e7", "0"], "grid origin x must be a finite number of metres within 1e7", 1),
        (["--jobs", "0"], "Invalid value for '-j' / '--jobs'", 2),
        (["--snapshot-every", "5"], "--snapshot-every goes with --mcap (the snapshots are written into it)", 1),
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


@pytest.mark.parametrize(
    "args, check",
    [
        (["--origin", "-1.0", "-1.0"], lambda g: g["origin"][:2] == [-1.0, -1.0] and g["rows"] > 10),
        (["--size", "40", "50"], lambda g: (g["rows"], g["cols"]) == (40, 50)),
        (
            ["--origin", "0", "0", "--size", "30", "20"],
            lambda g: (g["origin"], g["rows"], g["cols"]) == ([0, 0], 30, 20),
        ),
    ],
)
def test_origin_or_size_alone_fix_that_part_and_fit_the_rest(small_recording, tmp_path, args, check):
    result = run("compute", small_recording, "-o", tmp_path, "--max-range", "use", *args)
    assert result.exit_code == 0, result.output
    grid = json.loads((tmp_path / "small.json").read_text())["grid"]
    assert check(grid), grid
    assert run("compute", small_recording, "-o", tmp_path / "fitted", "--max-range", "use").exit_code == 0
    fitted = json.loads((tmp_path / "fitted" / "small.json").read_text())["grid"]
    if "--size" not in args:  # the fitted part reaches as far as the fitted grid does
        top = fitted["origin"][1] + fitted["rows"] * fitted["resolution"]
        assert grid["origin"][1] + grid["rows"] * grid["resolution"] >= top - 1e-9
    if "--origin" not in args:
        assert grid["origin"] == fitted["origin"]


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: GridOptions(resolution=0.0), "--resolution must be a positive number of metres, got 0.0"),
        (lambda: GridOptions(resolution=math.nan), "--resolution must be a positive number of metres"),
        (lambda: GridOptions(origin=(math.inf, 0.0)), "--origin must be finite numbers of metres, got inf 0.0"),
        (lambda: GridOptions(size=(0, 5)), "--size must be positive numbers of cells, got 0 5"),
        (lambda: GridOptions(origin=(2e7, 0.0)), "grid origin x must be a finite number of metres within 1e7"),
        (lambda: GridOptions(size=(200_000, 200_000)), "over the limit of"),
        (lambda: GridSpec(0, 0, 1e-5, 2, 2), "below the 0.1 mm this tool supports"),
        (lambda: GridSpec(0, 0, 0.1, 0, 2), "grid size must be positive, got 0 x 2"),
        (lambda: GridSpec.around(0, 0, math.nan, 1, 0.1), "outside the 1e7 m this tool maps"),
        (lambda: GridSpec.around(0, 0, 1, 1, -0.1), "--resolution must be a positive number of metres"),
    ],
)
def test_grids_the_library_is_asked_for_are_checked(make, message):
    with pytest.raises(ParameterError, match=re.escape(message)):
        make()


@pytest.mark.parametrize(
    "failure, message, code",
    [
        (RecursionError, "gridmap: error: the input nests too deeply to read", 1),
        (MemoryError, "gridmap: error: out of memory; try a coarser --resolution or a smaller input", 1),
        (KeyboardInterrupt, "gridmap: error: interrupted", 130),
    ],
)
def test_failures_deep_inside_a_command_are_one_line(monkeypatch, failure, message, code):
    import gridmap.app.models as models

    def fail():
        raise failure()

    monkeypatch.setattr(models, "describe_theories", fail)
    result = CliRunner().invoke(main, ["models"])
    assert result.exit_code == code and result.output.strip() == message


def test_the_progress_bar_clears_its_line_for_messages(monkeypatch, capsys):
    from gridmap.cli.group import Progress

    with Progress(3, "mapping") as bar:
        bar.visible = True  # as on a terminal
        bar.update()
        bar.echo("one line between")
        bar.to(3)
    captured = capsys.readouterr()
    assert "\r\x1b[K" in captured.err and captured.out == "one line between\n"


def test_a_log_of_only_max_range_readings_says_what_to_do(tmp_path):
    from gridmap.constants import TYPE_RANGE
    from gridmap.recording import rosmsg

    msgs = [
        (topic, kind, t, rosmsg.range_msg(t, "sonar_0", 0.4, 0.05, 3.0, 3.0) if kind == TYPE_RANGE else msg)
        for topic, kind, t, msg in straight_line_messages([1.0, 2.0, 3.0])
    ]
    blank = write_mcap(tmp_path / "blank.mcap", msgs)
    result = run("compute", blank, "-o", tmp_path / "o")
    assert result.exit_code == 1 and not (tmp_path / "o").exists()
    assert "all 3 readings are max-range readings, which --max-range skip leaves out; try --max-range clear or use" in (
        result.output
    )
    assert run("compute", blank, "-o", tmp_path / "o", "--max-range", "clear").exit_code == 0


def test_pose_choices_that_cannot_be_met_say_what_there_is(small_recording, tmp_path):
    no_poses = write_mcap(
        tmp_path / "odom.mcap", [m for m in straight_line_messages([1.0, 2.0]) if m[0] != "/ground_truth_odom"]
    )
    cases = [
        ([small_recording, "--pose-topic", "/nope"], "no topic /nope for --pose-topic; topics seen:"),
        (
            [small_recording, "--pose-topic", "/sonar_base"],
            "--pose-topic /sonar_base is a sensor_msgs/msg/Range, not a pose",
        ),
        ([no_poses, "--pose", "ground-truth"], "no ground-truth pose topic for --pose ground-truth"),
        ([no_poses, "--pose", "encoders"], "no /joint_states for --pose encoders; topics seen: /tf_static"),
    ]
    for args, message in cases:
        result = run("compute", *args, "-o", tmp_path / "o")
        assert result.exit_code == 1 and message in result.output, (args, result.output)
        assert not (tmp_path / "o").exists()
    by_topic = run("compute", small_recording, "--pose-topic", "/joint_states", "-o", tmp_path / "wheels")
    assert by_topic.exit_code == 0 and "pose /joint_states (encoders)" in by_topic.output, by_topic.output


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["compute", "--size", "10", "-o", "x"],
            "'-o' is not a number of cells (a whole number, 1 or more); --size takes",
        ),
        (["compute", "--size", "0", "5"], "0 is not a number of cells"),
        (["record", "--seed", "-4", "-o", "x.mcap"], "-4 is not a seed (a whole number, 0 or more)"),
        (["record", "--seed", "1.5", "-o", "x.mcap"], "'1.5' is not a seed"),
    ],
)
def test_whole_number_options_say_what_they_take(args, message):
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2 and message in result.output


def test_help_shows_bounds_and_defaults_in_words():
    record_help = CliRunner().invoke(main, ["record", "--help"]).output
    compute_help = " ".join(CliRunner().invoke(main, ["compute", "--help"]).output.split())
    assert "<=x<=" not in record_help and "--seed INTEGER" in record_help
    for option in ("--origin X Y", "--size ROWS COLS", "--clear-range NUMBER", "--range-cap NUMBER"):
        assert re.search(re.escape(option) + r"[^\[]*\[default: ", compute_help), option


def test_default_recording_names_hold_the_world(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    for world in ("office", "random:7"):
        result = runner.invoke(main, ["record", "--world", world, "--steps", "3"])
        assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.glob("*.mcap")) == [
        "gridmap-office-tour-seed0.mcap",
        "gridmap-random-7-tour-seed0.mcap",
    ]
    again = runner.invoke(main, ["record", "--world", "office", "--steps", "3"])
    assert again.exit_code == 1 and "already exists" in again.output


def test_the_command_list_is_not_cut_short():
    listing = CliRunner().invoke(main, ["--help"]).output.split("Commands:")[1]
    lines = [line for line in listing.splitlines() if line.strip()]
    assert len(lines) >= 13 and not any(line.rstrip().endswith("...") for line in lines)


def test_help_starts_without_the_numeric_stack():
    """`gridmap --help` answers at once, without numpy; a command's --help and `gridmap models` load
    the theory registry (numpy) but not numba or scipy, which come with the work."""
    import subprocess
    import sys

    probe = (
        "import sys; from gridmap.cli import main\n"
        "for args in (['--help'], ['compute', '--help'], ['sweep', '--help'], ['run', '--help'], ['models']):\n"
        "    try:\n"
        "        main(args)\n"
        "    except SystemExit:\n"
        "        pass\n"
        "    print(args[0], sorted(m for m in ('numpy', 'numba', 'scipy') if m in sys.modules), file=sys.stderr)\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    loaded = dict(line.split(" ", 1) for line in done.stderr.strip().splitlines())
    assert loaded == {
        "--help": "[]",
        "compute": "['numpy']",
        "sweep": "['numpy']",
        "run": "['numpy']",
        "models": "['numpy']",
    }
