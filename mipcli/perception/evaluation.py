"""Scoring detectors against labels: boxes at an IoU threshold (with ignore regions) and points at
a match radius. Tidy pandas results; used by the tests and the accuracy scripts in
tests/benchmarks/."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from mipcli.perception.camera import box_iou


@dataclass(kw_only=True)
class MatchCounts:
    """True positives, false positives and false negatives summed over frames.

    precision = tp / (tp + fp), recall = tp / (tp + fn) (NaN when undefined)."""

    tp: int = 0
    fp: int = 0
    fn: int = 0

    def __iadd__(self, other: "MatchCounts") -> "MatchCounts":
        self.tp += other.tp
        self.fp += other.fp
        self.fn += other.fn
        return self

    @property
    def precision(self) -> float:
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else float("nan")

    @property
    def recall(self) -> float:
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else float("nan")

    def as_dict(self) -> dict:
        return {"tp": self.tp, "fp": self.fp, "fn": self.fn, "precision": self.precision, "recall": self.recall}


def match_boxes(
    detections: np.ndarray,
    scores: np.ndarray,
    truth: np.ndarray,
    *,
    ignore: np.ndarray | None = None,
    iou_threshold: float = 0.5,
) -> MatchCounts:
    """PASCAL-style matching in one image: detections, highest score first, take the unmatched
    true box of highest IoU >= ``iou_threshold``. Detections that match no true box but overlap an
    ``ignore`` box (IoU >= threshold, or lying mostly inside it) count as neither TP nor FP."""
    det = np.asarray(detections, dtype=float).reshape(-1, 4)
    gt = np.asarray(truth, dtype=float).reshape(-1, 4)
    ign = np.empty((0, 4)) if ignore is None else np.asarray(ignore, dtype=float).reshape(-1, 4)
    order = np.lexsort((np.arange(len(det)), -np.asarray(scores, dtype=float).reshape(len(det))))
    iou = box_iou(det, gt)
    iou_ign = box_iou(det, ign)
    taken = np.zeros(len(gt), dtype=bool)
    tp = fp = 0
    for i in order:
        cand = np.where(taken, -1.0, iou[i]) if len(gt) else np.empty(0)
        j = int(np.argmax(cand)) if len(gt) else -1
        if j >= 0 and cand[j] >= iou_threshold:
            taken[j] = True
            tp += 1
        elif len(ign) and iou_ign[i].max() >= iou_threshold:
            continue
        else:
            fp += 1
    return MatchCounts(tp=tp, fp=fp, fn=int((~taken).sum()))


def match_points(
    detections: np.ndarray, truth: np.ndarray, *, radius: float, ignore: np.ndarray | None = None
) -> MatchCounts:
    """One-to-one matching of 2-D positions (m) minimising total distance (Hungarian), a pair
    counting only when closer than ``radius`` m. A detection matched to no true position that lies
    inside an ``ignore`` box (rows ``x_min, y_min, x_max, y_max``, m: someone the labels miss)
    counts as neither TP nor FP. ``truth`` None: nobody labelled."""
    det = np.asarray(detections, dtype=float).reshape(-1, 2)
    gt = np.empty((0, 2)) if truth is None else np.asarray(truth, dtype=float).reshape(-1, 2)
    ign = np.empty((0, 4)) if ignore is None else np.asarray(ignore, dtype=float).reshape(-1, 4)
    matched = np.zeros(len(det), dtype=bool)
    if len(det) and len(gt):
        d = np.hypot(det[:, None, 0] - gt[None, :, 0], det[:, None, 1] - gt[None, :, 1])
        cost = np.where(d <= radius, d, 1e6)
        rows, cols = linear_sum_assignment(cost)
        matched[rows[d[rows, cols] <= radius]] = True
    tp = int(matched.sum())
    free = det[~matched]
    inside = (
        (free[:, None, 0] >= ign[None, :, 0]) & (free[:, None, 0] <= ign[None, :, 2])
        & (free[:, None, 1] >= ign[None, :, 1]) & (free[:, None, 1] <= ign[None, :, 3])
    ).any(axis=1)
    return MatchCounts(tp=tp, fp=int((~inside).sum()), fn=len(gt) - tp)


def labels_on_structure(
    ranges: np.ndarray, angle_min: float, angle_increment: float, truth: np.ndarray, *,
    tolerance: float = 0.1, fraction: float = 0.9, beams: int = 2,
) -> np.ndarray:
    """Per labelled 2-D position (k, 2, laser frame, m): True when it lies on the room, not on a
    person: at least ``fraction`` of all the recording's scans (``ranges`` (scans, beams), m, NaN
    where invalid) read, on its bearing or up to ``beams`` beams beside it, a range within
    ``tolerance`` m of its distance. A wall or cupboard is there in (almost) every scan; a walking
    person's leg stands in one place for a stride or two."""
    t = np.asarray(truth, dtype=float).reshape(-1, 2)
    r = np.asarray(ranges, dtype=float)
    out = np.zeros(len(t), dtype=bool)
    if len(t) == 0 or r.size == 0:
        return out
    b = np.rint((np.arctan2(t[:, 1], t[:, 0]) - angle_min) / angle_increment).astype(int)
    dist = np.hypot(t[:, 0], t[:, 1])
    n_beams = r.shape[1]
    with np.errstate(invalid="ignore"):
        for i in range(len(t)):
            if b[i] < -beams or b[i] >= n_beams + beams:
                continue
            cols = r[:, max(b[i] - beams, 0): min(b[i] + beams + 1, n_beams)]
            out[i] = (np.abs(cols - dist[i]) < tolerance).any(axis=1).mean() >= fraction
    return out


def detection_counts(detections: np.ndarray, people: np.ndarray, *, points: np.ndarray, origin: np.ndarray,
                     radius: float = 0.3, max_range: float = 20.0, min_points: int = 5) -> dict[str, int]:
    """One frame of detections (k, 2) m against the true people (n, 2) m, in the world frame.

    People within ``max_range`` m (horizontal) of the sensor at ``origin`` count (``n_truth``);
    of those, the ones hit by at least ``min_points`` of the sensor's ``points`` (m, 3) more than
    0.2 m above the ground within 0.4 m are *visible* (``n_visible``). Detections within
    ``max_range`` are matched one-to-one to the visible people within ``radius`` m
    (:func:`match_points`: ``tp``, ``fp``, ``fn``); a detection within ``radius`` of an invisible
    person and of no visible one is neither TP nor FP."""
    pts = points[points[:, 2] > 0.2]
    near = np.hypot(*(people - origin).T) <= max_range
    people = people[near]
    hits = np.array([(np.hypot(*(pts[:, :2] - p).T) < 0.4).sum() for p in people], dtype=int)
    visible = hits >= min_points
    d = detections
    d = d[np.hypot(*(d - origin).T) <= max_range] if len(d) else d
    # Detections of people we do not score (too few returns) are not false alarms.
    if len(d) and (~visible).any():
        dist = np.hypot(d[:, None, 0] - people[None, ~visible, 0], d[:, None, 1] - people[None, ~visible, 1]).min(axis=1)
        near_vis = np.hypot(d[:, None, 0] - people[None, visible, 0], d[:, None, 1] - people[None, visible, 1]).min(axis=1) if visible.any() else np.full(len(d), np.inf)
        d = d[~((dist <= radius) & (near_vis > radius))]
    c = match_points(d, people[visible], radius=radius)
    return {"n_truth": int(near.sum()), "n_visible": int(visible.sum()), "tp": c.tp, "fp": c.fp, "fn": c.fn}
