"""Which topics a job uses: the sensors, and the pose source with the reason it was chosen.

By default the poses come from a topic named like ground truth, else from
the odometry, else from any other pose topic, else from the wheel encoders;
``--pose`` and ``--pose-topic`` choose. Every candidate is listed with why it
was or was not taken, for ``gridmap info``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..constants import (
    POSE_SOURCES,
    TOPIC_GROUND_TRUTH,
    TOPIC_JOINT_STATES,
    TOPIC_ODOM,
    TRUTH_WORDS,
    TYPE_JOINT_STATE,
    TYPE_ODOMETRY,
    TYPE_POSE_COVARIANCE,
)
from ..errors import RecordingError
from ..recording.source import Channel
from .messages import POSE_TYPES, SENSOR_TYPES, TF_TYPES


@dataclass(frozen=True)
class PoseChoice:
    source: str  # ground-truth, odom, pose or encoders
    channel: Channel
    reason: str
    candidates: list[tuple[str, str]] = field(default_factory=list)  # (topic and type, why or why not)

    @property
    def topic(self) -> str:
        return self.channel.topic

    def label(self) -> str:
        """How summaries name the poses: the topic, and what kind of pose it is."""
        return f"{self.channel.topic} ({self.source})"


def looks_like_truth(name: str) -> bool:
    lowered = name.lower()
    return any(word in lowered for word in TRUTH_WORDS) or "/gt" in lowered or lowered.startswith("gt")


def topics_seen(channels: list[Channel]) -> str:
    text = ", ".join(f"{c.topic} ({c.typename})" for c in channels) or "none"
    return text if len(text) < 600 else text[:600] + ", ..."


def _nonempty(channels: list[Channel]) -> list[Channel]:
    return [c for c in channels if c.count != 0]


def sensor_channels(channels: list[Channel]) -> list[Channel]:
    return [c for c in _nonempty(channels) if c.typename in SENSOR_TYPES]


def tf_channels(channels: list[Channel]) -> list[Channel]:
    return [c for c in channels if c.typename in TF_TYPES]


def wheel_channel(channels: list[Channel]) -> Channel | None:
    candidates = [c for c in _nonempty(channels) if c.typename == TYPE_JOINT_STATE]
    named = [c for c in candidates if c.topic == TOPIC_JOINT_STATES]
    chosen = named or candidates
    return chosen[0] if chosen else None


def choose_pose(
    channels: list[Channel],
    pose: str | None,
    pose_topic: str | None = None,
    *,
    has_wheel_parameters: bool = False,
    source: str = "",
) -> PoseChoice:
    """The pose source to use, why, and every other candidate with why not."""
    if pose is not None and pose not in POSE_SOURCES:
        raise RecordingError(f"unknown pose source {pose!r}; choose one of {', '.join(POSE_SOURCES)}")
    live = _nonempty(channels)
    posed = [c for c in live if c.typename in POSE_TYPES]
    truth = sorted(
        (c for c in posed if looks_like_truth(c.topic)), key=lambda c: (c.topic != TOPIC_GROUND_TRUTH, c.topic)
    )
    odometry = sorted(
        (c for c in posed if c.typename == TYPE_ODOMETRY and not looks_like_truth(c.topic)),
        key=lambda c: (c.topic != TOPIC_ODOM, "odom" not in c.topic.lower(), c.topic),
    )
    others = sorted(
        (c for c in posed if c.typename != TYPE_ODOMETRY and not looks_like_truth(c.topic)),
        key=lambda c: (c.typename != TYPE_POSE_COVARIANCE, c.topic),
    )
    wheels = wheel_channel(channels)
    present = ", ".join(f"{c.topic} ({c.typename})" for c in posed) or "none"
    chosen: PoseChoice | None = None
    if pose_topic is not None:
        named = [c for c in live if c.topic == pose_topic]
        if not named:
            raise RecordingError(f"{source}: no topic {pose_topic} for --pose-topic; topics seen: {topics_seen(live)}")
        channel = named[0]
        if channel.typename == TYPE_JOINT_STATE:
            chosen = PoseChoice("encoders", channel, "--pose-topic, wheel encoders")
        elif channel.typename not in POSE_TYPES:
            raise RecordingError(
                f"{source}: --pose-topic {pose_topic} is a {channel.typename}, not a pose "
                "(nav_msgs/Odometry, PoseStamped, PoseWithCovarianceStamped or JointState)"
            )
        else:
            kind = (
                "ground-truth"
                if looks_like_truth(channel.topic)
                else ("odom" if channel.typename == TYPE_ODOMETRY else "pose")
            )
            chosen = PoseChoice(kind, channel, "--pose-topic")
    elif pose == "ground-truth" or (pose is None and truth):
        if not truth:
            raise RecordingError(
                f"{source}: no ground-truth pose topic for --pose ground-truth "
                f"(none is named like ground truth); pose topics present: {present}"
            )
        chosen = PoseChoice("ground-truth", truth[0], "named like ground truth" + ("" if pose else " (the default)"))
    elif pose == "odom" or (pose is None and odometry):
        if not odometry:
            raise RecordingError(f"{source}: no odometry topic for --pose odom; pose topics present: {present}")
        chosen = PoseChoice("odom", odometry[0], "odometry" + ("" if pose else ": no topic is named like ground truth"))
    elif pose is None and others:
        chosen = PoseChoice("pose", others[0], f"{others[0].typename}: no ground truth and no odometry")
    elif pose == "encoders" or (pose is None and wheels is not None and has_wheel_parameters):
        if wheels is None:
            raise RecordingError(
                f"{source}: no {TOPIC_JOINT_STATES} for --pose encoders; topics seen: {topics_seen(live)}"
            )
        chosen = PoseChoice("encoders", wheels, "wheel encoders" + ("" if pose else ": no pose topic"))
    if chosen is None:
        raise RecordingError(
            f"{source}: no pose source (nav_msgs/Odometry, PoseStamped, PoseWithCovarianceStamped "
            f"or wheel joint states); topics seen: {topics_seen(live)}"
        )
    candidates = []
    for c in posed + ([wheels] if wheels is not None else []):
        if c is chosen.channel:
            verdict = f"chosen: {chosen.reason}"
        elif c in truth:
            verdict = "named like ground truth; --pose ground-truth" + (
                f" or --pose-topic {c.topic}" if truth[0] is not c else ""
            )
        elif c in odometry:
            verdict = "odometry; --pose odom" if odometry[0] is c else f"odometry; --pose-topic {c.topic}"
        elif c is wheels:
            verdict = "wheel encoders; --pose encoders" + ("" if has_wheel_parameters else " (TIAGo wheel parameters)")
        else:
            verdict = f"{c.typename.split('/')[-1]}; --pose-topic {c.topic}"
        candidates.append((f"{c.topic} ({c.typename}, {c.count} messages)", verdict))
    return PoseChoice(chosen.source, chosen.channel, chosen.reason, candidates)
