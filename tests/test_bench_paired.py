"""Paired comparison of two benchmark folders (mipcli.bench.paired)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mipcli.bench.paired import (
    load_runs_rows,
    outcome_classes,
    outcome_summary,
    pair_runs,
    paired_differences,
    upstream_groups,
)
from mipcli.errors import DataError, InputError

REPO = Path(__file__).resolve().parents[1]


def _write_run(root: Path, rows: list[dict]) -> Path:
    for row in rows:
        path = root / "episodes" / row["scenario"] / row["policy"] / f"ep{row['episode']:03d}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(row))
    return root


def _row(scenario: str, episode: int, complete: float, *, policy: str = "mip", seed: int | None = None, **extra) -> dict:
    return {"scenario": scenario, "policy": policy, "episode": episode, "seed": 1000 + episode if seed is None else seed,
            "complete_ratio_pct": complete, "success": complete >= 100.0, "collisions_at_fault": 0,
            "collisions_not_at_fault": 0, "timeout": complete < 100.0, **extra}


def test_the_paired_difference_is_the_mean_of_the_pairs_and_its_interval_holds_it(tmp_path):
    rng = np.random.default_rng(3)
    base = rng.uniform(10, 90, size=20)
    gain = 5.0 + rng.normal(0.0, 1.0, size=20)
    a = _write_run(tmp_path / "a", [_row("NC-UT", k, float(base[k])) for k in range(20)])
    b = _write_run(tmp_path / "b", [_row("NC-UT", k, float(base[k] + gain[k])) for k in range(20)])
    pairs = pair_runs(load_runs_rows(a), load_runs_rows(b))
    table = paired_differences(pairs, ["complete_ratio_pct"], n_boot=500)
    row = table.iloc[0]
    assert row["n"] == 20
    assert row["diff"] == pytest.approx(gain.mean())
    assert row["mean_b"] - row["mean_a"] == pytest.approx(gain.mean())
    # The crowd-to-crowd spread (sd about 23) cancels in the pairs: the interval is the gain's (sd 1).
    assert row["low"] < gain.mean() < row["high"]
    assert row["high"] - row["low"] < 1.5


def test_only_crowds_both_runs_finished_are_paired_and_failed_episodes_are_dropped(tmp_path):
    a = _write_run(tmp_path / "a", [_row("FI-UT", k, 50.0) for k in range(4)])
    b_rows = [_row("FI-UT", k, 60.0) for k in range(3)]
    b_rows[1] = {"scenario": "FI-UT", "policy": "mip", "episode": 1, "seed": 1001, "error": "boom"}
    b = _write_run(tmp_path / "b", b_rows)
    pairs = pair_runs(load_runs_rows(a), load_runs_rows(b))
    assert sorted(pairs["episode"]) == [0, 2]


def test_runs_of_different_crowds_are_refused(tmp_path):
    a = _write_run(tmp_path / "a", [_row("BA-UT", 0, 50.0, seed=7)])
    b = _write_run(tmp_path / "b", [_row("BA-UT", 0, 50.0, seed=8)])
    with pytest.raises(DataError, match="seeds 7 and 8 differ"):
        pair_runs(load_runs_rows(a), load_runs_rows(b))
    c = _write_run(tmp_path / "c", [_row("NC-DT", 0, 50.0)])
    with pytest.raises(DataError, match="share no episode"):
        pair_runs(load_runs_rows(a), load_runs_rows(c))


def test_a_folder_with_several_policies_needs_one_named(tmp_path):
    a = _write_run(tmp_path / "a", [_row("NC-UT", 0, 50.0), _row("NC-UT", 0, 20.0, policy="orca")])
    with pytest.raises(DataError, match="twice"):
        pair_runs(load_runs_rows(a), load_runs_rows(a))
    assert len(pair_runs(load_runs_rows(a, policy="orca"), load_runs_rows(a, policy="mip"))) == 1
    with pytest.raises(DataError, match="no finished episode of policy 'dwa'"):
        load_runs_rows(a, policy="dwa")
    with pytest.raises(InputError, match="not a benchmark folder"):
        load_runs_rows(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no finished episode"):
        load_runs_rows(tmp_path / "empty")


def test_outcome_classes_take_the_goal_first_then_fault_then_walked_into():
    rows = pd.DataFrame({
        "success": [True, False, False, False, False],
        "collisions_at_fault": [0, 1, 0, 0, 0],
        "collisions_not_at_fault": [0, 1, 2, 0, 0],
        "timeout": [False, False, False, True, False],
    })
    assert list(outcome_classes(rows)) == ["goal", "at_fault", "walked_into", "timeout", "other"]
    rows["scenario"] = ["NC-UT"] * 3 + ["NC-DT"] * 2
    summary = outcome_summary(rows).set_index("scenario")
    assert summary.loc["NC-UT", ["episodes", "goal", "at_fault", "walked_into"]].tolist() == [3, 1, 1, 1]
    assert summary.loc["NC-DT", ["timeout", "other"]].tolist() == [1, 1]


def test_groups_split_upstream_rows_from_the_rest(tmp_path):
    a = _write_run(tmp_path / "a", [_row("NC-UT", 0, 10.0), _row("NC-DT", 0, 100.0), _row("OPEN-LOW-DT", 0, 100.0)])
    b = _write_run(tmp_path / "b", [_row("NC-UT", 0, 30.0), _row("NC-DT", 0, 90.0), _row("OPEN-LOW-DT", 0, 100.0)])
    pairs = pair_runs(load_runs_rows(a), load_runs_rows(b))
    table = paired_differences(pairs, ["complete_ratio_pct", "success"], groups=upstream_groups(pairs), n_boot=50)
    table = table.set_index(["group", "column"])
    assert table.loc[("upstream", "complete_ratio_pct"), "diff"] == pytest.approx(20.0)
    assert table.loc[("with flow / open", "complete_ratio_pct"), "diff"] == pytest.approx(-5.0)
    assert table.loc[("with flow / open", "success"), "diff"] == pytest.approx(-0.5)
    assert np.isnan(table.loc[("upstream", "success"), "low"])  # one crowd: no interval


def test_the_script_prints_both_tables_and_fails_in_one_line_on_a_bad_folder(tmp_path):
    a = _write_run(tmp_path / "a", [_row("NC-UT", k, 20.0 + k) for k in range(3)])
    b = _write_run(tmp_path / "b", [_row("NC-UT", k, 40.0 + k) for k in range(3)])
    script = REPO / "tests" / "benchmarks" / "paired_runs.py"
    done = subprocess.run([sys.executable, str(script), str(a), str(b), "--boot", "50", "--labels", "old", "new"],
                          capture_output=True, text=True, check=True)
    assert "| NC-UT | old | 3 | 0 | 0 | 0 | 3 | 0 | 21.0 |" in done.stdout
    assert "| upstream | complete_ratio_pct | 3 | 21.000 | 41.000 | +20.000 [+20.000, +20.000] |" in done.stdout
    bad = subprocess.run([sys.executable, str(script), str(a), str(tmp_path / "nope")], capture_output=True, text=True)
    assert bad.returncode == 1
    assert bad.stderr.strip().count("\n") == 0 and "not a benchmark folder" in bad.stderr


def test_policy_totals_give_outcome_shares_with_wilson_intervals_and_frontal_per_minute_and_route():
    from mipcli.bench.paired import policy_totals

    rows = pd.DataFrame({
        "scenario": ["NC-UT"] * 4 + ["NC-DT"] * 2,
        "policy": ["mip"] * 6,
        "success": [True, False, False, False, True, True],
        "collisions_at_fault": [0, 1, 0, 0, 0, 0],
        "collisions_not_at_fault": [0, 0, 1, 0, 0, 0],
        "timeout": [False, False, False, True, False, False],
        "complete_ratio_pct": [100.0, 20.0, 40.0, 60.0, 100.0, 100.0],
        "frontal_interactions": [6, 0, 3, 3, 1, 1],
        "execution_time_s": [30.0, 30.0, 30.0, 30.0, 60.0, 60.0],
        "freezing_count": [0, 0, 1, 1, 0, 0],
    })
    table = policy_totals(rows, groups=upstream_groups(rows)).set_index("group")
    up = table.loc["upstream"]
    assert up["episodes"] == 4 and up["goal_pct"] == 25.0 and up["at_fault_pct"] == 25.0
    assert up["walked_into_pct"] == 25.0 and up["timeout"] == 1
    assert up["goal_low"] == pytest.approx(4.56, abs=0.01) and up["goal_high"] == pytest.approx(69.94, abs=0.01)
    assert up["frontal_per_min"] == pytest.approx(12 / 2.0)  # 12 interactions in 2 minutes
    assert up["complete_ratio_pct"] == pytest.approx(55.0)
    assert up["frontal_per_route"] == pytest.approx(12 / 2.2)  # 12 interactions over 2.2 routes completed
    flow = table.loc["with flow / open"]
    assert flow["goal_pct"] == 100.0 and flow["goal_high"] == 100.0 and flow["frontal_per_min"] == pytest.approx(1.0)


def test_grid_totals_prints_frontal_interactions_per_route_completed_by_scenario(tmp_path, capsys):
    from conftest import BENCHMARKS, load_script

    module = load_script(BENCHMARKS / "grid_totals.py")
    scores = tmp_path / "scores.csv"
    pd.DataFrame({
        "scenario": ["NC-UT", "NC-UT", "FI-UT"], "policy": ["mip", "mip", "mip"], "success": [0, 0, 1],
        "collisions_at_fault": [0, 0, 0], "collisions_not_at_fault": [0, 1, 0], "timeout": [1, 0, 0],
        "complete_ratio_pct": [30.0, 10.0, 100.0], "frontal_interactions": [10, 2, 8],
        "execution_time_s": [60.0, 20.0, 40.0], "freezing_count": [0, 0, 0], "idp_realised_mean": [0.5, 0.5, 0.5],
    }).to_csv(scores, index=False)
    assert module.main(["--by-scenario", str(scores)]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| NC-UT") or line.startswith("| FI-UT")]
    cells = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")] for line in lines}
    header = "rows | policy | episodes | goal | at fault | walked into | left | timeout | complete | frontal/ep | frontal/min | frontal/route".split(" | ")
    route = header.index("frontal/route") + 1
    assert cells["NC-UT"][route] == "30.0"  # 12 interactions over 0.4 routes
    assert cells["FI-UT"][route] == "8.0"
    assert module.main([str(tmp_path / "missing.csv")]) == 1
