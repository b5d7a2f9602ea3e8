"""Worlds: exact 2-D geometry (wall segments with thickness, boxes, circles).

A world file is YAML in metres::

    name: flat
    wall_thickness: 0.12            # default for walls without their own
    walls:  [{from: [0, 0], to: [4, 0], thickness: 0.2}, ...]
    boxes:  [{center: [2, 1], size: [0.8, 0.6], yaw: 0.0}, ...]   # yaw in radians
    circles: [{center: [3, 3], radius: 0.2}, ...]
    start: [1.0, 1.0, 0.0]          # optional robot start pose x, y, theta

Walls and boxes are both kept as oriented rectangles; ray casting, clearance
and rasterisation work on all shapes at once with numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .errors import InputError, shown
from .grid import GridSpec
from .raycasting import Geometry, raycast  # numba itself comes with the first ray cast
from .yamltext import AliasError, safe_load

DEFAULT_WALL_THICKNESS = 0.12


@dataclass(frozen=True)
class World:
    """Rectangles ``(K,)`` as centre, half sizes and yaw; circles ``(C,)`` as centre and radius."""

    name: str
    rect_centre: np.ndarray  # (K, 2) metres
    rect_half: np.ndarray  # (K, 2) metres, half length and half width
    rect_yaw: np.ndarray  # (K,) radians
    circle_centre: np.ndarray  # (C, 2) metres
    circle_radius: np.ndarray  # (C,) metres
    start: tuple[float, float, float] | None
    source_text: str

    # ---- derived geometry -------------------------------------------------
    def rect_corners(self) -> np.ndarray:
        """``(K, 4, 2)`` corners of every rectangle, counter-clockwise."""
        c, s = np.cos(self.rect_yaw), np.sin(self.rect_yaw)
        u = np.stack([c, s], axis=1) * self.rect_half[:, :1]
        v = np.stack([-s, c], axis=1) * self.rect_half[:, 1:]
        m = self.rect_centre
        return np.stack([m - u - v, m + u - v, m + u + v, m - u + v], axis=1)

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Start and end points ``(S, 2)`` of every rectangle edge."""
        return self._edges[0], self._edges[1]

    @cached_property
    def _edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        # The simulator asks for these thousands of times a second; compute them once.
        corners = self.rect_corners()
        a, b = corners.reshape(-1, 2), np.roll(corners, -1, axis=1).reshape(-1, 2)
        e = b - a
        length2 = np.einsum("sk,sk->s", e, e)
        normal = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.sqrt(length2)[:, None]
        return a, b, length2, normal

    def bounds(self) -> tuple[float, float, float, float]:
        corners = self.rect_corners().reshape(-1, 2)
        pts = [corners]
        if len(self.circle_radius):
            r = self.circle_radius[:, None]
            pts += [self.circle_centre - r, self.circle_centre + r]
        allp = np.concatenate(pts)
        return float(allp[:, 0].min()), float(allp[:, 1].min()), float(allp[:, 0].max()), float(allp[:, 1].max())

    # ---- queries ----------------------------------------------------------
    def clearance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance (metres) from points to the nearest surface; 0 inside a shape. Shapes ``(P,)``.

        Points are taken in blocks, so that memory stays bounded for a world of many shapes.
        """
        p = np.stack([np.atleast_1d(x), np.atleast_1d(y)], axis=1).astype(np.float64)
        edges = max(1, len(self._edges[0]) + len(self.circle_radius))
        block = max(1, 2_000_000 // edges)
        if len(p) > block:
            return np.concatenate([self._clearance(p[k : k + block]) for k in range(0, len(p), block)])
        return self._clearance(p)

    def _clearance(self, p: np.ndarray) -> np.ndarray:
        a, b, length2, _ = self._edges
        ab = b - a
        ap = p[:, None, :] - a[None, :, :]
        t = np.clip(np.einsum("psk,sk->ps", ap, ab) / length2, 0.0, 1.0)
        nearest = a[None] + t[..., None] * ab[None]
        dist = np.linalg.norm(p[:, None, :] - nearest, axis=2).min(axis=1, initial=np.inf)
        dist[self.inside_rect(p)] = 0.0
        if len(self.circle_radius):
            dc = np.linalg.norm(p[:, None, :] - self.circle_centre[None], axis=2) - self.circle_radius
            dist = np.minimum(dist, np.maximum(dc, 0.0).min(axis=1))
        return dist

    def inside_rect(self, p: np.ndarray) -> np.ndarray:
        d = p[:, None, :] - self.rect_centre[None]
        c, s = np.cos(self.rect_yaw), np.sin(self.rect_yaw)
        du = d[..., 0] * c + d[..., 1] * s
        dv = -d[..., 0] * s + d[..., 1] * c
        inside = (np.abs(du) < self.rect_half[:, 0]) & (np.abs(dv) < self.rect_half[:, 1])
        return inside.any(axis=1)

    def raycast(self, origin: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First surface along each ray.

        ``origin`` (2,) metres, ``directions`` (R, 2) unit vectors. Returns the
        distance ``(R,)`` (inf for no hit) and the cosine of the incidence angle
        between the ray and the surface normal ``(R,)``.
        """
        return raycast(origin, directions, self._geometry)

    @cached_property
    def _geometry(self) -> Geometry:
        a, b, _, normals = self._edges
        return Geometry(a, b - a, normals, self.circle_centre, self.circle_radius)

    def rasterise(self, grid: GridSpec) -> np.ndarray:
        """``(rows, cols)`` bool: True where the geometry covers any part of the cell."""
        cx, cy = grid.cell_centres()
        h = grid.resolution / 2
        occupied = np.zeros(grid.shape, dtype=bool)
        for (mx, my), (hx, hy), yaw in zip(self.rect_centre, self.rect_half, self.rect_yaw, strict=True):
            c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
            dx, dy = cx - mx, cy - my
            du = dx * math.cos(yaw) + dy * math.sin(yaw)
            dv = -dx * math.sin(yaw) + dy * math.cos(yaw)
            occupied |= (
                (np.abs(dx) < h + hx * c + hy * s)
                & (np.abs(dy) < h + hx * s + hy * c)
                & (np.abs(du) < hx + h * (c + s))
                & (np.abs(dv) < hy + h * (c + s))
            )
        for (mx, my), r in zip(self.circle_centre, self.circle_radius, strict=True):
            qx = np.clip(mx, cx - h, cx + h)
            qy = np.clip(my, cy - h, cy + h)
            occupied |= (qx - mx) ** 2 + (qy - my) ** 2 < r * r
        return occupied


