"""Pose sources: where the robot poses of a job come from, and why.

Every source is one entry of :data:`POSE_SOURCES`, typed against
:class:`PoseSource`: it looks through a recording's pose channels, sorted once
into a :class:`Catalog`, for those it can read, best first. ``--pose`` names a
source; without it the first source of :data:`DEFAULT_ORDER` that finds a
channel is taken: a topic named like ground truth, else the odometry corrected
by ``slam``, else any other pose topic, else the wheel encoders corrected by
``slam``. Every candidate channel is listed with why it was or was not taken,
for ``gridmap info``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

from ..constants import (
    POSE_TYPES,
    TF_TYPES,
    TOPIC_GROUND_TRUTH,
    TOPIC_JOINT_STATES,
    TOPIC_ODOM,
    TOPIC_TF_STATIC,
    TRUTH_WORDS,
    TYPE_JOINT_STATE,
    TYPE_ODOMETRY,
    TYPE_POSE_COVARIANCE,
)
from ..errors import RecordingError

if TYPE_CHECKING:  # the CLI reads the pose names at start-up; the readers come with the first file
    from ..recording.source import Channel


def looks_like_truth(name: str) -> bool:
    lowered = name.lower()
    return any(word in lowered for word in TRUTH_WORDS) or "/gt" in lowered or lowered.startswith("gt")


def topics_seen(channels: list[Channel]) -> str:
    text = ", ".join(f"{c.topic} ({c.typename})" for c in channels) or "none"
    return text if len(text) < 600 else text[:600] + ", ..."


@dataclass(frozen=True)
class Catalog:
    """A recording's pose channels, sorted into what the pose sources look for."""

    live: list[Channel]  # every channel with messages
    truth: list[Channel]  # pose topics named like ground truth, the simulator's first
    odometry: list[Channel]  # nav_msgs/Odometry not named like truth, the base controller's first
    others: list[Channel]  # other pose topics, PoseWithCovarianceStamped first
    wheels: Channel | None  # wheel joint states, /joint_states first
    wheel_parameters: bool  # the recording gives its wheel radius and separation
    tf: list[Channel] = field(default_factory=list)  # transforms that move (not /tf_static), /tf first

    @classmethod
    def of(cls, channels: list[Channel], *, wheel_parameters: bool = False) -> Catalog:
        live = [c for c in channels if c.count != 0]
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
        joints = [c for c in live if c.typename == TYPE_JOINT_STATE]
        named = [c for c in joints if c.topic == TOPIC_JOINT_STATES] or joints
        wheels = named[0] if named else None
        tf = sorted((c for c in live if c.typename in TF_TYPES and c.topic != TOPIC_TF_STATIC), key=lambda c: c.topic)
        return cls(live, truth, odometry, others, wheels, wheel_parameters, tf)

    @property
    def posed(self) -> list[Channel]:
        return [*self.truth, *self.odometry, *self.others]

    def present(self) -> str:
        return ", ".join(f"{c.topic} ({c.typename})" for c in self.posed) or "none"


class PoseSource(Protocol):
    """One way of getting poses: which channels it reads, and how it says so."""

    @property
    def name(self) -> str: ...

    @property
    def help(self) -> str: ...

    def find(self, catalog: Catalog) -> list[Channel]:
        """The channels this source can read, best first."""
        ...

    def missing(self, catalog: Catalog) -> tuple[str, str]:
        """What it found none of, and what the recording has instead (for the error of an explicit ``--pose``)."""
        ...

    def reason(self, channel: Channel) -> str:
        """Why ``channel`` is taken when this source is asked for."""
        ...


@dataclass(frozen=True)
class GroundTruth:
    name: str = "ground-truth"
    help: str = "a topic named like ground truth (a simulator's, a dataset's corrected poses)"

    def find(self, catalog: Catalog) -> list[Channel]:
        return catalog.truth

    def missing(self, catalog: Catalog) -> tuple[str, str]:
        return (
            "no ground-truth pose topic",
            f"(none is named like ground truth); pose topics present: {catalog.present()}",
        )

    def reason(self, channel: Channel) -> str:
        return truth_kind(channel)


def truth_kind(channel: Channel) -> str:
    """Why a topic is taken for ground truth, in its own words: a dataset's corrected poses (CARMEN's
    /corrected_odom) are not a simulator's ground truth, though both stand for the true path."""
    if "corrected" in channel.topic.lower() and "truth" not in channel.topic.lower():
        return "a dataset's corrected poses"
    return "named like ground truth"


