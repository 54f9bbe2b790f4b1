"""Collisions, distances to people, and the episode's outcome.

A collision means what :class:`mipcli.robot.RobotModel` says everywhere in the toolkit (and what
the simulator ends an episode on): a robot-pedestrian centre distance below
``collision_distance`` (radii plus safety margin), or a wall contact, a point of the footprint's
outline (``footprint_outline``) in an occupied cell of the static map. A pedestrian contact is
classified by who moved into whom (:func:`collision_fault`): the robot is at fault when its
velocity towards the person at contact exceeds a small threshold (0.1 m/s), not at fault when a
person walked into it while it stood or moved away.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mipcli.geometry import StaticMap, nearest_points_on_segments
from mipcli.metrics.episode import OutcomeRecord, PedestrianStates, RobotPath
from mipcli.metrics.timebase import robot_at_rows
from mipcli.robot import RobotModel


def pedestrian_distances(*, robot: RobotPath, pedestrians: PedestrianStates, max_gap: float = 0.5) -> np.ndarray:
    r"""(M,) centre distance :math:`\| p_j(t) - r(t) \|` (m) of every pedestrian row to the robot
    interpolated at the row's time; NaN where the robot pose is unknown (outside its time range
    or in a gap)."""
    xy, _, valid = robot_at_rows(robot=robot, pedestrians=pedestrians, max_gap=max_gap)
    dist = np.linalg.norm(pedestrians.xy - xy, axis=1)
    return np.where(valid, dist, np.nan)


def footprint_gaps(*, robot: RobotPath, pedestrians: PedestrianStates, model: RobotModel,
                   max_gap: float = 0.5) -> np.ndarray:
    r"""(M,) gap (m) between every pedestrian row's body, a disc of ``model.pedestrian_radius``, and
    the robot's footprint polygon at the row's time: :math:`d(p_j(t), F(t)) - r_{ped}`, with
    :math:`d` the distance from the centre to the polygon (negative inside it). Below 0 the bodies
    overlap; NaN where the robot pose is unknown.

    The collision test (``model.collision_distance``) is the paper's: a centre distance below the
    footprint's circumscribed radius plus the pedestrian radius plus a safety margin. Beside a
    rectangular footprint that leaves a person a hand's breadth from the robot's side, so this says
    how close a counted collision really came.
    """
    from matplotlib.path import Path as MplPath  # imported here: matplotlib's import costs every CLI start

    xy, theta, valid = robot_at_rows(robot=robot, pedestrians=pedestrians, max_gap=max_gap)
    d = pedestrians.xy - xy
    c, s = np.cos(theta), np.sin(theta)
    local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
    poly = model.footprint_array()
    edge = nearest_points_on_segments(local, np.stack([poly, np.roll(poly, -1, axis=0)], axis=1))[1]
    inside = MplPath(poly).contains_points(local)
    gap = np.where(inside, -edge, edge) - model.pedestrian_radius
    return np.where(valid, gap, np.nan)


def min_pedestrian_distance(*, robot: RobotPath, pedestrians: PedestrianStates, max_gap: float = 0.5) -> float:
    r"""Smallest robot-pedestrian centre distance over the episode, m: :math:`\min_{t, j} \| p_j(t) - r(t) \|`
    (NaN when no pedestrian was ever seen while the robot pose was known)."""
    dist = pedestrian_distances(robot=robot, pedestrians=pedestrians, max_gap=max_gap)
    finite = dist[np.isfinite(dist)]
    return float(finite.min()) if finite.size else float("nan")


FAULT_SPEED = 0.1  # m/s: robot speed towards the person above which a contact is the robot's fault


@dataclass(frozen=True, kw_only=True)
class Collision:
    """The first contact: ``time`` (s), ``kind`` ("pedestrian" or "wall"), ``pedestrian`` id (-1
    for a wall), ``distance`` (m: centre distance, or the wall's signed distance), and who moved
    into whom: ``robot_closing`` (m/s, the robot's velocity along the unit vector from its centre
    to the person's; NaN for a wall), ``pedestrian_closing`` (m/s, the person's
    velocity towards the robot's centre; NaN when unknown) and ``at_fault`` (see
    :func:`collision_fault`)."""

    time: float
    kind: str
    pedestrian: int
    distance: float
    robot_closing: float = float("nan")
    pedestrian_closing: float = float("nan")
    at_fault: bool = True


def robot_velocity_at(robot: RobotPath, t: float) -> np.ndarray:
    r"""The robot's velocity vector (2,) m/s at time ``t``: :math:`v (\cos\theta, \sin\theta)` from the
    logged signed forward speed (negative when reversing) where known, else the finite difference of the
    positions over the sample interval that ends at ``t`` (the motion that led to the contact)."""
    if len(robot) < 1:
        return np.full(2, np.nan)
    k = int(np.clip(np.searchsorted(robot.t, t, side="right") - 1, 0, len(robot) - 1))
    if np.isfinite(robot.v[k]) and np.isfinite(robot.theta[k]):
        return robot.v[k] * np.array([np.cos(robot.theta[k]), np.sin(robot.theta[k])])
    if len(robot) < 2:
        return np.full(2, np.nan)
    j = max(k, 1)
    dt = robot.t[j] - robot.t[j - 1]
    if not dt > 0:
        return np.full(2, np.nan)
    return (robot.xy[j] - robot.xy[j - 1]) / dt


def collision_fault(*, robot_velocity: np.ndarray, robot_xy: np.ndarray, person_xy: np.ndarray,
                    person_velocity: np.ndarray | None = None,
                    fault_speed: float = FAULT_SPEED) -> tuple[float, float, bool]:
    r"""Who moved into whom at a robot-pedestrian contact: (robot closing speed, pedestrian closing
    speed, at fault).

    With :math:`u = (p_j - r) / \|p_j - r\|` the unit vector from the robot's centre to the
    person's, the robot's closing speed is :math:`c_r = v_r \cdot u` and the person's
    :math:`c_j = -v_j \cdot u` (m/s; positive = moving towards the other). The robot is at fault
    when :math:`c_r >` ``fault_speed`` (it was driving into the person); otherwise (standing,
    creeping slower than the threshold, or moving away) the person walked into it. An unknown
    robot velocity counts as at fault (nothing shows that the robot stood)."""
    diff = np.asarray(person_xy, float).reshape(2) - np.asarray(robot_xy, float).reshape(2)
    norm = float(np.hypot(*diff))
    u = diff / norm if norm > 1e-9 else np.zeros(2)
    c_r = float(np.dot(np.asarray(robot_velocity, float).reshape(2), u))
    c_p = float("nan") if person_velocity is None else float(-np.dot(np.asarray(person_velocity, float).reshape(2), u))
    at_fault = not (np.isfinite(c_r) and c_r <= fault_speed)
    return c_r, c_p, at_fault


def first_collision(
    *,
    robot: RobotPath,
    model: RobotModel,
    pedestrians: PedestrianStates | None = None,
    static_map: StaticMap | None = None,
    max_gap: float = 0.5,
    fault_speed: float = FAULT_SPEED,
) -> Collision | None:
    r"""The earliest collision, or None.

    Pedestrian contact at a pedestrian frame: :math:`\| p_j(t) - r(t) \| < r_{robot} + r_{ped} + m`
    (``model.collision_distance``), classified by :func:`collision_fault` with the robot's
    velocity at that time (:func:`robot_velocity_at`). Wall contact at a robot sample: a point of
    the footprint outline at the robot's pose lies in an occupied cell (``distance`` is then the
    deepest signed distance of the outline, m, <= 0 inside the wall); a wall does not move, so a
    wall contact is always the robot's fault.
    """
    found: list[Collision] = []
    if pedestrians is not None and len(pedestrians):
        dist = pedestrian_distances(robot=robot, pedestrians=pedestrians, max_gap=max_gap)
        hit = np.flatnonzero(np.nan_to_num(dist, nan=np.inf) < model.collision_distance)
        if hit.size:
            times = pedestrians.row_t[hit]
            k = hit[int(np.argmin(times))]
            t_hit = float(pedestrians.row_t[k])
            robot_xy, _ = robot.pose_at(np.array([t_hit]))
            person_v = None if pedestrians.velocity is None else pedestrians.velocity[k]
            c_r, c_p, fault = collision_fault(robot_velocity=robot_velocity_at(robot, t_hit), robot_xy=robot_xy[0],
                                              person_xy=pedestrians.xy[k], person_velocity=person_v,
                                              fault_speed=fault_speed)
            found.append(Collision(time=t_hit, kind="pedestrian", pedestrian=int(pedestrians.ids[k]),
                                   distance=float(dist[k]), robot_closing=c_r, pedestrian_closing=c_p,
                                   at_fault=fault))
    if static_map is not None and len(robot) and static_map.occupied.any():
        outline = model.footprint_outline()
        c, s = np.cos(robot.theta)[:, None], np.sin(robot.theta)[:, None]
        world = np.stack([robot.x[:, None] + c * outline[None, :, 0] - s * outline[None, :, 1],
                          robot.y[:, None] + s * outline[None, :, 0] + c * outline[None, :, 1]], axis=-1)
        hit = np.flatnonzero(static_map.is_occupied(world).any(axis=1))
        if hit.size:
            k = int(hit[0])
            depth = float(static_map.distance(world[k]).min())
            found.append(Collision(time=float(robot.t[k]), kind="wall", pedestrian=-1, distance=depth))
    return min(found, key=lambda c: c.time) if found else None


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """How the episode ended: ``status`` goal / collision / timeout / left_area (None when it cannot be told:
    no goal and no collision), ``t_end`` (s), ``source`` "log" or "derived", and ``note``."""

    status: str | None
    t_end: float
    source: str
    note: str = ""


def classify_outcome(
    *,
    robot: RobotPath,
    goal: np.ndarray | None,
    collision: Collision | None,
    logged: OutcomeRecord | None = None,
    goal_tolerance: float = 0.5,
) -> Outcome:
    """The episode's outcome: the simulator's record when the log has one, else derived.

    Derived: the first of (goal reached: distance to the goal <= ``goal_tolerance`` m; collision);
    a run that ends with neither is a timeout (it stopped before the goal). Without a goal only a
    collision can be told; otherwise the status is None. A collision ends the episode.
    """
    t_last = float(robot.t[-1]) if len(robot) else float("nan")
    if logged is not None:
        t_end = logged.time if np.isfinite(logged.time) else t_last
        return Outcome(status=logged.status, t_end=float(t_end), source="log")
    t_goal = float("inf")
    if goal is not None and len(robot):
        near = np.flatnonzero(np.linalg.norm(robot.xy - np.asarray(goal).reshape(1, 2), axis=1) <= goal_tolerance)
        if near.size:
            t_goal = float(robot.t[near[0]])
    t_hit = collision.time if collision is not None else float("inf")
    if t_hit < float("inf") and t_hit <= t_goal:
        return Outcome(status="collision", t_end=t_hit, source="derived", note=f"{collision.kind} contact")
    if t_goal < float("inf"):
        return Outcome(status="goal", t_end=t_goal, source="derived")
    if goal is None:
        return Outcome(status=None, t_end=t_last, source="derived", note="no goal in the log")
    return Outcome(status="timeout", t_end=t_last, source="derived", note="the log ends before the goal")


__all__ = [
    "pedestrian_distances",
    "min_pedestrian_distance",
    "Collision",
    "FAULT_SPEED",
    "collision_fault",
    "robot_velocity_at",
    "first_collision",
    "Outcome",
    "classify_outcome",
]
