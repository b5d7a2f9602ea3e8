"""What the maps mean, for every registered theory and fusion: walls rank above free space in
the score, free space above walls in the ept layer, map_server sees walls as occupied, the
preview shows what was never observed, and all of it survives a round trip through the files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from PIL import Image

from gridmap.cli import main
from gridmap.evaluate import truth_from_world
from gridmap.evaluate.metrics import roc_auc
from gridmap.evaluate.truth import grow
from gridmap.io.maps import load_map
from gridmap.io.pgm import decode_pgm
from gridmap.io.png import LABEL_HEIGHT, UNKNOWN_RGB, scale_for
from gridmap.models.registry import THEORIES
from gridmap.world import load_world
from tests.helpers import simulate

PAIRS = [(name, fuse) for name, spec in THEORIES.items() for fuse in spec.fusions]
FUZZY = {"min", "product"}  # the t-norm fusions: memberships that fall with evidence (docs/theories.md)
# Floors from measurement on this 150-step tour, with room below what each pair scored when
# they were set (in brackets). A map that mixed up walls and free space sits at or below 0.5.
SCORE_AUC_FLOOR = 0.8  # lowest then: p1/product and p2-literal/min 0.84-0.89
WEAK_SCORE_AUC = {  # the two that rank walls only loosely, and why
    ("p1", "min"): 0.6,  # [0.66] one far reading's min of 0.02 marks a wall cell free for good
    ("p2-literal", "bayes"): 0.55,  # [0.61 on disk] the report as typed: f <= 0.5 at echoes, walls barely rise
}


@pytest.fixture(scope="module")
def tour(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return simulate(150, tmp_path_factory.mktemp("meaning") / "tour.mcap")


@pytest.fixture(scope="module")
def written(tour: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Path]:
    """Every pair's map set on disk (with --evaluate), keyed by (model, fusion)."""
    root = tmp_path_factory.mktemp("sets")
    folders = {}
    for model, fuse in PAIRS:
        folder = root / f"{model}-{fuse}"
        result = CliRunner().invoke(
            main, ["compute", str(tour), "-o", str(folder), "--model", model, "--fuse", fuse, "--evaluate"]
        )
        assert result.exit_code == 0, (model, fuse, result.output)
        folders[model, fuse] = folder
    return folders


def _truth_and_map(folder: Path):
    loaded = load_map(folder / "tour.json")
    truth = truth_from_world(load_world("default"), loaded.grid)
    return loaded, truth


def _within(truth, observed):
    return observed & truth.labelled


@pytest.mark.parametrize("model, fuse", PAIRS)
def test_walls_score_above_free_space_in_memory_and_on_disk(written, model, fuse):
    folder = written[model, fuse]
    loaded, truth = _truth_and_map(folder)
    scored = _within(truth, loaded.observed)
    floor = WEAK_SCORE_AUC.get((model, fuse), SCORE_AUC_FLOOR)
    on_disk = roc_auc(loaded.score[scored], truth.occupied[scored])
    # compute measured the float map it held; the files hold 100 levels, whose ties cost a little.
    in_memory = json.loads((folder / "tour.json").read_text())["metrics"]["auc"]
    assert on_disk > floor and in_memory > floor, (model, fuse, on_disk, in_memory)


def _layer_auc(folder: Path, name: str, truth, observed) -> float:
    levels, maxval = decode_pgm((folder / f"tour.{name}.pgm").read_bytes())
    values = levels[::-1].astype(float) / maxval
    scored = _within(truth, observed)
    return roc_auc(values[scored], truth.occupied[scored])


