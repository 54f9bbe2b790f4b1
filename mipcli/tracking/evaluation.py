"""Tracker evaluation on ground-truth trajectories: noisy detections at stated rates, the tracker
run over them, and MOT metrics of the result (docs/perception.md, "Tracking").

The detection model turns each ground-truth position into a detection with probability
``1 - miss_rate``, displaced by isotropic Gaussian noise of ``position_std`` m per axis, and adds a
Poisson number (mean ``false_alarms_per_frame``) of false alarms uniformly over the scene's
bounding box, grown by ``margin`` m. Every random draw comes from one ``numpy`` Generator seeded
with ``seed``, so a run is reproducible.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from mipcli.timing import pair_nearest
from mipcli.tracking.metrics import mot_metrics, split_by_frame
from mipcli.tracking.tracker import Tracker, TrackerConfig


@dataclass(kw_only=True)
class DetectionNoise:
    """Error rates of the synthetic detector: ``position_std`` m per axis, ``miss_rate`` (fraction
    of people not detected per frame), ``false_alarms_per_frame`` (Poisson mean), ``margin`` m
    added around the scene's bounding box where false alarms fall."""

    position_std: float = 0.1
    miss_rate: float = 0.1
    false_alarms_per_frame: float = 1.0
    margin: float = 1.0


def noisy_detections(truth: pd.DataFrame, *, noise: DetectionNoise, seed: int = 0) -> pd.DataFrame:
    """Detections from a ground-truth trajectory table (columns ``id``, ``frame``, ``t_s`` (s),
    ``x_m``, ``y_m`` (m), as :func:`mipcli.trajectories.read_trajectories` returns).

    Returns columns ``frame``, ``t_s``, ``x_m``, ``y_m``, ``truth_id`` (-1 for false alarms), sorted
    by frame.
    """
    rng = np.random.default_rng(seed)
    gt = truth.sort_values(["frame", "id"], kind="stable")
    keep = rng.random(len(gt)) >= noise.miss_rate
    xy = gt[["x_m", "y_m"]].to_numpy(float) + rng.normal(0.0, noise.position_std, size=(len(gt), 2))
    real = pd.DataFrame({
        "frame": gt["frame"].to_numpy()[keep],
        "t_s": gt["t_s"].to_numpy(float)[keep],
        "x_m": xy[keep, 0],
        "y_m": xy[keep, 1],
        "truth_id": gt["id"].to_numpy(np.int64)[keep],
    })
    frames = gt.groupby("frame", sort=True)["t_s"].first()
    counts = rng.poisson(noise.false_alarms_per_frame, size=len(frames))
    lo = gt[["x_m", "y_m"]].min().to_numpy(float) - noise.margin
    hi = gt[["x_m", "y_m"]].max().to_numpy(float) + noise.margin
    fa_xy = rng.uniform(lo, hi, size=(int(counts.sum()), 2))
    false = pd.DataFrame({
        "frame": np.repeat(frames.index.to_numpy(), counts),
        "t_s": np.repeat(frames.to_numpy(float), counts),
        "x_m": fa_xy[:, 0],
        "y_m": fa_xy[:, 1],
        "truth_id": np.full(int(counts.sum()), -1, dtype=np.int64),
    })
    out = pd.concat([real, false], ignore_index=True)
    return out.sort_values(["frame", "truth_id"], kind="stable").reset_index(drop=True)


def run_tracker(detections: pd.DataFrame, *, frames: pd.Series, config: TrackerConfig | None = None) -> pd.DataFrame:
    """Track ``detections`` (``frame``, ``x_m``, ``y_m``) over every frame of ``frames`` (a Series of
    times in s indexed by frame, in time order). Returns the reported tracks as a trajectory table
    ``id``, ``frame``, ``t_s``, ``x_m``, ``y_m``, ``vx_mps``, ``vy_mps``."""
    tracker = Tracker(config)
    groups = split_by_frame(detections.assign(id=0))
    empty = np.empty((0, 2))
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("id", "frame", "t_s", "x_m", "y_m", "vx_mps", "vy_mps")}
    for frame, time in frames.items():
        c = tracker.step(time=float(time), positions=groups.get(frame, (None, empty))[1]).crowd
        n = len(c)
        for key, value in (("id", c.ids), ("frame", np.full(n, frame)), ("t_s", np.full(n, float(time))),
                           ("x_m", c.positions[:, 0]), ("y_m", c.positions[:, 1]),
                           ("vx_mps", c.velocities[:, 0]), ("vy_mps", c.velocities[:, 1])):
            cols[key].append(value)
    return pd.DataFrame({k: np.concatenate(v) if v else np.empty(0) for k, v in cols.items()})


def evaluate_tracker(
    truth: pd.DataFrame,
    *,
    noise: DetectionNoise,
    config: TrackerConfig | None = None,
    match_distance: float = 0.5,
    seed: int = 0,
) -> pd.DataFrame:
    """One-row DataFrame: the MOT metrics (:func:`~mipcli.tracking.metrics.mot_metrics`) of the
    tracker on noisy detections of ``truth`` (``id``, ``frame``, ``t_s``, ``x_m``, ``y_m``), with the
    noise rates as extra columns."""
    detections = noisy_detections(truth, noise=noise, seed=seed)
    frames = truth.groupby("frame", sort=True)["t_s"].first()
    tracks = run_tracker(detections, frames=frames, config=config)
    row = mot_metrics(truth=truth, tracks=tracks, match_distance=match_distance)
    row.insert(0, "position_std", noise.position_std)
    row.insert(1, "miss_rate", noise.miss_rate)
    row.insert(2, "false_alarms_per_frame", noise.false_alarms_per_frame)
    row["seed"] = seed
    return row


def score_tracks(
    tracks: pd.DataFrame, truth: pd.DataFrame, *, match_distance: float = 0.5, time_tolerance: float = 0.05,
    region: Callable[[np.ndarray], np.ndarray] | None = None, frame_times: pd.Series | None = None,
) -> pd.DataFrame:
    """MOT metrics (:func:`mipcli.tracking.mot_metrics`) of a tracks table against a truth table
    sampled at other times: each tracks frame is paired with the truth frame nearest in time
    (within ``time_tolerance`` s, :func:`mipcli.timing.pair_nearest`); unpaired tracks frames are
    left out. ``region`` (xy (n, 2) -> bool (n,)), when given, keeps only the ground truth a sensor
    can see (e.g. within the detector's range), so people it never saw do not count as misses.
    ``frame_times`` (time per tracks frame) includes frames without any track, which the table
    cannot show (default: the frames of ``tracks``)."""
    t_truth = truth.groupby("frame", sort=True)["t_s"].first()
    if frame_times is not None:
        t_tracks = frame_times.sort_index()
    else:
        t_tracks = tracks.groupby("frame", sort=True)["t_s"].first() if len(tracks) else pd.Series(dtype=float)
    # The frames to score are the tracker's output instants (one per detection message).
    pair = pair_nearest(t_tracks.to_numpy(float), t_truth.to_numpy(float), tolerance=time_tolerance)
    mapping = {f: int(t_truth.index[j]) for f, j in zip(t_tracks.index.tolist(), pair.tolist()) if j >= 0}
    hyp = tracks[tracks["frame"].isin(list(mapping))].assign(frame=lambda d: d["frame"].map(mapping))
    gt = truth[truth["frame"].isin(set(mapping.values()))]
    if region is not None and len(gt):
        gt = gt[np.asarray(region(gt[["x_m", "y_m"]].to_numpy(float)), dtype=bool)]
    return mot_metrics(truth=gt, tracks=hyp, match_distance=match_distance)


def rows_within_range(table: pd.DataFrame, robot_at: Callable[[float], np.ndarray | None], *,
                      max_range: float) -> pd.DataFrame:
    """The rows of a trajectory table (``t_s``, ``x_m``, ``y_m``) within ``max_range`` m of the
    robot, whose position (m) at time t (s) is ``robot_at(t)`` (None where unknown: those rows
    are dropped): what a sensor of that range could see."""
    keep = np.zeros(len(table), dtype=bool)
    xy = table[["x_m", "y_m"]].to_numpy(float)
    times = table["t_s"].to_numpy(float)
    for t in np.unique(times):
        rows = np.flatnonzero(times == t)
        robot = robot_at(float(t))
        if robot is None:
            continue
        keep[rows] = np.hypot(*(xy[rows] - robot).T) <= max_range
    return table[keep]
