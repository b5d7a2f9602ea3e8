"""Robot poses: timed tracks and their arithmetic, and the registry of pose sources."""

from .track import Pose, PoseTrack, WheelOdometry, between, compose, inverse, wrap

__all__ = ["Pose", "PoseTrack", "WheelOdometry", "between", "compose", "inverse", "wrap"]
