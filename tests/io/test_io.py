import errno
import io
import json
import os
import sys
import time

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from PIL import Image, ImageFont

from gridmap.app.compute import map_recording
from gridmap.app.options import ComputeOptions
from gridmap.app.written import write_maps
from gridmap.grid import GridSpec
from gridmap.io.mapyaml import map_yaml, read_map_yaml
from gridmap.io.pgm import decode_pgm, encode_pgm
from gridmap.world import load_world

layers = arrays(np.float64, st.tuples(st.integers(1, 12), st.integers(1, 12)), elements=st.floats(0.0, 1.0))


@given(values=layers, ascii=st.booleans())
def test_pgm_round_trips_100_levels(values, ascii):
    data = encode_pgm(values, ascii=ascii)
    levels, maxval = decode_pgm(data)
    assert maxval == 100
    # Stored top row first: row 0 of the map is the last image row.
    assert np.array_equal(levels[::-1], np.rint(values * 100).astype(int))
    image = Image.open(io.BytesIO(data))
    assert image.mode == "L" and image.size == (values.shape[1], values.shape[0])
    # pillow stretches maxval 100 to 255; the 100 levels still come back exactly.
    assert np.array_equal(np.rint(np.asarray(image, dtype=float) * 100 / 255).astype(int), levels)


