"""Scoring head-orientation classes against labels, and judged awareness against a simulator's
truth (docs/perception.md, "Gaze and awareness")."""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from mipcli.awareness.faces import HEAD_CLASSES
from mipcli.timing import pair_nearest


def head_class_confusion(*, truth: Sequence[str], predicted: Sequence[str]) -> pd.DataFrame:
    """Confusion table: rows the labelled class, columns the predicted one (every class of
    :data:`~mipcli.awareness.faces.HEAD_CLASSES`), counts."""
    if len(truth) != len(predicted):
        raise ValueError(f"{len(truth)} labels but {len(predicted)} predictions")
    table = pd.crosstab(pd.Categorical(list(truth), categories=HEAD_CLASSES),
                        pd.Categorical(list(predicted), categories=HEAD_CLASSES), dropna=False)
    table.index.name, table.columns.name = "label", "predicted"
    return table


def head_class_accuracy(*, truth: Sequence[str], predicted: Sequence[str]) -> float:
    """Fraction of people whose predicted class equals the label (NaN for no people)."""
    if len(truth) != len(predicted):
        raise ValueError(f"{len(truth)} labels but {len(predicted)} predictions")
    if not len(truth):
        return float("nan")
    return sum(a == b for a, b in zip(truth, predicted)) / len(truth)


def score_awareness(
    awareness: pd.DataFrame, tracks: pd.DataFrame, truth: pd.DataFrame, *,
    match_distance: float = 0.5, time_tolerance: float = 0.05,
) -> pd.DataFrame:
    """Judged awareness against the truth, per evidence kind and overall.

    Each (time, track) of ``awareness`` gets the track's position from ``tracks`` (same stamps),
    the truth frame nearest in time (within ``time_tolerance`` s), and the true person paired with
    it by a minimum-distance assignment within ``match_distance`` m (unpaired tracks are left out).
    Rows: ``evidence`` (body, head, both, none, all), ``n``, ``accuracy`` (judged == true),
    ``precision`` and ``recall`` of "aware", ``head_yaw_error_deg`` (mean absolute difference of
    the head yaw from the true gaze yaw, where a head yaw was judged)."""
    key = lambda t: np.round(np.asarray(t, float), 6)  # noqa: E731 - stamps written and read back
    a = awareness.assign(tk=key(awareness["t_s"]))
    tr = tracks.assign(tk=key(tracks["t_s"]))[["tk", "id", "x_m", "y_m"]]
    joined = a.merge(tr, on=["tk", "id"], how="inner")
    t_truth = truth.groupby("frame", sort=True)["t_s"].first()
    truth_groups = {f: g for f, g in truth.groupby("frame", sort=True)}
    records = []
    for tk, group in joined.groupby("tk", sort=True):
        j = pair_nearest(np.array([tk]), t_truth.to_numpy(float), tolerance=time_tolerance)[0]
        if j < 0:
            continue
        g = truth_groups[t_truth.index[j]]
        d = cdist(group[["x_m", "y_m"]].to_numpy(float), g[["x_m", "y_m"]].to_numpy(float))
        rows, cols = linear_sum_assignment(np.where(d <= match_distance, d, 1e9))
        for r, c in zip(rows, cols):
            if d[r, c] > match_distance:
                continue
            rec = group.iloc[r]
            err = np.nan
            if np.isfinite(rec["head_yaw_rad"]):
                err = abs(np.degrees(np.angle(np.exp(1j * (rec["head_yaw_rad"] - g["gaze_yaw_rad"].iloc[c])))))
            records.append((rec["evidence"], bool(rec["aware"]), bool(g["aware"].iloc[c]), err))
    df = pd.DataFrame(records, columns=["evidence", "judged", "true", "yaw_err"])
    out = []
    for name in ("body", "head", "both", "none", "all"):
        sub = df if name == "all" else df[df["evidence"] == name]
        tp = int((sub["judged"] & sub["true"]).sum())
        out.append({
            "evidence": name, "n": len(sub),
            "accuracy": float((sub["judged"] == sub["true"]).mean()) if len(sub) else np.nan,
            "precision": tp / int(sub["judged"].sum()) if sub["judged"].sum() else np.nan,
            "recall": tp / int(sub["true"].sum()) if sub["true"].sum() else np.nan,
            "head_yaw_error_deg": float(sub["yaw_err"].mean()) if sub["yaw_err"].notna().any() else np.nan,
        })
    return pd.DataFrame(out)
