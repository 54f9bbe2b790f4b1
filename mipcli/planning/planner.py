"""The minimally-intrusive planner: one planning cycle (paper, "Method Overall"; notes, Planner).

``Planner(config, robot_model).plan(observation) -> Decision``:

1. ITT: Delaunay triangulation of the pedestrians, the goal and the walls' boundary points.
2. Candidates: motion primitives toward points in the faces within reach and in the free space
   around the crowd, toward the goal, a stop, and the kept previous choice (consistency); where
   walls block the straight line to the goal, also toward a point on the map's free path
   (:class:`mipcli.planning.candidates.RouteGuide`).
3. Pre-filter: drop candidates too close to walls; NID sampling; passive safety (braking from the
   end of the safe zone).
4. IDP of the survivors: PID once, TID per candidate (restricted to the groups it touches),
   Wasserstein per pedestrian, IDP = max.
5. FDP of the survivors' end states (flow-sensitive triangle search + GP MAP).
6. cost = w_idp IDP + w_fdp FDP + w_progress lost_progress + w_smooth effort, with
   lost_progress = max(|p_T - g| - max(|p_0 - g| - v_max T, 0), 0)
   + retreat_factor max(|p_T - g| - |p_0 - g|, 0) (m, 0 for ideal progress; :func:`lost_progress`;
   |p - g| is the free-path length on the map where the route guide has an aim) and
   effort = mean_k (dv_k / (a_max dt))^2 + (dw_k / (w'_max dt))^2 (dimensionless; steering rate
   for Ackermann), plus w_exposure * exposure (the oncoming people whose unreacting paths sweep the
   end point, :func:`mipcli.planning.safety.oncoming_exposure`; w_exposure = 0 by default); the
   kept candidate's cost times 1 - beta lambda^count.
7. Post-check against the pedestrians' robot-absent paths (the PID's expected paths, over the
   horizon, with the passive-safety contact and creep rules); the cheapest candidate that passes wins
   (among those that touch no TID argmax trajectory nor constant-velocity mean at all, standing or
   not, and do not retreat, when
   there are any). If
   none survives, the robot brakes (``Decision.fallback``, with the reason in ``notes``).

No I/O: the observation holds everything; the decision records every candidate, verdict and
phase timing (ms).
"""

from __future__ import annotations

import time
from contextlib import nullcontext
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from mipcli.awareness.heading import body_heading_aware
from mipcli.errors import DataError
from mipcli.robot import RobotModel
from mipcli.types import Crowd, Observation, RobotState, Trajectory

from mipcli.planning import candidates as cand_mod
from mipcli.planning import idp as idp_mod
from mipcli.planning import safety as safety_mod
from mipcli.planning.candidates import KIND_NAMES, KIND_PREVIOUS, CandidateSet
from mipcli.planning.config import IDPConfig, PlannerConfig
from mipcli.planning.consistency import (
    ConsistencyState,
    discount_factor,
    kept_is_candidate,
    update_state,
)
from mipcli.planning.nid import NIDSamples, sample_nid
from mipcli.planning.reaction import ReactionMemory

PHASES = ("triangulation", "candidates", "prefilter", "nid", "passive_safety", "pid", "tid", "wasserstein",
          "flow_prediction", "fdp", "selection", "post_check", "total")


@dataclass(kw_only=True)
class Decision:
    """The outcome of one planning cycle.

    ``trajectory`` the chosen one (absolute times); ``chosen`` its row in ``candidates`` (-1 for
    the braking fallback); ``candidates`` one row per candidate: kind, face, end point, static /
    passive-safety / post-check verdicts (``post_contact``: any contact with an argmax trajectory, also
    while standing), IDP, FDP, the cost terms, cost, effective cost (with the
    consistency discount), ``dropped`` (reason, "" if it survived) and ``chosen``;
    ``ibr_rounds``, ``ibr_converged``, ``ess_min``, ``ess_median`` (the TID solve's diagnostics,
    :meth:`TIDResult.candidate_stats`); ``pid_groups`` the PID's per group;
    ``candidate_xy`` (K, T+1, 2) their paths; ``timings`` ms by phase; ``notes`` what the cycle had
    to work around (no pedestrians, FDP unavailable, fallback...).
    """

    time: float
    trajectory: Trajectory
    chosen: int
    candidates: pd.DataFrame
    candidate_xy: np.ndarray
    timings: dict[str, float]
    fallback: bool = False
    reached_goal: bool = False
    notes: list[str] = field(default_factory=list)
    per_pedestrian_w: np.ndarray | None = None  # (K, n) W_i of every candidate
    pedestrian_ids: np.ndarray | None = None
    pid_groups: dict[str, np.ndarray] | None = None  # PeerModel.pid_group_stats() (None: no IDP)


