"""Two benchmark runs on the same crowds, compared episode by episode.

An episode's seed is a function of its scenario and episode index (:func:`mipcli.bench.grid.
episode_seed`), so two runs of `mip bench` with different settings meet the same crowds: the
episode pair is the unit, and the difference of a metric is averaged over pairs with a bootstrap
interval over pairs. Pairing removes the crowd-to-crowd spread that dominates an unpaired
comparison of ten episodes per row.

    from mipcli.bench.paired import load_runs_rows, pair_runs, paired_differences
    a, b = load_runs_rows("G4-ut", policy="mip"), load_runs_rows("C1-ut", policy="mip")
    table = paired_differences(pair_runs(a, b), ["complete_ratio_pct", "success"])

Outcome classes (:func:`outcome_classes`), one per episode, in this order of precedence:
``goal`` (``success``), ``at_fault`` (a collision with the robot moving towards the person),
``walked_into`` (only collisions the robot did not cause), ``timeout``, ``other`` (left the area,
stuck, error).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from mipcli.errors import DataError, InputError
from mipcli.metrics.validity import cluster_bootstrap

PAIR_KEYS = ("scenario", "episode")
OUTCOMES = ("goal", "at_fault", "walked_into", "timeout", "other")


def load_runs_rows(outdir: str | Path, *, policy: str | None = None) -> pd.DataFrame:
    """Every finished episode's row of the benchmark folder ``outdir`` (the per-episode JSON
    files, so an interrupted run counts what it finished), restricted to ``policy`` (the grid's
    policy column, e.g. ``mip`` or a sweep variant) when given. Rows of failed episodes (an
    ``error`` column) are dropped."""
    outdir = Path(outdir)
    if not outdir.is_dir():
        raise InputError(f"{outdir}: not a benchmark folder")
    files = sorted(outdir.glob("episodes/*/*/ep*.json"))
    if not files:
        raise InputError(f"{outdir}: no finished episode (episodes/SCENARIO/POLICY/epNNN.json)")
    rows = []
    for path in files:
        try:
            rows.append(json.loads(path.read_text()))
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: not an episode row ({exc})") from None
    table = pd.DataFrame(rows)
    if "error" in table:
        table = table[table["error"].isna()].drop(columns="error")
    if policy is not None:
        table = table[table["policy"] == policy]
        if table.empty:
            raise DataError(f"{outdir}: no finished episode of policy {policy!r}")
    return table.sort_values(list(PAIR_KEYS), kind="stable").reset_index(drop=True)


def pair_runs(a: pd.DataFrame, b: pd.DataFrame, *, suffixes: tuple[str, str] = ("_a", "_b")) -> pd.DataFrame:
    """The episodes both runs finished, one row per crowd (scenario, episode), every other
    column twice with ``suffixes``. Raises :class:`DataError` when a pair's seeds differ (the runs
    did not meet the same crowds) or when no episode is shared."""
    for name, frame in (("first", a), ("second", b)):
        dup = frame.duplicated(list(PAIR_KEYS))
        if dup.any():
            first = frame[dup].iloc[0]
            raise DataError(f"the {name} run has episode {first['episode']} of {first['scenario']} twice "
                            "(several policies? pass one)")
    merged = a.merge(b, on=list(PAIR_KEYS), suffixes=suffixes)
    if merged.empty:
        raise DataError("the two runs share no episode (scenario and episode index)")
    sa, sb = f"seed{suffixes[0]}", f"seed{suffixes[1]}"
    if sa in merged and sb in merged:
        bad = merged[merged[sa] != merged[sb]]
        if len(bad):
            row = bad.iloc[0]
            raise DataError(f"{row['scenario']} episode {row['episode']}: seeds {row[sa]} and {row[sb]} differ, "
                            "so the runs did not meet the same crowd")
    return merged


def outcome_classes(rows: pd.DataFrame) -> pd.Series:
    """One of :data:`OUTCOMES` per episode (module docstring for the precedence)."""
    def flag(column: str) -> np.ndarray:
        if column not in rows:
            return np.zeros(len(rows), dtype=bool)
        return rows[column].fillna(0).astype(float).to_numpy() > 0

    out = np.full(len(rows), "other", dtype=object)
    for name, hit in reversed((("goal", flag("success")), ("at_fault", flag("collisions_at_fault")),
                               ("walked_into", flag("collisions_not_at_fault")), ("timeout", flag("timeout")))):
        out[hit] = name
    return pd.Series(out, index=rows.index, name="outcome_class")


def outcome_summary(rows: pd.DataFrame, *, by: str = "scenario") -> pd.DataFrame:
    """Per ``by`` group: ``episodes``, the count of each outcome class, and the means of
    ``complete_ratio_pct`` (%), ``execution_time_s`` (s), ``frontal_interactions`` and
    ``freezing_count`` (per episode)."""
    classes = outcome_classes(rows)
    means = [c for c in ("complete_ratio_pct", "execution_time_s", "frontal_interactions", "freezing_count") if c in rows]
    out = []
    for key, group in rows.groupby(by, sort=False):
        counts = classes.loc[group.index].value_counts()
        out.append({by: key, "episodes": len(group), **{name: int(counts.get(name, 0)) for name in OUTCOMES},
                    **{c: float(group[c].astype(float).mean()) for c in means}})
    return pd.DataFrame(out)


def paired_differences(pairs: pd.DataFrame, columns: Sequence[str], *, groups: pd.Series | None = None,
                       suffixes: tuple[str, str] = ("_a", "_b"), n_boot: int = 2000, seed: int = 0,
                       level: float = 0.95) -> pd.DataFrame:
    """Per group (``groups``: a label per pair, e.g. "upstream"; None: all pairs) and column, the
    mean of each run, the mean paired difference b - a, and its percentile interval from
    ``n_boot`` resamples of whole pairs. Boolean columns (``success``) count as 0/1, so their
    difference is in episodes per episode. Pairs where either value is missing are left out of
    that column's figures; ``n`` says how many remain."""
    labels = pd.Series("all", index=pairs.index) if groups is None else pd.Series(groups, index=pairs.index)
    out = []
    for label, index in labels.groupby(labels, sort=False).groups.items():
        part = pairs.loc[index]
        for column in columns:
            ca, cb = column + suffixes[0], column + suffixes[1]
            if ca not in part or cb not in part:
                raise DataError(f"no column {column!r} in both runs")
            values = pd.DataFrame({"a": part[ca].astype(float).to_numpy(), "b": part[cb].astype(float).to_numpy()})
            values = values[np.isfinite(values["a"]) & np.isfinite(values["b"])].reset_index(drop=True)
            values["pair"] = np.arange(len(values))
            diff, low, high = (cluster_bootstrap(values, lambda f: float((f["b"] - f["a"]).mean()), cluster="pair",
                                                 n=n_boot, seed=seed, level=level)
                               if len(values) else (float("nan"),) * 3)
            out.append({"group": label, "column": column, "n": len(values), "mean_a": float(values["a"].mean()),
                        "mean_b": float(values["b"].mean()), "diff": diff, "low": low, "high": high})
    return pd.DataFrame(out)


