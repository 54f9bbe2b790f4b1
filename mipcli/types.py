"""The in-memory data model shared by every stage.

Stages exchange these plain dataclasses of numpy arrays; none of them knows MCAP or ROS. The log
layer (:mod:`mipcli.log`) converts between them and messages. All coordinates are in the world
frame (``map``, else ``odom``; see docs/topics.md), SI units, times in seconds (float, the log's
header-stamp time base).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from mipcli.geometry import StaticMap
    from mipcli.robot import RobotModel


@dataclass(kw_only=True)
class RobotState:
    """Robot pose and velocity at time ``t``: position (m), heading ``theta`` (rad), forward speed
    ``v`` (m/s), yaw rate ``omega`` (rad/s) and, for Ackermann bases, the steering angle ``steer``."""

    t: float
    x: float
    y: float
    theta: float
    v: float = 0.0
    omega: float = 0.0
    steer: float = 0.0

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y])

    @property
    def velocity(self) -> np.ndarray:
        return self.v * np.array([np.cos(self.theta), np.sin(self.theta)])


@dataclass(kw_only=True)
class Crowd:
    """Pedestrians at one instant, as perception (or the simulator's ground truth) gives them.

    ``ids`` (n,) int64 stable track ids; ``positions`` and ``velocities`` (n, 2) m and m/s;
    ``covariances`` (n, 4, 4) over (x, y, vx, vy) or None; ``aware`` (n,) bool, whether each person
    is judged aware of the robot; ``gaze`` (n,) head yaw in rad, NaN where unknown; ``histories`` one
    (k, 3) array of (t, x, y) per person, oldest first, ending at the current state.
    """

    ids: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    aware: np.ndarray | None = None
    gaze: np.ndarray | None = None
    covariances: np.ndarray | None = None
    histories: list[np.ndarray] = field(default_factory=list)
    radius: float = 0.25

    def __post_init__(self) -> None:
        self.ids = np.asarray(self.ids, dtype=np.int64).reshape(-1)
        n = self.ids.size
        self.positions = np.asarray(self.positions, dtype=float).reshape(n, 2)
        self.velocities = np.asarray(self.velocities, dtype=float).reshape(n, 2)
        if self.aware is None:
            self.aware = np.ones(n, dtype=bool)
        self.aware = np.asarray(self.aware, dtype=bool).reshape(n)
        if self.gaze is None:
            self.gaze = np.full(n, np.nan)
        self.gaze = np.asarray(self.gaze, dtype=float).reshape(n)
        if not self.histories:
            self.histories = [np.empty((0, 3)) for _ in range(n)]

    def __len__(self) -> int:
        return int(self.ids.size)

    @classmethod
    def empty(cls) -> "Crowd":
        return cls(ids=np.empty(0), positions=np.empty((0, 2)), velocities=np.empty((0, 2)))

    def advanced(self, dt: float) -> "Crowd":
        """The crowd ``dt`` s later at constant velocity: positions + velocities * dt (m); the
        crowd itself for dt <= 0 or nobody (a stale tracks message brought to a planning cycle)."""
        if dt <= 0 or len(self) == 0:
            return self
        return replace(self, positions=self.positions + self.velocities * dt)

    def subset(self, mask: np.ndarray) -> "Crowd":
        idx = np.flatnonzero(np.asarray(mask))
        return Crowd(
            ids=self.ids[idx],
            positions=self.positions[idx],
            velocities=self.velocities[idx],
            aware=self.aware[idx],
            gaze=self.gaze[idx],
            covariances=None if self.covariances is None else self.covariances[idx],
            histories=[self.histories[i] for i in idx],
            radius=self.radius,
        )


@dataclass(kw_only=True)
class Trajectory:
    """A timed robot trajectory: ``t`` (T,) s, ``xy`` (T, 2) m, ``theta`` (T,) rad, ``v`` (T,) m/s.
    ``omega`` (T,) rad/s and ``steer`` (T,) rad may be given for trackers that use them."""

    t: np.ndarray
    xy: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray | None = None
    steer: np.ndarray | None = None

    def __len__(self) -> int:
        return int(np.asarray(self.t).size)


@dataclass(kw_only=True)
class VelocityCommand:
    """A direct command: forward speed ``v`` (m/s) and yaw rate ``omega`` (rad/s) for a unicycle, or
    ``steer`` (rad) for an Ackermann base (``omega`` is then ignored)."""

    v: float
    omega: float = 0.0
    steer: float | None = None


@dataclass(kw_only=True)
class Observation:
    """What a policy sees at one control cycle."""

    time: float
    robot: RobotState
    robot_model: "RobotModel"
    goal: np.ndarray
    crowd: Crowd
    static_map: "StaticMap | None" = None
    flow: object | None = None  # a mipcli.flow prediction when one is available


@runtime_checkable
class Policy(Protocol):
    """A robot controller: the simulator and ``mip plan`` call ``act`` once per control cycle."""

    name: str

    def reset(self, *, robot: "RobotModel", seed: int) -> None: ...

    def act(self, observation: Observation) -> Trajectory | VelocityCommand: ...
