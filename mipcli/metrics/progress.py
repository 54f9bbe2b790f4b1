"""Progress along the route: the complete ratio, and the shortest-path distance it is measured in.

Where the episode gives a route polyline, progress is the arc length of the robot's projection on
it. Else, with a static map, distance to the goal is measured along the shortest free path on the
occupancy grid (a corridor with a bend is not a straight line); without a map it is Euclidean.
"""

from __future__ import annotations

import numpy as np

# The shortest free path lives with the map (the planner's route guide uses it too); named here as before.
from mipcli.geometry import GeodesicDistance, StaticMap


def route_progress(*, route: np.ndarray, point: np.ndarray) -> float:
    r"""Fraction of a polyline route covered at ``point``: :math:`s^*(p) / L_{route}`, where
    :math:`s^*` is the arc length of the closest point of the route to :math:`p`."""
    route = np.asarray(route, dtype=float).reshape(-1, 2)
    p = np.asarray(point, dtype=float).reshape(2)
    seg = np.diff(route, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    total = float(seg_len.sum())
    if total <= 0:
        return 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.clip(np.einsum("ij,ij->i", p - route[:-1], seg) / np.where(seg_len > 0, seg_len**2, 1.0), 0, 1)
    closest = route[:-1] + u[:, None] * seg
    k = int(np.argmin(np.linalg.norm(closest - p, axis=1)))
    covered = seg_len[:k].sum() + u[k] * seg_len[k]
    return float(covered / total)


def complete_ratio(
    *,
    start: np.ndarray,
    end: np.ndarray,
    goal: np.ndarray,
    route: np.ndarray | None = None,
    distance_to_goal=None,
    reached: bool = False,
) -> float:
    r"""Progress along the route at the end of the episode, percent.

    .. math::  CR = 100 \cdot \mathrm{clip}\left(1 - \frac{D(p_{end})}{D(p_{start})}, 0, 1\right)

    with :math:`D` the distance to the goal along the route: ``distance_to_goal`` (a callable on
    (k, 2) points, e.g. :class:`GeodesicDistance`), else the straight line. With a ``route``
    polyline, :math:`CR = 100 \cdot s^*(p_{end}) / L_{route}` instead. A run that reached the goal
    scores 100.
    """
    if reached:
        return 100.0
    if route is not None and len(route) >= 2:
        return 100.0 * float(np.clip(route_progress(route=route, point=end), 0.0, 1.0))
    pts = np.stack([np.asarray(start, dtype=float), np.asarray(end, dtype=float)])
    if distance_to_goal is not None:
        d0, d1 = distance_to_goal(pts)
    else:
        d0, d1 = np.linalg.norm(pts - np.asarray(goal, dtype=float), axis=1)
    if not np.isfinite(d0) or d0 <= 0:
        return 100.0 if d1 <= 0 else float("nan")
    return 100.0 * float(np.clip(1.0 - d1 / d0, 0.0, 1.0))


__all__ = ["GeodesicDistance", "route_progress", "complete_ratio"]