def test_map_yaml_is_a_map_server_map():
    grid = GridSpec(-2.5, -1.0, 0.05, 40, 60)
    doc = yaml.safe_load(map_yaml("m.occ.pgm", grid))
    assert doc == {
        "image": "m.occ.pgm",
        "mode": "trinary",
        "resolution": 0.05,
        "origin": [-2.5, -1.0, 0.0],
        "negate": 1,
        "occupied_thresh": 0.65,
        "free_thresh": 0.25,
    }
    # In map_saver's order, so that a map of ours reads like one it wrote.
    assert list(doc) == ["image", "mode", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"]


def test_compute_outputs_show_the_walls(bundled, tmp_path):
    mapped = map_recording(bundled, ComputeOptions())
    written = write_maps(mapped, tmp_path, "m")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["m.ept.pgm", "m.json", "m.occ.pgm", "m.png", "m.yaml"]
    doc = read_map_yaml(tmp_path / "m.yaml")
    grid = mapped.result.grid
    assert doc["origin"][:2] == [grid.origin_x, grid.origin_y] and doc["image"] == "m.occ.pgm"
    levels, maxval = decode_pgm((tmp_path / "m.occ.pgm").read_bytes())
    assert maxval == 100 and levels.shape == grid.shape
    # The lower-left pixel of the image is the cell at the YAML's origin.
    assert levels[-1, 0] == round(100 * mapped.result.layers["occ"][0, 0])
    truth = load_world("default").rasterise(grid)
    png = np.asarray(Image.open(tmp_path / "m.png").convert("L"), dtype=float)
    scale = png.shape[0] // grid.rows
    cells = png[::scale, ::scale][::-1][: grid.rows, : grid.cols]
    observed = mapped.result.observed
    near_wall = truth.copy()
    for axis in (0, 1):
        near_wall |= np.roll(near_wall, 1, axis) | np.roll(near_wall, -1, axis)
    dark = cells < 90
    assert dark.sum() > 300 and (dark & near_wall).sum() / dark.sum() > 0.6  # what is dark is wall
    assert cells[~near_wall & observed].mean() > cells[truth & observed].mean() + 40
    assert (cells[~observed] != cells[~near_wall & observed].mean()).all()  # unknown looks different
    assert (
        written.manifest["readings"]["used"] == 4369
        and written.manifest["max_range"] == "skip"
        and written.manifest["model"] == "p1"
    )


@pytest.mark.parametrize("failing", [0, 1, 2])
def test_a_write_that_fails_half_way_leaves_the_old_files_and_no_temporary(tmp_path, monkeypatch, failing):
    import gridmap.io.atomic as atomic

    names = ["a.pgm", "b.png", "c.json"]
    for name in names:
        (tmp_path / name).write_bytes(b"old " + name.encode())
    real_fdopen = os.fdopen
    opened = []

    class HalfWriter:
        """Writes the first half of what it is given, then fails like a full disk."""

        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def write(self, data):
            self.f.write(data[: len(data) // 2])
            self.f.flush()
            raise OSError(errno.ENOSPC, "No space left on device")

    def fdopen(fd, mode):
        opened.append(fd)
        f = real_fdopen(fd, mode)
        return HalfWriter(f) if len(opened) == failing + 1 else f

    monkeypatch.setattr(atomic.os, "fdopen", fdopen)
    with pytest.raises(OSError, match="No space"):
        atomic.write_set({tmp_path / n: b"new " * 1000 for n in names}, remove=[tmp_path / "a.pgm"])
    assert sorted(p.name for p in tmp_path.iterdir()) == names  # no temporary left
    assert all((tmp_path / n).read_bytes() == b"old " + n.encode() for n in names)


def test_panels_sit_side_by_side_each_under_its_label():
    from gridmap.io.png import LABEL_HEIGHT, PANEL_GAP, panels_png

    rng = np.random.default_rng(0)
    tiles = [rng.integers(0, 256, (3, 20, 3), dtype=np.uint8) for _ in range(3)]
    sheet = np.asarray(Image.open(io.BytesIO(panels_png([(f"layer {k}", t) for k, t in enumerate(tiles)], scale=5))))
    w, h = 20 * 5, 3 * 5
    assert sheet.shape == (h + LABEL_HEIGHT, 3 * (w + PANEL_GAP) - PANEL_GAP, 3)
    for k, tile in enumerate(tiles):
        x = k * (w + PANEL_GAP)
        panel = sheet[LABEL_HEIGHT:, x : x + w]
        np.testing.assert_array_equal(panel, np.repeat(np.repeat(tile, 5, axis=0), 5, axis=1))  # nearest, no blur
        label = sheet[:LABEL_HEIGHT, x : x + w]
        dark = label.max(axis=2) < 80
        assert dark.sum() > 20  # the label drawn dark on white
        ink = label.min(axis=2) < 255
        rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
        left, top, right, bottom = ImageFont.load_default(size=14).getbbox(f"layer {k}")
        # 14 px text set 2 px in from its panel's edge and 3 px down from the top.
        assert (cols[0], rows[0], rows[-1] + 1) == (2 + left, 3 + top, 3 + bottom)
        assert 0 <= 2 + right - (cols[-1] + 1) <= 1  # the last glyph's advance may end past its ink
        if k:
            assert (sheet[:, x - PANEL_GAP : x] == 255).all()  # a white gap between panels
    assert (sheet[:2, :, :] == 255).all()  # the label strip is white above the text


def test_a_signal_during_a_held_block_acts_when_the_block_ends():
    import signal

    from gridmap.io.atomic import signals_held

    # Python's own handler, whatever the runner (a mutation tester, say) installed before.
    outer = signal.signal(signal.SIGINT, signal.default_int_handler)
    reached_the_end = False
    try:
        with pytest.raises(KeyboardInterrupt):
            with signals_held():
                os.kill(os.getpid(), signal.SIGINT)
                reached_the_end = True  # held: the block runs to its end first
        assert reached_the_end
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the usual handler is back
    finally:
        signal.signal(signal.SIGINT, outer)


def test_temporaries_of_dead_writers_are_cleared_and_live_ones_kept(tmp_path):
    import subprocess

    from gridmap.io.atomic import write_atomic

    dead = subprocess.Popen(["true"])
    dead.wait()
    # A live writer that any signal but 0 would end (whatever the test runner ignores).
    writer = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import signal, time\nfor s in (1, 2, 15): signal.signal(s, signal.SIG_DFL)\ntime.sleep(60)",
        ]
    )
    try:
        time.sleep(0.5)  # its handlers are set
        stale = tmp_path / f".m.pgm.{dead.pid}.abc.tmp"
        live = tmp_path / f".m.pgm.{writer.pid}.def.tmp"
        odd = tmp_path / ".m.pgm.notapid.tmp"
        for p in (stale, live, odd):
            p.write_bytes(b"half")
        write_atomic(tmp_path / "m.pgm", b"whole")
        assert (tmp_path / "m.pgm").read_bytes() == b"whole"
        assert not stale.exists() and live.exists() and odd.exists()
        with pytest.raises(subprocess.TimeoutExpired):  # only asked whether it runs, not signalled
            writer.wait(timeout=0.5)
    finally:
        writer.kill()
        writer.wait()


def test_a_writer_killed_before_its_rename_leaves_a_temporary_that_the_next_write_clears(tmp_path, monkeypatch):
    import subprocess

    from gridmap.io import atomic

    dead = subprocess.Popen(["true"])
    dead.wait()
    monkeypatch.setattr(atomic.os, "getpid", lambda: dead.pid)
    staged = atomic._Staged(tmp_path / "m.pgm", b"half")  # killed here: neither renamed nor removed
    monkeypatch.undo()
    assert staged.tmp is not None and staged.tmp.parent == tmp_path  # beside its file, so the rename is atomic
    assert [p.name for p in tmp_path.iterdir()] == [staged.tmp.name]
    atomic.write_atomic(tmp_path / "m.pgm", b"whole")
    assert [p.name for p in tmp_path.iterdir()] == ["m.pgm"]


def test_temporaries_of_other_users_writers_are_left_and_the_search_goes_on(tmp_path, monkeypatch):
    from gridmap.io import atomic

    foreign, dead = range(1000, 1010), range(2000, 2010)  # pids: alive under another user / gone

    def kill(pid, signal):
        raise PermissionError if pid in foreign else ProcessLookupError

    for pid in (*foreign, *dead):
        (tmp_path / f".m.pgm.{pid}.x.tmp").write_bytes(b"half")
    monkeypatch.setattr(atomic.os, "kill", kill)
    atomic._clean_stale(tmp_path / "m.pgm")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f".m.pgm.{pid}.x.tmp" for pid in foreign)


