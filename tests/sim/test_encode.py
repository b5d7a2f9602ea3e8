"""The simulator's template serialisers write the bytes rosbags writes, for any values."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from gridmap.constants import TYPE_JOINT_STATE, TYPE_ODOMETRY, TYPE_RANGE
from gridmap.recording import rosmsg
from gridmap.sim.encode import Templates

TIMES = st.floats(0.0, 1e6, allow_nan=False)
VALUES = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)
TEMPLATES = Templates()


@given(TIMES, VALUES, VALUES, st.floats(-10 * math.pi, 10 * math.pi), VALUES, VALUES, st.sampled_from(["odom", "map"]))
def test_odometry_from_its_template_is_rosbags_bytes(t, x, y, yaw, v, w, frame):
    want = rosmsg.serialize(rosmsg.odometry_msg(t, frame, "base_footprint", (x, y, yaw), (v, w)), TYPE_ODOMETRY)
    assert TEMPLATES.odometry(t, frame, "base_footprint", (x, y, yaw), (v, w)) == want


@given(TIMES, VALUES, VALUES)
def test_joint_state_from_its_template_is_rosbags_bytes(t, left, right):
    names = ["wheel_left_joint", "wheel_right_joint"]
    want = rosmsg.serialize(rosmsg.joint_state_msg(t, names, [left, right], [0.0, 0.0]), TYPE_JOINT_STATE)
    assert TEMPLATES.joint_state(t, names, (left, right)) == want


@given(TIMES, st.floats(0.0, 100.0), st.sampled_from(["base_sonar_01_link", "base_sonar_12_link"]))
def test_range_from_its_template_is_rosbags_bytes(t, value, frame):
    want = rosmsg.serialize(rosmsg.range_msg(t, frame, 0.44, 0.02, 3.0, value), TYPE_RANGE)
    assert TEMPLATES.range(t, frame, 0.44, 0.02, 3.0, value) == want
