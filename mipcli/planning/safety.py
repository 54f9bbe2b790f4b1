"""Passive safety and collision checks (paper, "Passive Safety Guarantee" and "Collision Checking").

- Static pre-filter: a candidate is dropped when, at some step of the horizon, the robot's centre
  is closer than ``radius + static_margin`` to a wall (signed distance of the static map).
- Passive safety: with t_s = ``safe_fraction`` * horizon (the end of the safe zone), the robot
  brakes from its state at t_s at full deceleration, v(t) = max(v(t_s) - a_max (t - t_s), 0),
  along each of ``braking_branches`` steering angles (Ackermann, over +-max_steer) or yaw rates
  (unicycle, over +-max_yaw_rate) held fixed. The candidate is passively safe when its path over
  [0, t_s] and at least one branch until standstill keep (a) the walls at the robot radius and
  (b) every pedestrian at the collision distance r_robot + r_ped + margin of the robot model:
  ``mode = "samples"``: against every NID sample at the same time step;
  ``mode = "reachable"``: against the disc |x - p_i| <= reach_speed * t (anywhere they could be);
  ``mode = "mean"``: against the constant-velocity mean (sample 0) only, the least conservative.
  As passive safety asks (the robot is at rest whenever a collision happens), a contact counts
  only while the robot moves (speed > 1e-3 m/s; for pedestrians estimated aware of the robot,
  speed > ``aware_creep_speed`` for contacts ``aware_creep_after`` s or more ahead: they can step
  round a creeping robot as round a standing one; for everyone else, speed >
  ``unaware_creep_speed`` for contacts ``unaware_creep_after`` s or more ahead: the robot
  brakes to rest from that creep long before them), the distance is closing (smaller than at the
  step before), and the first such contact (per sample) is the robot's doing: its own step heads
  toward the person, (r_t - r_{t-1}) . (p_t - r_{t-1}) > 0. A robot that has stopped, drives away
  from someone already too close, or is caught up with from behind while driving on, is not
  colliding (stopping would not avoid the last either).
- Post-check: a scored candidate collides when, within ``post_check_horizon``, it comes within the
  collision distance of a pedestrian's predicted path (:func:`path_contacts`; the planner passes the
  robot-absent PID expected paths, or with ``post_check_reference = "tid"`` the TID argmax samples,
  :func:`post_check_collisions`), with the same moving-and-closing rule (``post_check_closing``,
  default on) and, against the robot-absent paths, the same creep rule for aware people.
- Waiting exposure (:func:`oncoming_exposure`): how many oncoming people's constant-velocity
  paths sweep a candidate's end point, where the robot stands if it has to wait; a cost term
  (``PlannerConfig.w_exposure``), not a verdict.
- Creep rule (:func:`creep_limits`): toward people estimated aware, "moving" means faster than
  ``aware_creep_speed`` only for contacts at least ``aware_creep_after`` s ahead; sooner, above
  1e-3 m/s (at rest), as for everyone else. Toward the others, faster than
  ``unaware_creep_speed`` (0.2 m/s) for contacts at least ``unaware_creep_after`` (1 s) ahead
  (0: at rest always, the former rule).
"""

from __future__ import annotations

import numpy as np

from mipcli.geometry import StaticMap
from mipcli.robot import RobotModel

from mipcli.planning.candidates import CandidateSet
from mipcli.planning.config import SafetyConfig
from mipcli.planning.idp import _numba, distance
from mipcli.planning.nid import NIDSamples

if _numba is not None:

    @_numba.njit(cache=True, fastmath=True)
    def _contact_kernel(tx, ty, px, py, rx, ry, r0, moving, kk, ii, th2):  # pragma: no cover - compiled
        # tx, ty (n, T, m) samples; px, py (n,) positions now; rx, ry (P, L) robot paths; r0 (P, 2)
        out = np.zeros(kk.size, dtype=np.bool_)
        m = tx.shape[2]
        L = rx.shape[1]
        for p in range(kk.size):
            k = kk[p]
            i = ii[p]
            for y in range(m):
                dx = px[i] - r0[k, 0]
                dy = py[i] - r0[k, 1]
                prev = dx * dx + dy * dy
                ox = r0[k, 0]
                oy = r0[k, 1]
                for t in range(L):
                    dx = tx[i, t, y] - rx[k, t]
                    dy = ty[i, t, y] - ry[k, t]
                    d2 = dx * dx + dy * dy
                    # the robot's own step heads toward the person (not merely being caught up with)
                    toward = (rx[k, t] - ox) * (tx[i, t, y] - ox) + (ry[k, t] - oy) * (ty[i, t, y] - oy) > 0.0
                    if moving[k, t] and d2 < th2 and d2 < prev:
                        # the first contact decides: the robot's doing, or the person's
                        out[p] = toward
                        break
                    prev = d2
                    ox = rx[k, t]
                    oy = ry[k, t]
                if out[p]:
                    break
        return out


