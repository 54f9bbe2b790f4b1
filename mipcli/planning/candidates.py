"""Candidate robot trajectories (paper, "Sampling-based Trajectory Generation and Evaluation").

Each candidate is a motion primitive: the robot's kinematic model (unicycle or Ackermann, with the
robot model's speed, acceleration, yaw-rate / steering and steering-rate limits) rolled out for the
horizon under a point-seeking law toward a target end point p*:

    e_k = bearing of p* in the robot frame,  d_k = |p* - p_k|,  tau_k = T - t_k
    v_des = min(v_max, d_k / max(tau_k, dt)) * max(cos e_k, 0)        (unicycle)
    v_des = min(v_max, d_k / max(tau_k, dt)) * max(cos e_k, 0.3)      (Ackermann: cannot turn on the spot)
    omega_des = heading_gain * e_k                                    (unicycle)
    delta_des = atan(L * 2 sin(e_k) / d_k)                            (Ackermann, pure pursuit)

each clipped to its limits and rate-limited, integrated with the midpoint heading. Speeds are
chosen so the robot arrives at p* at the end of the horizon, so the end point lies at (or, when p*
is beyond reach, toward) the target. Targets: points in every triangle face of the pedestrians
(ITT) that lies within reach, a polar grid in the free space outside the pedestrians' hull (plus
lanes at lateral offsets beside the straight line to the goal), the point toward the goal, and a stop (full
braking along the current heading and yaw rate, :func:`braking_candidate`, not a seek back to the
current position). The previous choice's unexecuted part is added by the planner (temporal
consistency). Where walls stand between the robot and the goal, targets toward a point on the
static map's shortest free path are added (:class:`RouteGuide`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mipcli.geometry import GeodesicDistance, StaticMap
from mipcli.robot import RobotModel
from mipcli.types import RobotState, Trajectory

from mipcli.planning.config import CandidateConfig

KIND_PREVIOUS = 0
KIND_GOAL = 1
KIND_STOP = 2
KIND_FACE = 3
KIND_FREE = 4
KIND_NAMES = ("previous", "goal", "stop", "face", "free")


@dataclass(kw_only=True)
class CandidateSet:
    """K candidates on one time grid: ``times`` (T+1,) s after now (0 first); ``xy`` (K, T+1, 2),
    ``theta``, ``v``, ``omega``, ``steer`` (K, T+1); ``kind`` (K,) one of the KIND_* codes;
    ``face`` (K,) target face (-1 if none); ``target`` (K, 2) the target end point."""

    times: np.ndarray
    xy: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    steer: np.ndarray
    kind: np.ndarray
    face: np.ndarray
    target: np.ndarray

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    def subset(self, idx: np.ndarray) -> "CandidateSet":
        idx = np.asarray(idx)
        return CandidateSet(times=self.times, xy=self.xy[idx], theta=self.theta[idx], v=self.v[idx],
                            omega=self.omega[idx], steer=self.steer[idx], kind=self.kind[idx],
                            face=self.face[idx], target=self.target[idx])

    @classmethod
    def concatenate(cls, sets: list["CandidateSet"]) -> "CandidateSet":
        sets = [s for s in sets if len(s)]
        if not sets:
            raise ValueError("no candidate sets to concatenate")
        cat = lambda name: np.concatenate([getattr(s, name) for s in sets])  # noqa: E731
        return cls(times=sets[0].times, xy=cat("xy"), theta=cat("theta"), v=cat("v"), omega=cat("omega"),
                   steer=cat("steer"), kind=cat("kind"), face=cat("face"), target=cat("target"))

    def end_states(self) -> np.ndarray:
        """(K, 4) [x, y, vx, vy] at the end of the horizon."""
        th, v = self.theta[:, -1], self.v[:, -1]
        return np.column_stack([self.xy[:, -1], v * np.cos(th), v * np.sin(th)])

    def trajectory(self, k: int, t0: float) -> Trajectory:
        """Candidate ``k`` as a :class:`Trajectory` with absolute times t0 + times."""
        return Trajectory(t=t0 + self.times, xy=self.xy[k].copy(), theta=self.theta[k].copy(), v=self.v[k].copy(),
                          omega=self.omega[k].copy(), steer=self.steer[k].copy())


def time_grid(config: CandidateConfig) -> np.ndarray:
    """(T+1,) relative times 0, dt, ..., horizon."""
    steps = int(round(config.horizon / config.dt))
    return config.dt * np.arange(steps + 1)


def rollout_to_targets(*, state: RobotState, robot: RobotModel, targets: np.ndarray, config: CandidateConfig,
                       kind: np.ndarray | None = None, face: np.ndarray | None = None,
                       arrive: np.ndarray | None = None) -> CandidateSet:
    """Roll the point-seeking primitive out toward each of ``targets`` (K, 2); module docstring.
    ``arrive`` (K,) s: when each should reach its target (default the horizon T; tau_k =
    max(arrive - t_k, dt), so an earlier arrival drives there faster and then stands)."""
    targets = np.asarray(targets, dtype=float).reshape(-1, 2)
    K = targets.shape[0]
    times = time_grid(config)
    T = times.size - 1
    dt = config.dt
    horizon = np.full(K, times[-1]) if arrive is None else np.asarray(arrive, dtype=float).reshape(K)
    vmax = config.speed_cap(robot.max_speed)
    ack = robot.kinematics == "ackermann"
    xy = np.empty((K, T + 1, 2))
    th = np.empty((K, T + 1))
    v = np.empty((K, T + 1))
    om = np.empty((K, T + 1))
    st = np.empty((K, T + 1))
    x = np.full(K, state.x)
    y = np.full(K, state.y)
    heading = np.full(K, state.theta)
    speed = np.full(K, float(np.clip(state.v, -robot.max_reverse_speed, vmax)))
    omega = np.full(K, state.omega)
    steer = np.full(K, state.steer if ack else 0.0)
    xy[:, 0, 0], xy[:, 0, 1], th[:, 0], v[:, 0], om[:, 0], st[:, 0] = x, y, heading, speed, omega, steer
    for k in range(T):
        dx, dy = targets[:, 0] - x, targets[:, 1] - y
        dist = np.hypot(dx, dy)
        err = np.arctan2(dy, dx) - heading
        err = (err + np.pi) % (2 * np.pi) - np.pi
        left = np.maximum(horizon - times[k], dt)
        v_des = np.minimum(vmax, dist / left)
        v_des = v_des * np.maximum(np.cos(err), 0.3 if ack else 0.0)
        v_des = np.where(dist < 0.02, 0.0, v_des)
        speed = np.clip(v_des, speed - robot.max_decel * dt, speed + robot.max_accel * dt)
        speed = np.clip(speed, -robot.max_reverse_speed, vmax)
        if ack:
            curv = 2.0 * np.sin(err) / np.maximum(dist, 1e-3)
            d_des = np.clip(np.arctan(robot.wheelbase * curv), -robot.max_steer, robot.max_steer)
            rate = (robot.max_steer_rate or 1e3) * dt
            steer = np.clip(d_des, steer - rate, steer + rate)
            omega = speed * np.tan(steer) / robot.wheelbase
        else:
            w_des = np.clip(config.heading_gain * err, -robot.max_yaw_rate, robot.max_yaw_rate)
            rate = robot.max_yaw_accel * dt
            omega = np.clip(w_des, omega - rate, omega + rate)
        mid = heading + 0.5 * omega * dt
        x = x + speed * np.cos(mid) * dt
        y = y + speed * np.sin(mid) * dt
        heading = heading + omega * dt
        xy[:, k + 1, 0], xy[:, k + 1, 1] = x, y
        th[:, k + 1], v[:, k + 1], om[:, k + 1], st[:, k + 1] = heading, speed, omega, steer
    return CandidateSet(
        times=times, xy=xy, theta=th, v=v, omega=om, steer=st,
        kind=np.full(K, KIND_FREE, dtype=np.int64) if kind is None else np.asarray(kind, dtype=np.int64),
        face=np.full(K, -1, dtype=np.int64) if face is None else np.asarray(face, dtype=np.int64),
        target=targets,
    )


class RouteGuide:
    """The static map's shortest free path to ``goal``, as the candidates' aim where walls block the
    straight line (docs/method.md, "Candidates").

    The map is inflated by ``clearance`` m (robot radius plus margin: cells whose signed distance is
    at most that count as walls) and :class:`mipcli.geometry.GeodesicDistance` (the
    complete-ratio metric's Dijkstra field, 8-connected, ``resolution`` m) gives D(p), the free-path
    length to the goal (m). The path from p descends D cell by cell (8 neighbours, strictly
    decreasing). :meth:`aim` is the farthest point of that path within arc length ``reach`` that the
    robot sees in a straight line keeping ``clearance`` from the walls (or the robot's own distance
    to them less 2 cm, where that is smaller), or None when the straight segment to the goal itself
    keeps that clearance (then nothing changes).
    """

    def __init__(self, static_map: StaticMap, goal: np.ndarray, *, clearance: float, resolution: float):
        self.static_map = static_map
        self.goal = np.asarray(goal, dtype=float).reshape(2)
        self.clearance = float(clearance)
        inflated = StaticMap(occupied=static_map.sdf <= self.clearance, resolution=static_map.resolution,
                             origin=static_map.origin)
        self._geodesic = GeodesicDistance(static_map=inflated, goal=self.goal, resolution=resolution)
        factor = max(1, int(round(resolution / static_map.resolution)))
        self._res = static_map.resolution * factor
        self._origin = np.asarray(static_map.origin, dtype=float)
        h, w = static_map.occupied.shape
        hc, wc = -(-h // factor), -(-w // factor)
        cc, rr = np.meshgrid(np.arange(wc), np.arange(hc))
        centres = self._origin + (np.stack([cc.ravel(), rr.ravel()], axis=1) + 0.5) * self._res
        # D at every cell centre; inflated cells are not stepped on.
        values = self._geodesic(centres)
        values[inflated.is_occupied(centres)] = np.inf
        self._values = values.reshape(hc, wc)

    @property
    def reachable(self) -> bool:
        return bool(np.isfinite(self._values).any())

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(k,) free-path length D to the goal, m (inf where no free path leads there)."""
        return self._geodesic(points)

    def path(self, start: np.ndarray, max_length: float) -> np.ndarray:
        """(n, 2) the free path from ``start``: ``start``, then cell centres down D, until the
        goal's cell, a cell with no lower neighbour, or ``max_length`` m of arc."""
        p = np.asarray(start, dtype=float).reshape(2)
        hc, wc = self._values.shape
        c, r = np.floor((p - self._origin) / self._res).astype(int)
        out = [p]
        if not (0 <= r < hc and 0 <= c < wc):
            return np.asarray(out)
        if not np.isfinite(self._values[r, c]):
            # Start inside the inflation (beside a wall): enter at the best free neighbour.
            r0, r1, c0, c1 = max(r - 1, 0), min(r + 2, hc), max(c - 1, 0), min(c + 2, wc)
            window = self._values[r0:r1, c0:c1]
            if not np.isfinite(window).any():
                return np.asarray(out)
            i, j = np.unravel_index(int(np.argmin(window)), window.shape)
            r, c = r0 + i, c0 + j
        length = 0.0
        offsets = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]
        while length < max_length:
            centre = self._origin + (np.array([c, r]) + 0.5) * self._res
            length += float(np.linalg.norm(centre - out[-1]))
            out.append(centre)
            best, nxt = self._values[r, c], None
            for dr, dc in offsets:
                rn, cn = r + dr, c + dc
                if 0 <= rn < hc and 0 <= cn < wc and self._values[rn, cn] < best:
                    best, nxt = self._values[rn, cn], (rn, cn)
            if nxt is None:
                break
            r, c = nxt
        return np.asarray(out)

    def aim(self, start: np.ndarray, reach: float) -> np.ndarray | None:
        """The route's aim point from ``start`` (class docstring), or None where the straight line
        to the goal keeps the clearance or no free path is known."""
        p = np.asarray(start, dtype=float).reshape(2)
        # A robot standing closer to a wall than the clearance (in a wall lane, pushed) would see
        # nothing: there the clearance is what it has.
        here = float(self.static_map.distance(p[None])[0])
        clearance = min(self.clearance, max(here - 0.02, 0.0))
        if bool(self.static_map.segment_free(p, self.goal, clearance)[0]):
            return None
        path = self.path(p, reach)
        if path.shape[0] < 2:
            return None
        seen = self.static_map.segment_free(np.broadcast_to(p, path.shape), path, clearance)
        seen[0] = True
        far = int(np.flatnonzero(seen)[-1])
        if far == 0:
            far = 1  # nothing in sight (the robot is in the inflation): the next step of the path
        return path[far].copy()