# ---- loading ---------------------------------------------------------------


BUILT_IN_WORLDS = ("apartment", "office", "corridor")  # "default" is the apartment
MAX_WORLD_BYTES = 1 << 20
MAX_SHAPES = 5000  # walls, boxes and circles: beyond this the simulator would crawl


def world_text(name: str) -> str:
    return resources.files("gridmap").joinpath(f"data/worlds/{name}.yaml").read_text(encoding="utf-8")


def load_world(spec: str | Path) -> World:
    """Load ``spec``: ``"default"`` or a built-in world's name, ``random:SEED`` (a generated floor,
    see ``worldgen``), else a path to a world YAML."""
    name = "apartment" if str(spec) == "default" else str(spec)
    if name in BUILT_IN_WORLDS:
        return parse_world(world_text(name), f"{name} world")
    from .worldgen import load_random_world, parse_seed

    seed = parse_seed(name)
    if seed is not None:
        return load_random_world(seed)
    path = Path(spec)
    try:
        if path.is_file() and path.stat().st_size > MAX_WORLD_BYTES:
            raise InputError(f"world file {path} is over 1 MB")
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"world file not found: {path}") from None
    except IsADirectoryError:
        raise InputError(f"world file {path} is a folder") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read world file {path}: {str(exc)[:120]}") from None
    return parse_world(text, str(path))


def _point(value: Any, where: str) -> tuple[float, float]:
    if not (isinstance(value, (list, tuple)) and len(value) == 2):
        raise InputError(f"{where}: expected a point [x, y], got {shown(value)}")
    return _number(value[0], where), _number(value[1], where)


