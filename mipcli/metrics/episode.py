"""The in-memory episode that every metric reads.

An :class:`Episode` holds what a log says about one run: the robot's states, the pedestrians'
states per frame (ground truth or tracks), optionally the robot-absent counterfactual, the goal,
the static map, the outcome record and the planner's own per-cycle predictions. The log layer
(:func:`mipcli.log.codecs.episode.read_episode`) builds it from a log; tests build it by hand.

Pedestrian states are kept in long ("tidy") form, one row per person and frame, so that 100
people over 6000 frames are a few flat arrays rather than thousands of objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from mipcli.geometry import StaticMap
from mipcli.robot import UNICYCLE, RobotModel

OUTCOMES = ("goal", "collision", "timeout", "left_area")


@dataclass(kw_only=True)
class RobotPath:
    """Robot states over time: ``t`` (N,) s increasing, ``x``, ``y`` (N,) m, ``theta`` (N,) rad,
    ``v`` (N,) m/s forward speed (NaN where unknown: then speeds come from the positions)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        n = self.t.size
        for name in ("x", "y", "theta", "v"):
            value = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if value.size != n:
                raise ValueError(f"RobotPath.{name} has {value.size} values for {n} times")
            setattr(self, name, value)
        if n > 1 and np.any(np.diff(self.t) < 0):
            order = np.argsort(self.t, kind="stable")
            for name in ("t", "x", "y", "theta", "v"):
                setattr(self, name, getattr(self, name)[order])

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def xy(self) -> np.ndarray:
        return np.stack([self.x, self.y], axis=1)

    def speed(self) -> np.ndarray:
        """(N,) speed in m/s: the logged ``v`` where known, else from finite differences of x, y."""
        known = np.isfinite(self.v)
        if known.all():
            return np.abs(self.v)
        diff = finite_difference_speed(t=self.t, xy=self.xy)
        return np.where(known, np.abs(self.v), diff)

    def truncated(self, t_end: float) -> "RobotPath":
        keep = self.t <= t_end
        return RobotPath(t=self.t[keep], x=self.x[keep], y=self.y[keep], theta=self.theta[keep], v=self.v[keep])

    def pose_at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interpolated (x, y) (k, 2) and heading (k,) at ``times``; NaN outside the time range."""
        times = np.asarray(times, dtype=float)
        if len(self) == 0:
            return np.full((times.size, 2), np.nan), np.full(times.size, np.nan)
        inside = (times >= self.t[0]) & (times <= self.t[-1])
        x = np.interp(times, self.t, self.x)
        y = np.interp(times, self.t, self.y)
        theta_unwrapped = np.unwrap(self.theta) if len(self) > 1 else self.theta
        theta = np.interp(times, self.t, theta_unwrapped)
        xy = np.stack([x, y], axis=1)
        xy[~inside] = np.nan
        theta = np.where(inside, theta, np.nan)
        return xy, theta


def finite_difference_speed(*, t: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Speed |dp/dt| (m/s) by central differences (one-sided at the ends); NaN for one sample."""
    t = np.asarray(t, dtype=float)
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if t.size < 2:
        return np.full(t.size, np.nan)
    dt = np.diff(t)
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        seg = np.where(dt > 0, step / np.where(dt > 0, dt, 1.0), np.nan)
    speed = np.empty(t.size)
    speed[0], speed[-1] = seg[0], seg[-1]
    speed[1:-1] = 0.5 * (seg[:-1] + seg[1:])
    return speed


