"""At home in the tool chain: maps in MCAP, Nav2 map_saver files, repair of cut files, no silent overwrites."""

import io
import json
import math
import os

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from PIL import Image
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from gridmap.cli import main
from gridmap.io.mapyaml import read_map_yaml
from gridmap.io.pgm import read_pgm
from tests.helpers import ReadBack


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def map_io_load(yaml_path):
    """navigation2 map_io.cpp's loadMapFromFile, written out: the OccupancyGrid map_server serves, row 0 at
    the bottom (100 occupied, 0 free, -1 unknown)."""
    doc = read_map_yaml(yaml_path)
    image = yaml_path.parent / doc["image"]
    if image.suffix == ".pgm":
        levels, maxval = read_pgm(image)
        shade, alpha = levels / maxval, np.ones(levels.shape, bool)
    else:
        rgba = np.asarray(Image.open(image).convert("RGBA"), dtype=float)
        shade, alpha = rgba[..., :3].mean(axis=2) / 255, rgba[..., 3] == 255
    # In single precision with both thresholds inclusive, as map_io compares them.
    occ = (shade if doc["negate"] else 1.0 - shade).astype(np.float32)
    occupied, free = np.float32(doc["occupied_thresh"]), np.float32(doc["free_thresh"])
    grid = np.full(occ.shape, -1, dtype=int)
    grid[occ >= occupied] = 100
    grid[occ <= free] = 0
    if doc["mode"] == "scale":
        between = (occ > free) & (occ < occupied)
        grid[between] = np.rint((occ[between] - free) / (occupied - free) * 100)
        grid[~alpha] = -1
    return grid[::-1]


def test_map_mcap_matches_the_pgm_and_yaml_in_mcap_and_rosbags(small_recording, tmp_path):
    result = run("compute", small_recording, "-o", tmp_path, "--mcap", "--snapshot-every", "10")
    assert result.exit_code == 0, result.output
    doc = read_map_yaml(tmp_path / "small.yaml")
    levels, _ = read_pgm(tmp_path / "small.occ.pgm")
    manifest = json.loads((tmp_path / "small.json").read_text())
    with open(tmp_path / "small.map.mcap", "rb") as f:
        messages = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    maps = [(m.log_time, d) for _, c, m, d in messages if c.topic == "/map"]
    assert [t for t, _ in maps] == sorted(t for t, _ in maps) and len(maps) == 4  # 40 scans: 3 snapshots and the end
    final = maps[-1][1]
    assert (final.info.width, final.info.height) == (manifest["grid"]["cols"], manifest["grid"]["rows"])
    assert final.info.resolution == pytest.approx(doc["resolution"])
    assert [final.info.origin.position.x, final.info.origin.position.y] == pytest.approx(doc["origin"][:2])
    values = np.array(final.data, dtype=int).reshape(final.info.height, final.info.width)
    known = values >= 0
    np.testing.assert_array_equal(values[known], levels[::-1][known])  # the PGM holds P(occ) too
    assert (levels[::-1][~known] == 50).all()
    path = [d for _, c, _, d in messages if c.topic == "/path"][0]
    assert len(path.poses) > 100
    with AnyReader([tmp_path / "small.map.mcap"], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        grids = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages() if c.topic == "/map"]
        assert len(grids) == 4 and np.array_equal(np.asarray(grids[-1].data), np.asarray(final.data))


def test_run_mcap_has_a_map_per_snapshot(tmp_path):
    result = run("run", "--steps", "150", "-o", tmp_path, "--mcap", "--snapshot-every", "50")
    assert result.exit_code == 0, result.output
    with open(tmp_path / "run.map.mcap", "rb") as f:
        stamps = [m.log_time for _, c, m in make_reader(f).iter_messages() if c.topic == "/map"]
    assert len(stamps) == 4 and stamps == sorted(stamps)  # after steps 50, 100, 150 and the end