def route_guide(static_map: StaticMap | None, goal: np.ndarray, *, robot: RobotModel,
                config: CandidateConfig) -> RouteGuide | None:
    """The :class:`RouteGuide` of ``config`` (clearance = robot radius + ``route_clearance``), or
    None without walls, with ``route_guide`` off, or when no free path reaches the goal."""
    if not config.route_guide or static_map is None or not static_map.occupied.any():
        return None
    guide = RouteGuide(static_map, goal, clearance=robot.radius + config.route_clearance,
                       resolution=config.route_resolution)
    return guide if guide.reachable else None


def wall_lane_points(*, pos: np.ndarray, base: float, along: np.ndarray, reach: float, static_map: StaticMap,
                     clearance: float, step: float) -> np.ndarray:
    """(P, 2) the lanes at the walls: for each distance a of ``along`` (m) ahead of ``pos`` in the
    direction ``base`` (rad) and each side, the point a ahead and o = j ``step`` across with the
    largest j such that every point from the straight line out to it keeps ``clearance`` m from the
    walls and lies within ``reach``; only where a wall ends that run (a lane along a wall, not the
    open side of a hall), and not the straight line itself."""
    ahead = np.array([np.cos(base), np.sin(base)])
    across = np.array([-ahead[1], ahead[0]])
    out = []
    for a in np.asarray(along, dtype=float):
        if a >= reach:
            a = np.sqrt(max(reach ** 2 - step ** 2, 0.0))
        n = int(np.floor(np.sqrt(max(reach ** 2 - a ** 2, 0.0)) / step))
        if n < 2:
            continue
        o = step * np.arange(n + 1)
        for sign in (1.0, -1.0):
            pts = pos + a * ahead + sign * o[:, None] * across
            clear = static_map.distance(pts) > clearance
            if not clear[0] or clear.all():
                continue
            first_blocked = int(np.argmin(clear))
            if first_blocked > 1:  # a wall within reach, and room beside the straight line
                out.append(pts[first_blocked - 1])
    return np.asarray(out, dtype=float).reshape(-1, 2)


