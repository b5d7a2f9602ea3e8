"""The files of a map set, and the registry of map formats (``--format``).

Every set has the layers as 100-level PGM images, a PNG preview and, for a corrected path, the path in
TUM format with a picture of it; the map format decides how a map server is told about the map (a
writer's ``files``), and ``--mcap`` adds the map in MCAP. A new format is one writer here, or one module
with its writer and one line in ``FORMATS``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:  # the CLI reads the registry's names at start-up: numpy comes with the first map
    from .mapset import MapSet

Files = dict[Path, bytes]


class MapWriter(Protocol):
    @property
    def summary(self) -> str:
        """What the format writes, for ``--help``."""
        ...

    def files(self, maps: MapSet, image: Path, outdir: Path, stem: str) -> tuple[Files, dict[str, str]]:
        """The format's files for the set, and the names the manifest lists them under; ``image`` is the
        map layer's PGM, already among the set's files."""
        ...


@dataclass(frozen=True)
class GridmapYaml:
    """map_server's YAML beside the map layer's 100-level PGM (``negate: 1``: white is occupied)."""

    summary: str = "map_server YAML beside the 100-level PGM of each layer"

    def files(self, maps: MapSet, image: Path, outdir: Path, stem: str) -> tuple[Files, dict[str, str]]:
        from .mapyaml import map_yaml

        path = outdir / f"{stem}.yaml"
        return {path: map_yaml(image.name, maps.final.grid)}, {"yaml": path.name}


@dataclass(frozen=True)
class MapSaver:
    """Nav2 map_saver's pair: an 8-bit image (trinary, or scale) and its YAML; map_server loads it to the
    same cells as gridmap's own YAML."""

    mode: str
    summary: str

    def files(self, maps: MapSet, image: Path, outdir: Path, stem: str) -> tuple[Files, dict[str, str]]:
        from .mapsaver import saver_files

        final = maps.final
        saved = saver_files(maps.score(), final.observed, final.grid, outdir, stem, mode=self.mode)
        names = {"map_saver_image": next(p.name for p in saved if p.suffix != ".yaml"), "yaml": f"{stem}.yaml"}
        return saved, names


FORMATS: dict[str, MapWriter] = {
    "gridmap": GridmapYaml(),
    "map-saver": MapSaver("trinary", "Nav2 map_saver's trinary PGM (0 / 205 / 254) and YAML"),
    "map-saver-scale": MapSaver("scale", "Nav2 map_saver's scale PNG (grey levels, unknown transparent) and YAML"),
}


def set_files(
    maps: MapSet, outdir: Path, stem: str, *, map_format: str, mcap: bool = False
) -> tuple[Files, dict[str, str]]:
    """Every file of the set but its manifest, and the names the manifest lists them under."""
    from .pgm import encode_pgm  # loaded when maps are written, not when the command line starts
    from .png import map_png

    final, theory = maps.final, maps.theory
    files: Files = {}
    names: dict[str, str] = {}
    for name in dict.fromkeys((*maps.written, theory.map_layer)):  # map_server needs the map layer's image
        path = outdir / f"{stem}.{name}.pgm"
        files[path] = encode_pgm(final.layers[name], ascii=maps.ascii, comment=f"gridmap {maps.label} layer {name}")
        names[name] = path.name
    image = outdir / f"{stem}.{theory.map_layer}.pgm"
    written, listed = FORMATS[map_format].files(maps, image, outdir, stem)
    files.update(written)
    names.update(listed)
    files[outdir / f"{stem}.png"] = map_png(theory, final.layers, final.observed)
    names.update(png=f"{stem}.png", manifest=f"{stem}.json")
    trajectory = maps.trajectory
    if trajectory is not None and trajectory.corrected:
        # The corrected path, for evo and `gridmap evaluate --trajectory`, and drawn beside the others.
        from .trajectory import path_png, tum_text

        files[outdir / f"{stem}.tum"] = tum_text(trajectory.path)
        drawn = [("ground truth", trajectory.truth)] if trajectory.truth is not None else []
        drawn += [("odometry", trajectory.odometry)] if trajectory.odometry is not None else []
        drawn += [("corrected", trajectory.path)]
        files[outdir / f"{stem}.path.png"] = path_png(maps.score(), final.observed, final.grid, drawn)
        names.update(trajectory=f"{stem}.tum", paths=f"{stem}.path.png")
    if mcap:
        from .map_mcap import map_mcap

        path = outdir / f"{stem}.map.mcap"
        files[path] = map_mcap(maps)
        names["mcap"] = path.name
    return files, names