@pytest.mark.parametrize("fmt", ["map-saver", "map-saver-scale"])
def test_map_saver_files_load_to_the_same_cells(small_recording, tmp_path, fmt):
    assert run("compute", small_recording, "-o", tmp_path / "ours").exit_code == 0
    result = run("compute", small_recording, "-o", tmp_path / "nav2", "--format", fmt)
    assert result.exit_code == 0, result.output
    doc = read_map_yaml(tmp_path / "nav2" / "small.yaml")
    assert doc["negate"] == 0 and doc["mode"] == ("scale" if fmt.endswith("scale") else "trinary")
    # map_saver's own thresholds: fixed by the trinary pixel values, its defaults for a scale image.
    assert (doc["occupied_thresh"], doc["free_thresh"]) == (0.65, 0.25 if fmt.endswith("scale") else 0.196)
    ours = map_io_load(tmp_path / "ours" / "small.yaml")
    theirs = map_io_load(tmp_path / "nav2" / "small.yaml")
    if fmt == "map-saver":
        np.testing.assert_array_equal(ours, theirs)
        levels, maxval = read_pgm(tmp_path / "nav2" / "small.pgm")
        assert maxval == 255 and set(np.unique(levels)) <= {0, 205, 254}
    else:
        # Scale mode grades the cells between its thresholds, 0.65 and 0.25: occupied where ours are,
        # free where ours are free or at most 0.25; 8-bit greys can move a cell right at a threshold.
        levels, _ = read_pgm(tmp_path / "ours" / "small.occ.pgm")
        v = levels[::-1]
        clear = ~np.isin(v, [19, 20, 25, 26, 64, 65, 66])
        np.testing.assert_array_equal((ours == 100)[clear], (theirs == 100)[clear])
        np.testing.assert_array_equal((theirs == 0)[clear], ((v <= 25) & (ours != -1))[clear])
        assert ((theirs == -1) <= (ours == -1)).all()