@dataclass(kw_only=True)
class PedestrianStates:
    """Pedestrian states in long form: one row per person and frame.

    ``t`` (F,) frame times, s, increasing; ``frame`` (M,) index into ``t``; ``ids`` (M,) int64;
    ``xy`` (M, 2) m; ``velocity`` (M, 2) m/s (NaN rows are filled from finite differences per
    person); ``aware`` (M,) bool or None; ``minor_flow`` (M,) bool, whether the person belongs to
    a minor counterflow, when the source knows it (the simulator does), else None.
    """

    t: np.ndarray
    frame: np.ndarray
    ids: np.ndarray
    xy: np.ndarray
    velocity: np.ndarray | None = None
    aware: np.ndarray | None = None
    minor_flow: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        self.frame = np.asarray(self.frame, dtype=np.int64).reshape(-1)
        m = self.frame.size
        self.ids = np.asarray(self.ids, dtype=np.int64).reshape(m)
        self.xy = np.asarray(self.xy, dtype=float).reshape(m, 2)
        if self.frame.size and (self.frame.min() < 0 or self.frame.max() >= self.t.size):
            raise ValueError("PedestrianStates.frame indexes outside t")
        # Rows ordered by person, then time: every per-person computation is then a run of rows.
        order = np.lexsort((self.frame, self.ids))
        self.frame, self.ids, self.xy = self.frame[order], self.ids[order], self.xy[order]
        if self.velocity is None:
            self.velocity = np.full((m, 2), np.nan)
        self.velocity = np.asarray(self.velocity, dtype=float).reshape(m, 2)[order]
        if self.aware is not None:
            self.aware = np.asarray(self.aware, dtype=bool).reshape(m)[order]
        if self.minor_flow is not None:
            self.minor_flow = np.asarray(self.minor_flow, dtype=bool).reshape(m)[order]
        missing = ~np.isfinite(self.velocity).all(axis=1)
        if missing.any():
            self.velocity[missing] = self._difference_velocity()[missing]

    @classmethod
    def from_frames(
        cls,
        *,
        times: list[float] | np.ndarray,
        ids: list[np.ndarray],
        positions: list[np.ndarray],
        velocities: list[np.ndarray] | None = None,
        aware: list[np.ndarray] | None = None,
        minor_flow: list[np.ndarray] | None = None,
    ) -> "PedestrianStates":
        """From per-frame arrays (as messages arrive): ``ids[f]`` (n_f,), ``positions[f]`` (n_f, 2)."""
        counts = np.array([np.asarray(i).size for i in ids], dtype=np.int64)
        frame = np.repeat(np.arange(counts.size), counts)

        def stack(parts, width, dtype):
            if not parts:
                return np.empty((0, width) if width else (0,), dtype=dtype)
            shape = (-1, width) if width else (-1,)
            return np.concatenate([np.asarray(p, dtype=dtype).reshape(shape) for p in parts])

        return cls(
            t=np.asarray(times, dtype=float),
            frame=frame,
            ids=stack(ids, 0, np.int64),
            xy=stack(positions, 2, float),
            velocity=None if velocities is None else stack(velocities, 2, float),
            aware=None if aware is None else stack(aware, 0, bool),
            minor_flow=None if minor_flow is None else stack(minor_flow, 0, bool),
        )

    def __len__(self) -> int:
        return int(self.frame.size)

    @property
    def row_t(self) -> np.ndarray:
        """(M,) time of each row, s."""
        return self.t[self.frame]

    def person_starts(self) -> np.ndarray:
        """Row index where each person's run of rows begins, plus the total row count at the end."""
        if self.ids.size == 0:
            return np.array([0], dtype=np.int64)
        change = np.flatnonzero(np.diff(self.ids)) + 1
        return np.concatenate([[0], change, [self.ids.size]]).astype(np.int64)

    def unique_ids(self) -> np.ndarray:
        return self.ids[self.person_starts()[:-1]] if self.ids.size else np.empty(0, dtype=np.int64)

    def frames_per_person(self) -> np.ndarray:
        return np.diff(self.person_starts())

    def _difference_velocity(self) -> np.ndarray:
        """Per-person finite-difference velocity (m/s); NaN for people seen in one frame only."""
        vel = np.full(self.xy.shape, np.nan)
        if self.ids.size < 2:
            return vel
        t = self.row_t
        same = self.ids[1:] == self.ids[:-1]
        dt = np.diff(t)
        ok = same & (dt > 0)
        seg = np.full((self.ids.size - 1, 2), np.nan)
        seg[ok] = np.diff(self.xy, axis=0)[ok] / dt[ok, None]
        back = np.vstack([np.full((1, 2), np.nan), seg])  # velocity of the segment ending at row i
        fwd = np.vstack([seg, np.full((1, 2), np.nan)])  # segment starting at row i
        both = np.isfinite(back).all(axis=1) & np.isfinite(fwd).all(axis=1)
        vel[both] = 0.5 * (back[both] + fwd[both])
        only_back = np.isfinite(back).all(axis=1) & ~both
        only_fwd = np.isfinite(fwd).all(axis=1) & ~both
        vel[only_back] = back[only_back]
        vel[only_fwd] = fwd[only_fwd]
        return vel

    def to_dataframe(self) -> pd.DataFrame:
        """Tidy table: frame, t_s, id, x_m, y_m, vx_m_per_s, vy_m_per_s (plus aware, minor_flow)."""
        data = {
            "frame": self.frame,
            "t_s": self.row_t,
            "id": self.ids,
            "x_m": self.xy[:, 0],
            "y_m": self.xy[:, 1],
            "vx_m_per_s": self.velocity[:, 0],
            "vy_m_per_s": self.velocity[:, 1],
        }
        if self.aware is not None:
            data["aware"] = self.aware
        if self.minor_flow is not None:
            data["minor_flow"] = self.minor_flow
        return pd.DataFrame(data)


@dataclass(kw_only=True)
class OutcomeRecord:
    """The simulator's own verdict (/sim/outcome): ``status`` one of goal / collision / timeout /
    left_area (the robot left the scenario's bounds),
    ``time`` (s, when the episode ended), ``time_limit`` (s, 0 unknown) and the run's labels."""

    status: str
    time: float = float("nan")
    time_limit: float = 0.0
    scenario: str = ""
    policy: str = ""
    seed: int | None = None

    def __post_init__(self) -> None:
        if self.status not in OUTCOMES:
            raise ValueError(f"unknown outcome status {self.status!r}; known: {', '.join(OUTCOMES)}")