@pytest.mark.parametrize("model, fuse", PAIRS)
def test_each_layer_moves_the_way_its_theory_says(written, model, fuse):
    """Probabilities and masses of occupied rise at walls and of empty fall there; the fuzzy
    memberships fall with evidence: mu(occ) at echoes, mu(ept) in the free space seen."""
    folder = written[model, fuse]
    loaded, truth = _truth_and_map(folder)
    made = json.loads((folder / "tour.json").read_text())["layers"]
    occ = _layer_auc(folder, "occ", truth, loaded.observed)
    ept = _layer_auc(folder, "ept", truth, loaded.observed) if "ept" in made else None
    literal = model == "p2-literal" and fuse == "bayes"
    if fuse in FUZZY:
        assert occ < 0.4, (model, fuse, occ)  # [0.34 at most]
        assert ept is not None and ept > 0.53, (model, fuse, ept)  # [0.55 for p1/min, else 0.85 up]
    else:
        assert occ > (0.6 if literal else 0.8), (model, fuse, occ)  # [0.61 literal, else 0.87 up]
        assert ept is None or ept < (0.45 if literal else 0.2), (model, fuse, ept)  # [0.39, else 0.11 down]


def map_server_occupancy(yaml_path: Path) -> tuple[np.ndarray, dict]:
    """Cell occupancy in [0, 1] as navigation2's map_io computes it from the image and its YAML:
    shade = pixel / maxval, occupancy = shade if negate else 1 - shade; row 0 at the bottom."""
    doc = yaml.safe_load(yaml_path.read_text())
    levels, maxval = decode_pgm((yaml_path.parent / doc["image"]).read_bytes())
    shade = levels[::-1].astype(float) / maxval
    return (shade if doc["negate"] else 1.0 - shade), doc


@pytest.mark.parametrize("model, fuse", PAIRS)
def test_map_server_sees_the_walls_occupied_and_the_free_space_free(written, model, fuse):
    folder = written[model, fuse]
    loaded, truth = _truth_and_map(folder)
    occupancy, doc = map_server_occupancy(folder / "tour.yaml")
    occupied = occupancy > doc["occupied_thresh"]
    free = occupancy < doc["free_thresh"]
    walls = truth.surface() & loaded.observed
    open_space = truth.free & ~grow(truth.occupied, 2) & loaded.observed
    drawn = (walls & grow(occupied, 1)).sum() / walls.sum()  # wall faces with a dark cell within one cell
    false_walls = occupied[open_space].mean()
    assert false_walls < 0.05 and free[open_space].mean() > 0.5, (model, fuse, false_walls)
    if (model, fuse) == ("p2-literal", "bayes"):
        assert drawn < 0.05  # as docs/theories.md says of the report's typed P2: almost no walls
    elif fuse in FUZZY:
        # The fuzzy score rarely passes map_server's 0.65 (p2/product draws 5% of the wall
        # faces): weak walls, but still far more often dark at a wall than in the open.
        assert drawn > 0.03 and drawn > 10 * false_walls, (model, fuse, drawn, false_walls)
    else:
        assert drawn > 0.5, (model, fuse, drawn)  # [0.68 forward, else 0.84 up]


@pytest.mark.parametrize("model, fuse", [("p1", "bayes"), ("fuzzy", "product"), ("ds", "dempster")])
def test_the_preview_shows_never_observed_cells_in_their_own_colour(written, model, fuse):
    folder = written[model, fuse]
    loaded, _ = _truth_and_map(folder)
    rgb = np.asarray(Image.open(folder / "tour.png").convert("RGB"))
    if THEORIES[model].make(fuse).preview:  # labelled panels, the score first
        rgb = rgb[LABEL_HEIGHT:]
    scale = scale_for(loaded.grid.shape)
    cells = rgb[::scale, ::scale][::-1][: loaded.grid.rows, : loaded.grid.cols].astype(int)
    assert rgb.shape[0] == scale * loaded.grid.rows
    # Read back, "observed" means "moved off the prior by a level"; a cell that a reading
    # touched by less still counts as observed in the preview, so the test goes one way.
    unseen, seen = cells[~loaded.observed], cells[loaded.observed]
    marked = (cells == UNKNOWN_RGB).all(axis=2)
    assert not (marked & loaded.observed).any()
    assert marked.sum() > 0.9 * len(unseen), (marked.sum(), len(unseen))
    assert (seen[:, 0] == seen[:, 1]).all() and (seen[:, 1] == seen[:, 2]).all()  # grey
    # Grey follows the score: black = occupied.
    expected = np.rint(255 * (1 - loaded.score[loaded.observed]))
    assert np.abs(seen[:, 0] - expected).max() <= 2
