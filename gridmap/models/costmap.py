"""navigation2's range sensor layer as it runs (``--model rsl --fuse costmap``): reading by reading in
time order on a grid of 8-bit costs.

``RangeSensorLayer::updateCostmap`` first sets the cell the reading ends in to cost 233, whatever it
held, then updates every cell of the box around the cone (its sides drawn to 1.2 times the range;
``inflate_cone`` 1, the default, takes the whole box) by Bayes' rule with the sensor model, and
stores each result as a cost again, ``(unsigned char)(p * 254)``: truncated, so that even a cell
the model leaves at one half can lose a unit. A reading cleared at its maximum range
(``clear_on_max_reading``) sets the sensor value to 0 over the box. Costs start at
``(unsigned char)(0.5 * 254)``, 127. The loop below follows the C++ operation by operation, in
double precision as it is, so the costs come out the same.
"""

from __future__ import annotations

import math

import numba
import numpy as np

LETHAL = 254.0
TARGET = 233  # the cost the reading's end cell is set to before the cone is fused over it
START = 127  # to_cost(0.5)
CONE_SIDE = 1.2  # the cone's sides are drawn to this many times the range, for the box


@numba.njit(cache=True, nogil=True)
def _sensor(r: float, phi: float, theta: float, half: float, phi_v: float, band: float) -> float:
    """``RangeSensorLayer::sensor_model``: ``phi`` the cell's distance, ``theta`` its bearing."""
    gamma = 0.0 if abs(theta) > half else 1.0 - (theta / half) ** 2
    lbda = (1.0 - (1.0 + math.tanh(2.0 * (phi - phi_v))) / 2.0) * gamma
    if phi >= 0.0 and phi < r - 2.0 * band * r:
        return (1.0 - lbda) * 0.5
    if phi < r - band * r:
        return lbda * 0.5 * ((phi - (r - 2.0 * band * r)) / (band * r)) ** 2 + (1.0 - lbda) * 0.5
    if phi < r + band * r:
        j = (r - phi) / (band * r)
        return lbda * ((1.0 - 0.5 * j**2) - 0.5) + 0.5
    return 0.5


@numba.njit(cache=True, nogil=True)
def _cell(wx: float, wy: float, ox: float, oy: float, res: float) -> tuple[int, int, bool]:
    """``worldToMap``: the cell of a point and whether it is on the map (a C cast truncates)."""
    if wx < ox or wy < oy:
        return 0, 0, False
    return int((wx - ox) / res), int((wy - oy) / res), True


@numba.njit(cache=True, nogil=True)
def _normalise(a: float) -> float:
    """``angles::normalize_angle`` (ROS angles): into (-pi, pi]."""
    result = np.fmod(a + math.pi, 2.0 * math.pi)  # C fmod: the sign of the dividend
    if result <= 0.0:
        return result + math.pi
    return result - math.pi


@numba.njit(cache=True, nogil=True)
def run_layer(
    sx: np.ndarray,
    sy: np.ndarray,
    axis: np.ndarray,
    r: np.ndarray,
    half: np.ndarray,
    clear: np.ndarray,
    cost: np.ndarray,
    touched: np.ndarray,
    origin_x: float,
    origin_y: float,
    res: float,
    phi_v: float,
    band: float,
) -> int:
    """Apply the readings (in the order given) to ``cost`` ``(rows, cols)`` uint8, marking ``touched``;
    the (reading, cell) updates made."""
    rows, cols = cost.shape
    updates = 0
    for k in range(sx.shape[0]):
        ox, oy, th, d = sx[k], sy[k], axis[k], r[k]
        tx, ty = ox + d * math.cos(th), oy + d * math.sin(th)
        ax, ay, on_map = _cell(tx, ty, origin_x, origin_y, res)
        if on_map and ax < cols and ay < rows:
            cost[ay, ax] = TARGET
            touched[ay, ax] = True
        # worldToMapNoBounds: the same cast, no check
        bx0 = bx1 = int((ox - origin_x) / res)
        by0 = by1 = int((oy - origin_y) / res)
        for side in (-1.0, 1.0):
            mx = ox + math.cos(th + side * half[k]) * d * CONE_SIDE
            my = oy + math.sin(th + side * half[k]) * d * CONE_SIDE
            cx, cy = int((mx - origin_x) / res), int((my - origin_y) / res)
            bx0, bx1, by0, by1 = min(bx0, cx), max(bx1, cx), min(by0, cy), max(by1, cy)
        bx0, by0 = max(0, bx0), max(0, by0)
        bx1, by1 = min(cols, bx1), min(rows, by1)
        for x in range(bx0, bx1 + 1):
            for y in range(by0, by1 + 1):
                wx, wy = origin_x + (x + 0.5) * res, origin_y + (y + 0.5) * res  # mapToWorld
                cx, cy, on_map = _cell(wx, wy, origin_x, origin_y, res)
                if not on_map or cx >= cols or cy >= rows:
                    continue
                dx, dy = wx - ox, wy - oy
                theta = _normalise(math.atan2(dy, dx) - th)
                phi = math.sqrt(dx * dx + dy * dy)
                sensor = 0.0 if clear[k] else _sensor(d, phi, theta, half[k], phi_v, band)
                prior = cost[cy, cx] / LETHAL
                occupied = sensor * prior
                free = (1.0 - sensor) * (1.0 - prior)
                if occupied + free > 0.0:  # 0 only for a cost of 254, which no update reaches
                    cost[cy, cx] = np.uint8(int((occupied / (occupied + free)) * LETHAL))
                touched[cy, cx] = True
                updates += 1
    return updates