def awareness_flags(crowd: Crowd, robot_xy: np.ndarray, config: IDPConfig) -> np.ndarray:
    """(n,) bool awareness of the robot, by ``config.awareness``: the observation's flags
    ("given"), everyone ("all"), or the paper's test ("estimate"): within ``awareness_range`` and
    within ``awareness_half_fov_deg`` of the body heading, or within
    ``awareness_gaze_half_angle_deg`` of the gaze yaw where it is known."""
    n = len(crowd)
    if config.awareness == "all":
        return np.ones(n, dtype=bool)
    if config.awareness == "given":
        return np.asarray(crowd.aware, dtype=bool).reshape(n)
    body = body_heading_aware(positions=crowd.positions, velocities=crowd.velocities, robot_xy=robot_xy,
                              max_range=config.awareness_range,
                              half_fov=np.deg2rad(config.awareness_half_fov_deg))
    gaze = np.asarray(crowd.gaze, dtype=float).reshape(n)
    known = np.isfinite(gaze)
    to_robot = np.asarray(robot_xy, dtype=float)[None] - crowd.positions
    dist = np.linalg.norm(to_robot, axis=1)
    bearing = np.arctan2(to_robot[:, 1], to_robot[:, 0])
    diff = np.abs((bearing - np.where(known, gaze, 0.0) + np.pi) % (2 * np.pi) - np.pi)
    by_gaze = known & (dist <= config.awareness_range) & (diff <= np.deg2rad(config.awareness_gaze_half_angle_deg))
    return body | by_gaze


def _finite_crowd(crowd: Crowd) -> tuple[Crowd, int]:
    ok = np.isfinite(crowd.positions).all(axis=1)
    if ok.all():
        return crowd, 0
    return crowd.subset(ok), int((~ok).sum())


def _check_observation(obs: Observation) -> np.ndarray:
    r = obs.robot
    state = np.array([r.x, r.y, r.theta, r.v, r.omega, r.steer, r.t], dtype=float)
    if not np.isfinite(state).all():
        raise DataError(f"robot state is not finite at t={r.t}: x={r.x}, y={r.y}, theta={r.theta}, v={r.v}")
    goal = np.asarray(obs.goal, dtype=float).reshape(-1)[:2]
    if goal.size != 2 or not np.isfinite(goal).all():
        raise DataError(f"goal must be a finite (x, y), got {np.asarray(obs.goal).tolist()}")
    return goal


def _effort(cands: CandidateSet, robot: RobotModel) -> np.ndarray:
    dt = float(cands.times[1] - cands.times[0])
    acc = np.diff(cands.v, axis=1) / dt / max(robot.max_accel, 1e-6)
    if robot.kinematics == "ackermann":
        turn = np.diff(cands.steer, axis=1) / dt / max(robot.max_steer_rate or 1.0, 1e-6)
    else:
        turn = np.diff(cands.omega, axis=1) / dt / max(robot.max_yaw_accel, 1e-6)
    return (acc ** 2 + turn ** 2).mean(axis=1)


def lost_progress(d_now: float, d_end: np.ndarray, *, reach: float, retreat_factor: float) -> np.ndarray:
    """Progress lost over the horizon (m, 0 for ideal progress), from the goal distances now
    (``d_now``) and at the candidates' ends (``d_end``):

        lost = max(d_end - max(d_now - reach, 0), 0) + retreat_factor max(d_end - d_now, 0)

    with ``reach`` = v_max T. A retreat (the end farther from the goal than now) counts
    ``1 + retreat_factor`` times: it is made up later at the speed the robot can gain against
    whatever pushed it back, not at v_max (docs/method.md, "Cost, temporal consistency and selection")."""
    d_end = np.asarray(d_end, dtype=float)
    ideal = max(d_now - reach, 0.0)
    return np.maximum(d_end - ideal, 0.0) + retreat_factor * np.maximum(d_end - d_now, 0.0)