def _toward(path: np.ndarray, start: np.ndarray, ped: np.ndarray) -> np.ndarray:
    """Whether each robot step (``path`` (..., L, 2) after ``start`` (..., 2)) heads toward the
    person's position at its end (``ped`` (..., L, 2)): (r_t - r_{t-1}) . (p_t - r_{t-1}) > 0."""
    path, ped = np.broadcast_arrays(path, ped)
    before = np.concatenate([np.broadcast_to(start[..., None, :], path[..., :1, :].shape), path[..., :-1, :]], axis=-2)
    return ((path - before) * (ped - before)).sum(axis=-1) > 0.0


def _first_event_toward(event: np.ndarray, toward: np.ndarray) -> np.ndarray:
    """(...,) bool over the last axis (time): the first contact event is one the robot heads into."""
    first = event.argmax(axis=-1)
    return event.any(axis=-1) & np.take_along_axis(toward, first[..., None], axis=-1)[..., 0]


def closing_contacts(*, nid: NIDSamples, paths: np.ndarray, start: np.ndarray, moving: np.ndarray,
                     threshold: float) -> np.ndarray:
    """(P,) bool: robot path p (``paths`` (P, L, 2) on the samples' steps 1..L, from ``start``
    (P, 2)) comes within ``threshold`` of some NID sample while moving (``moving`` (P, L)) and
    closing in. Pairs whose mean and spread exclude contact are skipped."""
    P, L = paths.shape[0], paths.shape[1]
    out = np.zeros(P, dtype=bool)
    if P == 0 or nid.n == 0:
        return out
    L = min(L, nid.times.size)
    gap = distance(paths[:, None, :L], nid.mean[None, :, :L]) - nid.spread[None, :, :L]
    kk, ii = np.nonzero(gap.min(axis=2) < threshold)
    if kk.size == 0:
        return out
    if _numba is not None:
        tx, ty = nid.time_major_xy(np.float64)
        hit = _contact_kernel(tx, ty, nid.positions[:, 0].copy(), nid.positions[:, 1].copy(),
                              np.ascontiguousarray(paths[:, :L, 0]), np.ascontiguousarray(paths[:, :L, 1]),
                              np.ascontiguousarray(start), np.ascontiguousarray(moving[:, :L]), kk, ii,
                              float(threshold) ** 2)
    else:
        s = nid.samples[ii, :, :L]  # (Q, m, L, 2)
        d = distance(s, paths[kk][:, None, :L])
        d0 = distance(nid.positions[ii], start[kk])[:, None, None]
        prev = np.concatenate([np.broadcast_to(d0, d.shape[:2] + (1,)), d[..., :-1]], axis=-1)
        event = (d < threshold) & (d < prev) & moving[kk][:, None, :L]
        hit = _first_event_toward(event, _toward(paths[kk][:, None, :L], start[kk][:, None], s)).any(axis=1)
    np.logical_or.at(out, kk[hit], True)
    return out


def static_clear(cands: CandidateSet, static_map: StaticMap | None, robot: RobotModel, margin: float) -> np.ndarray:
    """(K,) bool: the whole candidate keeps ``robot.radius + margin`` m from every wall."""
    if static_map is None or not static_map.occupied.any() or len(cands) == 0:
        return np.ones(len(cands), dtype=bool)
    return (static_map.distance(cands.xy) > robot.radius + margin).all(axis=1)