def _number(value: Any, where: str, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: expected a number, got {shown(value)}")
    if positive and value <= 0:
        raise InputError(f"{where}: must be positive, got {shown(value)}")
    return float(value)


def _items(doc: dict[str, Any], key: str, source: str) -> list[dict[str, Any]]:
    items = doc.get(key) or []
    if not isinstance(items, list):
        raise InputError(f"{source}: '{key}' must be a list")
    if len(items) > MAX_SHAPES:
        raise InputError(f"{source}: {len(items)} {key}; a world holds at most {MAX_SHAPES} shapes")
    for i, item in enumerate(items):
        if not isinstance(item, dict):
            raise InputError(f"{source}: {key}[{i}] must be a mapping, got {shown(item)}")
    return items


def parse_world(text: str, source: str = "world") -> World:
    """Parse and validate world YAML; every error names the file and the item."""
    if len(text) > MAX_WORLD_BYTES:
        raise InputError(f"{source}: over 1 MB, not a world file")
    try:
        doc = safe_load(text)
    except AliasError as exc:
        raise InputError(f"{source}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" at line {mark.line + 1}" if mark is not None else ""
        raise InputError(f"{source}: not valid YAML{line}") from None
    except RecursionError:
        raise InputError(f"{source}: nests too deeply to be a world file") from None
    if not isinstance(doc, dict):
        raise InputError(f"{source}: a world file must be a YAML mapping with walls, boxes or circles")
    unknown = set(doc) - {"name", "wall_thickness", "walls", "boxes", "circles", "start"}
    if unknown:
        names = sorted(str(k)[:30] for k in unknown)
        raise InputError(f"{source}: unknown key(s) {', '.join(names[:5])}{' ...' if len(names) > 5 else ''}")
    default_thickness = _number(
        doc.get("wall_thickness", DEFAULT_WALL_THICKNESS), f"{source}: wall_thickness", positive=True
    )
    centres, halves, yaws = [], [], []
    for i, wall in enumerate(_items(doc, "walls", source)):
        where = f"{source}: walls[{i}]"
        if "from" not in wall or "to" not in wall:
            raise InputError(f"{where}: needs 'from' and 'to' points")
        (x0, y0), (x1, y1) = _point(wall["from"], where), _point(wall["to"], where)
        thickness = _number(wall.get("thickness", default_thickness), f"{where}.thickness", positive=True)
        length = math.hypot(x1 - x0, y1 - y0)
        if length == 0:
            raise InputError(f"{where}: 'from' and 'to' are the same point")
        # Walls extend by half their thickness past each end so that corners close.
        centres.append(((x0 + x1) / 2, (y0 + y1) / 2))
        halves.append((length / 2 + thickness / 2, thickness / 2))
        yaws.append(math.atan2(y1 - y0, x1 - x0))
    for i, box in enumerate(_items(doc, "boxes", source)):
        where = f"{source}: boxes[{i}]"
        if "center" not in box or "size" not in box:
            raise InputError(f"{where}: needs 'center' and 'size'")
        cx, cy = _point(box["center"], where)
        w, h = _point(box["size"], f"{where}.size")
        if w <= 0 or h <= 0:
            raise InputError(f"{where}.size: must be positive, got {shown(box['size'])}")
        centres.append((cx, cy))
        halves.append((w / 2, h / 2))
        yaws.append(_number(box.get("yaw", 0.0), f"{where}.yaw"))
    circle_centres, radii = [], []
    for i, circle in enumerate(_items(doc, "circles", source)):
        where = f"{source}: circles[{i}]"
        if "center" not in circle or "radius" not in circle:
            raise InputError(f"{where}: needs 'center' and 'radius'")
        circle_centres.append(_point(circle["center"], where))
        radii.append(_number(circle["radius"], f"{where}.radius", positive=True))
    if len(centres) + len(circle_centres) > MAX_SHAPES:
        raise InputError(f"{source}: {len(centres) + len(circle_centres)} shapes; a world holds at most {MAX_SHAPES}")
    if not centres and not circle_centres:
        raise InputError(f"{source}: the world has no walls, boxes or circles")
    start = doc.get("start")
    if start is not None:
        if not (isinstance(start, list) and len(start) == 3):
            raise InputError(f"{source}: start must be [x, y, theta]")
        start = tuple(_number(v, f"{source}: start") for v in start)
    return World(
        name=str(doc.get("name", Path(source).stem))[:80],
        rect_centre=np.array(centres, dtype=np.float64).reshape(-1, 2),
        rect_half=np.array(halves, dtype=np.float64).reshape(-1, 2),
        rect_yaw=np.array(yaws, dtype=np.float64),
        circle_centre=np.array(circle_centres, dtype=np.float64).reshape(-1, 2),
        circle_radius=np.array(radii, dtype=np.float64),
        start=start,
        source_text=text,
    )