def expected_paths(logw: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """(n, T, 2) each pedestrian's expected path sum_y w_iy tau_iy / sum_y w_iy (m) under the
    log weights ``logw`` (n, m) of its samples (n, m, T, 2)."""
    w = np.exp(logw - logw.max(axis=1, keepdims=True))
    w /= w.sum(axis=1, keepdims=True)
    return np.einsum("nm,nmtc->ntc", w, samples)


def robot_positions_on_grid(trajectory: Trajectory, t0: float, times: np.ndarray) -> np.ndarray:
    """(len(times), 2) positions of ``trajectory`` at t0 + times, held at its ends."""
    t = np.asarray(trajectory.t, dtype=float)
    xy = np.asarray(trajectory.xy, dtype=float).reshape(-1, 2)
    q = t0 + np.asarray(times, dtype=float)
    if t.size == 1:
        return np.repeat(xy, q.size, axis=0)
    return np.stack([np.interp(q, t, xy[:, 0]), np.interp(q, t, xy[:, 1])], axis=1)


class _FDPAdapter:
    """Calls :mod:`mipcli.planning.fdp` when it is importable and enabled; records why not."""

    def __init__(self, config: PlannerConfig):
        self.reason = ""
        self.engine = None
        if not config.fdp.enabled or config.w_fdp == 0.0:
            self.reason = "FDP disabled"
            return
        try:
            from mipcli.planning.fdp import FlowDisturbance
        except ImportError as exc:  # pragma: no cover - the FDP package ships with the planner
            self.reason = f"FDP unavailable ({exc})"
            return
        self.engine = FlowDisturbance(config.fdp.options)

    def evaluate(self, *, end_states, t_end, goal, flow, static_map, triangulation, robot_radius):
        if self.engine is None or triangulation is None:
            return np.zeros(len(end_states)), None
        res = self.engine.evaluate(end_states=end_states, t_end=t_end, goal=goal, flow=flow, static_map=static_map,
                                   triangulation=triangulation, robot_radius=robot_radius)
        return np.asarray(res.values, dtype=float), res


def _triangulate(crowd: Crowd, static_map, goal, config=None):
    from mipcli.planning.triangulation import triangulate

    return triangulate(points=crowd.positions, static_map=static_map, goal=goal, config=config)


class Planner:
    """One planner instance keeps the temporal-consistency state and the cycle counter (which,
    with ``config.seed``, seeds each cycle's NID sampling). ``robot_model`` None plans for each
    observation's ``robot_model``. See the module docstring."""

    def __init__(self, config: PlannerConfig | None = None, robot_model: RobotModel | None = None):
        self.config = config or PlannerConfig()
        self.robot = robot_model  # None: each observation's robot_model
        self.consistency = ConsistencyState()
        self.cycle = 0
        self._fdp = _FDPAdapter(self.config)
        self._blas = None
        self._flow = None  # (time, prediction) predicted by the planner itself
        self._route = None  # (key, RouteGuide or None, map) for the current static map and goal
        self._aware_memory = idp_mod.AwarenessMemory()  # idp.awareness_memory over the cycles
        self._reaction = self._new_reaction()  # safety.creep_evidence = "reaction" over the cycles
        self._stream_side, self._stream_seen = 0.0, -np.inf  # w_stream_wall's side and when a stream was last seen

    def reset(self, *, seed: int | None = None) -> None:
        from dataclasses import replace

        if seed is not None:
            self.config = replace(self.config, seed=int(seed))
        self.consistency = ConsistencyState()
        self.cycle = 0
        self._flow = None
        self._aware_memory = idp_mod.AwarenessMemory()
        self._reaction = self._new_reaction()
        self._stream_side, self._stream_seen = 0.0, -np.inf

    def _stream_side_for(self, t: float, pos: np.ndarray, nid, travel: np.ndarray, static_map) -> float:
        """The wall the robot keeps to against a stream: +1 left of ``travel``, -1 right, 0 none.
        Chosen once, the side of the wall nearest the robot when the stream is first seen, and
        kept until no stream has been seen for ``stream_memory`` s: costing both walls alike, a
        robot in a corridor's middle took one side, then the other, and stayed in the middle."""
        sc = self.config.safety
        seen = bool(nid.n) and safety_mod.oncoming_stream(
            position=pos, positions=nid.positions, velocities=nid.velocities, travel=travel,
            radius=sc.stream_radius, min_speed=sc.exposure_min_speed, min_people=sc.stream_min_people)
        walls = static_map is not None and static_map.occupied.any()
        if seen:
            self._stream_seen = t
            near_wall = walls and float(static_map.distance(pos[None])[0]) <= sc.stream_wall_reach
            if not self._stream_side and near_wall:
                side = safety_mod.wall_side(pos[None], static_map, travel=travel, ridge=0.0)[0]
                self._stream_side = float(side) if side else 1.0  # exactly between two walls: the left
        elif t - self._stream_seen > sc.stream_memory:
            self._stream_side = 0.0
        return self._stream_side

    def _new_reaction(self) -> ReactionMemory:
        s = self.config.safety
        return ReactionMemory(window=s.reaction_window, rise=s.reaction_rise, memory=s.reaction_memory)

    def flow_for(self, obs: Observation, crowd: Crowd, goal: np.ndarray):
        """The flow map FDP uses: the observation's, else (``fdp.predict_flow``) the planner's own
        prediction from the crowd, refreshed every ``fdp.flow_period`` s; None without people."""
        if obs.flow is not None or not self.config.fdp.predict_flow or self._fdp.engine is None:
            return obs.flow
        if len(crowd) == 0:
            return None
        if self._flow is not None and 0.0 <= obs.time - self._flow[0] < self.config.fdp.flow_period:
            return self._flow[1]
        from mipcli.flow import predict_flow

        prediction = predict_flow(crowd=crowd, t0=obs.time, config=self.config.fdp.flow, static_map=obs.static_map,
                                  robot=obs.robot.position, goal=goal)
        self._flow = (obs.time, prediction)
        return prediction

    def route_for(self, static_map, goal: np.ndarray, robot: RobotModel):
        """The :class:`~mipcli.planning.candidates.RouteGuide` for this map and goal (built once,
        then reused while both stay the same), or None."""
        key = (id(static_map), tuple(np.round(goal, 6)), robot.radius)
        if self._route is None or self._route[0] != key:
            guide = cand_mod.route_guide(static_map, goal, robot=robot, config=self.config.candidates)
            self._route = (key, guide, static_map)  # the map is held so its id is not reused
        return self._route[1]

    def _blas_limit(self):
        if self.config.blas_threads <= 0:
            return nullcontext()
        if self._blas is None:
            from threadpoolctl import ThreadpoolController

            self._blas = ThreadpoolController()
        return self._blas.limit(limits=self.config.blas_threads, user_api="blas")

    def plan(self, observation: Observation) -> Decision:
        """Plan one cycle from ``observation``; raises DataError on a non-finite robot state or goal."""
        with self._blas_limit():
            decision = self._plan(observation)
        self.cycle += 1
        return decision

    # ------------------------------------------------------------------------------------------
    def _plan(self, obs: Observation) -> Decision:
        cfg = self.config
        robot = self.robot or obs.robot_model
        timings = {p: 0.0 for p in PHASES}
        notes: list[str] = []
        t_start = time.perf_counter()
        clock = [t_start]

        def lap(phase: str) -> None:
            now = time.perf_counter()
            timings[phase] += 1e3 * (now - clock[0])
            clock[0] = now

        goal = _check_observation(obs)
        state = obs.robot
        crowd, dropped_nan = _finite_crowd(obs.crowd)
        if dropped_nan:
            notes.append(f"{dropped_nan} pedestrian(s) with non-finite position ignored")
        if len(crowd) == 0:
            notes.append("no pedestrians: planning toward the goal alone")
        static_map = obs.static_map
        if static_map is not None and static_map.occupied.any() and float(static_map.distance(goal[None])[0]) <= 0:
            notes.append("goal lies inside an obstacle")
        pos = np.array([state.x, state.y])
        reached = float(np.linalg.norm(goal - pos)) <= cfg.goal_tolerance

        tri = _triangulate(crowd, static_map, goal, cfg.triangulation)
        lap("triangulation")

        ccfg = cfg.candidates
        reach = ccfg.speed_cap(robot.max_speed) * ccfg.horizon
        route = self.route_for(static_map, goal, robot)
        aim = route.aim(pos, reach) if route is not None and not reached else None
        if aim is not None:
            notes.append(f"walls block the straight line: aiming along the map's free path at ({aim[0]:.2f}, {aim[1]:.2f})")
        cands = cand_mod.generate_candidates(state=state, robot=robot, goal=goal, config=ccfg, triangulation=tri,
                                             static_map=static_map, route_aim=aim)
        kept_index = None
        if kept_is_candidate(self.consistency, cfg.consistency) and not reached:
            prev = cand_mod.continue_trajectory(previous=self.consistency.kept, state=state, robot=robot, config=ccfg)
            cands = CandidateSet.concatenate([prev, cands])
            kept_index = 0
        elif self.consistency.kept is not None and cfg.consistency.enabled:
            notes.append(f"kept trajectory expired after {self.consistency.count} cycles")
        if reached:
            cands = cand_mod.braking_candidate(state=state, robot=robot, config=ccfg)
            notes.append("goal reached: stopping")
        K = len(cands)
        lap("candidates")

        static_ok = safety_mod.static_clear(cands, static_map, robot, cfg.safety.static_margin)
        lap("prefilter")

        rng = np.random.default_rng([cfg.seed, self.cycle])
        nid = sample_nid(crowd=crowd, times=cands.times[1:], config=cfg.nid, rng=rng)
        lap("nid")

        aware = awareness_flags(crowd, pos, cfg.idp)
        aware_idp = self._aware_memory.update(crowd.ids, aware, obs.time, cfg.idp.awareness_memory)
        if cfg.safety.creep_evidence == "reaction":
            # The creep rules trust only those seen avoiding the robot; IDP keeps the flags.
            aware = aware & self._reaction.update(ids=crowd.ids, positions=crowd.positions,
                                                  velocities=crowd.velocities, robot_xy=pos, t=obs.time,
                                                  standing_flags=aware)
        if cfg.safety.passive:
            safe = np.zeros(K, dtype=bool)
            idx = np.flatnonzero(static_ok)
            safe[idx] = safety_mod.passive_safe(cands=cands.subset(idx), robot=robot, config=cfg.safety, nid=nid,
                                                static_map=static_map, aware=aware)
        else:
            safe = static_ok.copy()
        lap("passive_safety")

        alive = np.flatnonzero(static_ok & safe)
        idp = np.full(K, np.nan)
        fdp = np.full(K, np.nan)
        W_all = np.zeros((K, nid.n))
        # IBR diagnostics of each candidate's TID (docs/topics.md, /mip/plan/candidates).
        ibr = {"rounds": np.zeros(K, dtype=np.int64), "converged": np.ones(K, dtype=bool),
               "ess_min": np.full(K, np.nan), "ess_median": np.full(K, np.nan)}
        pid_stats = None
        argmax = np.zeros((K, nid.n), dtype=np.int64)
        absent = nid.mean  # (n, T, 2) robot-absent paths: the PID's expected ones once it is solved
        if alive.size:
            sub = cands.subset(alive)
            if cfg.w_idp != 0.0 and nid.n:
                model = idp_mod.build_peer_model(nid=nid, config=cfg.idp, static_map=static_map,
                                                 pedestrian_radius=crowd.radius)
                lap("pid")
                th = idp_mod.robot_threshold(cfg.idp, robot.collision_distance)
                costs = idp_mod.robot_costs(nid, sub.xy[:, 1:], config=cfg.idp, threshold=th, aware=aware_idp)
                tid = idp_mod.solve_tid(model, robot=costs)
                lap("tid")
                for key, value in tid.candidate_stats().items():
                    ibr[key][alive] = value
                pid_stats = model.pid_group_stats()
                # A sum needs every pedestrian's exact W1; the max may skip those bounded below it,
                # and so may max_sum unless exact_sum, the skipped at their lower bound.
                W, a_tid = idp_mod.wasserstein(model, tid, only_max=idp_mod.skips_below_max(cfg.idp))
                idp[alive] = idp_mod.idp_values(W, cfg.idp.aggregate, sum_weight=cfg.idp.sum_weight)
                W_all[alive] = W
                # An unaware person's late reaction counts as disturbance, but the robot may not rely
                # on it to clear its way: the post-check sees their robot-absent (PID) argmax.
                a_pid = idp_mod.tied_argmax(model.pid_logw, cfg.idp.tie_tolerance)
                argmax[alive] = np.where(aware[None, :], a_tid, a_pid[None, :])
                absent = expected_paths(model.pid_logw, nid.samples)
                lap("wasserstein")
            else:
                idp[alive] = 0.0
            flow = self.flow_for(obs, crowd, goal)
            lap("flow_prediction")
            fvals, _ = self._fdp.evaluate(end_states=sub.end_states(), t_end=obs.time + ccfg.horizon, goal=goal,
                                          flow=flow, static_map=static_map, triangulation=tri,
                                          robot_radius=robot.radius)
            fdp[alive] = fvals
            if self._fdp.reason and cfg.w_fdp != 0.0:
                notes.append(self._fdp.reason)
            lap("fdp")

        d_now = float(np.linalg.norm(goal - pos))
        d_end = np.linalg.norm(cands.xy[:, -1] - goal, axis=1)
        if aim is not None:
            # Along the map's free path: straight-line progress toward a goal behind a wall
            # rewards ending against that wall (docs/method.md, "Candidates").
            d_path = route.distance(np.vstack([pos[None], cands.xy[:, -1]]))
            if np.isfinite(d_path[0]):
                # An end with no free path (off the map) counts as a retreat by the reach.
                d_now = float(d_path[0])
                d_end = np.where(np.isfinite(d_path[1:]), d_path[1:], d_now + reach)
        lost = lost_progress(d_now, d_end, reach=reach, retreat_factor=cfg.retreat_factor)
        effort = _effort(cands, robot)
        toward = goal if aim is None else aim
        u_goal = (toward - pos) / max(float(np.linalg.norm(toward - pos)), 1e-9)
        exposure = np.zeros(K)
        if cfg.w_exposure > 0.0 and nid.n:
            # Where the robot may have to stand: people who would walk into it there are hit by
            # a robot passive safety calls safe (docs/method.md, "Waiting out of the stream").
            sc = cfg.safety
            exposure = safety_mod.oncoming_exposure(ends=cands.xy[:, -1], positions=nid.positions,
                                                    velocities=nid.velocities, travel=u_goal,
                                                    radius=robot.collision_distance, band=sc.exposure_band,
                                                    window=sc.exposure_window, min_speed=sc.exposure_min_speed)
        wall = np.zeros(K)
        if cfg.w_stream_wall > 0.0:
            side = self._stream_side_for(obs.time, pos, nid, u_goal, static_map)
            if side:
                # In the middle of an oncoming stream people pass the robot on both sides, each
                # side a lane narrower than a pass beyond the collision distance needs; at a wall
                # they pass on one side (docs/method.md, "Keeping to the wall").
                wall = safety_mod.wall_offset(cands.xy[:, 1:], static_map,
                                              lane=robot.radius + cfg.candidates.wall_clearance,
                                              reach=cfg.safety.stream_wall_reach, side=side, travel=u_goal)
        cost = (cfg.w_idp * np.nan_to_num(idp) + cfg.w_fdp * np.nan_to_num(fdp) + cfg.w_progress * lost
                + cfg.w_smooth * effort + cfg.w_exposure * exposure + cfg.w_stream_wall * wall)
        eff = cost.copy()
        if kept_index is not None:
            eff[kept_index] *= discount_factor(self.consistency.count, cfg.consistency)
        lap("selection")

        collide = np.zeros(K, dtype=bool)
        touched = np.zeros(K, dtype=bool)  # any contact at all, the robot standing or not
        if cfg.safety.post_check and alive.size and nid.n:
            check = dict(cands=cands.subset(alive), nid=nid, argmax=argmax[alive], robot=robot,
                         horizon=cfg.safety.post_check_horizon)
            if cfg.safety.post_check_reference == "absent":
                # Against where each person would walk without the robot (the PID's expected path):
                # a TID path has already stepped out of the candidate's way, so it never meets it.
                # Aware people may be met by a creeping robot, as in passive safety.
                creep = safety_mod.creep_limits(nid.times, cfg.safety)
                slow = safety_mod.creep_limits(nid.times, cfg.safety, aware=False)
                still = np.where(aware[:, None], creep[None], slow[None])
                collide[alive] = safety_mod.path_contacts(cands=check["cands"], paths=absent[None], robot=robot,
                                                          positions=nid.positions, times=nid.times,
                                                          horizon=cfg.safety.post_check_horizon,
                                                          closing_only=cfg.safety.post_check_closing, still=still)
            else:
                collide[alive] = safety_mod.post_check_collisions(**check, closing_only=cfg.safety.post_check_closing)
            touched[alive] = collide[alive]
            if cfg.safety.prefer_no_contact:
                # Against the TID argmax and the constant-velocity means (people who might not
                # react: awareness is only estimated), standing or not, over contact_horizon s.
                near = dict(check, horizon=cfg.safety.contact_horizon)
                touched[alive] = (safety_mod.post_check_collisions(**near, closing_only=False)
                                  | safety_mod.post_check_collisions(**dict(near, argmax=np.zeros_like(argmax[alive])),
                                                                     closing_only=False))
        lap("post_check")

        dropped = np.full(K, "", dtype=object)
        dropped[~static_ok] = "static"
        dropped[static_ok & ~safe] = "passive_safety"
        dropped[static_ok & safe & collide] = "post_check"
        ok = dropped == ""
        fallback = False
        if reached:
            chosen = 0
            ok[:] = True
            dropped[:] = ""
        elif ok.any():
            # Being at rest when someone walks into the robot is passively safe, but a candidate
            # that keeps clear of everyone is preferred when there is one (docs/method.md).
            # Not by retreating, though: against a flow the only paths that touch nobody's
            # unreacting motion run away with the stream (docs/method.md, "Progress against a
            # flow: diagnosis"), so the preference is among those that end at most no_contact_retreat m
            # behind the robot along the direction to the goal (stepping aside, not running away).
            holds = (cands.xy[:, -1] - pos) @ u_goal >= -cfg.safety.no_contact_retreat
            best = ok & ~touched & holds
            best = best if best.any() else ok
            masked = np.where(best, eff, np.inf)
            chosen = int(np.argmin(masked))
        else:
            chosen = -1
            fallback = True
            counts = {r: int((dropped == r).sum()) for r in ("static", "passive_safety", "post_check")}
            notes.append("no candidate survived (" + ", ".join(f"{r}: {c}" for r, c in counts.items() if c)
                         + "): braking")

        if chosen >= 0:
            trajectory = cands.trajectory(chosen, state.t)
        else:
            trajectory = cand_mod.braking_candidate(state=state, robot=robot, config=ccfg).trajectory(0, state.t)
        chose_kept = kept_index is not None and chosen == kept_index
        # Standing is not kept: the discount would hold the robot still against a forward
        # candidate that costs less (docs/method.md, "Progress against a flow: diagnosis"), and a
        # stop has no path to keep consistent. Standing: moving less than min_speed * horizon
        # (a brake from creeping speed included).
        moved = float(np.linalg.norm(trajectory.xy[-1] - trajectory.xy[0]))
        stands = moved < cfg.consistency.min_speed * ccfg.horizon
        self.consistency = update_state(self.consistency, chose_kept=chose_kept,
                                        chosen=None if (fallback or reached or stands) else trajectory)

        table = pd.DataFrame({
            "candidate": np.arange(K),
            "kind": [KIND_NAMES[k] for k in cands.kind],
            "face": cands.face,
            "end_x": cands.xy[:, -1, 0],
            "end_y": cands.xy[:, -1, 1],
            "static_ok": static_ok,
            "passive_safe": safe,
            "post_collision": collide,
            "post_contact": touched,
            "idp": idp,
            "fdp": fdp,
            "lost_progress": lost,
            "effort": effort,
            "exposure": exposure,
            "wall_offset": wall,
            "cost": cost,
            "effective_cost": eff,
            "dropped": dropped.astype(str),
            "chosen": np.arange(K) == chosen,
            "ibr_rounds": ibr["rounds"],
            "ibr_converged": ibr["converged"],
            "ess_min": ibr["ess_min"],
            "ess_median": ibr["ess_median"],
        })
        timings["total"] = 1e3 * (time.perf_counter() - t_start)
        return Decision(time=obs.time, trajectory=trajectory, chosen=chosen, candidates=table,
                        candidate_xy=cands.xy, timings=timings, fallback=fallback, reached_goal=reached,
                        notes=notes, per_pedestrian_w=W_all, pedestrian_ids=crowd.ids.copy(), pid_groups=pid_stats)


def individual_disturbances(observation: Observation, robot_xy: np.ndarray, config: PlannerConfig | None = None,
                            modes: tuple[str, ...] | None = None,
                            aware: np.ndarray | None = None,
                            as_planner: bool = False) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Per-pedestrian predicted disturbance W_i (m) of K robot paths in ``observation``.

    ``robot_xy`` (K, T+1, 2) m on the planner's time grid (observation.time + dt k, k = 0..T).
    The NID is seeded by ``config.seed``; PID, TID and the robot term as in the planner. Returns
    the observed pedestrians' ids (n,) and {mode: W (K, n)} for each Wasserstein form in ``modes``
    (default: the configured one): ``"argmax"``, ``"exact"`` (W1) or ``"mean"`` (the shift of the
    TID mean path from the PID mean path, W1's lower bound). ``aware`` (one flag per row of
    ``observation.crowd``) replaces the awareness the robot term uses (e.g. a planner's
    :class:`mipcli.planning.idp.AwarenessMemory` flags); default: :func:`awareness_flags` of now.
    Every touched person's exact W1 is solved unless ``as_planner``: then the people the planner's
    aggregate skips hold their lower bound, as in its candidate table
    (:func:`mipcli.planning.idp.skips_below_max`).
    """
    cfg = config or PlannerConfig()
    crowd, _ = _finite_crowd(observation.crowd)
    if aware is not None:
        ok = np.isfinite(np.asarray(observation.crowd.positions, dtype=float)).all(axis=1)
        aware = np.asarray(aware, dtype=bool).reshape(ok.size)[ok]
    modes = modes or (cfg.idp.wasserstein,)
    robot_xy = np.asarray(robot_xy, dtype=float)
    K = robot_xy.shape[0]
    if len(crowd) == 0:
        return np.asarray(crowd.ids), {mode: np.zeros((K, 0)) for mode in modes}
    times = cand_mod.time_grid(cfg.candidates)
    nid = sample_nid(crowd=crowd, times=times[1:], config=cfg.nid, rng=np.random.default_rng([cfg.seed, 0]))
    model = idp_mod.build_peer_model(nid=nid, config=cfg.idp, static_map=observation.static_map,
                                     pedestrian_radius=crowd.radius)
    if aware is None:
        aware = awareness_flags(crowd, observation.robot.position, cfg.idp)
    costs = idp_mod.robot_costs(nid, robot_xy[:, 1:], config=cfg.idp, aware=aware,
                                threshold=idp_mod.robot_threshold(cfg.idp, observation.robot_model.collision_distance))
    tid = idp_mod.solve_tid(model, robot=costs)
    only_max = as_planner and idp_mod.skips_below_max(cfg.idp)
    return np.asarray(crowd.ids), {mode: idp_mod.wasserstein(model, tid, mode=mode, only_max=only_max)[0] for mode in modes}


def score_trajectory(observation: Observation, trajectory: Trajectory,
                     config: PlannerConfig | None = None) -> tuple[float, float]:
    """Realised (IDP, FDP) of any robot ``trajectory`` in the situation ``observation``.

    IDP: the planner's NID (seeded by ``config.seed``), PID and the TID for the robot positions
    of ``trajectory`` at observation.time + k dt (held at its ends), Wasserstein per
    ``config.idp.wasserstein``, aggregated over pedestrians by ``config.idp.aggregate`` as the
    planner does (m). FDP: from the trajectory's state at the
    end of the horizon to the goal (0 when FDP is disabled or there is no flow map)."""
    cfg = config or PlannerConfig()
    goal = _check_observation(observation)
    crowd, _ = _finite_crowd(observation.crowd)
    robot = observation.robot_model
    times = cand_mod.time_grid(cfg.candidates)
    rxy = robot_positions_on_grid(trajectory, observation.time, times)
    idp_value = 0.0
    if len(crowd):
        _, forms = individual_disturbances(observation, rxy[None], cfg, as_planner=True)
        idp_value = float(idp_mod.idp_values(forms[cfg.idp.wasserstein], cfg.idp.aggregate, sum_weight=cfg.idp.sum_weight)[0])
    t = np.asarray(trajectory.t, dtype=float)
    t_end = observation.time + times[-1]
    if t.size >= 2:
        vx = np.interp(t_end, t, np.gradient(np.asarray(trajectory.xy)[:, 0], t))
        vy = np.interp(t_end, t, np.gradient(np.asarray(trajectory.xy)[:, 1], t))
    else:
        vx = vy = 0.0
    end = np.array([[rxy[-1, 0], rxy[-1, 1], vx, vy]])
    planner = Planner(cfg, robot)
    adapter = planner._fdp
    tri = _triangulate(crowd, observation.static_map, goal, cfg.triangulation) if adapter.engine is not None else None
    flow = planner.flow_for(observation, crowd, goal)
    fvals, _ = adapter.evaluate(end_states=end, t_end=t_end, goal=goal, flow=flow,
                                static_map=observation.static_map, triangulation=tri, robot_radius=robot.radius)
    return idp_value, float(fvals[0])


__all__ = ["Planner", "Decision", "score_trajectory", "lost_progress", "individual_disturbances", "awareness_flags", "robot_positions_on_grid", "PHASES"]
