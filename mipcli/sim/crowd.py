"""The simulated crowd: a spawn schedule fixed in advance and the social-force stepping of it.

Randomness is split so that a run with the robot and its robot-absent counterfactual differ only
by the robot (``numpy.random.SeedSequence`` spawn keys):

- ``(1, f)``: flow f's arrival process (Poisson arrival times, rider/group draws);
- ``(0, i)``: pedestrian i's own stream (spawn point, lateral lane, desired speed, distraction,
  gaze pattern), i being the index in the merged schedule (arrival time order).

Nothing random is drawn while stepping, so the dynamics are a deterministic function of the
schedule and the robot's motion.

Awareness (the truth that perception is scored against): pedestrian i notices the robot at a step
when the robot is within its noticing range and within ``half_fov`` of its true body yaw
(:func:`mipcli.awareness.body_heading_aware` with the true body yaw); an attentive pedestrian
notices at once within ``awareness_range``, a distracted one (a scenario's
``distracted_fraction``) only within ``distracted_range`` and after the robot has stayed there for
``distracted_delay`` seconds (late and at short range, not never). It is aware while it noticed the
robot at some time in the last ``awareness_memory`` seconds, so people passing the robot keep
avoiding it after it has left their field of view (docs/simulation.md gives the evidence and says
which values are judgements). The body yaw
follows the velocity direction with first-order smoothing (time constant ``body_yaw_tau``) and
holds while slower than ``min_heading_speed``. The gaze yaw is the body yaw plus a head turn: an
aware pedestrian looks at the robot (turn capped at ``max_head_turn``); otherwise the head scans,
``A sin(2 pi f t + phi)`` with A, f, phi drawn per pedestrian.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace

import numpy as np

from mipcli.awareness import body_heading_aware
from mipcli.sim import _kernels as K
from mipcli.sim._kernels import (
    HAVE_NUMBA,
    R_COLLISION,
    R_HAS_HEADING,
    R_HEADING_COS,
    R_HEADING_SIN,
    R_MODE,
    R_RADIUS,
    R_SIZE,
    R_VX,
    R_VY,
    R_X,
    R_Y,
    crowd_perceive,
    crowd_step,
)
from mipcli.sim.scenario import Scenario
from mipcli.sim.social_force import (
    SocialForceParams,
    desired_forces,
    group_forces,
    interaction_forces,
    nearest_segment_points,
    obstacle_forces,
    contact_forces,
    robot_forces,
    segments_crossed,
    skip_ratio,
)

KINDS = ("pedestrian", "rider")


@dataclass(frozen=True, kw_only=True)
class CrowdParams:
    """Pedestrian population and perception-of-robot parameters (``[sim.crowd]``)."""

    speed_mean: float = 1.34  # m/s, desired walking speed ~ N(mean, std)
    speed_std: float = 0.26
    speed_min: float = 0.5  # clip
    speed_max: float = 2.0
    rider_speed_mean: float = 4.0  # m/s (e-bikes)
    rider_speed_std: float = 0.6
    rider_speed_min: float = 2.5
    rider_speed_max: float = 6.0
    awareness_range: float = 10.0  # m
    awareness_memory: float = 2.0  # s a pedestrian keeps avoiding the robot after it was last noticed
    distracted_range: float = 2.0  # m; a distracted pedestrian notices the robot only this close
    distracted_delay: float = 0.5  # s the robot must stay within that range and view before it is noticed
    half_fov: float = math.radians(45.0)  # rad: the paper's 90-degree field of view
    min_heading_speed: float = 0.1  # m/s; below, the body yaw holds
    body_yaw_tau: float = 0.3  # s
    max_head_turn: float = math.radians(80.0)  # rad
    scan_amplitude: tuple[float, float] = (math.radians(5.0), math.radians(35.0))  # rad, uniform
    scan_frequency: tuple[float, float] = (0.05, 0.3)  # Hz, uniform
    stuck_time: float = 60.0  # s; a pedestrian slower than 0.05 m/s this long is removed
    gait_stride: float = 1.4  # m per full gait cycle (two steps), for the legs the sensors see


@dataclass(kw_only=True)
class Schedule:
    """Every pedestrian the episode will spawn, drawn in advance, sorted by spawn time."""

    spawn_time: np.ndarray  # (N,) s (episode clock; the warm-up is negative)
    position: np.ndarray  # (N, 2)
    targets: np.ndarray  # (N, K, 2) waypoints with the pedestrian's lateral offset, padded
    route_len: np.ndarray  # (N,)
    leg_dir: np.ndarray  # (N, K, 2) unit direction of the leg arriving at each waypoint
    desired_speed: np.ndarray  # (N,)
    distracted: np.ndarray  # (N,) bool
    kind: np.ndarray  # (N,) index into KINDS
    group: np.ndarray  # (N,) group id, -1 alone
    flow: np.ndarray  # (N,) index into the scenario's flows
    scan_amp: np.ndarray
    scan_freq: np.ndarray
    scan_phase: np.ndarray

    def __len__(self) -> int:
        return int(self.spawn_time.size)


def schedule_from_arrays(
    *,
    spawn_time: np.ndarray,
    position: np.ndarray,
    targets: np.ndarray,
    desired_speed: np.ndarray,
    distracted: np.ndarray | None = None,
) -> Schedule:
    """A schedule given explicitly: spawn times (N,) s, positions (N, 2), waypoints (N, K, 2) per
    pedestrian or (K, 2) for all (the last is the sink), desired speeds (N,) m/s. For replaying a recorded inflow or
    placing a crowd by hand; sorted here by spawn time (stable)."""
    order = np.argsort(np.asarray(spawn_time, dtype=float), kind="stable")
    t = np.asarray(spawn_time, dtype=float)[order]
    pos = np.asarray(position, dtype=float).reshape(-1, 2)[order]
    tg = np.asarray(targets, dtype=float)
    if tg.ndim == 2:  # one route for everyone
        tg = np.broadcast_to(tg, (t.size, *tg.shape))
    tg = np.array(tg[order], dtype=float)
    n, k = tg.shape[0], tg.shape[1]
    prev = np.concatenate([pos[:, None, :], tg[:, :-1, :]], axis=1)
    leg = tg - prev
    norm = np.linalg.norm(leg, axis=2, keepdims=True)
    leg_dir = np.where(norm > 1e-9, leg / np.maximum(norm, 1e-12), np.array([1.0, 0.0]))
    return Schedule(
        spawn_time=t,
        position=pos,
        targets=tg,
        route_len=np.full(n, k, dtype=np.int64),
        leg_dir=leg_dir,
        desired_speed=np.asarray(desired_speed, dtype=float)[order],
        distracted=np.zeros(n, dtype=bool) if distracted is None else np.asarray(distracted, dtype=bool)[order],
        kind=np.zeros(n, dtype=np.int64),
        group=np.full(n, -1, dtype=np.int64),
        flow=np.zeros(n, dtype=np.int64),
        scan_amp=np.zeros(n),
        scan_freq=np.zeros(n),
        scan_phase=np.zeros(n),
    )


def ped_rng(seed: int, index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0, index)))


def flow_rng(seed: int, flow_index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, flow_index)))


def make_schedule(scenario: Scenario, *, seed: int, t_start: float, t_end: float, params: CrowdParams) -> Schedule:
    """Draw the arrivals of every flow in [t_start, t_end) and each pedestrian's attributes."""
    arrivals = []  # (time, flow, group id or -1, kind, member rank)
    group_counter = 0
    for f_idx, flow in enumerate(scenario.flows):
        rng = flow_rng(seed, f_idx)
        lo, hi = max(t_start, flow.start_time), min(t_end, flow.end_time)
        t = lo
        while True:
            t += rng.exponential(1.0 / flow.rate)
            is_rider = rng.random() < flow.rider_fraction
            is_group = rng.random() < flow.group_fraction
            size = int(rng.integers(flow.group_size[0], flow.group_size[1] + 1)) if is_group else 1
            if t >= hi:
                break
            if size > 1 and not is_rider:
                gid = group_counter
                group_counter += 1
                for rank in range(size):
                    arrivals.append((t, f_idx, gid, 0, rank))
            else:
                arrivals.append((t, f_idx, -1, 1 if is_rider else 0, 0))
    arrivals.sort(key=lambda a: (a[0], a[1], a[4]))
    n = len(arrivals)
    kmax = max((len(f.route) for f in scenario.flows), default=1)
    sched = Schedule(
        spawn_time=np.array([a[0] for a in arrivals], dtype=float),
        position=np.zeros((n, 2)),
        targets=np.zeros((n, kmax, 2)),
        route_len=np.zeros(n, dtype=np.int64),
        leg_dir=np.zeros((n, kmax, 2)),
        desired_speed=np.zeros(n),
        distracted=np.zeros(n, dtype=bool),
        kind=np.array([a[3] for a in arrivals], dtype=np.int64),
        group=np.array([a[2] for a in arrivals], dtype=np.int64),
        flow=np.array([a[1] for a in arrivals], dtype=np.int64),
        scan_amp=np.zeros(n),
        scan_freq=np.zeros(n),
        scan_phase=np.zeros(n),
    )
    for i, (_, f_idx, _, kind, _) in enumerate(arrivals):
        flow = scenario.flows[f_idx]
        rng = ped_rng(seed, i)
        a, b = np.asarray(flow.source, dtype=float)
        sched.position[i] = a + rng.random() * (b - a)
        lateral = rng.random() - 0.5
        prev = sched.position[i]
        for k, point in enumerate(flow.route):
            xy = np.asarray(point[:2], dtype=float)
            width = float(point[2]) if len(point) == 3 else flow.lane_width
            leg = xy - prev
            norm = np.linalg.norm(leg)
            d = leg / norm if norm > 1e-9 else np.array([1.0, 0.0])
            normal = np.array([-d[1], d[0]])
            sched.targets[i, k] = xy + lateral * width * normal
            sched.leg_dir[i, k] = d
            prev = xy
        sched.route_len[i] = len(flow.route)
        if kind == 1:
            speed = rng.normal(params.rider_speed_mean, params.rider_speed_std)
            speed = np.clip(speed, params.rider_speed_min, params.rider_speed_max)
        else:
            speed = np.clip(rng.normal(params.speed_mean, params.speed_std), params.speed_min, params.speed_max)
        sched.desired_speed[i] = speed
        sched.distracted[i] = rng.random() < scenario.distracted_fraction
        sched.scan_amp[i] = rng.uniform(*params.scan_amplitude)
        sched.scan_freq[i] = rng.uniform(*params.scan_frequency)
        sched.scan_phase[i] = rng.uniform(0.0, 2.0 * math.pi)
    return sched