@dataclass(frozen=True)
class Odometry:
    name: str = "odom"
    help: str = "the wheel odometry topic, as recorded"

    def find(self, catalog: Catalog) -> list[Channel]:
        return catalog.odometry

    def missing(self, catalog: Catalog) -> tuple[str, str]:
        return "no odometry topic", f"; pose topics present: {catalog.present()}"

    def reason(self, channel: Channel) -> str:
        return "odometry"


@dataclass(frozen=True)
class Encoders:
    name: str = "encoders"
    help: str = "the wheel angles of /joint_states, integrated with the recorded wheel parameters"

    def find(self, catalog: Catalog) -> list[Channel]:
        return [catalog.wheels] if catalog.wheels is not None else []

    def missing(self, catalog: Catalog) -> tuple[str, str]:
        return f"no {TOPIC_JOINT_STATES}", f"; topics seen: {topics_seen(catalog.live)}"

    def reason(self, channel: Channel) -> str:
        return "wheel encoders"


@dataclass(frozen=True)
class Corrected:
    """The odometry (else the wheel encoders) corrected by scan matching and a pose graph."""

    name: str = "slam"
    help: str = "the odometry (or wheel encoders) corrected by scan matching, loop closure and a pose graph"

    def find(self, catalog: Catalog) -> list[Channel]:
        return [*catalog.odometry, *Encoders().find(catalog), *catalog.tf]

    def missing(self, catalog: Catalog) -> tuple[str, str]:
        return "no odometry, wheel encoders or /tf to correct", f"; topics seen: {topics_seen(catalog.live)}"

    def reason(self, channel: Channel) -> str:
        if channel.typename in TF_TYPES:
            return "the base frame's transforms corrected"
        return f"{'wheel encoders' if channel.typename == TYPE_JOINT_STATE else 'odometry'} corrected"


@dataclass(frozen=True)
class TfPoses:
    """The robot's base frame as /tf moves it: odom -> base_link, and map -> odom above it when published."""

    name: str = "tf"
    help: str = "the robot's base frame in /tf (odom -> base_link, under map -> odom when a localiser publishes it)"

    def find(self, catalog: Catalog) -> list[Channel]:
        return catalog.tf

    def missing(self, catalog: Catalog) -> tuple[str, str]:
        return "no /tf transforms", f"; topics seen: {topics_seen(catalog.live)}"

    def reason(self, channel: Channel) -> str:
        return "the base frame's transforms"


POSE_SOURCES: dict[str, PoseSource] = {
    s.name: s for s in (GroundTruth(), Odometry(), Encoders(), Corrected(), TfPoses())
}
POSE_NAMES: tuple[str, ...] = tuple(POSE_SOURCES)
CORRECTING = "slam"  # the source whose poses a corrector makes from another source's


@dataclass(frozen=True)
class PoseChoice:
    """The pose source of a job: its name, the channel it reads, why, and every other candidate."""

    source: str  # a POSE_SOURCES name, or "pose" for another pose topic
    channel: Channel
    reason: str
    candidates: list[tuple[str, str]] = field(default_factory=list)  # (topic and type, why or why not)

    @property
    def topic(self) -> str:
        return self.channel.topic

    @property
    def wheels(self) -> bool:
        """The channel holds wheel angles to integrate, not poses."""
        return self.channel.typename == TYPE_JOINT_STATE

    @property
    def tf(self) -> bool:
        """The channel holds transforms, whose chain above the base frame gives the poses."""
        return self.channel.typename in TF_TYPES

    @property
    def corrected(self) -> bool:
        return self.source == CORRECTING

    @property
    def base(self) -> str:
        """The kind of track the channel gives before any correction."""
        if self.wheels:
            return "encoders"
        if self.source == CORRECTING:
            return "tf" if self.tf else "odom"
        return self.source

    def label(self) -> str:
        """How summaries name the poses: the topic, and what kind of pose it is."""
        if self.corrected:
            return f"{self.source} ({self.channel.topic} corrected)"
        return f"{self.channel.topic} ({self.source})"


def _explicit(pose: str, catalog: Catalog, source: str) -> PoseChoice:
    entry = POSE_SOURCES[pose]
    found = entry.find(catalog)
    if not found:
        what, context = entry.missing(catalog)
        raise RecordingError(f"{source}: {what} for --pose {pose}{' ' if context.startswith('(') else ''}{context}")
    return PoseChoice(pose, found[0], entry.reason(found[0]))