@dataclass(kw_only=True)
class PlanRecord:
    """The planner's per-cycle prediction for the trajectory it chose (/mip/plan/candidates):
    ``t`` (C,) s, ``idp`` (C,) and ``fdp`` (C,) of the chosen candidate (NaN where it logged none)."""

    t: np.ndarray
    idp: np.ndarray
    fdp: np.ndarray

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        self.idp = np.asarray(self.idp, dtype=float).reshape(self.t.size)
        self.fdp = np.asarray(self.fdp, dtype=float).reshape(self.t.size)


@dataclass(kw_only=True)
class Episode:
    """Everything the metrics read about one run (all in the world frame, SI units).

    ``pedestrians`` are the people as the log knows them (simulator ground truth, else tracks);
    ``counterfactual`` the same episode simulated without the robot; ``start`` defaults to the
    robot's first position; ``route`` (k, 2) is the intended path start -> goal when known (else
    the map's shortest path, else the straight line); ``tracks`` optional perceived crowd for the
    realised IDP/FDP (else ``pedestrians`` are used); ``notes`` are problems found while reading
    the log (they make the scores partial).
    """

    robot: RobotPath
    pedestrians: PedestrianStates | None = None
    counterfactual: PedestrianStates | None = None
    tracks: PedestrianStates | None = None
    goal: np.ndarray | None = None
    start: np.ndarray | None = None
    route: np.ndarray | None = None
    static_map: StaticMap | None = None
    robot_model: RobotModel = UNICYCLE
    outcome: OutcomeRecord | None = None
    plan: PlanRecord | None = None
    name: str = ""
    scenario: str = ""
    policy: str = ""
    seed: int | None = None
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.goal is not None:
            self.goal = np.asarray(self.goal, dtype=float).reshape(2)
        if self.start is not None:
            self.start = np.asarray(self.start, dtype=float).reshape(2)
        if self.route is not None:
            self.route = np.asarray(self.route, dtype=float).reshape(-1, 2)
        if self.outcome is not None:
            self.scenario = self.scenario or self.outcome.scenario
            self.policy = self.policy or self.outcome.policy
            self.seed = self.seed if self.seed is not None else self.outcome.seed


def robot_path_from_samples(odom: list[tuple[float, ...]], notes: list[str], topic: str) -> RobotPath:
    """The robot path of odometry samples ``(t s, x m, y m, yaw rad, v m/s)`` in arrival order:
    non-finite samples left out, a repeated stamp kept once (its last sample), ``v`` NaN when the
    odometry has no twist but the robot moved. Each such repair adds a note to ``notes`` naming
    ``topic``."""
    if not odom:
        notes.append(f"no robot odometry ({topic} is missing or empty)")
        return RobotPath(t=[], x=[], y=[], theta=[], v=[])
    arr = np.asarray(odom, dtype=float)
    finite = np.isfinite(arr).all(axis=1)
    if not finite.all():
        # A NaN or inf pose, yaw or speed would make path length, jerk and irregularity NaN and
        # drop the sample from distance minima: such samples are left out and the scores marked
        # partial (the note), never computed from them.
        bad = int((~finite).sum())
        notes.append(f"{bad} of {arr.shape[0]} odometry sample(s) on {topic} have NaN/inf values "
                     f"(first at t={arr[~finite][0, 0]:.3f} s): left out")
        arr = arr[finite]
        if arr.shape[0] == 0:
            notes.append(f"no finite robot odometry on {topic}")
            return RobotPath(t=[], x=[], y=[], theta=[], v=[])
    # Equal stamps: keep the last message of each (a re-sent state, not a second instant).
    _, last = np.unique(arr[::-1, 0], return_index=True)
    keep = np.sort(arr.shape[0] - 1 - last)
    if keep.size < arr.shape[0]:
        notes.append(f"{arr.shape[0] - keep.size} odometry message(s) repeat a stamp: kept the last of each")
    arr = arr[keep]
    v = arr[:, 4]
    moved = np.linalg.norm(np.diff(arr[:, 1:3], axis=0), axis=1).sum() if arr.shape[0] > 1 else 0.0
    if np.all(v == 0) and moved > 0.1:
        # Odometry without twist: speeds come from the positions instead.
        v = np.full_like(v, np.nan)
    return RobotPath(t=arr[:, 0], x=arr[:, 1], y=arr[:, 2], theta=arr[:, 3], v=v)



__all__ = [
    "robot_path_from_samples",
    "Episode",
    "RobotPath",
    "PedestrianStates",
    "OutcomeRecord",
    "PlanRecord",
    "OUTCOMES",
    "finite_difference_speed",
]