def policy_totals(rows: pd.DataFrame, *, groups: pd.Series | None = None, confidence: float = 0.95) -> pd.DataFrame:
    """Per group (``groups``, e.g. :func:`upstream_groups`; None: all rows) and policy, the
    episodes and the share of each outcome class (``goal``, ``at_fault``, ``walked_into``, %, with
    Wilson intervals ``*_low`` / ``*_high``); the counts of ``timeout`` and ``left_area``; the
    means of ``complete_ratio_pct`` (%), ``frontal_interactions`` and ``freezing_count`` (per
    episode) and ``idp_realised_mean`` (m); ``frontal_per_min``, the frontal interactions over
    the minutes of episode (a policy that collides early has few per episode for the wrong
    reason); and ``frontal_per_route``, the frontal interactions over the routes completed,
    sum_e frontal_e / sum_e (complete_ratio_e / 100) (against a stream every metre gained meets
    people face to face, so a policy that does not advance has few per episode for the wrong
    reason too; NaN when nothing was completed)."""
    from mipcli.metrics.aggregate import wilson_interval

    labels = pd.Series("all", index=rows.index) if groups is None else pd.Series(groups, index=rows.index)
    classes = outcome_classes(rows)
    out = []
    for (label, policy), part in rows.groupby([labels, rows["policy"]], sort=True):
        n = len(part)
        row: dict = {"group": label, "policy": policy, "episodes": n}
        for name in ("goal", "at_fault", "walked_into"):
            k = int((classes.loc[part.index] == name).sum())
            low, high = wilson_interval(successes=k, n=n, confidence=confidence)
            row.update({f"{name}_pct": 100.0 * k / n, f"{name}_low": 100.0 * low, f"{name}_high": 100.0 * high})
        for column in ("timeout", "left_area"):
            row[column] = int(part[column].fillna(0).astype(float).gt(0).sum()) if column in part else 0
        for column in ("complete_ratio_pct", "frontal_interactions", "freezing_count", "idp_realised_mean"):
            row[column] = float(part[column].astype(float).mean()) if column in part else float("nan")
        minutes = float(part["execution_time_s"].astype(float).sum()) / 60.0 if "execution_time_s" in part else 0.0
        row["frontal_per_min"] = (float(part["frontal_interactions"].astype(float).sum()) / minutes
                                  if minutes > 0 and "frontal_interactions" in part else float("nan"))
        routes = float(part["complete_ratio_pct"].astype(float).clip(lower=0.0).sum()) / 100.0 \
            if "complete_ratio_pct" in part else 0.0
        row["frontal_per_route"] = (float(part["frontal_interactions"].astype(float).sum()) / routes
                                    if routes > 0 and "frontal_interactions" in part else float("nan"))
        out.append(row)
    return pd.DataFrame(out)


def upstream_groups(pairs: pd.DataFrame) -> pd.Series:
    """"upstream" for the rows against the main flow (``-UT`` scenarios), "with flow / open"
    for the rest: the split docs/benchmark.md reports."""
    return pd.Series(np.where(pairs["scenario"].str.contains("-UT"), "upstream", "with flow / open"),
                     index=pairs.index)


__all__ = ["OUTCOMES", "PAIR_KEYS", "load_runs_rows", "outcome_classes", "outcome_summary", "pair_runs",
           "paired_differences", "policy_totals", "upstream_groups"]