def _by_topic(pose: str | None, pose_topic: str, catalog: Catalog, source: str) -> PoseChoice:
    named = [c for c in catalog.live if c.topic == pose_topic]
    if not named:
        raise RecordingError(
            f"{source}: no topic {pose_topic} for --pose-topic; topics seen: {topics_seen(catalog.live)}"
        )
    channel = named[0]
    is_tf, is_wheels = channel.typename in TF_TYPES, channel.typename == TYPE_JOINT_STATE
    if not is_wheels and not is_tf and channel.typename not in POSE_TYPES:
        raise RecordingError(
            f"{source}: --pose-topic {pose_topic} is a {channel.typename}, not a pose "
            "(nav_msgs/Odometry, PoseStamped, PoseWithCovarianceStamped, JointState or TFMessage)"
        )
    if pose is not None:
        if pose == CORRECTING or ((pose == "encoders") == is_wheels and (pose == "tf") == is_tf):
            return PoseChoice(pose, channel, f"--pose-topic, {POSE_SOURCES[pose].reason(channel)}")
        raise RecordingError(f"{source}: --pose {pose} cannot read --pose-topic {pose_topic} ({channel.typename})")
    if is_wheels:
        return PoseChoice("encoders", channel, "--pose-topic, wheel encoders")
    if is_tf:
        return PoseChoice("tf", channel, "--pose-topic, the base frame's transforms")
    kind = (
        "ground-truth" if looks_like_truth(channel.topic) else ("odom" if channel.typename == TYPE_ODOMETRY else "pose")
    )
    return PoseChoice(kind, channel, "--pose-topic")


def _default(catalog: Catalog, source: str) -> PoseChoice:
    if catalog.truth:
        return PoseChoice("ground-truth", catalog.truth[0], f"{truth_kind(catalog.truth[0])} (the default)")
    if catalog.odometry:
        return PoseChoice(
            CORRECTING, catalog.odometry[0], "odometry corrected (the default: odometry is the only pose source)"
        )
    if catalog.others:
        first = catalog.others[0]
        return PoseChoice("pose", first, f"{first.typename}: no ground truth and no odometry")
    if catalog.wheels is not None and catalog.wheel_parameters:
        return PoseChoice(
            CORRECTING, catalog.wheels, "wheel encoders corrected (the default: the wheels are the only pose source)"
        )
    if catalog.tf:
        return PoseChoice("tf", catalog.tf[0], "the base frame's transforms (the default: no pose topic)")
    raise RecordingError(
        f"{source}: no pose source (nav_msgs/Odometry, PoseStamped, PoseWithCovarianceStamped, "
        f"wheel joint states or /tf); topics seen: {topics_seen(catalog.live)}"
    )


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
        raise RecordingError(f"unknown pose source {pose!r}; choose one of {', '.join(POSE_NAMES)}")
    catalog = Catalog.of(channels, wheel_parameters=has_wheel_parameters)
    if pose_topic is not None:
        chosen = _by_topic(pose, pose_topic, catalog, source)
    elif pose is not None:
        chosen = _explicit(pose, catalog, source)
    else:
        chosen = _default(catalog, source)
    return PoseChoice(chosen.source, chosen.channel, chosen.reason, _candidates(catalog, chosen))


def _candidates(catalog: Catalog, chosen: PoseChoice) -> list[tuple[str, str]]:
    wheels = catalog.wheels
    out = []
    for c in [*catalog.posed, *([wheels] if wheels is not None else []), *catalog.tf]:
        if c is chosen.channel:
            verdict = f"chosen: {chosen.reason}"
        elif c in catalog.truth:
            verdict = f"{truth_kind(c)}; --pose ground-truth" + (
                f" or --pose-topic {c.topic}" if catalog.truth[0] is not c else ""
            )
        elif c in catalog.odometry:
            verdict = (
                "odometry; --pose odom takes it as recorded, --pose slam corrects it"
                if catalog.odometry[0] is c
                else f"odometry; --pose-topic {c.topic}"
            )
        elif c is wheels:
            verdict = "wheel encoders; --pose encoders" + (
                "" if catalog.wheel_parameters else " (TIAGo wheel parameters)"
            )
        elif c in catalog.tf:
            verdict = "transforms; --pose tf takes the base frame's path from them"
        else:
            verdict = f"{c.typename.split('/')[-1]}; --pose-topic {c.topic}"
        out.append((f"{c.topic} ({c.typename}, {c.count} messages)", verdict))
    return out
