"""Maps in MCAP, for Foxglove (or RViz through ros2 bag play): nav_msgs/OccupancyGrid on /map, the poses on /path.

The map as it grew (``--snapshot-every``) comes first, each stamped with the
recording time it was taken at, the final map last; the OccupancyGrid's info
(resolution, size, origin) matches the YAML, its values are -1 for cells no
reading reached and ``round(100 score)`` elsewhere.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer

from .. import __version__
from ..recording import rosmsg
from .mapsaver import occupancy_values

TOPIC_MAP = "/map"
TOPIC_PATH = "/path"
TYPE_GRID = "nav_msgs/msg/OccupancyGrid"
TYPE_PATH = "nav_msgs/msg/Path"


def occupancy_grid(score: np.ndarray, observed: np.ndarray, grid: Any, t: float) -> Any:
    types = rosmsg.typestore().types
    values = occupancy_values(score, observed)
    info = types["nav_msgs/msg/MapMetaData"](
        map_load_time=rosmsg._time(t),
        resolution=float(grid.resolution),
        width=int(grid.cols),
        height=int(grid.rows),
        origin=rosmsg._pose(grid.origin_x, grid.origin_y, 0.0),
    )
    return types[TYPE_GRID](header=rosmsg._header(t, "map"), info=info, data=values.ravel().astype(np.int8))


def path_message(poses: np.ndarray, t: float) -> Any:
    """``poses`` (M, 4): t, x, y, theta."""
    types = rosmsg.typestore().types
    stamped = [rosmsg.pose_stamped_msg(float(p[0]), "map", (float(p[1]), float(p[2]), float(p[3]))) for p in poses]
    return types[TYPE_PATH](header=rosmsg._header(t, "map"), poses=stamped)


def map_mcap(mapped: Any) -> bytes:
    """The bytes of STEM.map.mcap for a mapped recording (its snapshots, the final map, its path)."""
    theory, result = mapped.theory, mapped.result
    out = io.BytesIO()
    writer = Writer(out, compression=CompressionType.ZSTD)
    writer.start(profile="ros2", library=f"gridmap {__version__}")
    channels = {}
    for topic, typename in ((TOPIC_MAP, TYPE_GRID), (TOPIC_PATH, TYPE_PATH)):
        schema = writer.register_schema(typename, SchemaEncoding.ROS2, rosmsg.msgdef(typename).encode())
        channels[topic] = writer.register_channel(
            topic, MessageEncoding.CDR, schema, {"offered_qos_profiles": rosmsg.offered_qos(latched=True)}
        )

    def add(topic: str, t: float, message: Any, typename: str) -> None:
        ns = rosmsg.stamp_ns(max(t, 0.0))
        writer.add_message(channels[topic], ns, rosmsg.serialize(message, typename), ns)

    poses = mapped.extraction.robot_path if mapped.extraction.robot_path is not None else np.zeros((0, 4))
    end = float(poses[-1, 0]) if len(poses) else 0.0
    for t, snapshot in mapped.snapshots:
        add(TOPIC_MAP, t, occupancy_grid(theory.score(snapshot.layers), snapshot.observed, snapshot.grid, t), TYPE_GRID)
        end = max(end, t)
    add(TOPIC_MAP, end, occupancy_grid(theory.score(result.layers), result.observed, result.grid, end), TYPE_GRID)
    add(TOPIC_PATH, end, path_message(poses, end), TYPE_PATH)
    writer.finish()
    return out.getvalue()