@dataclass(kw_only=True)
class RobotObstacle:
    """The robot as the pedestrians see it during one step."""

    xy: np.ndarray
    velocity: np.ndarray
    radius: float
    parked_clearance: float | None = None  # collision distance, m, when the robot is parked (warm-up)
    heading: float | None = None  # rad; a parked robot keeps its path ahead clear too


@dataclass(kw_only=True)
class CrowdFrame:
    """The crowd's true state at time ``t`` (rows sorted by id)."""

    t: float
    ids: np.ndarray  # (n,) int64 schedule index
    positions: np.ndarray  # (n, 2) m
    velocities: np.ndarray  # (n, 2) m/s
    body_yaw: np.ndarray  # (n,) rad
    gaze_yaw: np.ndarray  # (n,) rad
    aware: np.ndarray  # (n,) bool
    distracted: np.ndarray  # (n,) bool
    kind: np.ndarray  # (n,) index into KINDS
    group: np.ndarray  # (n,)
    flow: np.ndarray  # (n,)
    desired_speed: np.ndarray  # (n,)
    gait_phase: np.ndarray  # (n,) rad

    def __len__(self) -> int:
        return int(self.ids.size)


@dataclass(kw_only=True)
class CrowdSim:
    """Steps the crowd of a scenario by the social-force model. Copy it to fork a run."""

    scenario: Scenario
    schedule: Schedule
    sf: SocialForceParams
    params: CrowdParams
    pedestrian_radius: float
    dt: float
    t_start: float
    step_index: int = 0
    segments: np.ndarray = field(default_factory=lambda: np.empty((0, 2, 2)))
    cursor: int = 0
    ids: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    pos: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    vel: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    yaw: np.ndarray = field(default_factory=lambda: np.empty(0))
    wp: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    slow_time: np.ndarray = field(default_factory=lambda: np.empty(0))
    gait: np.ndarray = field(default_factory=lambda: np.empty(0))
    aware: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=bool))
    gaze: np.ndarray = field(default_factory=lambda: np.empty(0))
    seen: np.ndarray = field(default_factory=lambda: np.empty(0))  # last time the robot was noticed, s
    since: np.ndarray = field(default_factory=lambda: np.empty(0))  # since when the robot is in view, s (inf: not)
    compiled: bool = True  # the step as one numba kernel (when numba is present); False: the numpy path
    _prm: np.ndarray | None = field(default=None, repr=False, compare=False)
    _prm_key: tuple | None = field(default=None, repr=False, compare=False)
    _n_groups: int = field(default=-1, repr=False, compare=False)
    _robot_vector: np.ndarray = field(default_factory=lambda: np.zeros(R_SIZE), repr=False, compare=False)

    @classmethod
    def create(
        cls,
        scenario: Scenario,
        *,
        seed: int,
        t_start: float,
        t_end: float,
        dt: float,
        sf: SocialForceParams,
        params: CrowdParams,
        pedestrian_radius: float,
    ) -> "CrowdSim":
        sched = make_schedule(scenario, seed=seed, t_start=t_start, t_end=t_end, params=params)
        return cls.from_schedule(scenario, sched, t_start=t_start, dt=dt, sf=sf, params=params, pedestrian_radius=pedestrian_radius)

    @classmethod
    def from_schedule(
        cls,
        scenario: Scenario,
        schedule: Schedule,
        *,
        t_start: float,
        dt: float,
        sf: SocialForceParams,
        params: CrowdParams,
        pedestrian_radius: float,
    ) -> "CrowdSim":
        """A crowd that follows a given schedule (e.g. :func:`schedule_from_arrays`) in a scenario's geometry."""
        if sf.body_radius is None:
            sf = replace(sf, body_radius=pedestrian_radius)
        sched = schedule
        return cls(
            scenario=scenario,
            schedule=sched,
            sf=sf,
            params=params,
            pedestrian_radius=pedestrian_radius,
            dt=dt,
            t_start=t_start,
            segments=scenario.segments(),
        )

    @property
    def t(self) -> float:
        """Simulation time, s (t_start + step_index * dt, exact for a whole number of steps)."""
        return self.t_start + self.step_index * self.dt

    def fork(self) -> "CrowdSim":
        """An independent copy (the schedule and scenario are shared, read-only)."""
        other = copy.copy(self)
        for name in ("ids", "pos", "vel", "yaw", "wp", "slow_time", "gait", "aware", "gaze", "seen", "since", "_robot_vector"):
            setattr(other, name, getattr(self, name).copy())
        return other

    # -- stepping -------------------------------------------------------------------------------
    def _spawn(self) -> None:
        s = self.schedule
        end = self.cursor
        while end < len(s) and s.spawn_time[end] <= self.t + 1e-9:
            end += 1
        if end == self.cursor:
            return
        new = np.arange(self.cursor, end)
        self.cursor = end
        first = s.targets[new, 0] - s.position[new]
        yaw = np.arctan2(first[:, 1], first[:, 0])
        v0 = s.desired_speed[new, None] * np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
        self.ids = np.concatenate([self.ids, new])
        self.pos = np.vstack([self.pos, s.position[new]])
        self.vel = np.vstack([self.vel, v0])
        self.yaw = np.concatenate([self.yaw, yaw])
        self.wp = np.concatenate([self.wp, np.zeros(new.size, dtype=np.int64)])
        self.slow_time = np.concatenate([self.slow_time, np.zeros(new.size)])
        self.gait = np.concatenate([self.gait, np.zeros(new.size)])
        self.aware = np.concatenate([self.aware, np.zeros(new.size, dtype=bool)])
        self.gaze = np.concatenate([self.gaze, yaw])
        self.seen = np.concatenate([self.seen, np.full(new.size, -np.inf)])
        self.since = np.concatenate([self.since, np.full(new.size, np.inf)])

    def _keep(self, mask: np.ndarray) -> None:
        for name in ("ids", "pos", "vel", "yaw", "wp", "slow_time", "gait", "aware", "gaze", "seen", "since"):
            setattr(self, name, getattr(self, name)[mask])

    def update_perception(self, robot: RobotObstacle | None, *, everyone_sees: bool = False) -> None:
        """True awareness and gaze of the robot at the current state (``everyone_sees``: the parked
        robot of the warm-up, which everyone within range has walked around). Compiled
        (:func:`mipcli.sim._kernels.crowd_perceive`) like :meth:`step`, else ``_perceive_numpy``."""
        if not (self.compiled and HAVE_NUMBA) or self.ids.size == 0:
            self._perceive_numpy(robot, everyone_sees)
            return
        s = self.schedule
        rob = self._robot_vector
        rob[R_MODE] = 0.0 if robot is None else 1.0
        if robot is not None:
            rob[R_X], rob[R_Y] = robot.xy[0], robot.xy[1]
        crowd_perceive(self.pos, self.yaw, self.ids, s.distracted, s.scan_amp, s.scan_freq, s.scan_phase, rob,
                       bool(everyone_sees), self.t, self._parameters(), self.aware, self.since, self.seen, self.gaze)

    def _perceive_numpy(self, robot: RobotObstacle | None, everyone_sees: bool) -> None:
        n = self.ids.size
        s = self.schedule
        p = self.params
        if robot is None or n == 0:
            self.aware = np.zeros(n, dtype=bool)
            self.since = np.full(n, np.inf)
        else:
            distracted = s.distracted[self.ids]
            reach = np.where(distracted, min(p.distracted_range, p.awareness_range), p.awareness_range)
            d = np.hypot(self.pos[:, 0] - robot.xy[0], self.pos[:, 1] - robot.xy[1])
            if everyone_sees:
                in_view = d <= reach
            else:
                in_view = (d <= reach) & body_heading_aware(
                    positions=self.pos,
                    velocities=self.vel,
                    robot_xy=robot.xy,
                    max_range=p.awareness_range,
                    half_fov=p.half_fov,
                    headings=self.yaw,
                )
            self.since = np.where(in_view, np.minimum(self.since, self.t), np.inf)
            # The parked robot of the warm-up has been in view all along: no reaction delay.
            delay = 0.0 if everyone_sees else np.where(distracted, p.distracted_delay, 0.0)
            noticed = in_view & (self.t - self.since >= delay - 1e-9)
            self.seen = np.where(noticed, self.t, self.seen)
            self.aware = self.t - self.seen <= p.awareness_memory + 1e-9
        scan = s.scan_amp[self.ids] * np.sin(2.0 * math.pi * s.scan_freq[self.ids] * self.t + s.scan_phase[self.ids])
        turn = scan
        if robot is not None and self.aware.any():
            to_robot = robot.xy[None, :] - self.pos
            bearing = np.arctan2(to_robot[:, 1], to_robot[:, 0])
            look = np.clip(_wrap(bearing - self.yaw), -p.max_head_turn, p.max_head_turn)
            turn = np.where(self.aware, look, scan)
        self.gaze = _wrap(self.yaw + turn)

    def step(self, robot: RobotObstacle | None = None, *, everyone_avoids: bool = False) -> None:
        """Advance by ``dt`` seconds: spawn, forces, integration, waypoints, sinks.

        The robot term acts on the pedestrians aware at the last :meth:`update_perception` call,
        or on everyone with ``everyone_avoids`` (the parked robot of the warm-up). With numba the
        whole step is one compiled call (:func:`mipcli.sim._kernels.crowd_step`); ``compiled =
        False`` (or no numba) runs the same model term by term with numpy (``_step_numpy``).
        """
        self._spawn()
        if self.ids.size:
            if self.compiled and HAVE_NUMBA:
                self._step_compiled(robot, everyone_avoids)
            else:
                self._step_numpy(robot, everyone_avoids)
        self.step_index += 1

    def _parameters(self) -> np.ndarray:
        key = (self.sf, self.params, self.scenario, self.dt, self.pedestrian_radius)
        if self._prm_key is None or any(a is not b for a, b in zip(key, self._prm_key)):
            # Rebuilt only when a parameter object is replaced (they are frozen): comparing by
            # identity costs nothing per step, comparing the dataclasses' fields would.
            self._prm_key = key
            self._prm = step_parameters(self)
        return self._prm

    def _step_compiled(self, robot: RobotObstacle | None, everyone_avoids: bool) -> None:
        s = self.schedule
        prm = self._parameters()
        if self._n_groups < 0:
            self._n_groups = int(s.group.max()) + 1 if s.group.size else 0
        rob = self._robot_vector
        if robot is None:
            rob[R_MODE] = 0.0
        else:
            rob[R_MODE] = 1.0 if robot.parked_clearance is None else 2.0
            rob[R_X], rob[R_Y] = robot.xy[0], robot.xy[1]
            rob[R_VX], rob[R_VY] = robot.velocity[0], robot.velocity[1]
            rob[R_RADIUS] = robot.radius
            rob[R_COLLISION] = 0.0 if robot.parked_clearance is None else robot.parked_clearance
            rob[R_HAS_HEADING] = 0.0 if robot.heading is None else 1.0
            if robot.heading is not None:
                rob[R_HEADING_COS], rob[R_HEADING_SIN] = math.cos(robot.heading), math.sin(robot.heading)
        keep = np.empty(self.ids.size, dtype=bool)
        stay = crowd_step(
            self.pos, self.vel, self.yaw, self.gait, self.slow_time, self.wp, self.ids, self.aware, bool(everyone_avoids),
            s.targets, s.leg_dir, s.route_len, s.desired_speed, s.group, self._n_groups, self.segments, rob, prm, keep,
        )
        if stay < keep.size:
            self._keep(keep)

    def _step_numpy(self, robot: RobotObstacle | None, everyone_avoids: bool) -> None:
        dt = self.dt
        s = self.schedule
        n = self.ids.size
        if n:
            targets = s.targets[self.ids, self.wp]
            speeds = s.desired_speed[self.ids]
            acc = desired_forces(
                positions=self.pos, velocities=self.vel, targets=targets, desired_speeds=speeds, params=self.sf
            )
            acc += interaction_forces(positions=self.pos, velocities=self.vel, params=self.sf)
            nearest = nearest_segment_points(self.pos, self.segments)
            acc += obstacle_forces(positions=self.pos, segments=self.segments, params=self.sf, nearest=nearest)
            if self.sf.factor_group:
                acc += group_forces(positions=self.pos, groups=s.group[self.ids], params=self.sf)
            if robot is not None and robot.parked_clearance is None:
                near = np.flatnonzero(
                    np.abs(self.pos[:, 0] - robot.xy[0]) + np.abs(self.pos[:, 1] - robot.xy[1])
                    < 2.0 * (robot.radius + self.pedestrian_radius + 6.0 * self.sf.contact_sigma)
                )
                if near.size:
                    acc[near] += contact_forces(
                        positions=self.pos[near],
                        robot_xy=robot.xy,
                        robot_radius=robot.radius,
                        pedestrian_radius=self.pedestrian_radius,
                        params=self.sf,
                    )
            reacting = np.ones(n, dtype=bool) if everyone_avoids else self.aware
            if robot is not None and reacting.any():
                idx = np.flatnonzero(reacting)
                acc[idx] += robot_forces(
                    positions=self.pos[idx],
                    velocities=self.vel[idx],
                    robot_xy=robot.xy,
                    robot_velocity=robot.velocity,
                    robot_radius=robot.radius,
                    pedestrian_radius=self.pedestrian_radius,
                    params=self.sf,
                    parked_clearance=robot.parked_clearance,
                    parked_heading=robot.heading,
                )
            vel = self.vel + dt * acc
            speed = np.sqrt(vel[:, 0] * vel[:, 0] + vel[:, 1] * vel[:, 1])
            over = speed > speeds
            vel[over] *= (speeds[over] / speed[over])[:, None]
            new_pos = self.pos + dt * vel
            if self.segments.shape[0]:
                # A step through a wall, or into its surface, slides along the wall instead (PedSim
                # has no such guard; dense pushes would otherwise leak people through thin walls).
                # Only those whose step is longer than their distance to the walls can be affected.
                move = new_pos - self.pos
                step = np.sqrt(move[:, 0] * move[:, 0] + move[:, 1] * move[:, 1])
                risky = np.flatnonzero(nearest[1] <= step + self.sf.wall_clearance)
                if risky.size:
                    _, dist = nearest_segment_points(new_pos[risky], self.segments)
                    bad = segments_crossed(self.pos[risky], new_pos[risky], self.segments) | (dist < self.sf.wall_clearance)
                    if bad.any():
                        self._slide(risky[bad], new_pos, vel, nearest)
            move = new_pos - self.pos
            step_len = np.sqrt(move[:, 0] * move[:, 0] + move[:, 1] * move[:, 1])
            self.gait = np.mod(self.gait + 2.0 * math.pi * step_len / self.params.gait_stride, 2.0 * math.pi)
            self.pos = new_pos
            self.vel = vel
            speed = np.sqrt(vel[:, 0] * vel[:, 0] + vel[:, 1] * vel[:, 1])
            moving = speed >= self.params.min_heading_speed
            heading = np.arctan2(vel[:, 1], vel[:, 0])
            alpha = 1.0 - math.exp(-dt / self.params.body_yaw_tau)
            self.yaw = np.where(moving, _wrap(self.yaw + alpha * _wrap(heading - self.yaw)), self.yaw)
            self.slow_time = np.where(speed < 0.05, self.slow_time + dt, 0.0)
            self._advance_waypoints()

    def _slide(self, idx: np.ndarray, new_pos: np.ndarray, vel: np.ndarray, nearest: tuple[np.ndarray, np.ndarray]) -> None:
        """Remove the into-the-wall part of the step and velocity of ``idx``; stay put if still bad."""
        away = self.pos[idx] - nearest[0][idx]
        norm = np.maximum(np.hypot(away[:, 0], away[:, 1]), 1e-9)
        nrm = away / norm[:, None]
        move = new_pos[idx] - self.pos[idx]
        into = np.minimum((move * nrm).sum(axis=1), 0.0)
        slid = self.pos[idx] + move - into[:, None] * nrm
        v_into = np.minimum((vel[idx] * nrm).sum(axis=1), 0.0)
        vel[idx] = vel[idx] - v_into[:, None] * nrm
        _, dist = nearest_segment_points(slid, self.segments)
        still = segments_crossed(self.pos[idx], slid, self.segments) | (dist < self.sf.wall_clearance)
        slid[still] = self.pos[idx][still]
        vel[idx[still]] = 0.0
        new_pos[idx] = slid

    def _advance_waypoints(self) -> None:
        s = self.schedule
        route_len = s.route_len[self.ids]
        # A waypoint is reached when passed (beyond the plane through it across the leg arriving at
        # it) or within 0.5 m; a fast rider may pass two close waypoints in one step.
        idx = np.arange(self.ids.size)
        for _ in range(2):
            w = self.wp[idx]
            ped = self.ids[idx]
            tgt = s.targets[ped, w]
            leg = s.leg_dir[ped, w]
            dx = self.pos[idx, 0] - tgt[:, 0]
            dy = self.pos[idx, 1] - tgt[:, 1]
            passed = (dx * leg[:, 0] + dy * leg[:, 1] > 0.0) | (dx * dx + dy * dy < 0.25)
            idx = idx[passed]
            if idx.size == 0:
                break
            self.wp[idx] += 1
            idx = idx[self.wp[idx] < route_len[idx]]
        done = self.wp >= route_len
        xmin, ymin, xmax, ymax = self.scenario.bounds
        x, y = self.pos[:, 0], self.pos[:, 1]
        outside = (x < xmin) | (x > xmax) | (y < ymin) | (y > ymax)
        stuck = self.slow_time > self.params.stuck_time
        keep = ~(done | outside | stuck)
        if not keep.all():
            self._keep(keep)


    def frame(self) -> CrowdFrame:
        s = self.schedule
        return CrowdFrame(
            t=self.t,
            ids=self.ids.copy(),
            positions=self.pos.copy(),
            velocities=self.vel.copy(),
            body_yaw=self.yaw.copy(),
            gaze_yaw=self.gaze.copy(),
            aware=self.aware.copy(),
            distracted=s.distracted[self.ids],
            kind=s.kind[self.ids],
            group=s.group[self.ids],
            flow=s.flow[self.ids],
            desired_speed=s.desired_speed[self.ids],
            gait_phase=self.gait.copy(),
        )