def _wall_lanes(*, state: RobotState, robot: RobotModel, goal: np.ndarray, config: CandidateConfig,
                static_map: StaticMap | None) -> np.ndarray:
    """The wall-lane targets of ``config`` around the robot (empty without walls or wall lanes)."""
    if not config.wall_lanes or static_map is None or not static_map.occupied.any() or not config.free_radii:
        return np.empty((0, 2))
    pos = np.array([state.x, state.y])
    to_goal = np.asarray(goal, dtype=float)[:2] - pos
    base = np.arctan2(to_goal[1], to_goal[0]) if np.linalg.norm(to_goal) > 1e-6 else state.theta
    reach = config.speed_cap(robot.max_speed) * config.horizon
    along = np.concatenate([reach * np.asarray(config.free_radii, dtype=float), [config.wall_lane_near]])
    return wall_lane_points(pos=pos, base=base, along=along, reach=reach, static_map=static_map,
                            clearance=robot.radius + config.wall_clearance, step=config.wall_lane_step)


def _creep_targets(*, state: RobotState, robot: RobotModel, goal: np.ndarray, config: CandidateConfig,
                   static_map: StaticMap | None) -> np.ndarray:
    """Targets c T ahead along the line to the goal for each creep speed c of ``config.creep_speeds``
    (m/s), and, with walls, the lanes at the walls at those distances: reached at the horizon's
    end, each holds c for the whole horizon (the slowest straight or wall-lane primitive is
    otherwise 0.3 of the reach, 0.36 m/s at v_max 1.2 m/s)."""
    pos = np.array([state.x, state.y])
    to_goal = np.asarray(goal, dtype=float)[:2] - pos
    d = float(np.linalg.norm(to_goal))
    base = np.arctan2(to_goal[1], to_goal[0]) if d > 1e-6 else state.theta
    along = np.asarray(config.creep_speeds, dtype=float) * config.horizon
    along = along[(along > 0.0) & (along < max(d, 1e-9))]
    ahead = np.array([np.cos(base), np.sin(base)])
    pts = [pos + along[:, None] * ahead]
    if config.wall_lanes and static_map is not None and static_map.occupied.any():
        reach = config.speed_cap(robot.max_speed) * config.horizon
        pts.append(wall_lane_points(pos=pos, base=base, along=along, reach=reach, static_map=static_map,
                                    clearance=robot.radius + config.wall_clearance, step=config.wall_lane_step))
    return np.vstack(pts).reshape(-1, 2)


def candidate_targets(*, state: RobotState, robot: RobotModel, goal: np.ndarray, config: CandidateConfig,
                      triangulation=None, static_map: StaticMap | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Target end points (P, 2), their kind codes (P,) and faces (P,), in priority order: goal,
    stop, points in the triangle faces among pedestrians within reach, then the free-space grid
    (points outside every all-pedestrian face) with the lanes beside the straight line and at the
    walls (:func:`wall_lane_points`). Points closer to walls than the robot's radius
    are left out."""
    pos = np.array([state.x, state.y])
    reach = config.speed_cap(robot.max_speed) * config.horizon
    goal = np.asarray(goal, dtype=float)[:2]
    to_goal = goal - pos
    dgoal = float(np.linalg.norm(to_goal))
    pts: list[np.ndarray] = []
    kinds: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    if config.include_goal:
        g = goal if dgoal <= reach else pos + to_goal / max(dgoal, 1e-9) * reach
        pts.append(g[None])
        kinds.append(np.array([KIND_GOAL]))
        faces.append(np.array([-1]))
    if config.include_stop:
        pts.append(pos[None])
        kinds.append(np.array([KIND_STOP]))
        faces.append(np.array([-1]))
    crowd_face = None
    if triangulation is not None and triangulation.n_faces:
        crowd_face = triangulation.pedestrian_vertices_per_face == 3
        near = np.flatnonzero(crowd_face & (np.linalg.norm(triangulation.centroids - pos, axis=1) <= reach))
        if near.size:
            fp, owner = triangulation.sample_points(per_face=1 + config.face_samples, faces=near)
            keep = np.linalg.norm(fp - pos, axis=1) <= reach
            pts.append(fp[keep])
            kinds.append(np.full(int(keep.sum()), KIND_FACE))
            faces.append(owner[keep])
    if config.free_angles > 0 and config.free_radii:
        base = np.arctan2(to_goal[1], to_goal[0]) if dgoal > 1e-6 else state.theta
        ang = base + 2 * np.pi * np.arange(config.free_angles) / config.free_angles
        rad = reach * np.asarray(config.free_radii, dtype=float)
        grid = pos + np.stack([np.outer(rad, np.cos(ang)), np.outer(rad, np.sin(ang))], axis=-1).reshape(-1, 2)
        if config.lane_offsets:
            # Lanes beside the straight line to the goal, at each radius: in a corridor the polar
            # grid's other directions end in the walls at full reach.
            off = np.asarray(config.lane_offsets, dtype=float)
            off = np.concatenate([off, -off])
            along = np.array([np.cos(base), np.sin(base)])
            across = np.array([-along[1], along[0]])
            # On the same circles (within reach): distance along sqrt(r^2 - o^2), o across.
            r, o = np.broadcast_arrays(rad[:, None], off[None, :])
            fit = np.abs(o) < r
            ahead = np.sqrt(r[fit] ** 2 - o[fit] ** 2)
            lanes = pos + ahead[:, None] * along + o[fit][:, None] * across
            grid = np.vstack([grid, lanes])
        grid = np.vstack([grid, _wall_lanes(state=state, robot=robot, goal=goal, config=config, static_map=static_map)])
        if config.creep_speeds:
            grid = np.vstack([grid, _creep_targets(state=state, robot=robot, goal=goal, config=config,
                                                   static_map=static_map)])
        face_of = np.full(grid.shape[0], -1, dtype=np.int64)
        if crowd_face is not None:
            face_of = triangulation.find_face(grid)
            inside_crowd = (face_of >= 0) & crowd_face[np.maximum(face_of, 0)]
            grid, face_of = grid[~inside_crowd], face_of[~inside_crowd]
        pts.append(grid)
        kinds.append(np.full(grid.shape[0], KIND_FREE))
        faces.append(face_of)
    P = np.vstack(pts)
    kind = np.concatenate(kinds).astype(np.int64)
    face = np.concatenate(faces).astype(np.int64)
    if static_map is not None and static_map.occupied.any():
        ok = (static_map.distance(P) > robot.radius) | (kind == KIND_STOP)
        P, kind, face = P[ok], kind[ok], face[ok]
    return P, kind, face


def dedupe(cands: CandidateSet, distance: float, max_count: int) -> CandidateSet:
    """Drop candidates whose end point lies within ``distance`` m of an earlier one's (earlier =
    higher priority), keeping at most ``max_count``."""
    end = cands.xy[:, -1]
    keep: list[int] = []
    for k in range(len(cands)):
        if keep and np.min(np.linalg.norm(end[keep] - end[k], axis=1)) < distance:
            continue
        keep.append(k)
        if len(keep) >= max_count:
            break
    return cands.subset(np.asarray(keep, dtype=np.int64))


def generate_candidates(*, state: RobotState, robot: RobotModel, goal: np.ndarray, config: CandidateConfig,
                        triangulation=None, static_map: StaticMap | None = None,
                        route_aim: np.ndarray | None = None) -> CandidateSet:
    """All motion-primitive candidates of one cycle (without the previous choice). With
    ``route_aim`` (:meth:`RouteGuide.aim`), beside the targets laid out toward the goal: the aim
    and the points +-``lane_offsets`` across the line to it at its distance (kind "goal", right
    after the goal's target), and one more candidate that drives to the aim at full speed and
    stands (an aim at a corner closer than the reach would otherwise be approached at
    |aim - p| / T)."""
    targets, kind, face = candidate_targets(state=state, robot=robot, goal=goal, config=config,
                                            triangulation=triangulation, static_map=static_map)
    if route_aim is not None:
        aim = np.asarray(route_aim, dtype=float).reshape(2)
        pos = np.array([state.x, state.y])
        d_aim = float(np.linalg.norm(aim - pos))
        extra = [aim]
        if d_aim > 1e-6 and config.lane_offsets:
            across = np.array([-(aim - pos)[1], (aim - pos)[0]]) / d_aim
            off = np.asarray(config.lane_offsets, dtype=float)
            off = np.concatenate([off, -off])
            off = off[np.abs(off) < d_aim]
            ahead = np.sqrt(d_aim ** 2 - off ** 2)
            extra.append(pos + ahead[:, None] * (aim - pos) / d_aim + off[:, None] * across)
        extra = np.vstack(extra)
        if static_map is not None:
            extra = extra[static_map.distance(extra) > robot.radius]
        at = 1 if config.include_goal else 0
        targets = np.vstack([targets[:at], extra, targets[at:]])
        kind = np.concatenate([kind[:at], np.full(extra.shape[0], KIND_GOAL), kind[at:]])
        face = np.concatenate([face[:at], np.full(extra.shape[0], -1), face[at:]])
    cands = rollout_to_targets(state=state, robot=robot, targets=targets, config=config, kind=kind, face=face)
    stop = np.flatnonzero(cands.kind == KIND_STOP)
    if stop.size:
        # The stop brakes where it is: seeking its start point, a robot that is moving turns round
        # and drives back to it, into whoever follows (in a flow it then failed passive safety
        # whenever the robot moved with the stream, and only driving on with it survived).
        brake = braking_candidate(state=state, robot=robot, config=config)
        for name in ("xy", "theta", "v", "omega", "steer"):
            getattr(cands, name)[stop] = getattr(brake, name)[0]
        cands.target[stop] = brake.xy[0, -1]
    cands = dedupe(cands, config.dedupe_distance, config.max_candidates)
    quick = _wall_lanes(state=state, robot=robot, goal=goal, config=config, static_map=static_map)
    room = config.max_candidates - len(cands)
    if config.wall_lane_arrival < 1.0 and quick.shape[0] and room > 0:
        # Into the lane at the wall early, then standing there: a robot in an oncoming stream must
        # clear the lane it stands in before the next person arrives, which a primitive that
        # arrives at the horizon's end does too slowly. Same end points as the wall-lane targets,
        # so they are deduplicated among themselves only.
        arrive = np.full(quick.shape[0], config.wall_lane_arrival * config.horizon)
        fast = rollout_to_targets(state=state, robot=robot, targets=quick, config=config, arrive=arrive)
        cands = CandidateSet.concatenate([cands, dedupe(fast, config.dedupe_distance, room)])
    room = config.max_candidates - len(cands)
    if route_aim is not None and room > 0:
        vmax = config.speed_cap(robot.max_speed)
        aim = np.asarray(route_aim, dtype=float).reshape(2)
        d_aim = float(np.hypot(aim[0] - state.x, aim[1] - state.y))
        arrive = np.array([min(max(d_aim / vmax, config.dt), config.horizon)])
        fast = rollout_to_targets(state=state, robot=robot, targets=aim[None], config=config,
                                  kind=np.array([KIND_GOAL]), arrive=arrive)
        cands = CandidateSet.concatenate([cands, fast])
    return cands


def continue_trajectory(*, previous: Trajectory, state: RobotState, robot: RobotModel,
                        config: CandidateConfig) -> CandidateSet:
    """The unexecuted part of ``previous`` on this cycle's grid, from the current time on,
    translated to start at the robot's position; past its end it is continued with its last speed
    and yaw rate (so every candidate spans the same horizon)."""
    times = time_grid(config)
    t_abs = state.t + times
    pt = np.asarray(previous.t, dtype=float)
    pxy = np.asarray(previous.xy, dtype=float)
    pth = np.unwrap(np.asarray(previous.theta, dtype=float))
    pv = np.asarray(previous.v, dtype=float)
    inside = t_abs <= pt[-1]
    xy = np.stack([np.interp(t_abs, pt, pxy[:, 0]), np.interp(t_abs, pt, pxy[:, 1])], axis=1)
    th = np.interp(t_abs, pt, pth)
    v = np.interp(t_abs, pt, pv)
    if pt.size >= 2:
        w_last = (pth[-1] - pth[-2]) / max(pt[-1] - pt[-2], 1e-9)
    else:
        w_last = 0.0
    om = np.gradient(th, times) if times.size > 1 else np.zeros_like(th)
    last = int(np.flatnonzero(inside)[-1]) if inside.any() else 0
    for k in range(last + 1, times.size):
        dt = times[k] - times[k - 1]
        th[k] = th[k - 1] + w_last * dt
        v[k] = v[last]
        mid = th[k - 1] + 0.5 * w_last * dt
        xy[k] = xy[k - 1] + v[k] * dt * np.array([np.cos(mid), np.sin(mid)])
        om[k] = w_last
    xy = xy + (np.array([state.x, state.y]) - xy[0])
    steer = np.zeros_like(th)
    if robot.kinematics == "ackermann":
        steer = np.arctan(robot.wheelbase * om / np.maximum(np.abs(v), 1e-3) * np.sign(v + 1e-12))
    return CandidateSet(times=times, xy=xy[None], theta=th[None], v=v[None], omega=om[None], steer=steer[None],
                        kind=np.array([KIND_PREVIOUS]), face=np.array([-1]), target=xy[-1][None])


def braking_candidate(*, state: RobotState, robot: RobotModel, config: CandidateConfig) -> CandidateSet:
    """Full braking along the current heading and yaw rate / steering (the fallback)."""
    times = time_grid(config)
    n = times.size
    dt = config.dt
    xy = np.empty((n, 2))
    th = np.empty(n)
    v = np.empty(n)
    om = np.empty(n)
    xy[0] = (state.x, state.y)
    th[0], v[0] = state.theta, max(state.v, 0.0)
    ack = robot.kinematics == "ackermann"
    for k in range(1, n):
        v[k] = max(v[k - 1] - robot.max_decel * dt, 0.0)
        w = v[k] * np.tan(state.steer) / robot.wheelbase if ack else (state.omega if v[k] > 0 else 0.0)
        om[k] = w
        mid = th[k - 1] + 0.5 * w * dt
        xy[k] = xy[k - 1] + v[k] * dt * np.array([np.cos(mid), np.sin(mid)])
        th[k] = th[k - 1] + w * dt
    om[0] = om[1] if n > 1 else 0.0
    return CandidateSet(times=times, xy=xy[None], theta=th[None], v=v[None], omega=om[None],
                        steer=np.full((1, n), state.steer if ack else 0.0), kind=np.array([KIND_STOP]),
                        face=np.array([-1]), target=xy[-1][None])


__all__ = [
    "CandidateSet",
    "KIND_NAMES",
    "KIND_PREVIOUS",
    "KIND_GOAL",
    "KIND_STOP",
    "KIND_FACE",
    "KIND_FREE",
    "time_grid",
    "rollout_to_targets",
    "candidate_targets",
    "wall_lane_points",
    "RouteGuide",
    "route_guide",
    "generate_candidates",
    "continue_trajectory",
    "braking_candidate",
    "dedupe",
]