def braking_branches(cands: CandidateSet, robot: RobotModel, config: SafetyConfig,
                     safe_index: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions (K, B, S, 2) and speeds (K, B, S) of the braking branches after the safe zone,
    S steps of dt until the fastest candidate has stopped (a stopped branch stays put)."""
    dt = float(cands.times[1] - cands.times[0]) if cands.times.size > 1 else 0.1
    K = len(cands)
    B = max(1, int(config.braking_branches))
    p0 = cands.xy[:, safe_index]
    th0 = cands.theta[:, safe_index]
    v0 = np.maximum(cands.v[:, safe_index], 0.0)
    vmax = float(v0.max(initial=0.0))
    S = max(1, int(np.ceil(vmax / robot.max_decel / dt)))
    if robot.kinematics == "ackermann":
        setting = np.linspace(-robot.max_steer, robot.max_steer, B) if B > 1 else np.zeros(1)
    else:
        setting = np.linspace(-robot.max_yaw_rate, robot.max_yaw_rate, B) if B > 1 else np.zeros(1)
    x = np.broadcast_to(p0[:, None, 0], (K, B)).copy()
    y = np.broadcast_to(p0[:, None, 1], (K, B)).copy()
    th = np.broadcast_to(th0[:, None], (K, B)).copy()
    v = np.broadcast_to(v0[:, None], (K, B)).copy()
    out = np.empty((K, B, S, 2))
    speed = np.empty((K, B, S))
    for s in range(S):
        # speed over the step: the robot still moves during the step it comes to rest in
        speed[:, :, s] = v
        v = np.maximum(v - robot.max_decel * dt, 0.0)
        if robot.kinematics == "ackermann":
            w = v * np.tan(setting)[None] / robot.wheelbase
        else:
            w = np.where(v > 0, setting[None], 0.0)
        mid = th + 0.5 * w * dt
        x = x + v * np.cos(mid) * dt
        y = y + v * np.sin(mid) * dt
        th = th + w * dt
        out[:, :, s, 0], out[:, :, s, 1] = x, y
    return out, speed


def _people(nid: NIDSamples, keep: np.ndarray) -> NIDSamples:
    """The samples of the pedestrians ``keep`` (bool (n,)) only."""
    return NIDSamples(times=nid.times, samples=nid.samples[keep], mean=nid.mean[keep], spread=nid.spread[keep],
                      positions=nid.positions[keep], velocities=nid.velocities[keep])


def passive_safe(*, cands: CandidateSet, robot: RobotModel, config: SafetyConfig, nid: NIDSamples | None,
                 static_map: StaticMap | None, aware: np.ndarray | None = None) -> np.ndarray:
    """(K,) bool: passively safe per the module docstring; ``aware`` (n,) bool marks the
    pedestrians (estimated) aware of the robot, against whom a contact counts only above
    ``config.aware_creep_speed`` (None: nobody is)."""
    K = len(cands)
    if K == 0:
        return np.zeros(0, dtype=bool)
    T = cands.times.size - 1
    ts = int(np.clip(round(config.safe_fraction * T), 1, T))
    branches, bspeed = braking_branches(cands, robot, config, ts)  # (K, B, S, 2), (K, B, S)
    B, S = branches.shape[1], branches.shape[2]
    head = cands.xy[:, 1:ts + 1]  # steps 1..ts
    # (K*B, ts+S, 2): the common safe zone followed by each branch.
    paths = np.concatenate([np.repeat(head[:, None], B, axis=1), branches], axis=2).reshape(K * B, ts + S, 2)
    head_speed = np.maximum(np.abs(cands.v[:, 0:ts]), np.abs(cands.v[:, 1:ts + 1]))
    speed = np.concatenate([np.repeat(head_speed[:, None], B, axis=1), bspeed], axis=2).reshape(K * B, ts + S)
    start = np.repeat(cands.xy[:, 0], B, axis=0)
    ok = np.ones(K * B, dtype=bool)
    if static_map is not None and static_map.occupied.any():
        ok &= (static_map.distance(paths) > robot.radius).all(axis=1)
    if nid is not None and nid.n:
        if config.mode == "mean":
            nid = NIDSamples(times=nid.times, samples=nid.samples[:, :1], mean=nid.mean, spread=np.zeros_like(nid.spread),
                             positions=nid.positions, velocities=nid.velocities)
        aware = np.zeros(nid.n, dtype=bool) if aware is None else np.asarray(aware, dtype=bool).reshape(nid.n)
        # At rest (above 1e-3 m/s counts as moving) for people who may not react; creeping (up to
        # aware_creep_speed) for people who see the robot and can step round it as round a
        # standing one (the "passive friendly" reading: docs/method.md, "Passive safety").
        # Only once they have had aware_creep_after s to step aside: a contact sooner finds them
        # where they are going now (a walker who has just noticed the robot 1 m away cannot clear it).
        dt = float(cands.times[1] - cands.times[0]) if cands.times.size > 1 else 0.1
        steps = dt * np.arange(1, ts + S + 1)
        # People who may not react: at rest, or (unaware_creep_speed > 0) creeping so slowly that a
        # contact at least unaware_creep_after s ahead leaves the replanning robot time to brake
        # to rest before it (docs/method.md, "Creeping toward people who may not react").
        # (aware_creep_speed = 0 makes the aware limit 1e-3 throughout: at rest for them.)
        groups = [(~aware, creep_limits(steps, config, aware=False)), (aware, creep_limits(steps, config))]
        for who, still in groups:
            if who.any():
                ok &= _people_clear(nid=_people(nid, who), paths=paths, start=start, moving=speed > still[None],
                                    robot=robot, config=config)
    return ok.reshape(K, B).any(axis=1)


def creep_limits(times: np.ndarray, config: SafetyConfig, *, aware: bool = True) -> np.ndarray:
    """Speed (m/s) above which the robot counts as moving at a contact with someone aware of it
    (``aware``) or not, at each of ``times`` (s from now): ``aware_creep_speed`` from
    ``aware_creep_after`` s on (``unaware_creep_speed`` from ``unaware_creep_after`` s on), at
    rest (1e-3) before. The unaware rule is Fraichard's at-rest condition under replanning: from
    speed v the robot brakes to rest in v / a_max s (0.1 s from 0.2 m/s at 2 m/s^2), so a contact
    predicted at least ``unaware_creep_after`` s ahead (several planning periods more than that)
    finds it at rest if it brakes when the contact comes closer; the cycles in between see the
    contact inside the window and keep only candidates at rest by then."""
    times = np.asarray(times, dtype=float)
    if aware:
        speed, after = config.aware_creep_speed, config.aware_creep_after
    else:
        speed, after = config.unaware_creep_speed, config.unaware_creep_after
    return np.where(times >= after - 1e-9, max(speed, 1e-3), 1e-3)


def _people_clear(*, nid: NIDSamples, paths: np.ndarray, start: np.ndarray, moving: np.ndarray, robot: RobotModel,
                  config: SafetyConfig) -> np.ndarray:
    """(P,) bool: path p makes no contact with ``nid``'s people while ``moving`` (P, L), per mode."""
    cd = robot.collision_distance
    L = paths.shape[1]
    steps = min(L, nid.times.size)
    if config.mode == "reachable":
        t = nid.times[:steps]
        d = distance(paths[:, None, :steps], nid.positions[None, :, None])
        return ~((d < cd + config.reach_speed * t[None, None]) & moving[:, None, :steps]).any(axis=(1, 2))
    ok = ~closing_contacts(nid=nid, paths=paths[:, :steps], start=start, moving=moving[:, :steps], threshold=cd)
    if L > steps:
        # Braking past the samples' horizon: hold each sample's last position.
        tail = paths[:, steps:]
        last = nid.samples[:, :, -1].reshape(-1, 2)
        d = distance(tail[:, :, None], last[None, None])
        ok &= ~((d < cd) & moving[:, steps:, None]).any(axis=(1, 2))
    return ok


def path_contacts(*, cands: CandidateSet, paths: np.ndarray, positions: np.ndarray, robot: RobotModel,
                  horizon: float, times: np.ndarray, closing_only: bool = True,
                  still: np.ndarray | None = None) -> np.ndarray:
    """(K,) bool: candidate k comes within the collision distance of pedestrian i's predicted path
    ``paths`` ((K or 1), n, L, 2 on ``times``, from ``positions`` (n, 2) now) within ``horizon`` s.
    With ``closing_only`` a contact counts only while the robot moves faster than ``still`` m/s
    ((n,) per pedestrian or (n, L) per pedestrian and step; default 1e-3 for everyone: at rest), the gap closes and the first such contact is the robot's
    doing, as in :func:`passive_safe`."""
    K = len(cands)
    n = positions.shape[0]
    if K == 0 or n == 0:
        return np.zeros(K, dtype=bool)
    steps = int(np.searchsorted(times, horizon + 1e-9))
    steps = max(1, min(steps, times.size, cands.xy.shape[1] - 1))
    ped = paths[:, :, :steps]
    rob = cands.xy[:, 1:steps + 1]
    d = distance(ped, rob[:, None])  # (K, n, steps)
    if not closing_only:
        return (d < robot.collision_distance).any(axis=(1, 2))
    d0 = distance(positions[None], cands.xy[:, None, 0])[:, :, None]  # (K, n, 1)
    prev = np.concatenate([np.broadcast_to(d0, d.shape[:2] + (1,)), d[:, :, :-1]], axis=2)
    speed = np.maximum(np.abs(cands.v[:, :steps]), np.abs(cands.v[:, 1:steps + 1]))  # (K, steps)
    if still is None:
        limit = np.full((n, steps), 1e-3)
    else:  # per pedestrian (n,) or per pedestrian and step (n, >= steps)
        limit = np.asarray(still, dtype=float)
        limit = np.broadcast_to(limit[:, None] if limit.ndim == 1 else limit[:, :steps], (n, steps))
    moving = speed[:, None, :] > np.maximum(limit, 1e-3)[None]
    event = (d < robot.collision_distance) & (d < prev) & moving
    return _first_event_toward(event, _toward(rob[:, None], cands.xy[:, None, 0], ped)).any(axis=1)


def post_check_collisions(*, cands: CandidateSet, nid: NIDSamples, argmax: np.ndarray, robot: RobotModel,
                          horizon: float, closing_only: bool = True, still: np.ndarray | None = None) -> np.ndarray:
    """(K,) bool: candidate k comes within the collision distance of some pedestrian's NID sample
    ``argmax[k, i]`` (the TID or PID argmax) within ``horizon`` s; with ``closing_only`` (default)
    a contact counts only while the robot moves (faster than ``still``, default at rest) and the
    distance is closing, as in :func:`passive_safe` (a robot standing still, or driving away from
    someone already close, is not colliding). See :func:`path_contacts`."""
    if len(cands) == 0 or nid.n == 0:
        return np.zeros(len(cands), dtype=bool)
    ped = nid.samples[np.arange(nid.n)[None, :], argmax]  # (K, n, T, 2)
    return path_contacts(cands=cands, paths=ped, positions=nid.positions, robot=robot, horizon=horizon,
                         times=nid.times, closing_only=closing_only, still=still)


def closest_approach(targets: np.ndarray, positions: np.ndarray, velocities: np.ndarray, *,
                     horizon: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """When and how close each constant-velocity path p_i + v_i t comes to each of ``targets``
    (K, 2): t*_ki = (e_k - p_i) . v_i / |v_i|^2 (s, unclamped; 0 for someone standing) and the
    miss distance |e_k - p_i - v_i clip(t*_ki, 0, ``horizon``)| (m), both (K, n)."""
    rel = np.asarray(targets, dtype=float).reshape(-1, 2)[:, None, :] - np.asarray(positions, dtype=float)[None]
    v = np.asarray(velocities, dtype=float)
    speed2 = (v * v).sum(axis=1)[None]
    t_star = np.where(speed2 > 1e-12, (rel * v[None]).sum(axis=-1) / np.maximum(speed2, 1e-12), 0.0)
    miss = np.linalg.norm(rel - v[None] * np.clip(t_star, 0.0, horizon)[..., None], axis=-1)
    return t_star, miss


def oncoming_exposure(*, ends: np.ndarray, positions: np.ndarray, velocities: np.ndarray, travel: np.ndarray,
                      radius: float, band: float, window: float, min_speed: float) -> np.ndarray:
    """(K,) people (soft count) who would walk into a robot standing at each of ``ends`` (K, 2).

    Pedestrian i (``positions``, ``velocities`` (n, 2), m and m/s) counts when it walks against the
    robot's direction of travel ``travel`` (unit (2,)), v_i . travel < -``min_speed``, and its
    constant-velocity path p_i + v_i t comes closest to the end point e within t in (0, ``window``]
    s: with t* = min((e - p_i) . v_i / |v_i|^2, window) > 0 and the miss distance
    d* = |e - p_i - v_i t*|,

        exposure_k = sum_i clip((radius + band - d*_ki) / band, 0, 1)

    (1 for a path straight through the robot, i.e. d* < ``radius`` = the collision distance,
    falling to 0 at ``band`` m beyond it). Passive safety accepts standing where someone walks into
    the robot; the simulator and the person do not, and the awareness estimate cannot tell a
    distracted walker from an aware one, so the place to wait is one the oncoming stream does not
    sweep (docs/method.md, "Progress against a flow: diagnosis", "Waiting out of the stream")."""
    ends = np.asarray(ends, dtype=float).reshape(-1, 2)
    positions = np.asarray(positions, dtype=float).reshape(-1, 2)
    velocities = np.asarray(velocities, dtype=float).reshape(-1, 2)
    out = np.zeros(ends.shape[0])
    if ends.shape[0] == 0 or positions.shape[0] == 0:
        return out
    ok = np.isfinite(velocities).all(axis=1) & np.isfinite(positions).all(axis=1)
    ok &= velocities @ np.asarray(travel, dtype=float).reshape(2) < -min_speed
    if not ok.any():
        return out
    t_star, miss = closest_approach(ends, positions[ok], velocities[ok], horizon=window)
    share = np.clip((radius + band - miss) / max(band, 1e-9), 0.0, 1.0)
    return np.where(t_star > 0.0, share, 0.0).sum(axis=1)


def oncoming_stream(*, position: np.ndarray, positions: np.ndarray, velocities: np.ndarray, travel: np.ndarray,
                    radius: float, min_speed: float, min_people: int) -> bool:
    """Whether the robot at ``position`` faces a stream: at least ``min_people`` people within
    ``radius`` m ahead of it (a positive component along ``travel``, the unit direction of travel)
    walk against that direction faster than ``min_speed`` m/s, v_i . travel < -min_speed."""
    positions = np.asarray(positions, dtype=float).reshape(-1, 2)
    velocities = np.asarray(velocities, dtype=float).reshape(-1, 2)
    if positions.shape[0] < max(min_people, 1):
        return False
    travel = np.asarray(travel, dtype=float).reshape(2)
    rel = positions - np.asarray(position, dtype=float).reshape(1, 2)
    ok = np.isfinite(rel).all(axis=1) & np.isfinite(velocities).all(axis=1)
    ahead = ok & (rel @ travel > 0.0) & (np.linalg.norm(rel, axis=1) <= radius)
    against = ahead & (np.where(ok[:, None], velocities, 0.0) @ travel < -min_speed)
    return int(against.sum()) >= min_people


def wall_side(points: np.ndarray, static_map, *, travel: np.ndarray, ridge: float = 0.2) -> np.ndarray:
    """(P,) on which side of the direction of ``travel`` (unit (2,)) the nearest wall of
    ``static_map`` lies from each of ``points`` (P, 2): +1 left, -1 right, 0 where it cannot be
    told (no wall, or on the ridge between two walls, where the distance's gradient has less than
    ``ridge`` across the travel)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if static_map is None or not static_map.occupied.any() or pts.size == 0:
        return np.zeros(pts.shape[0])
    travel = np.asarray(travel, dtype=float).reshape(2)
    left = np.array([-travel[1], travel[0]])
    toward_wall = -(static_map.gradient(pts) @ left)  # the gradient points away from the wall
    return np.where(np.abs(toward_wall) > ridge, np.sign(toward_wall), 0.0)


def wall_offset(xy: np.ndarray, static_map, *, lane: float, reach: float, side: float = 0.0,
                travel: np.ndarray | None = None) -> np.ndarray:
    """(K,) mean over each trajectory of ``xy`` (K, S, 2) of how far it keeps beyond the lane at
    the wall: the mean of clip(d_wall(p) - ``lane``, 0, ``reach`` - ``lane``) (m), d_wall the
    distance to the nearest wall of ``static_map``. Saturated at ``reach``, so in open space every
    trajectory costs the same and only the last ``reach`` m to a wall tell them apart; zeros
    without a map or walls. With ``side`` = +1 / -1 only the walls left / right of ``travel``
    count: a point whose nearest wall is not on that side costs the saturation."""
    xy = np.asarray(xy, dtype=float)
    K = xy.shape[0]
    if static_map is None or not static_map.occupied.any() or xy.size == 0:
        return np.zeros(K)
    flat = xy.reshape(-1, 2)
    top = max(reach - lane, 0.0)
    excess = np.clip(static_map.distance(flat) - lane, 0.0, top)
    if side:
        if travel is None:
            raise ValueError("a side needs the direction of travel")
        excess = np.where(wall_side(flat, static_map, travel=travel) == np.sign(side), excess, top)
    return excess.reshape(K, -1).mean(axis=1)


__all__ = ["static_clear", "closest_approach", "oncoming_exposure", "oncoming_stream", "wall_offset", "wall_side", "passive_safe", "braking_branches", "closing_contacts", "post_check_collisions",
           "path_contacts", "creep_limits"]