def step_parameters(sim: CrowdSim) -> np.ndarray:
    """The parameter vector of :func:`mipcli.sim._kernels.crowd_step` and ``crowd_perceive`` (layout ``P_*`` there)."""
    sf, p = sim.sf, sim.params
    prm = np.zeros(K.P_SIZE)
    prm[K.P_DT] = sim.dt
    prm[K.P_CUTOFF] = sf.neighbour_cutoff
    prm[K.P_SKIP] = skip_ratio(sf)
    prm[K.P_LAMBDA] = sf.lambda_importance
    prm[K.P_GAMMA] = sf.gamma
    prm[K.P_N] = sf.n
    prm[K.P_N_PRIME] = sf.n_prime
    prm[K.P_TAU] = sf.relaxation_time
    prm[K.P_K_DESIRED] = sf.factor_desired
    prm[K.P_K_SOCIAL] = sf.factor_social
    prm[K.P_K_OBSTACLE] = sf.factor_obstacle
    prm[K.P_SIGMA_OBSTACLE] = sf.obstacle_sigma
    prm[K.P_R_OBSTACLE] = sf.obstacle_radius
    prm[K.P_K_BODY] = sf.body_factor
    prm[K.P_SIGMA_BODY] = sf.body_sigma
    prm[K.P_BODY_DIAMETER] = 2.0 * (0.25 if sf.body_radius is None else float(sf.body_radius))
    prm[K.P_K_ROBOT] = sf.factor_robot
    prm[K.P_SIGMA_ROBOT] = sf.robot_sigma
    prm[K.P_K_CONTACT] = sf.contact_factor
    prm[K.P_SIGMA_CONTACT] = sf.contact_sigma
    prm[K.P_K_PARKED] = sf.parked_factor
    prm[K.P_SIGMA_PARKED] = sf.parked_sigma
    prm[K.P_CLEARANCE_PARKED] = sf.parked_clearance
    prm[K.P_PATH_PARKED] = sf.parked_path
    prm[K.P_K_GROUP] = sf.factor_group
    prm[K.P_D_GROUP] = sf.group_distance
    prm[K.P_WALL_CLEARANCE] = sf.wall_clearance
    prm[K.P_PED_RADIUS] = sim.pedestrian_radius
    prm[K.P_MIN_HEADING_SPEED] = p.min_heading_speed
    prm[K.P_YAW_ALPHA] = 1.0 - math.exp(-sim.dt / p.body_yaw_tau)
    prm[K.P_GAIT_STRIDE] = p.gait_stride
    prm[K.P_STUCK_TIME] = p.stuck_time
    prm[K.P_XMIN], prm[K.P_YMIN], prm[K.P_XMAX], prm[K.P_YMAX] = sim.scenario.bounds
    prm[K.P_AWARENESS_RANGE] = p.awareness_range
    prm[K.P_DISTRACTED_RANGE] = p.distracted_range
    prm[K.P_DISTRACTED_DELAY] = p.distracted_delay
    prm[K.P_COS_HALF_FOV] = math.cos(p.half_fov)
    prm[K.P_AWARENESS_MEMORY] = p.awareness_memory
    prm[K.P_MAX_HEAD_TURN] = p.max_head_turn
    return prm


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi
