r"""Does a disturbance predictor rank the true (robot-absent counterfactual) disturbance?

The data are tidy tables built by ``tests/benchmarks/disturbance_validity.py`` from forks of the
simulated crowd (:mod:`mipcli.sim.forks`), one row per unit:

- **pedestrian-instant** (``per_pedestrian``): at a planning instant :math:`t_0`, pedestrian
  :math:`i`'s true disturbance over the horizon :math:`H` (the prediction's own),

  .. math::  d_i = \frac{1}{S}\sum_{s=1}^{S} \lVert x_i^{\text{robot}}(t_0 + s\,\Delta t) - x_i^{\text{absent}}(t_0 + s\,\Delta t) \rVert \quad [\text{m}]

  (the mean over the steps both copies still hold :math:`i`), beside each predictor's value for
  the same pedestrian and robot path;
- **candidate** (``per_candidate``): every candidate path of the cycle, driven open loop against
  its own fork, with the worst and the total true disturbance (:math:`\max_i d_i`,
  :math:`\sum_i d_i`) beside each predictor's aggregate.

Statistics (all with percentile bootstrap intervals that resample whole clusters: episodes for
pooled figures, so correlated instants of one episode do not pass for independent evidence):

- :func:`spearman` pooled over pedestrian-instants, :func:`auc` of a predictor for
  :math:`d_i > 0.1` m;
- :func:`aggregate_forms` — a candidate aggregate judged against both truths: the worst
  pedestrian ranked by the sum, the total ranked by the max, or both by max + w sum (how the
  planner's ``idp.aggregate`` is chosen);
- :func:`within_instant` — per instant, Spearman :math:`\rho` across candidates, whether the
  predictor's lowest candidate is truly the least disturbing (within ``tie`` m), and the regret
  :math:`d(\arg\min \hat{d}) - \min d` (m); averaged over instants.

Baseline predictors (:func:`inverse_min_distance`, :func:`inverse_time_to_collision`) use only
the pedestrians' observed positions and velocities (constant velocity) and the robot path.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd
from scipy import stats


def fork_disturbance(with_robot: np.ndarray, absent: np.ndarray) -> np.ndarray:
    """Per-pedestrian mean displacement (m) between two forks' positions (S+1, n, 2) over steps
    1..S where both hold the pedestrian (NaN if none: the person left at once)."""
    dev = np.linalg.norm(np.asarray(with_robot)[1:] - np.asarray(absent)[1:], axis=2)
    valid = np.isfinite(dev)
    counts = valid.sum(axis=0)
    total = np.where(valid, dev, 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, total / np.maximum(counts, 1), np.nan)


def _cv_distances(ped_xy: np.ndarray, ped_v: np.ndarray, robot_xy: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(T, n) distance between each pedestrian's constant-velocity path and the robot path."""
    future = ped_xy[None, :, :] + times[:, None, None] * ped_v[None, :, :]
    return np.linalg.norm(future - robot_xy[:, None, :], axis=2)


def inverse_min_distance(ped_xy: np.ndarray, ped_v: np.ndarray, robot_xy: np.ndarray, times: np.ndarray) -> np.ndarray:
    r"""Baseline predictor :math:`1 / \min_t \lVert x_i + t v_i - r(t) \rVert` (1/m) per pedestrian,
    over ``times`` (T,) s after now with the robot at ``robot_xy`` (T, 2); distances below 0.05 m
    count as 0.05 m."""
    d = _cv_distances(np.asarray(ped_xy, float), np.asarray(ped_v, float), np.asarray(robot_xy, float), np.asarray(times, float))
    return 1.0 / np.maximum(d.min(axis=0), 0.05)


def inverse_time_to_collision(ped_xy: np.ndarray, ped_v: np.ndarray, robot_xy: np.ndarray, times: np.ndarray,
                              collision_distance: float) -> np.ndarray:
    r"""Baseline predictor :math:`1 / t_c` (1/s) per pedestrian, :math:`t_c` the first time the
    constant-velocity path comes within ``collision_distance`` m of the robot path (0 when it
    never does within the horizon; :math:`t_c \ge` the first time step)."""
    times = np.asarray(times, float)
    d = _cv_distances(np.asarray(ped_xy, float), np.asarray(ped_v, float), np.asarray(robot_xy, float), times)
    hit = d < collision_distance
    first = np.where(hit.any(axis=0), times[np.argmax(hit, axis=0)], np.inf)
    return 1.0 / np.maximum(first, max(float(times[1] - times[0]) if times.size > 1 else 0.1, 1e-3))


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rho over the finite pairs (NaN when fewer than 3 or either is constant)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return float("nan")
    return float(stats.spearmanr(x[ok], y[ok]).statistic)


def auc(score: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve of ``score`` for the boolean ``positive`` (Mann-Whitney U / n+ n-;
    ties count half; NaN when a class is empty)."""
    score, positive = np.asarray(score, float), np.asarray(positive, bool)
    ok = np.isfinite(score)
    score, positive = score[ok], positive[ok]
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = stats.rankdata(score)
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def cluster_bootstrap(frame: pd.DataFrame, statistic: Callable[[pd.DataFrame], float], *, cluster: str,
                      n: int = 1000, seed: int = 0, level: float = 0.95) -> tuple[float, float, float]:
    """(estimate, low, high): ``statistic`` of ``frame`` and its percentile interval from ``n``
    resamples of whole ``cluster`` groups with replacement (NaN resamples dropped)."""
    estimate = float(statistic(frame))
    groups = list(frame.groupby(cluster, sort=True).indices.values())
    if len(groups) < 2:
        return estimate, float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    values = []
    for _ in range(n):
        pick = rng.integers(0, len(groups), size=len(groups))
        values.append(statistic(frame.iloc[np.concatenate([groups[k] for k in pick])]))
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return estimate, float("nan"), float("nan")
    alpha = (1.0 - level) / 2.0
    return estimate, float(np.quantile(values, alpha)), float(np.quantile(values, 1.0 - alpha))


def instant_choice(truth: np.ndarray, predicted: np.ndarray, *, tie: float = 0.01) -> tuple[float, float, float]:
    """(rho, picked-best, regret m) for one instant's candidates: Spearman across candidates, 1.0
    when the predictor's lowest candidate is within ``tie`` m of the truly least disturbing one,
    and its excess true disturbance over that one."""
    truth, predicted = np.asarray(truth, float), np.asarray(predicted, float)
    ok = np.isfinite(truth) & np.isfinite(predicted)
    truth, predicted = truth[ok], predicted[ok]
    if truth.size < 2:
        return float("nan"), float("nan"), float("nan")
    low = predicted.min()
    picks = np.flatnonzero(predicted <= low + 1e-12)  # ties of the predictor: the mean of its picks
    regret = float(np.mean(truth[picks]) - truth.min())
    best = float(np.mean(truth[picks] <= truth.min() + tie))
    return spearman(predicted, truth), best, regret


def within_instant(per_candidate: pd.DataFrame, *, truth: str, predictors: list[str], instant: str = "instant",
                   tie: float = 0.01) -> pd.DataFrame:
    """One row per (instant, predictor): ``rho``, ``best`` and ``regret_m`` of :func:`instant_choice`,
    with the instant's number of candidates ``k``; the instant's other columns (episode, scenario)
    carried over."""
    keep = [c for c in ("episode", "scenario") if c in per_candidate]
    rows = []
    for key, group in per_candidate.groupby(instant, sort=True):
        meta = {c: group[c].iloc[0] for c in keep}
        for name in predictors:
            rho, best, regret = instant_choice(group[truth].to_numpy(), group[name].to_numpy(), tie=tie)
            rows.append({instant: key, **meta, "predictor": name, "k": int(group[truth].notna().sum()),
                         "rho": rho, "best": best, "regret_m": regret})
    return pd.DataFrame(rows)


def aggregate_names(predictor: str, sum_weights: tuple[float, ...] = ()) -> tuple[str, ...]:
    """The rankings :func:`aggregate_forms` adds for ``predictor``: ``{predictor}.max``,
    ``{predictor}.sum`` and ``{predictor}.max+{w}sum`` for each weight."""
    return (f"{predictor}.max", f"{predictor}.sum") + tuple(f"{predictor}.max+{w:g}sum" for w in sum_weights)


def aggregate_forms(per_candidate: pd.DataFrame, predictor: str, *, sum_weights: tuple[float, ...] = ()) -> pd.DataFrame:
    """``per_candidate`` with one ranking per aggregate of ``predictor``, each usable against
    either truth: for each name N of :func:`aggregate_names` (max_i, sum_i, max_i + w sum_i), the
    columns ``N_max`` and ``N_sum`` both hold that aggregate (m), so that :func:`within_instant`
    ranks the worst and the total truth by the same value. Needs the columns ``{predictor}_max``
    and ``{predictor}_sum``; returns a copy."""
    if any(not w >= 0 for w in sum_weights):
        raise ValueError(f"a sum weight must be >= 0, not {sum_weights!r}")
    out = per_candidate.copy()
    top, total = out[f"{predictor}_max"], out[f"{predictor}_sum"]
    values = [top, total] + [top + w * total for w in sum_weights]
    for name, value in zip(aggregate_names(predictor, sum_weights), values):
        out[f"{name}_max"] = value
        out[f"{name}_sum"] = value
    return out


__all__ = [
    "aggregate_forms",
    "aggregate_names",
    "fork_disturbance",
    "inverse_min_distance",
    "inverse_time_to_collision",
    "spearman",
    "auc",
    "cluster_bootstrap",
    "instant_choice",
    "within_instant",
]
