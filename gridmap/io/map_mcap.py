"""Maps in MCAP, for Foxglove (or RViz through ros2 bag play): nav_msgs/OccupancyGrid on /map, the poses on /path.

The map as it grew (``--snapshot-every``) comes first, each stamped with the
recording time it was taken at, the final map last; the OccupancyGrid's info
(resolution, size, origin) matches the YAML, its values are -1 for cells no
reading reached and ``round(100 score)`` elsewhere. Both channels are offered
transient-local, as map_server and a path publisher latch them.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer

from .. import __version__
from ..constants import FRAME_WORLD, TOPIC_MAP, TOPIC_PATH, TYPE_MAP_META, TYPE_OCCUPANCY_GRID, TYPE_PATH
from ..grid import GridSpec
from ..recording import rosmsg
from .mapsaver import occupancy_values
from .mapset import MapSet


def occupancy_grid(score: np.ndarray, observed: np.ndarray, grid: GridSpec, t: float) -> Any:
    types = rosmsg.typestore().types
    values = occupancy_values(score, observed)
    info = types[TYPE_MAP_META](
        map_load_time=rosmsg.time_msg(t),
        resolution=float(grid.resolution),
        width=int(grid.cols),
        height=int(grid.rows),
        origin=rosmsg.pose_msg(grid.origin_x, grid.origin_y, 0.0),
    )
    header = rosmsg.header_msg(t, FRAME_WORLD)
    return types[TYPE_OCCUPANCY_GRID](header=header, info=info, data=values.ravel().astype(np.int8))


def path_message(poses: np.ndarray, t: float) -> Any:
    """``poses`` (M, 4): t, x, y, theta."""
    types = rosmsg.typestore().types
    stamped = [
        rosmsg.pose_stamped_msg(float(p[0]), FRAME_WORLD, (float(p[1]), float(p[2]), float(p[3]))) for p in poses
    ]
    return types[TYPE_PATH](header=rosmsg.header_msg(t, FRAME_WORLD), poses=stamped)


def map_mcap(maps: MapSet) -> bytes:
    """The bytes of STEM.map.mcap: the map's snapshots, the final map, the path it was made with."""
    out = io.BytesIO()
    writer = Writer(out, compression=CompressionType.ZSTD)
    writer.start(profile="ros2", library=f"gridmap {__version__}")
    channels = {}
    for topic, typename in ((TOPIC_MAP, TYPE_OCCUPANCY_GRID), (TOPIC_PATH, TYPE_PATH)):
        schema = writer.register_schema(typename, SchemaEncoding.ROS2, rosmsg.msgdef(typename).encode())
        channels[topic] = writer.register_channel(
            topic, MessageEncoding.CDR, schema, {"offered_qos_profiles": rosmsg.offered_qos(latched=True)}
        )

    def add(topic: str, t: float, message: Any, typename: str) -> None:
        ns = rosmsg.stamp_ns(max(t, 0.0))
        writer.add_message(channels[topic], ns, rosmsg.serialize(message, typename), ns)

    poses = maps.trajectory.path if maps.trajectory is not None else np.zeros((0, 4))
    end = float(poses[-1, 0]) if len(poses) else 0.0
    for t, snapshot in maps.snapshots:
        grid = occupancy_grid(maps.score(snapshot), snapshot.observed, snapshot.grid, t)
        add(TOPIC_MAP, t, grid, TYPE_OCCUPANCY_GRID)
        end = max(end, t)
    final = maps.final
    add(TOPIC_MAP, end, occupancy_grid(maps.score(), final.observed, final.grid, end), TYPE_OCCUPANCY_GRID)
    add(TOPIC_PATH, end, path_message(poses, end), TYPE_PATH)
    writer.finish()
    return out.getvalue()