def test_a_set_replaces_files_follows_the_umask_and_removes_only_what_it_does_not_write(tmp_path):
    from gridmap.io.atomic import _UMASK, write_set

    for name in ("old.png", "kept.json", "a.pgm"):
        (tmp_path / name).write_bytes(b"old")
    write_set(
        {tmp_path / "sub" / "a.pgm": b"A", tmp_path / "a.pgm": b"B", tmp_path / "kept.json": b"C"},
        remove=[tmp_path / "old.png", tmp_path / "kept.json", tmp_path / "never.there"],
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.pgm", "kept.json", "sub"]  # no temporary left
    assert [(tmp_path / n).read_bytes() for n in ("sub/a.pgm", "a.pgm", "kept.json")] == [b"A", b"B", b"C"]
    assert (tmp_path / "a.pgm").stat().st_mode & 0o777 == 0o666 & ~_UMASK


def test_stale_temporaries_are_matched_by_the_exact_file_name(tmp_path):
    import subprocess

    from gridmap.io.atomic import glob_escape, write_atomic

    assert glob_escape("m[1]*?.pgm") == "m[[]1][*][?].pgm"
    dead = subprocess.Popen(["true"])
    dead.wait()
    mine = tmp_path / f".m[1].pgm.{dead.pid}.abc.tmp"
    other = tmp_path / f".m1.pgm.{dead.pid}.abc.tmp"  # another file's: "[1]" is not a pattern here
    for p in (mine, other):
        p.write_bytes(b"half")
    write_atomic(tmp_path / "m[1].pgm", b"whole")
    assert not mine.exists() and other.exists()


@pytest.mark.parametrize("handler", ["callable", "ignored"])
def test_a_held_signal_goes_to_the_handler_that_was_there_before(handler):
    import signal

    from gridmap.io.atomic import signals_held

    called = []
    before = (lambda signum, frame: called.append(signum)) if handler == "callable" else signal.SIG_IGN
    outer = signal.signal(signal.SIGHUP, before)
    try:
        with signals_held():
            os.kill(os.getpid(), signal.SIGHUP)
            os.kill(os.getpid(), signal.SIGHUP)
            assert called == []  # held
        assert called == ([signal.SIGHUP] if handler == "callable" else [])  # once, after the block
    finally:
        signal.signal(signal.SIGHUP, outer)


def test_previews_are_scaled_to_about_600_pixels_and_pgms_carry_their_comment():
    from gridmap.io.png import scale_for

    assert scale_for((100, 300, 3)) == 2 and scale_for((700, 10, 3)) == 1 and scale_for((10, 10, 3)) == 8
    assert b"\n# gridmap p1/bayes layer occ\n" in encode_pgm(np.zeros((1, 1)), comment="gridmap p1/bayes layer occ")


def test_previews_are_enlarged_by_whole_pixels_to_the_scale_asked_or_chosen():
    from gridmap.io.png import encode_png

    rgb = np.random.default_rng(1).integers(0, 256, (100, 300, 3), dtype=np.uint8)
    for scale, size in ((None, (600, 200)), (3, (900, 300)), (1, (300, 100))):
        image = Image.open(io.BytesIO(encode_png(rgb, scale=scale)))
        assert image.size == size and image.mode == "RGB"
        factor = size[0] // 300
        np.testing.assert_array_equal(np.asarray(image), np.repeat(np.repeat(rgb, factor, axis=0), factor, axis=1))


def test_brightness_is_exact_at_both_ends_and_the_score_preview_is_black_for_walls():
    from gridmap.io.png import UNKNOWN_RGB, brightness_rgb, preview_rgb

    values = np.array([[0.0, 1.0, 0.5, 0.3]])
    observed = np.array([[True, True, True, False]])
    np.testing.assert_array_equal(brightness_rgb(values, observed)[0], [[0] * 3, [255] * 3, [128] * 3, UNKNOWN_RGB])
    np.testing.assert_array_equal(preview_rgb(values, observed)[0], [[255] * 3, [0] * 3, [128] * 3, UNKNOWN_RGB])


def test_a_multi_layer_preview_labels_its_panels(monkeypatch):
    import gridmap.io.png as png
    from gridmap.models import build_model

    labels = []
    monkeypatch.setattr(png, "panels_png", lambda panels: labels.extend(label for label, _ in panels) or b"")
    theory = build_model("ds", "dempster")
    layers = theory.outputs({name: np.zeros((2, 2)) for name in theory.layers})
    png.map_png(theory, layers, np.ones((2, 2), dtype=bool))
    assert labels == [
        "score (black = occupied)",
        "occ (black = 1)",
        "ept (white = 1)",
        "unk (white = 1)",
        "conflict (white = 1)",
    ]
    labels.clear()
    fuzzy = build_model("fuzzy", "product")
    png.map_png(fuzzy, fuzzy.outputs({n: np.zeros((2, 2)) for n in fuzzy.layers}), np.ones((2, 2), dtype=bool))
    assert labels == ["score (black = occupied)", "ept (black = 1)", "occ (white = 1)"]


def test_yaml_origins_are_written_as_a_person_would():
    grid = GridSpec(0.1 - 0.4, -(0.1 + 0.2), 0.1, 5, 5)  # -0.30000000000000004 both
    assert b"origin:\n- -0.3\n- -0.3\n- 0.0\n" in map_yaml("m.pgm", grid)


def test_every_registered_map_format_is_a_choice_and_writes_what_its_manifest_names(small_recording, tmp_path):
    from click.testing import CliRunner

    from gridmap.cli import main
    from gridmap.cli.maps import compute
    from gridmap.io.writers import FORMATS

    choices = next(p.type.choices for p in compute.params if p.name == "fmt")
    assert tuple(choices) == tuple(FORMATS)
    for name in FORMATS:
        out = tmp_path / name
        result = CliRunner().invoke(main, ["compute", str(small_recording), "-o", str(out), "--format", name])
        assert result.exit_code == 0, result.output
        manifest = json.loads((out / "small.json").read_text())
        assert sorted(manifest["files"].values()) == sorted(p.name for p in out.iterdir())
