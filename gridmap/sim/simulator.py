"""The simulation loop: a differential-drive robot, slipping wheels, a sonar ring firing in turn."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from ..constants import WHEEL_RADIUS, WHEEL_SEPARATION
from ..errors import InputError
from ..rig import SonarRig
from ..world import World
from .motion import Motion, Situation
from .sonar import SonarPhysics, echo_range

BODY_RADIUS = 0.27  # TIAGo base footprint, metres
TOUR_CLEARANCE = BODY_RADIUS + 0.13  # metres a planned tour keeps from every surface


SLIP_BLOCK = 4096  # wheel slips drawn at once (an even number: two a tick)


@dataclass(frozen=True)
class RobotParams:
    wheel_radius: float = WHEEL_RADIUS
    wheel_separation: float = WHEEL_SEPARATION
    body_radius: float = BODY_RADIUS


@dataclass(frozen=True)
class SimConfig:
    """``period`` seconds per step (all sonars fire once); ``tick`` the physics step."""

    period: float = 1.0
    tick: float = 0.025
    publish_every: int = 2  # ticks between odometry / joint-state samples: 20 Hz
    seed: int = 0
    physics: SonarPhysics = field(default_factory=SonarPhysics)
    slip: float = 0.03  # relative std of each wheel's ground travel per tick
    # True wheel radii differ from the nominal one the odometry assumes: the
    # systematic part of the drift (a slow turn), as on a real base.
    radius_error: tuple[float, float] = (0.0006, -0.0006)


@dataclass(frozen=True)
class PoseSample:
    t: float
    true_pose: tuple[float, float, float]
    true_twist: tuple[float, float]
    odom_pose: tuple[float, float, float]
    odom_twist: tuple[float, float]
    wheels: tuple[float, float]  # measured wheel angles left, right; radians


@dataclass(frozen=True)
class Echo:
    t: float
    sonar: int
    range: float


@dataclass
class Step:
    index: int
    echoes: list[Echo]
    samples: list[PoseSample]


def _advance(x: float, y: float, th: float, ds: float, dth: float) -> tuple[float, float, float]:
    mid = th + dth / 2
    return x + ds * math.cos(mid), y + ds * math.sin(mid), math.atan2(math.sin(th + dth), math.cos(th + dth))


class Simulator:
    """Steps a robot through ``world``; ``steps(n)`` yields what every sensor saw in each step."""

    def __init__(
        self,
        world: World,
        rig: SonarRig,
        motion: Motion,
        config: SimConfig | None = None,
        robot: RobotParams | None = None,
        start: tuple[float, float, float] | None = None,
    ) -> None:
        self.world, self.rig, self.motion = world, rig, motion
        self.config = config or SimConfig()
        self.robot = robot or RobotParams()
        sonar_seed, slip_seed = np.random.SeedSequence(self.config.seed).spawn(2)
        self._sonar_rng = np.random.default_rng(sonar_seed)
        self._slip_rng = np.random.default_rng(slip_seed)
        self._slip_block: list[float] = []
        self._slip_at = 0
        self.pose = start or world_start(world, self.robot.body_radius)
        # Odometry starts at the true start pose so that maps from either pose
        # source share one frame and can be compared cell by cell.
        self.odom = self.pose
        self.odom_twist = (0.0, 0.0)
        self.true_twist = (0.0, 0.0)
        self.wheels = [0.0, 0.0]
        self.ranges = rig.max_range.copy()
        self.t = 0.0
        self.ticks = 0
        self.blocked = False
        self.collisions = 0
        # The latest clearance computed, and where: clearance is 1-Lipschitz, so a point closer to
        # it than its clearance minus the body radius is clear without a look at the world.
        self._clear_at: tuple[float, float, float] | None = None
        self.distance = 0.0

    @property
    def ticks_per_step(self) -> int:
        return max(1, round(self.config.period / self.config.tick))

    def sample(self) -> PoseSample:
        return PoseSample(
            self.t, self.pose, self.true_twist, self.odom, self.odom_twist, (self.wheels[0], self.wheels[1])
        )

    def fire(self, sonar: int) -> Echo:
        x, y, th = self.pose
        rig = self.rig
        c, s = math.cos(th), math.sin(th)
        origin = np.array([x + c * rig.x[sonar] - s * rig.y[sonar], y + s * rig.x[sonar] + c * rig.y[sonar]])
        r = echo_range(
            self.world,
            origin,
            th + float(rig.yaw[sonar]),
            float(rig.aperture[sonar]),
            float(rig.min_range[sonar]),
            float(rig.max_range[sonar]),
            self.config.physics,
            self._sonar_rng,
        )
        self.ranges[sonar] = r
        return Echo(self.t, sonar, r)

    def integrate(self, v: float, w: float) -> None:
        dt, cfg = self.config.tick, self.config
        radius, separation = self.robot.wheel_radius, self.robot.wheel_separation
        half = separation / 2
        for attempt_v in (v, 0.0):
            # Wheel turns commanded through the nominal geometry; the ground travel
            # uses the true radii and a random slip.
            turn_l = (attempt_v - w * half) * dt / radius
            turn_r = (attempt_v + w * half) * dt / radius
            slip_l, slip_r = self._slips()
            travel_l = turn_l * radius * (1 + cfg.radius_error[0]) * (1 + slip_l)
            travel_r = turn_r * radius * (1 + cfg.radius_error[1]) * (1 + slip_r)
            ds, dth = (travel_l + travel_r) / 2, (travel_r - travel_l) / separation
            candidate = _advance(*self.pose, ds, dth)
            if attempt_v == 0.0 or self._clear(candidate[0], candidate[1], self.robot.body_radius):
                break
            # A bumper stop: the base refuses the move into the obstacle and only turns.
            self.collisions += 1
        self.blocked = attempt_v != v
        self.pose = candidate
        self.distance += abs(ds)
        self.true_twist = (ds / dt, dth / dt)
        self.wheels[0] += turn_l
        self.wheels[1] += turn_r
        ods = (turn_l + turn_r) * radius / 2
        odth = (turn_r - turn_l) * radius / separation
        self.odom = _advance(*self.odom, ods, odth)
        self.odom_twist = (ods / dt, odth / dt)

    def _slips(self) -> tuple[float, float]:
        """The next two wheel slips. Drawn a block at a time: a generator's normal draws come out the
        same one by one or many at once, and one call a tick cost more than the rest of the tick."""
        if self._slip_at >= len(self._slip_block):
            self._slip_block = self._slip_rng.normal(0.0, self.config.slip, SLIP_BLOCK).tolist()
            self._slip_at = 0
        k = self._slip_at
        self._slip_at = k + 2
        return self._slip_block[k], self._slip_block[k + 1]

    def _clear(self, x: float, y: float, radius: float) -> bool:
        """Whether the world is at least ``radius`` from ``(x, y)``: as ``world.clearance`` says, which
        is asked only when the last clearance computed, less the distance from where it was, does not
        already say so (with a nanometre to spare for rounding)."""
        known = self._clear_at
        if known is not None and known[2] - math.hypot(x - known[0], y - known[1]) >= radius + 1e-9:
            return True
        clearance = float(self.world.clearance(np.array([x]), np.array([y]))[0])
        self._clear_at = (x, y, clearance)
        return clearance >= radius

    def steps(self, count: int, stop: Callable[[], bool] | None = None) -> Iterator[Step]:
        """``count`` steps; ``stop`` is asked between ticks, so a request to stop is honoured within a tick."""
        n = len(self.rig)
        per_step = self.ticks_per_step
        firing: list[list[int]] = [[] for _ in range(per_step)]  # the sonars that fire at each tick, in order
        for sonar in range(n):
            firing[sonar * per_step // n].append(sonar)
        for index in range(count):
            step = Step(index, [], [])
            for tick in range(per_step):
                if stop is not None and stop():
                    if step.samples or step.echoes:
                        yield step
                    return
                if self.ticks % self.config.publish_every == 0:
                    step.samples.append(self.sample())
                for sonar in firing[tick]:
                    step.echoes.append(self.fire(sonar))
                situation = Situation(self.t, *self.pose, self.ranges, self.rig.yaw, self.blocked)
                v, w = self.motion.command(situation)
                self.integrate(v, w)
                self.ticks += 1
                self.t = self.ticks * self.config.tick
            yield step
            if self.motion.finished:
                return


def world_start(world: World, body_radius: float) -> tuple[float, float, float]:
    """The world's own start pose, else the most open point inside it."""
    if world.start is not None:
        x, y, _ = world.start
        xmin, ymin, xmax, ymax = world.bounds()
        if not (xmin < x < xmax and ymin < y < ymax):
            raise InputError(f"the world's start [{x:g}, {y:g}] lies outside its walls")
        if world.clearance(np.array([x]), np.array([y]))[0] < body_radius:
            raise InputError(f"the world's start [{x:g}, {y:g}] is closer than {body_radius:g} m to a wall or object")
        return world.start
    from .planner import FreeSpace

    space = FreeSpace(world, body_radius)
    row, col = np.unravel_index(np.argmax(space.distance), space.distance.shape)
    cx, cy = space.grid.cell_to_world(row, col)
    return float(cx), float(cy), 0.0
