"""Maps read back (PGM, map_server YAML, manifests): what is accepted, and a clear one-line
refusal naming the file and the fault for everything else."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

import gridmap.io.maps as maps
import gridmap.io.mapyaml as mapyaml
import gridmap.io.pgm as pgm
from gridmap.errors import InputError
from gridmap.io.maps import load_map, stem_of
from gridmap.io.mapyaml import inside, read_map_yaml
from gridmap.io.pgm import decode_pgm, encode_pgm, read_pgm


@pytest.mark.parametrize(
    "data, message",
    [
        (b"", "not a PGM image"),
        (b"P2 3 2", "not a PGM image"),
        (b"P2 " + b"9" * 30 + b" 1 100\n0", "not a PGM image"),
        (b"P3 1 1 255\n0 0 0", "not a PGM image (P2 or P5)"),
        (b"P2 x 1 100\n0", "malformed PGM header"),
        (b"P2 1 1 0\n0", "maxval must be 1..65535, got 0"),
        (b"P2 1 1 70000\n0", "maxval must be 1..65535, got 70000"),
        (b"P2 0 1 100\n", "PGM size 0 x 1 is empty or too large"),
        (b"P2 100000 100000 100\n0", "is empty or too large"),
        (b"P5 2 2 100\n\x00\x01\x02", "PGM image is truncated"),
        (b"P5 2 1 1000\n\x00\x01\x00", "PGM image is truncated"),  # 16-bit samples need 4 bytes
        (b"P2 2 1 100\n1", "PGM image has 1 values, expected 2"),
        (b"P2 2 1 100\n1 2.5", "values that are not whole numbers"),
        (b"P2 2 1 100\n1 " + b"9" * 30, "values that are not whole numbers"),
        (b"P2 2 1 100\n1 101", "PGM values outside 0..100"),
        (b"P2 2 1 100\n1 -1", "PGM values outside 0..100"),
    ],
)
def test_bad_pgm_images_are_refused_by_name(data, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")) as caught:
        decode_pgm(data, "m.pgm")
    assert str(caught.value).startswith("m.pgm: ") and "\n" not in str(caught.value)


def test_sixteen_bit_and_commented_pgms_read():
    levels, maxval = decode_pgm(b"P5\n# made by hand\n2 1\n# the maxval\n1000\n\x03\xe8\x00\x07")
    assert maxval == 1000 and levels.tolist() == [[1000, 7]]
    ascii_levels, _ = decode_pgm(encode_pgm(np.array([[0.0, 1.0]]), ascii=True, comment="two cells"))
    assert ascii_levels.tolist() == [[0, 100]]


def test_reading_a_pgm_file(tmp_path, monkeypatch):
    with pytest.raises(InputError, match="map image not found"):
        read_pgm(tmp_path / "none.pgm")
    with pytest.raises(InputError, match="is a folder"):
        read_pgm(tmp_path)
    image = tmp_path / "m.pgm"
    image.write_bytes(encode_pgm(np.zeros((2, 2))))
    assert read_pgm(image)[0].shape == (2, 2)
    monkeypatch.setattr(pgm, "MAX_PGM_BYTES", 4)
    with pytest.raises(InputError, match="over 1 GB, not a map image"):
        read_pgm(image)


def _yaml(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "m.yaml"
    path.write_text(text)
    return path


GOOD = "image: m.pgm\nresolution: 0.1\norigin: [1.0, 2.0, 0.0]\n"


@pytest.mark.parametrize(
    "text, message",
    [
        ("image: [unclosed\n", "not a readable map YAML"),
        ("- a list\n", "needs image, resolution and origin"),
        ("image: m.pgm\nresolution: 0.1\n", "needs image, resolution and origin"),
        ("image: ''\nresolution: 0.1\norigin: [0, 0]\n", "image must be a file name"),
        ("image: 3\nresolution: 0.1\norigin: [0, 0]\n", "image must be a file name"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0]\n", "origin must be a list of two or three numbers"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, .nan]\n", "origin must be a list of two or three numbers"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, true]\n", "origin must be a list of two or three numbers"),
        ("image: m.pgm\nresolution: fine\norigin: [0, 0]\n", "resolution must be a finite number"),
        ("image: m.pgm\nresolution: true\norigin: [0, 0]\n", "resolution must be a finite number"),
        ("image: m.pgm\nresolution: 0\norigin: [0, 0]\n", "resolution must be positive"),
        (GOOD + "occupied_thresh: 1.5\n", "must lie in \\[0, 1\\]"),
        (GOOD + "free_thresh: -0.1\n", "must lie in \\[0, 1\\]"),
        (GOOD + "free_thresh: 1.01\n", "must lie in \\[0, 1\\]"),
        (GOOD + "occupied_thresh: -0.01\n", "must lie in \\[0, 1\\]"),
        (GOOD + "occupied_thresh: .nan\n", "occupied_thresh must be a finite number"),
        (GOOD + "free_thresh: low\n", "free_thresh must be a finite number"),
        (GOOD + "negate: 2\n", "negate must be 0 or 1"),
        (GOOD + "negate: 0.5\n", "negate must be 0 or 1"),
    ],
)
def test_bad_map_yamls_are_refused_by_name(tmp_path, text, message):
    with pytest.raises(InputError, match=message) as caught:
        read_map_yaml(_yaml(tmp_path, text))
    assert str(caught.value).startswith(str(tmp_path / "m.yaml"))


def test_a_good_map_yaml_gets_its_defaults(tmp_path, monkeypatch):
    doc = read_map_yaml(_yaml(tmp_path, GOOD))
    assert doc == {
        "image": "m.pgm",
        "resolution": 0.1,
        "origin": [1.0, 2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.25,
        "mode": "trinary",
    }
    with pytest.raises(InputError, match="map YAML not found"):
        read_map_yaml(tmp_path / "none.yaml")
    (tmp_path / "bad.yaml").write_bytes(b"\xff\xfe")
    with pytest.raises(InputError, match="not a readable map YAML"):
        read_map_yaml(tmp_path / "bad.yaml")
    monkeypatch.setattr(mapyaml, "MAX_YAML_BYTES", 8)
    with pytest.raises(InputError, match="over 1 MB"):
        read_map_yaml(tmp_path / "m.yaml")


@pytest.mark.parametrize("free, occupied", [(0, 1), (1, 0), (0.0, 0.0), (1.0, 1.0)])
def test_thresholds_may_sit_on_either_end_of_their_range(tmp_path, free, occupied):
    doc = read_map_yaml(_yaml(tmp_path, GOOD + f"free_thresh: {free}\noccupied_thresh: {occupied}\nnegate: 1\n"))
    assert (doc["free_thresh"], doc["occupied_thresh"], doc["negate"]) == (free, occupied, 1)


def test_size_limits_let_a_file_of_exactly_the_limit_through(tmp_path, monkeypatch):
    path = _yaml(tmp_path, GOOD)
    monkeypatch.setattr(mapyaml, "MAX_YAML_BYTES", path.stat().st_size)
    assert read_map_yaml(path)["image"] == "m.pgm"
    image = tmp_path / "m.pgm"
    image.write_bytes(encode_pgm(np.zeros((2, 2))))
    monkeypatch.setattr(pgm, "MAX_PGM_BYTES", image.stat().st_size)
    assert read_pgm(image)[0].shape == (2, 2)


def test_an_image_that_leads_out_of_the_folder_is_refused_naming_the_yaml(tmp_path):
    from gridmap.io.mapyaml import map_image_path

    path = _yaml(tmp_path, "image: ../m.pgm\nresolution: 0.1\norigin: [0, 0]\n")
    with pytest.raises(InputError) as caught:
        map_image_path(path, read_map_yaml(path))
    assert str(caught.value).startswith(f"{path}: image must be a file in {tmp_path}")


def test_an_image_name_may_not_climb_or_be_absolute_even_inside_its_folder(tmp_path):
    maps_folder = tmp_path / "maps"
    (maps_folder / "sub").mkdir(parents=True)
    (maps_folder / "m.pgm").write_bytes(b"P2 1 1 1\n0")
    for name in ("sub/../m.pgm", str(maps_folder / "m.pgm")):
        with pytest.raises(InputError, match="must be a file in"):
            inside(maps_folder, name, "image")
    long = "x" * 100 + ".pgm"
    os.symlink(long, maps_folder / long)  # a link to itself
    with pytest.raises(InputError) as caught:
        inside(maps_folder, long, "image")
    assert str(caught.value) == f"image: cannot resolve {long[:80]!r}"  # long names cut at 80 characters
    with pytest.raises(InputError) as caught:
        inside(maps_folder, "../" + long, "image")
    assert str(caught.value) == f"image must be a file in {maps_folder}, not {('../' + long)[:80]!r}"
    away = "y" * 100 + ".pgm"
    os.symlink(tmp_path, maps_folder / away)  # a link out of the folder
    with pytest.raises(InputError) as caught:
        inside(maps_folder, away, "image")
    assert str(caught.value) == f"image must be a file in {maps_folder}, not {away[:80]!r}"


def test_an_image_name_may_not_lead_out_of_its_folder(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "secret.pgm").write_bytes(b"P2 1 1 1\n0")
    os.symlink(tmp_path / "secret.pgm", tmp_path / "maps" / "link.pgm")
    for name in ("/etc/passwd", "../secret.pgm", "", "link.pgm"):
        with pytest.raises(InputError, match="must be a file in"):
            inside(tmp_path / "maps", name, "image")
    assert inside(tmp_path / "maps", "sub/m.pgm", "image") == tmp_path / "maps" / "sub" / "m.pgm"


@pytest.mark.parametrize(
    "name, stem",
    [
        ("run.json", "run"),
        ("run.diff.png", "run"),
        ("run.map.mcap", "run"),
        ("run.occ.pgm", "run"),
        ("run.pgm", "run"),
        ("run.v2.saver.yaml", "run.v2"),
        ("run.v2.score.pgm", "run.v2"),  # a layer image: its last two suffixes go
        ("run.v2.txt", "run.v2"),  # anything else: only its last
    ],
)
def test_any_file_of_a_set_names_its_stem(name, stem):
    assert stem_of(Path("out") / name) == (Path("out"), stem)


@pytest.fixture()
def written(small_recording, tmp_path):
    from click.testing import CliRunner

    from gridmap.cli import main

    result = CliRunner().invoke(main, ["compute", str(small_recording), "-o", str(tmp_path / "set")])
    assert result.exit_code == 0, result.output
    return tmp_path / "set"


def _edit_manifest(folder: Path, change) -> Path:
    path = folder / "small.json"
    manifest = json.loads(path.read_text())
    change(manifest)
    path.write_text(json.dumps(manifest))
    return path


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda m: m.pop("grid"), "not a gridmap manifest"),
        (lambda m: m["grid"].pop("rows"), "the manifest's grid is not origin, resolution, rows and cols"),
        (lambda m: m["grid"].update(resolution=-1), "the manifest's grid: "),
        (lambda m: m.update(model="nope"), "names a theory gridmap cannot rebuild"),
        (lambda m: m["files"].pop("occ"), "the layers written do not include 'occ'"),
        (lambda m: m["grid"].update(rows=m["grid"]["rows"] + 1), "the occ layer is"),
        (lambda m: m["files"].update(occ="../../etc/passwd"), "must be a file in"),
        (lambda m: m["files"].update(occ=3), "the manifest lists no occ layer"),
    ],
)
def test_a_damaged_manifest_is_refused_by_name(written, change, message):
    path = _edit_manifest(written, change)
    with pytest.raises(InputError, match=message) as caught:
        load_map(path)
    assert str(caught.value).startswith(str(path))


def test_a_layer_of_another_size_says_both_sizes(written):
    path = _edit_manifest(written, lambda m: m["grid"].update(rows=m["grid"]["rows"] + 1))
    manifest = json.loads(path.read_text())
    rows, cols = manifest["grid"]["rows"], manifest["grid"]["cols"]
    assert rows - 1 != cols  # a square map would hide a swapped side
    with pytest.raises(InputError) as caught:
        load_map(path)
    assert str(caught.value) == f"{path}: the occ layer is {cols} x {rows - 1}, the grid {cols} x {rows}"


def test_a_map_read_back_keeps_the_options_it_was_made_with(small_recording, tmp_path):
    from click.testing import CliRunner

    from gridmap.cli import main

    args = ["compute", str(small_recording), "-o", str(tmp_path), "--eps", "0.3", "--delta", "0.1"]
    assert CliRunner().invoke(main, args).exit_code == 0
    loaded = load_map(tmp_path / "small.json")
    assert loaded.label == "p1/bayes eps 0.3 delta 0.1 max-range skip"


@pytest.mark.parametrize("negate", [0, 1])
@pytest.mark.parametrize("given", ["site.saver.yaml", "site.pgm"])
def test_a_bare_map_server_map_reads_by_either_file(tmp_path, negate, given):
    from gridmap.grid import GridSpec
    from gridmap.io.mapyaml import map_yaml

    occ = np.array([[0.0, 0.49, 0.5], [0.51, 1.0, 0.2]])  # row 0 at the bottom
    (tmp_path / "site.pgm").write_bytes(encode_pgm(occ if negate else 1 - occ))
    yaml_text = map_yaml("site.pgm", GridSpec(1.5, -2.5, 0.05, 2, 3), negate=negate).decode()
    (tmp_path / "site.saver.yaml").write_text(yaml_text.replace("- 0.0\n", "- 0.7\n"))  # a yaw, ignored
    if given == "site.pgm":
        (tmp_path / "site.yaml").write_text((tmp_path / "site.saver.yaml").read_text())
    loaded = load_map(tmp_path / given, model="p1")
    assert loaded.label == "p1" and loaded.manifest is None
    assert (loaded.grid.origin_x, loaded.grid.origin_y, loaded.grid.resolution) == (1.5, -2.5, 0.05)
    np.testing.assert_allclose(loaded.score, occ, atol=1e-12)
    np.testing.assert_array_equal(loaded.observed, occ != 0.5)  # one level off 0.5 is a reading


def test_an_old_manifest_without_its_layer_list_reads_the_occ_and_ept_layers(small_recording, tmp_path):
    from click.testing import CliRunner

    from gridmap.cli import main

    args = ["compute", str(small_recording), "-o", str(tmp_path), "--model", "fuzzy", "--fuse", "min"]
    assert CliRunner().invoke(main, args).exit_code == 0
    whole = load_map(tmp_path / "small.json")
    path = _edit_manifest(tmp_path, lambda m: m.pop("layers"))
    np.testing.assert_array_equal(load_map(path).score, whole.score)  # the fuzzy score needs both


def test_manifests_that_are_not_json_or_too_big(written, monkeypatch):
    path = written / "small.json"
    path.write_text("{not json")
    with pytest.raises(InputError, match="not readable JSON"):
        load_map(path)
    path.write_text("[1, 2]")
    with pytest.raises(InputError, match="not a gridmap manifest"):
        load_map(path)
    monkeypatch.setattr(maps, "MAX_MANIFEST_BYTES", 2)
    with pytest.raises(InputError, match="over 4 MB"):
        load_map(path)
    monkeypatch.setattr(maps, "MAX_MANIFEST_BYTES", path.stat().st_size)  # exactly at the limit: read
    with pytest.raises(InputError) as caught:
        load_map(path)
    assert str(caught.value) == f"{path}: not a gridmap manifest"  # read, and found to be a list


def test_an_older_manifest_with_eps_and_delta_reads(written):
    path = _edit_manifest(written, lambda m: (m.pop("options"), m.update(eps=0.2, delta=0.1)))
    assert "eps 0.2 delta 0.1" in load_map(path).label


def test_a_bare_map_server_map_needs_its_model_and_reads_with_it(written):
    (written / "small.json").unlink()
    with pytest.raises(InputError, match="no manifest small.json beside it; give --model"):
        load_map(written / "small.yaml")
    loaded = load_map(written / "small.yaml", model="p1", fuse="bayes")
    assert loaded.label == "p1/bayes" and loaded.manifest is None
    occ, _ = read_pgm(written / "small.occ.pgm")
    np.testing.assert_allclose(loaded.score, occ[::-1] / 100)  # negate: 1, the image is P(occ)
    assert loaded.observed.any() and not loaded.observed.all()


@pytest.mark.parametrize(
    "data, levels, maxval",
    [
        (b"P2 2 1 1\n0 1", [[0, 1]], 1),  # a bilevel image
        (b"P5 1 1 255\n\xff\n", [[255]], 255),  # one byte per sample up to 255, trailing bytes ignored
        (b"P5 1 1 256\n\x01\x00", [[256]], 256),  # two bytes from 256 on, most significant first
        (b"P5 1 1 65535\n\xff\xff", [[65535]], 65535),
        (b"P2 00000000000000000002 1 100\n3 4", [[3, 4]], 100),  # a field of 20 characters still reads
    ],
)
def test_pgm_images_at_the_edges_of_the_format(data, levels, maxval):
    got, got_maxval = decode_pgm(data)
    assert got.tolist() == levels and got_maxval == maxval and got.dtype == np.int64


@pytest.mark.parametrize(
    "data, message",
    [
        (b"P2 1 1 65536\n0", "maxval must be 1..65535, got 65536"),
        (b"P2 1 0 100\n", "PGM size 1 x 0 is empty or too large"),
        (b"P2 000000000000000000002 1 100\n3 4", "not a PGM image"),
    ],
)
def test_pgm_images_just_past_the_edges(data, message):
    with pytest.raises(InputError, match=re.escape(message)):
        decode_pgm(data)


def test_pgm_size_limit_is_inclusive(monkeypatch):
    monkeypatch.setattr(pgm, "MAX_CELLS", 6)
    assert decode_pgm(b"P2 3 2 9\n1 2 3 4 5 6")[0].shape == (2, 3)
    with pytest.raises(InputError, match="is empty or too large"):
        decode_pgm(b"P2 7 1 9\n1 2 3 4 5 6 7")


def test_a_bad_pgm_file_is_named_in_its_error(tmp_path):
    bad = tmp_path / "m.pgm"
    bad.write_bytes(b"P2 2 1 100\n1")
    with pytest.raises(InputError, match=re.escape(f"{bad}: PGM image has 1 values, expected 2")):
        read_pgm(bad)
    (tmp_path / "file").write_text("")
    with pytest.raises(
        InputError, match=re.escape(f"cannot read map image {tmp_path / 'file' / 'm.pgm'}: Not a directory")
    ):
        read_pgm(tmp_path / "file" / "m.pgm")


def test_the_pgm_functions_defaults_are_a_binary_image_and_a_plain_source_name():
    assert encode_pgm(np.zeros((1, 2))) == b"P5\n# gridmap\n2 1\n100\n\x00\x00"
    with pytest.raises(InputError) as caught:
        decode_pgm(b"junk")
    assert str(caught.value) == "PGM: not a PGM image"


@pytest.mark.parametrize(
    "maxval, levels, observed",
    [
        (1, [0, 1], [True, True]),  # black and white: every cell is known
        (255, [126, 127, 128, 129], [True, False, False, True]),  # the two levels nearest 0.5 are unknown
        (100, [49, 50, 51], [True, False, True]),
        (2, [0, 1, 2], [True, False, True]),
        (3, [0, 1, 2, 3], [True, False, False, True]),  # 1/3 and 2/3 lie a float's width off half a level
        (7, [2, 3, 4, 5], [True, False, False, True]),
        (65535, [32766, 32767, 32768, 32769], [True, False, False, True]),
    ],
)
@pytest.mark.parametrize("negate", [0, 1])
def test_a_bare_map_is_unobserved_only_at_the_levels_nearest_one_half(tmp_path, maxval, levels, observed, negate):
    from gridmap.grid import GridSpec
    from gridmap.io.mapyaml import map_yaml

    row = " ".join(map(str, levels))
    (tmp_path / "m.pgm").write_bytes(f"P2 {len(levels)} 1 {maxval}\n{row}\n".encode())
    (tmp_path / "m.yaml").write_bytes(map_yaml("m.pgm", GridSpec(0.0, 0.0, 0.1, 1, len(levels)), negate=negate))
    mask = load_map(tmp_path / "m.yaml", model="p1").observed
    assert mask.dtype == bool and mask[0].tolist() == observed  # a mask, which the metrics combine with &