def test_every_occupancy_value_reaches_map_server_as_gridmaps_own_map_gives_it(tmp_path):
    from gridmap.grid import GridSpec
    from gridmap.io.mapsaver import saver_files
    from gridmap.io.mapyaml import map_yaml
    from gridmap.io.pgm import encode_pgm

    values = np.arange(-1, 101)  # every OccupancyGrid value, one cell each
    score = np.clip(values, 0, 100)[None, :] / 100.0
    observed = values[None, :] >= 0
    grid = GridSpec(0.0, 0.0, 0.1, 1, values.size)
    (tmp_path / "own.pgm").write_bytes(encode_pgm(np.where(observed, score, 0.5)))
    (tmp_path / "own.yaml").write_bytes(map_yaml("own.pgm", grid))
    for mode in ("trinary", "scale"):
        for path, data in saver_files(score, observed, grid, tmp_path, mode, mode=mode).items():
            path.write_bytes(data)
    own, trinary = map_io_load(tmp_path / "own.yaml")[0], map_io_load(tmp_path / "trinary.yaml")[0]
    want = np.where(values >= 65, 100, np.where((values >= 0) & (values <= 25), 0, -1))  # 26 to 64 unknown
    np.testing.assert_array_equal(trinary, want)
    np.testing.assert_array_equal(own, want)
    scale = map_io_load(tmp_path / "scale.yaml")[0]
    # map_saver's scale thresholds, 0.65 and 0.25, graded between them (to 1 % through the 8-bit greys)
    graded = np.where(values >= 65, 100, np.where(values <= 25, 0, np.rint((values - 25) / 40 * 100)))
    assert np.abs(scale[1:] - graded[1:]).max() <= 1 and scale[0] == -1
    assert (scale[1:][values[1:] <= 25] == 0).all() and (scale[1:][values[1:] >= 65] == 100).all()
    assert (tmp_path / "trinary.pgm").read_bytes().startswith(b"P5\n# gridmap map_saver trinary\n")  # binary
    rgba = np.asarray(Image.open(tmp_path / "scale.png8.png"))[0]
    np.testing.assert_array_equal(rgba[0], [255, 255, 255, 0])  # never observed: transparent white
    np.testing.assert_array_equal(rgba[1:, 0], np.rint(255 * (100 - values[1:]) / 100))  # grey (100 - v) / 100
    assert (rgba[1:, 3] == 255).all() and (rgba[:, 0] == rgba[:, 1]).all() and (rgba[:, 1] == rgba[:, 2]).all()


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(fraction=st.floats(0.05, 0.97))
def test_a_cut_recording_repaired_opens_everywhere(small_recording, tmp_path, fraction):
    data = small_recording.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    fixed = tmp_path / "fixed.mcap"
    result = run("repair", cut, "-o", fixed, "--force")
    assert result.exit_code == 0, result.output
    kept = ReadBack(cut)
    with open(fixed, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        counted = {summary.channels[k].topic: v for k, v in summary.statistics.channel_message_counts.items()}
        messages = list(reader.iter_messages())
    assert {t: len(v) for t, v in kept.raw.items()} == {t: n for t, n in counted.items() if n}
    assert len(messages) == sum(len(v) for v in kept.raw.values())
    with AnyReader([fixed], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        assert sum(1 for _ in reader.messages()) == len(messages)
    assert ReadBack(fixed).raw == kept.raw and ReadBack(fixed).complete
    with open(small_recording, "rb") as f:  # each channel's metadata (QoS profiles, say) survives the repair
        original = {c.topic: c.metadata for c in make_reader(f).get_summary().channels.values()}
    repaired = {c.topic: c.metadata for c in summary.channels.values()}
    assert repaired and all(repaired[topic] == original[topic] for topic in repaired)
    assert "offered_qos_profiles" in repaired.get("/tf_static", {"offered_qos_profiles": ""})


def test_info_on_a_cut_file_suggests_repair(small_recording, tmp_path):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(small_recording.read_bytes()[:20000])
    result = run("info", cut)
    assert result.exit_code == 0 and "gridmap repair" in result.output


def test_maps_of_other_settings_are_not_overwritten_silently(small_recording, tmp_path):
    assert run("compute", small_recording, "-o", tmp_path).exit_code == 0
    assert run("compute", small_recording, "-o", tmp_path).exit_code == 0  # the same settings again: fine
    before = (tmp_path / "small.occ.pgm").read_bytes()
    other = run("compute", small_recording, "-o", tmp_path, "--model", "p2")
    assert other.exit_code == 1 and "give --force" in other.output and "p1/bayes" in other.output
    assert (tmp_path / "small.occ.pgm").read_bytes() == before
    forced = run("compute", small_recording, "-o", tmp_path, "--model", "fuzzy", "--force")
    assert forced.exit_code == 0 and json.loads((tmp_path / "small.json").read_text())["model"] == "fuzzy"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["small.json", "small.yaml", "small.png", "small.occ.pgm", "small.ept.pgm", "small.score.pgm"]
    )


def test_record_and_import_refuse_an_existing_output_and_make_folders(tmp_path):
    out = tmp_path / "deep" / "er" / "r.mcap"
    assert run("record", "--steps", "2", "-o", out).exit_code == 0 and out.exists()
    before = out.read_bytes()
    again = run("record", "--steps", "3", "-o", out)
    assert again.exit_code == 1 and "already exists; give --force" in again.output and out.read_bytes() == before
    assert run("record", "--steps", "3", "-o", out, "--force").exit_code == 0 and out.read_bytes() != before
    text = tmp_path / "t.txt"
    text.write_text("0 0 0 0 " + " ".join(["1"] * 12) + "\n")
    assert run("import", text, "-o", tmp_path / "new" / "t.mcap").exit_code == 0
    refused = run("import", text, "-o", tmp_path / "new" / "t.mcap")
    assert refused.exit_code == 1 and "already exists" in refused.output


def test_evaluate_rows_name_the_maps_and_sweep_manifests_hold_absolute_paths(small_recording, tmp_path):
    out = tmp_path / "sweep"
    assert run("sweep", small_recording, "--model", "p1,p2", "-o", out, "--jobs", "1").exit_code == 0
    manifest = json.loads(next(out.glob("*.json")).read_text())
    assert os.path.isabs(manifest["input"])
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    cwd = os.getcwd()
    try:
        os.chdir(elsewhere)
        result = run("evaluate", out)
    finally:
        os.chdir(cwd)
    assert result.exit_code == 0, result.output
    rows = result.output.strip().splitlines()[1:]
    assert len(rows) == 2 and len({row.split()[0] for row in rows}) == 2
    assert any(" p1/bayes " in row for row in rows) and any(" p2/bayes " in row for row in rows)


def test_sweep_skip_notes_once_and_captions_wrap(small_recording, tmp_path):
    result = run(
        "sweep",
        small_recording,
        "--model",
        "fuzzy,p1",
        "--fuse",
        "bayes,product",
        "--eps",
        "0.1,0.2",
        "--max-range",
        "skip,use",
        "-o",
        tmp_path,
        "--jobs",
        "1",
    )
    assert result.exit_code == 0, result.output
    notes = [line for line in result.output.splitlines() if "skipping fuzzy/bayes" in line]
    assert len(notes) == 1 and "eps None" not in result.output
    sheet = Image.open(tmp_path / "contact-sheet.png")
    assert sheet.width > 400 and sheet.height > 400


def test_help_shows_the_default_numbers_and_bad_eps_warns(small_recording, tmp_path):
    help_text = run("compute", "--help").output
    assert "bayes: eps 0.1, delta 0.05 (p1) or 0.15 (p2)" in " ".join(help_text.split())
    assert "product: eps 0.8, delta 0.02" in " ".join(help_text.split())
    result = run("compute", small_recording, "-o", tmp_path, "--eps", "0.8")
    assert result.exit_code == 0 and "gridmap: warning: eps 0.8 is above 0.5 under bayes" in result.output
    blank = run("compute", small_recording, "-o", tmp_path / "b", "--eps", "0.5")
    assert "the map stays blank" in blank.output


def test_multi_layer_png_shows_the_layers_side_by_side(small_recording, tmp_path):
    assert run("compute", small_recording, "-o", tmp_path / "p1").exit_code == 0
    assert run("compute", small_recording, "-o", tmp_path / "fz", "--model", "fuzzy").exit_code == 0
    single = Image.open(tmp_path / "p1" / "small.png")
    panels = Image.open(tmp_path / "fz" / "small.png")
    assert panels.width > 2.5 * single.width  # score, mu(ept) and mu(occ)


@pytest.mark.parametrize(
    "path_times, snapshot_times, end",
    [
        ([0.25, 0.5, 2.75], [-0.5, 1.5], 2.75),  # the final map at the path's last pose; a negative stamp at 0
        ([0.25, 0.5], [3.5], 3.5),  # ... or at the last snapshot if that came later
        (None, [], 0.0),  # no path asked for: an empty one, the map at 0
    ],
)
def test_map_mcap_stamps_frames_and_poses_message_by_message(path_times, snapshot_times, end):
    from gridmap import __version__
    from gridmap.grid import GridSpec
    from gridmap.io.map_mcap import map_mcap
    from gridmap.io.mapset import Layers, MapSet, Trajectory
    from gridmap.models import build_model

    grid = GridSpec(1.5, -2.0, 0.1, 3, 4)
    score = np.linspace(0.0, 1.0, 12).reshape(3, 4)
    observed = score != score[1, 1]
    final = Layers({"occ": score, "ept": 1 - score}, observed, grid)
    path = None if path_times is None else np.array([[t, 0.5 * t, -t, 0.1 * t] for t in path_times])
    maps = MapSet(
        build_model("p1"),
        "p1/bayes",
        final,
        ("occ",),
        Trajectory(path) if path is not None else None,
        [(t, final) for t in snapshot_times],
    )
    reader = make_reader(io.BytesIO(map_mcap(maps)), decoder_factories=[DecoderFactory()])
    assert reader.get_header().library == f"gridmap {__version__}" and reader.get_header().profile == "ros2"
    assert {c.compression for c in reader.get_summary().chunk_indexes} == {"zstd"}
    messages = [(c.topic, m.log_time, d) for _, c, m, d in reader.iter_decoded_messages()]
    stamps = [max(t, 0.0) for t in snapshot_times] + [end]
    assert [(topic, t) for topic, t, _ in messages] == [("/map", round(t * 1e9)) for t in stamps] + [
        ("/path", round(end * 1e9))
    ]
    final = messages[-2][2]
    assert final.header.frame_id == "map" and final.header.stamp.sec + final.header.stamp.nanosec * 1e-9 == end
    origin = final.info.origin
    assert (origin.position.x, origin.position.y, origin.position.z) == (1.5, -2.0, 0.0)
    assert (origin.orientation.z, origin.orientation.w) == (0.0, 1.0)
    want = np.where(observed, np.rint(100 * score), -1)  # OccupancyGrid: 0..100, -1 never observed
    np.testing.assert_array_equal(np.asarray(final.data), want.ravel())
    poses = messages[-1][2]
    assert poses.header.frame_id == "map" and len(poses.poses) == len(path_times or [])
    for pose, t in zip(poses.poses, path_times or [], strict=True):
        assert pose.header.frame_id == "map" and pose.header.stamp.sec + pose.header.stamp.nanosec * 1e-9 == t
        assert (pose.pose.position.x, pose.pose.position.y) == (0.5 * t, -t)
        assert pose.pose.orientation.z == pytest.approx(math.sin(0.05 * t))


def test_latched_topics_are_offered_transient_local_as_rosbags_reads_them(small_recording, tmp_path):
    from rosbags.interfaces import QosDurability, QosReliability

    assert run("compute", small_recording, "-o", tmp_path, "--mcap").exit_code == 0
    recording = tmp_path / "r.mcap"
    assert run("record", "--steps", "5", "-o", recording).exit_code == 0
    offered = {}
    for path in (tmp_path / "small.map.mcap", recording):
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            offered.update({c.topic: c.ext.offered_qos_profiles for c in reader.connections})
    for topic in ("/map", "/path", "/tf_static"):
        (profile,) = offered[topic]
        assert profile.durability == QosDurability.TRANSIENT_LOCAL and profile.depth == 1, topic
        assert profile.reliability == QosReliability.RELIABLE, topic
    for topic in ("/sonar_base", "/mobile_base_controller/odom", "/joint_states"):
        (profile,) = offered[topic]
        assert profile.durability == QosDurability.VOLATILE and profile.reliability == QosReliability.RELIABLE
