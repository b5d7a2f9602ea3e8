"""Rays against a world's edges and circles, one ray at a time: the loop behind ``World.raycast``.

It computes what the array expressions it replaced computed, operation for operation (the same
products, differences and quotients in the same order, the first of equal distances), so that a
seed records the same readings; only ``d . (origin - centre)`` is left to numpy, whose matrix
product fuses a multiply and an add where the loop could not.
"""

from __future__ import annotations

import math

import numpy as np

from .loops import compiled, loop


@loop(cache=True, nogil=True)
def _cast(origin, d, a, e, normals, centre, radius, bq, dist, cos_inc):
    ox, oy = origin[0], origin[1]
    for r in range(d.shape[0]):
        dx, dy = d[r, 0], d[r, 1]
        best, best_t = 0, np.inf
        for k in range(a.shape[0]):
            den = dx * e[k, 1] - dy * e[k, 0]
            if not abs(den) > 1e-12:
                continue
            aox, aoy = a[k, 0] - ox, a[k, 1] - oy
            t = (aox * e[k, 1] - aoy * e[k, 0]) / den
            u = (aox * dy - aoy * dx) / den
            if t > 1e-9 and u >= 0.0 and u <= 1.0 and t < best_t:
                best, best_t = k, t
        dist[r] = best_t
        cos_inc[r] = abs(dx * normals[best, 0] + dy * normals[best, 1]) if a.shape[0] else 0.0
        cbest, cdist = -1, np.inf
        for c in range(radius.shape[0]):
            ocx, ocy = ox - centre[c, 0], oy - centre[c, 1]
            cq = (ocx * ocx + ocy * ocy) - radius[c] ** 2
            disc = bq[r, c] ** 2 - cq
            if disc >= 0:
                tc = -bq[r, c] - math.sqrt(disc)
                if tc > 1e-9 and tc < cdist:
                    cbest, cdist = c, tc
        if cbest >= 0 and cdist < dist[r]:
            nx = (ox + cdist * dx - centre[cbest, 0]) / radius[cbest]
            ny = (oy + cdist * dy - centre[cbest, 1]) / radius[cbest]
            cos_inc[r] = abs(dx * nx + dy * ny)
            dist[r] = cdist


def raycast(origin: np.ndarray, directions: np.ndarray, geometry: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """First surface along each ray ``(R, 2)`` (unit vectors) from ``origin`` ``(2,)``: distance ``(R,)``
    (inf for none) and the cosine of the angle between the ray and the surface's normal."""
    o = np.ascontiguousarray(origin, dtype=np.float64).reshape(2)
    d = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 2)
    g = geometry
    bq = np.ascontiguousarray(d @ (o - g.centre).T) if len(g.radius) else np.zeros((len(d), 0))
    dist, cos_inc = np.empty(len(d)), np.empty(len(d))
    compiled(_cast)(o, d, g.start, g.edge, g.normal, g.centre, g.radius, bq, dist, cos_inc)
    return dist, cos_inc


class Geometry:
    """What a ray meets, as the loop reads it: edges as start points, vectors and unit normals
    ``(S, 2)`` each; circles as centres ``(C, 2)`` and radii ``(C,)``."""

    def __init__(
        self, start: np.ndarray, edge: np.ndarray, normal: np.ndarray, centre: np.ndarray, radius: np.ndarray
    ) -> None:
        self.start, self.edge, self.normal = (
            np.ascontiguousarray(v, dtype=np.float64).reshape(-1, 2) for v in (start, edge, normal)
        )
        self.centre = np.ascontiguousarray(centre, dtype=np.float64).reshape(-1, 2)
        self.radius = np.ascontiguousarray(radius, dtype=np.float64).reshape(-1)
        if not len(self.start) == len(self.edge) == len(self.normal) or len(self.centre) != len(self.radius):
            raise ValueError("raycast geometry: edges or circles of different lengths")
