"""ROS 2 message construction and CDR (de)serialisation, through the rosbags typestore."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from ..constants import TYPE_JOINT_STATE, TYPE_ODOMETRY, TYPE_RANGE, TYPE_TF

ULTRASOUND = 0
_ZERO_COVARIANCE = np.zeros(36, dtype=np.float64)


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    return get_typestore(Stores.ROS2_HUMBLE)


def msgdef(typename: str) -> str:
    """The concatenated ``ros2msg`` definition that MCAP stores as a channel's schema."""
    text, _ = typestore().generate_msgdef(typename, ros_version=2)
    return text


def serialize(message: Any, typename: str) -> bytes:
    return bytes(typestore().serialize_cdr(message, typename))


# rosbag2's QoS profile as it stores one per channel (``offered_qos_profiles``, Humble's numbers):
# history 1 keep-last, reliability 1 reliable, durability 1 transient-local / 2 volatile, liveliness 1
# automatic; durations of 0 s are "the default", which is infinite.
_NO_DURATION = {"sec": 0, "nsec": 0}


def offered_qos(*, latched: bool) -> str:
    """The ``offered_qos_profiles`` a channel carries, so that ``ros2 bag play`` publishes it as the
    original publisher did: latched topics (``/tf_static``, ``/map``) transient-local with one message
    kept, so that RViz, tf's static listener and map subscribers that join late still get them;
    streams reliable and volatile, ROS's default profile."""
    profile = {
        "history": 1,
        "depth": 1 if latched else 10,
        "reliability": 1,
        "durability": 1 if latched else 2,
        "deadline": dict(_NO_DURATION),
        "lifespan": dict(_NO_DURATION),
        "liveliness": 1,
        "liveliness_lease_duration": dict(_NO_DURATION),
        "avoid_ros_namespace_conventions": False,
    }
    return yaml.safe_dump([profile], sort_keys=False).strip()


def stamp_ns(t: float) -> int:
    return int(round(t * 1e9))


def time_msg(t: float) -> Any:
    ns = stamp_ns(t)
    return typestore().types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def header_msg(t: float, frame_id: str) -> Any:
    return typestore().types["std_msgs/msg/Header"](stamp=time_msg(t), frame_id=frame_id)


def _quaternion(yaw: float) -> Any:
    return typestore().types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def range_msg(t: float, frame_id: str, fov: float, min_range: float, max_range: float, value: float) -> Any:
    return typestore().types[TYPE_RANGE](
        header=header_msg(t, frame_id),
        radiation_type=ULTRASOUND,
        field_of_view=fov,
        min_range=min_range,
        max_range=max_range,
        range=value,
    )


def odometry_msg(t: float, frame_id: str, child: str, pose: Sequence[float], twist: Sequence[float]) -> Any:
    types = typestore().types
    vec = types["geometry_msgs/msg/Vector3"]
    return types[TYPE_ODOMETRY](
        header=header_msg(t, frame_id),
        child_frame_id=child,
        pose=types["geometry_msgs/msg/PoseWithCovariance"](
            pose=types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](x=pose[0], y=pose[1], z=0.0),
                orientation=_quaternion(pose[2]),
            ),
            covariance=_ZERO_COVARIANCE,
        ),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](
            twist=types["geometry_msgs/msg/Twist"](
                linear=vec(x=twist[0], y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=twist[1])
            ),
            covariance=_ZERO_COVARIANCE,
        ),
    )


def transform_stamped(t: float, parent: str, child: str, x: float, y: float, yaw: float, z: float = 0.0) -> Any:
    types = typestore().types
    return types["geometry_msgs/msg/TransformStamped"](
        header=header_msg(t, parent),
        child_frame_id=child,
        transform=types["geometry_msgs/msg/Transform"](
            translation=types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
            rotation=_quaternion(yaw),
        ),
    )


def tf_msg(transforms: list[Any]) -> Any:
    return typestore().types[TYPE_TF](transforms=transforms)


def joint_state_msg(t: float, names: list[str], positions: list[float], velocities: list[float]) -> Any:
    return typestore().types[TYPE_JOINT_STATE](
        header=header_msg(t, ""),
        name=names,
        position=np.array(positions, dtype=np.float64),
        velocity=np.array(velocities, dtype=np.float64),
        effort=np.zeros(0, dtype=np.float64),
    )


def laser_scan_msg(
    t: float,
    frame_id: str,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    ranges: ArrayLike,
    time_increment: float = 0.0,
) -> Any:
    ranges = np.asarray(ranges, dtype=np.float32)
    return typestore().types["sensor_msgs/msg/LaserScan"](
        header=header_msg(t, frame_id),
        angle_min=angle_min,
        angle_max=angle_min + angle_increment * max(len(ranges) - 1, 0),
        angle_increment=angle_increment,
        time_increment=time_increment,
        scan_time=0.0,
        range_min=range_min,
        range_max=range_max,
        ranges=ranges,
        intensities=np.zeros(0, dtype=np.float32),
    )


def pose_msg(x: float, y: float, yaw: float) -> Any:
    types = typestore().types
    return types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=_quaternion(yaw)
    )


def pose_stamped_msg(t: float, frame_id: str, pose: Sequence[float]) -> Any:
    return typestore().types["geometry_msgs/msg/PoseStamped"](header=header_msg(t, frame_id), pose=pose_msg(*pose[:3]))


def pose_covariance_msg(t: float, frame_id: str, pose: Sequence[float]) -> Any:
    types = typestore().types
    return types["geometry_msgs/msg/PoseWithCovarianceStamped"](
        header=header_msg(t, frame_id),
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose_msg(*pose[:3]), covariance=_ZERO_COVARIANCE),
    )


MAX_STAMP = 2.0**31 - 1  # seconds: ROS 2 Time holds an int32
