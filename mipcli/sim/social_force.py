"""The pedestrians' social-force model, in the form PedSim (libpedsim) uses.

Each pedestrian i with position p_i (m), velocity v_i (m/s), desired speed v0_i and desired direction
e0_i (towards its current waypoint) feels, per unit mass (m/s^2),

    a_i = k_d * (v0_i e0_i - v_i) / tau                          (desired force)
        + k_s * sum_j f_ij                                        (Moussaid et al. 2009 interaction)
        + k_o * exp(-(d_iw - r_o) / sigma_o) n_iw                 (nearest wall, PedSim)
        + [aware_i] * f_ir                                        (robot, only while aware)
        + k_g * (c_g - p_i) * [|c_g - p_i| > d_g]                 (group cohesion)

with the Moussaid interaction, e_ij = (p_j - p_i) / |p_j - p_i|, D_ij = lambda (v_i - v_j) + e_ij,
t_ij = D_ij / |D_ij|, B = gamma |D_ij|, theta the signed angle from t_ij to e_ij and n_ij the left
normal of t_ij:

    f_ij = -exp(-|p_j - p_i| / B - (n' B theta)^2) t_ij - sign(theta) exp(-|p_j - p_i| / B - (n B theta)^2) n_ij

PedSim's defaults: lambda 2.0, gamma 0.35, n 2, n' 3, tau 0.5 s, k_d 1, k_s 2.1, k_o 10,
sigma_o 0.8 m, r_o 0.35 m. Velocities are integrated explicitly, v <- v + a dt, capped at the
pedestrian's v_max = v0, then p <- p + v dt (PedSim's ``Tagent::move``).

Interactions are cut off at ``neighbour_cutoff`` (10 m, PedSim's neighbourhood), and a pair is skipped
when its force is provably below ``force_tolerance``: both terms are at most exp(-d/B), so
k_s |f_ij| <= sqrt(2) k_s exp(-d/B) < tolerance once d > B ln(sqrt(2) k_s / tolerance) (about 7.9 B
at the defaults: 2.7 m for people walking together, B = 0.35 m, the full 10 m for head-on
counterflow, B = 2.2 m). Pairs
come from a k-d tree and are summed in a canonical order (by row, then neighbour row) so that a
pedestrian's force does not depend on how the tree happened to order its neighbours: two runs
that differ only far away give bit-identical forces here. The interaction is antisymmetric
(f_ji = -f_ij), so each pair is evaluated once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from mipcli.geometry import nearest_points_on_segments
from mipcli.sim._kernels import HAVE_NUMBA, cell_pair_sums, nearest_segments

_EPS = 1e-9


@dataclass(frozen=True, kw_only=True)
class SocialForceParams:
    """Parameters of the pedestrian model (PedSim's defaults; SI units)."""

    lambda_importance: float = 2.0  # weight of the velocity difference in D_ij
    gamma: float = 0.35  # B = gamma |D_ij|
    n: float = 2.0  # angular interaction exponent (sideways term)
    n_prime: float = 3.0  # angular interaction exponent (deceleration term)
    relaxation_time: float = 0.5  # tau, s
    factor_desired: float = 1.0
    factor_social: float = 2.1
    factor_obstacle: float = 10.0
    obstacle_sigma: float = 0.1  # m (libpedsim: 0.8, which squeezes a 3 m corridor into one file)
    obstacle_radius: float = 0.2  # r_o, m, used by the wall force only (PedSim-ROS: 0.35, which shuts a 0.5 m door)
    neighbour_cutoff: float = 10.0  # m; pairs farther apart do not interact (PedSim's neighbourhood)
    force_tolerance: float = 1e-3  # m/s^2; pairs whose force is provably below this are skipped
    body_factor: float = 10.0  # m/s^2; body contact between pedestrians, k_b exp(-(d - 2 r) / sigma_b); 0 = PedSim
    body_sigma: float = 0.08  # m
    body_radius: float | None = None  # m, r; None = RobotModel.pedestrian_radius (0.25 m when unknown)
    factor_robot: float = 3.0  # amplitude of the robot's repulsion on aware pedestrians, m/s^2
    robot_sigma: float = 0.5  # m, range of the robot's repulsion
    contact_factor: float = 10.0  # m/s^2, obstacle-like push of the robot on everyone, aware or not
    contact_sigma: float = 0.2  # m, range of it beyond touching (pedestrian + robot radius)
    parked_factor: float = 10.0  # m/s^2, repulsion of the parked robot during the warm-up (on everyone)
    parked_sigma: float = 0.2  # m
    parked_clearance: float = 0.3  # m kept beyond the robot-pedestrian collision distance
    parked_path: float = 2.0  # m of the robot's path ahead of its start kept as clear as its disc (warm-up)
    factor_group: float = 1.0  # group cohesion gain, 1/s^2
    group_distance: float = 0.8  # m, members farther than this from their group's centre are pulled back
    wall_clearance: float = 0.05  # m; a step ending closer to a wall than this (or through it) is undone

    def __post_init__(self) -> None:
        for name in ("gamma", "relaxation_time", "obstacle_sigma", "robot_sigma", "neighbour_cutoff"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive")


def neighbour_pairs(positions: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Undirected pairs (i, j), i < j, with |p_i - p_j| <= cutoff, sorted by (i, j)."""
    n = positions.shape[0]
    if n < 2:
        empty = np.empty(0, dtype=np.intp)
        return empty, empty
    pairs = cKDTree(positions).query_pairs(cutoff, output_type="ndarray")
    if pairs.size == 0:
        empty = np.empty(0, dtype=np.intp)
        return empty, empty
    key = pairs[:, 0].astype(np.int64) * n + pairs[:, 1]
    key.sort()
    return key // n, key % n


def moussaid_force(
    *,
    diff: np.ndarray,
    dist: np.ndarray,
    rel_velocity: np.ndarray,
    params: SocialForceParams,
) -> np.ndarray:
    """Moussaid interaction force on i from j (per unit mass, before ``factor_social``).

    ``diff`` (m, 2) = p_j - p_i, ``dist`` (m,) its norm, ``rel_velocity`` (m, 2) = v_i - v_j.
    """
    e = diff / np.maximum(dist, _EPS)[:, None]
    d = params.lambda_importance * rel_velocity + e
    d_len = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
    d_len = np.maximum(d_len, _EPS)
    t = d / d_len[:, None]
    cross = t[:, 0] * e[:, 1] - t[:, 1] * e[:, 0]
    dot = t[:, 0] * e[:, 0] + t[:, 1] * e[:, 1]
    theta = np.arctan2(cross, dot)
    b = params.gamma * d_len
    base = -dist / b
    bt = b * theta
    f_vel = -np.exp(base - (params.n_prime * bt) ** 2)
    f_ang = -np.where(theta >= 0.0, 1.0, -1.0) * np.exp(base - (params.n * bt) ** 2)
    fx = f_vel * t[:, 0] - f_ang * t[:, 1]
    fy = f_vel * t[:, 1] + f_ang * t[:, 0]
    return np.stack([fx, fy], axis=1)


def interaction_forces(
    *, positions: np.ndarray, velocities: np.ndarray, params: SocialForceParams
) -> np.ndarray:
    """Sum over neighbours of the Moussaid force, (n, 2) m/s^2 (``factor_social`` applied).

    The form is antisymmetric: swapping i and j negates e_ij and D_ij, hence t_ij and n_ij, and keeps
    B and theta, so f_ji = -f_ij. Each pair is evaluated once and added to i and subtracted from j,
    in a compiled loop over a cell list (:func:`mipcli.sim._kernels.cell_pair_sums`);
    :func:`interaction_forces_numpy` is the same sum with a k-d tree and numpy.
    """
    n = positions.shape[0]
    if n < 2:
        return np.zeros((n, 2))
    if not HAVE_NUMBA:  # pragma: no cover
        return interaction_forces_numpy(positions=positions, velocities=velocities, params=params)
    pos = np.ascontiguousarray(positions, dtype=float)
    vel = np.ascontiguousarray(velocities, dtype=float)
    out = np.zeros((n, 4))
    body = np.array([params.body_factor, params.body_sigma, 2.0 * _body_radius(params)])
    cell_pair_sums(
        pos, vel, float(params.neighbour_cutoff), skip_ratio(params), params.lambda_importance, params.gamma,
        params.n, params.n_prime, body, out,
    )
    return params.factor_social * out[:, :2] + out[:, 2:]


def _body_radius(params: SocialForceParams) -> float:
    return 0.25 if params.body_radius is None else float(params.body_radius)


def skip_ratio(params: SocialForceParams) -> float:
    """ln(sqrt(2) k_s / tolerance): a pair with |p_j - p_i| > this * B has |k_s f_ij| below the tolerance."""
    return math.log(math.sqrt(2.0) * params.factor_social / params.force_tolerance)


def interaction_forces_numpy(
    *, positions: np.ndarray, velocities: np.ndarray, params: SocialForceParams
) -> np.ndarray:
    """The same sum as :func:`interaction_forces` with numpy's vector operations (the reference)."""
    n = positions.shape[0]
    out = np.zeros((n, 2))
    i, j = neighbour_pairs(positions, params.neighbour_cutoff)
    if i.size == 0:
        return out
    diff = positions[j] - positions[i]
    dist = np.sqrt(diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1])
    rel = velocities[i] - velocities[j]
    e = diff / np.maximum(dist, _EPS)[:, None]
    b = params.gamma * np.maximum(np.hypot(*(params.lambda_importance * rel + e).T), _EPS)
    keep = dist <= skip_ratio(params) * b
    i, j, diff, dist, rel = i[keep], j[keep], diff[keep], dist[keep], rel[keep]
    f = params.factor_social * moussaid_force(diff=diff, dist=dist, rel_velocity=rel, params=params)
    if params.body_factor > 0:
        i_all, j_all = neighbour_pairs(positions, params.neighbour_cutoff)
        d_all = np.hypot(*(positions[j_all] - positions[i_all]).T)
        r2 = 2.0 * _body_radius(params)
        touch = d_all < r2 + 8.0 * params.body_sigma
        bi, bj, bd = i_all[touch], j_all[touch], d_all[touch]
        e_b = (positions[bj] - positions[bi]) / np.maximum(bd, _EPS)[:, None]
        push = -(params.body_factor * np.exp(-(bd - r2) / params.body_sigma))[:, None] * e_b
        for c in range(2):
            out[:, c] += np.bincount(bi, weights=push[:, c], minlength=n) - np.bincount(bj, weights=push[:, c], minlength=n)
    for c in range(2):
        out[:, c] += np.bincount(i, weights=f[:, c], minlength=n) - np.bincount(j, weights=f[:, c], minlength=n)
    return out


# The numpy reference lives in mipcli.geometry (the score's footprint gap uses it too).
nearest_segment_points_numpy = nearest_points_on_segments


def nearest_segment_points(points: np.ndarray, segments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each point, the nearest point on any segment and its distance: ((n, 2), (n,)).

    ``segments`` is (s, 2, 2); with no segments the distances are infinite.
    """
    n = points.shape[0]
    if segments.shape[0] == 0 or n == 0:
        return np.zeros((n, 2)), np.full(n, np.inf)
    if not HAVE_NUMBA:  # pragma: no cover
        return nearest_segment_points_numpy(points, segments)
    closest = np.empty((n, 2))
    dist = np.empty(n)
    nearest_segments(np.ascontiguousarray(points, dtype=float), np.ascontiguousarray(segments, dtype=float), closest, dist)
    return closest, dist


def obstacle_forces(
    *,
    positions: np.ndarray,
    segments: np.ndarray,
    params: SocialForceParams,
    nearest: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """PedSim's wall force from the nearest wall point, (n, 2) m/s^2 (``factor_obstacle`` applied).

    ``nearest`` = :func:`nearest_segment_points` of ``positions`` when the caller has it already.
    """
    closest, dist = nearest_segment_points(positions, segments) if nearest is None else nearest
    if not np.isfinite(dist).any():
        return np.zeros_like(positions)
    away = (positions - closest) / np.maximum(dist, _EPS)[:, None]
    amount = np.exp(-(dist - params.obstacle_radius) / params.obstacle_sigma)
    amount = np.where(np.isfinite(dist), amount, 0.0)
    return params.factor_obstacle * amount[:, None] * away


def desired_forces(
    *,
    positions: np.ndarray,
    velocities: np.ndarray,
    targets: np.ndarray,
    desired_speeds: np.ndarray,
    params: SocialForceParams,
) -> np.ndarray:
    """k_d (v0 e0 - v) / tau towards ``targets``, (n, 2) m/s^2."""
    to_target = targets - positions
    dist = np.sqrt(to_target[:, 0] * to_target[:, 0] + to_target[:, 1] * to_target[:, 1])
    e0 = to_target / np.maximum(dist, _EPS)[:, None]
    return params.factor_desired * (desired_speeds[:, None] * e0 - velocities) / params.relaxation_time


def robot_forces(
    *,
    positions: np.ndarray,
    velocities: np.ndarray,
    robot_xy: np.ndarray,
    robot_velocity: np.ndarray,
    robot_radius: float,
    pedestrian_radius: float,
    params: SocialForceParams,
    parked_clearance: float | None = None,
    parked_heading: float | None = None,
) -> np.ndarray:
    """Force of the robot on each pedestrian, (n, 2) m/s^2 (the caller masks unaware ones).

    The robot is a Moussaid interaction partner whose centre distance is reduced by how much wider
    than a pedestrian it is, plus PedSim-ROS's robot repulsion
    k_r exp(-(|p_i - p_r| - r_i - r_r) / sigma_r) (p_i - p_r) / |p_i - p_r|.
    A parked robot (``parked_clearance`` = the collision distance, m) instead repels like a wall:
    k_p exp(-(d_i - parked_clearance - c_p) / sigma_p), so that nobody stands in contact with it
    when the episode starts; d_i is the distance to the robot's centre or, with ``parked_heading``
    (rad), to the segment from the centre to ``params.parked_path`` metres ahead along it, so that
    nobody walking at the standing robot is already within reach of it at t = 0 either.
    """
    n = positions.shape[0]
    if n == 0:
        return np.zeros((0, 2))
    diff = np.asarray(robot_xy, float)[None, :] - positions
    dist = np.sqrt(diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1])
    away = -diff / np.maximum(dist, _EPS)[:, None]
    if parked_clearance is not None:
        if parked_heading is not None and params.parked_path > 0:
            axis = np.array([math.cos(parked_heading), math.sin(parked_heading)])
            along = np.clip(-(diff @ axis), 0.0, params.parked_path)
            diff = np.asarray(robot_xy, float)[None, :] + along[:, None] * axis[None, :] - positions
            dist = np.sqrt(diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1])
            away = -diff / np.maximum(dist, _EPS)[:, None]
        gap = dist - parked_clearance - params.parked_clearance
        return params.parked_factor * np.exp(-gap / params.parked_sigma)[:, None] * away
    eff = np.maximum(dist - max(robot_radius - pedestrian_radius, 0.0), 0.05)
    social = moussaid_force(
        diff=diff, dist=eff, rel_velocity=velocities - np.asarray(robot_velocity, float)[None, :], params=params
    )
    gap = dist - pedestrian_radius - robot_radius
    repulsion = params.factor_robot * np.exp(-gap / params.robot_sigma)[:, None] * away
    return params.factor_social * social + repulsion


def contact_forces(
    *, positions: np.ndarray, robot_xy: np.ndarray, robot_radius: float, pedestrian_radius: float, params: SocialForceParams
) -> np.ndarray:
    """Body contact with the robot, felt by everyone (unaware pedestrians do not anticipate the robot
    but do not walk through it either): k_c exp(-(d - r_i - r_r) / sigma_c) away from the robot, (n, 2)."""
    if positions.shape[0] == 0 or params.contact_factor == 0:
        return np.zeros_like(positions)
    away = positions - np.asarray(robot_xy, float)[None, :]
    dist = np.sqrt((away * away).sum(axis=1))
    gap = dist - pedestrian_radius - robot_radius
    amount = params.contact_factor * np.exp(-np.maximum(gap, -1.0) / params.contact_sigma)
    return (amount / np.maximum(dist, _EPS))[:, None] * away


def group_forces(*, positions: np.ndarray, groups: np.ndarray, params: SocialForceParams) -> np.ndarray:
    """Cohesion towards the centre of each pedestrian's group (group -1 = alone), (n, 2) m/s^2."""
    n = positions.shape[0]
    out = np.zeros((n, 2))
    member = groups >= 0
    if params.factor_group == 0 or member.sum() < 2:
        return out
    g = groups[member]
    uniq, inv, counts = np.unique(g, return_inverse=True, return_counts=True)
    cx = np.bincount(inv, weights=positions[member, 0]) / counts
    cy = np.bincount(inv, weights=positions[member, 1]) / counts
    to_c = np.stack([cx[inv], cy[inv]], axis=1) - positions[member]
    far = (np.sqrt((to_c * to_c).sum(axis=1)) > params.group_distance) & (counts[inv] > 1)
    out[member] = np.where(far[:, None], params.factor_group * to_c, 0.0)
    return out


def segments_crossed(start: np.ndarray, end: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(n,) bool: whether the step start[i] -> end[i] crosses any wall segment."""
    n = start.shape[0]
    if segments.shape[0] == 0 or n == 0:
        return np.zeros(n, dtype=bool)
    p = start[:, None, :]
    r = (end - start)[:, None, :]
    q = segments[None, :, 0, :]
    s = (segments[:, 1, :] - segments[:, 0, :])[None]
    rxs = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
    qp = q - p
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[..., 1] - qp[..., 1] * s[..., 0]) / rxs
        u = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / rxs
    hit = (np.abs(rxs) > _EPS) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    return hit.any(axis=1)
