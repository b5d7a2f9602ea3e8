"""The simulator's steps as ROS 2 messages: what a recording (or the online mapper) receives."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from .. import __version__
from ..constants import (
    FRAME_BASE,
    FRAME_ODOM,
    FRAME_WORLD,
    TOPIC_GROUND_TRUTH,
    TOPIC_JOINT_STATES,
    TOPIC_ODOM,
    TOPIC_SONAR,
    TOPIC_TF_STATIC,
    TYPE_JOINT_STATE,
    TYPE_ODOMETRY,
    TYPE_RANGE,
    TYPE_TF,
    WHEEL_LEFT_JOINT,
    WHEEL_RIGHT_JOINT,
)
from ..recording import rosmsg
from ..recording.writer import EncodedMessage
from ..rig import SonarRig
from .encode import Templates
from .simulator import Simulator, Step

TOPIC_TYPES = {
    TOPIC_TF_STATIC: TYPE_TF,
    TOPIC_SONAR: TYPE_RANGE,
    TOPIC_GROUND_TRUTH: TYPE_ODOMETRY,
    TOPIC_ODOM: TYPE_ODOMETRY,
    TOPIC_JOINT_STATES: TYPE_JOINT_STATE,
}


def _f32(values: tuple[float, ...]) -> tuple[float, ...]:
    """Values rounded to float32 precision (micrometres, microradians).

    Far below any sensor's noise, and it halves the size of a recording:
    the spare mantissa bits of a double are what compresses worst.
    """
    return tuple(np.asarray(values, dtype=np.float64).astype(np.float32).tolist())


def mounts_message(rig: SonarRig) -> Any:
    """The /tf_static message with every sonar's mount on the robot base."""
    return rosmsg.tf_msg(
        [
            rosmsg.transform_stamped(0.0, FRAME_BASE, name, float(x), float(y), float(yaw))
            for name, x, y, yaw in zip(rig.names, rig.x, rig.y, rig.yaw, strict=True)
        ]
    )


TEMPLATES = Templates()


def encode_step(step: Step, rig: SonarRig) -> list[EncodedMessage]:
    """Every message of one simulated step, serialised, in the order they are written."""
    out: list[EncodedMessage] = []
    joints = (WHEEL_LEFT_JOINT, WHEEL_RIGHT_JOINT)
    # Every sample's values rounded at once: pose and twist, true and odometry, and the wheels.
    rounded = _f32(
        tuple(v for s in step.samples for v in (*s.true_pose, *s.true_twist, *s.odom_pose, *s.odom_twist, *s.wheels))
    )
    for k, sample in enumerate(step.samples):
        t, r = sample.t, rounded[12 * k : 12 * k + 12]
        true_pose, true_twist, odom_pose, odom_twist, wheels = r[0:3], r[3:5], r[5:8], r[8:10], r[10:12]
        out.append((TOPIC_GROUND_TRUTH, t, TEMPLATES.odometry(t, FRAME_WORLD, FRAME_BASE, true_pose, true_twist)))
        out.append((TOPIC_ODOM, t, TEMPLATES.odometry(t, FRAME_ODOM, FRAME_BASE, odom_pose, odom_twist)))
        out.append((TOPIC_JOINT_STATES, t, TEMPLATES.joint_state(t, joints, wheels)))
    for echo in step.echoes:
        i = echo.sonar
        fov, lo, hi = float(rig.aperture[i]), float(rig.min_range[i]), float(rig.max_range[i])
        out.append((TOPIC_SONAR, echo.t, TEMPLATES.range(echo.t, rig.names[i], fov, lo, hi, echo.range)))
    return out


def recording_metadata(sim: Simulator, *, world_name: str, motion: str, steps: int) -> dict[str, str]:
    cfg, robot = sim.config, sim.robot
    return {
        "generator": "gridmap",
        "version": __version__,
        "wheel_radius": repr(robot.wheel_radius),
        "wheel_separation": repr(robot.wheel_separation),
        "seed": str(cfg.seed),
        "period": repr(cfg.period),
        "steps": str(steps),
        "world": world_name,
        "motion": motion,
        "start_pose": json.dumps(list(map(float, sim.pose))),
    }


def mounts_encoded(rig: SonarRig) -> EncodedMessage:
    return (TOPIC_TF_STATIC, 0.0, rosmsg.serialize(mounts_message(rig), TYPE_TF))
