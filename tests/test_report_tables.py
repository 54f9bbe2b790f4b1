"""Paper-layout tables: cells, intervals, totals and the best per scenario."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mipcli.metrics import COLUMNS
from mipcli.metrics.aggregate import mean_interval, summarise_scores, wilson_interval
from mipcli.report.tables import PAPER_TABLE, paper_table


def _scores(rows):
    frame = pd.DataFrame([{c: np.nan for c in COLUMNS} | r for r in rows], columns=COLUMNS)
    return frame


def test_wilson_and_student_intervals():
    lo, hi = wilson_interval(successes=36, n=40)
    assert lo == pytest.approx(0.7689, abs=1e-3) and hi == pytest.approx(0.9604, abs=1e-3)
    mean, lo, hi = mean_interval(values=np.array([1.0, 2.0, 3.0, 4.0]))
    assert mean == 2.5 and hi - mean == pytest.approx(3.182446 * np.std([1, 2, 3, 4], ddof=1) / 2, rel=1e-5)
    assert np.isnan(mean_interval(values=np.array([5.0]))[1])


def test_table_cells_totals_and_best_marks():
    rows = []
    # Method A: 3 of 4 succeed, 2 freezes in total; method B: 1 of 4, 6 freezes; both on S1.
    for method, success, freezes, time in (("A", [1, 1, 1, 0], [0, 1, 1, 0], [30, 32, 34, 36]),
                                           ("B", [1, 0, 0, 0], [3, 1, 2, 0], [40, 41, 42, 43])):
        for s, f, t in zip(success, freezes, time):
            rows.append({"scenario": "S1", "policy": method, "success": float(s), "timeout": 0.0,
                         "collision": float(1 - s), "freezing_count": float(f), "execution_time_s": float(t)})
    rows.append({"scenario": "S2", "policy": "A", "success": 1.0, "timeout": 0.0, "collision": 0.0,
                 "freezing_count": 0.0, "execution_time_s": 50.0})
    table = paper_table(scores=_scores(rows))
    cells = table.cells.set_index(["Scenario", "Method"])
    best = table.best.set_index(table.cells["Scenario"] + "/" + table.cells["Method"])
    assert cells.loc[("S1", "A"), "Success Rate (%)"].startswith("75.00 [")
    assert cells.loc[("S1", "A"), "Freezing Num"].startswith("2 (0.50 [")
    assert cells.loc[("S1", "B"), "Freezing Num"].startswith("6 (1.50 [")
    assert cells.loc[("S1", "A"), "Episodes"] == "4"
    assert best.loc["S1/A", "Success Rate (%)"] and not best.loc["S1/B", "Success Rate (%)"]
    assert best.loc["S1/A", "Freezing Num"] and best.loc["S1/A", "Execution Time (s)"]
    assert best.loc["S1/A", "Timeout Rate (%)"] and best.loc["S1/B", "Timeout Rate (%)"]  # a tie: both
    assert not best.loc["S2/A"].any()  # one method alone in its scenario: nothing to beat
    assert cells.loc[("S1", "A"), "Jerk (m/s^3)"] == "-"
    md = table.to_markdown()
    assert "**75.00 [" in md and md.count("\n") == 2 + 3
    assert '<td class="best">75.00<br><span class="ci">[' in table.to_html()
    assert list(table.cells.columns)[3:] == [c.title for c in PAPER_TABLE]


def test_summary_is_sorted_and_rates_are_percent():
    rows = [{"scenario": s, "policy": p, "success": v} for s, p, v in
            (("b", "y", 1.0), ("a", "z", 0.0), ("a", "y", 1.0), ("a", "y", 0.0))]
    summary = summarise_scores(scores=_scores(rows), metrics=("success",))
    assert summary[["scenario", "policy"]].values.tolist() == [["a", "y"], ["a", "z"], ["b", "y"]]
    assert summary["mean"].tolist() == [50.0, 0.0, 100.0]
    assert summary["total"].tolist() == [1.0, 0.0, 1.0]


def test_intervals_stay_within_what_a_metric_can_take():
    rows = [{"scenario": "S", "policy": "A", "complete_ratio_pct": v, "freezing_count": f, "time_lost_total_s": d}
            for v, f, d in ((100.0, 0.0, -3.0), (10.0, 0.0, 2.0), (100.0, 3.0, -1.0))]
    summary = summarise_scores(scores=_scores(rows)).set_index("metric")
    assert summary.loc["complete_ratio_pct", "ci_high"] == 100.0
    assert summary.loc["freezing_count", "ci_low"] == 0.0
    assert summary.loc["time_lost_total_s", "ci_low"] < -3.0  # signed: not cut


def test_scenarios_go_to_the_paper_table_they_belong_in():
    from mipcli.report.tables import paper_group

    assert [paper_group(s) for s in ("NC-DT", "FI-UT-CF", "BA-UT", "OPEN-HIGH-DT-CF", "ROAD-DT", "mine")] == [
        "no-cf", "cf", "no-cf", "open", "other", "other"]


def test_timeout_and_execution_time_are_never_best_for_colliding_early():
    # "straight" collides in every episode: its printed timeout rate (0 %) and execution time (3 s)
    # are the lowest, but it never reached the goal, so neither column may mark it best.
    rows = []
    for e in range(4):
        rows.append({"scenario": "S", "policy": "straight", "success": 0.0, "timeout": 0.0, "collision": 1.0,
                     "execution_time_s": 3.0})
        goal = e < 3  # mip: 3 of 4 at the goal in 40-43 s, one timeout at the 60 s limit
        rows.append({"scenario": "S", "policy": "mip", "success": float(goal), "timeout": float(not goal),
                     "collision": 0.0, "execution_time_s": 40.0 + e if goal else 60.0})
        goal = e < 2  # orca: 2 at the goal (faster, 35 s), 2 collisions
        rows.append({"scenario": "S", "policy": "orca", "success": float(goal), "timeout": 0.0,
                     "collision": float(not goal), "execution_time_s": 35.0 if goal else 10.0})
    table = paper_table(scores=_scores(rows))
    best = table.best.set_index(table.cells["Method"])
    cells = table.cells.set_index("Method")
    assert cells.loc["straight", "Timeout Rate (%)"].startswith("0.00") and not best.loc["straight"].any()
    # orca: none of its collision-free episodes timed out (0 of 2); mip: 1 of 4.
    assert best.loc["orca", "Timeout Rate (%)"] and not best.loc["mip", "Timeout Rate (%)"]
    # Execution time over the episodes at the goal: orca 35 s, mip 41 s (printed means 22.5 and 45.75).
    assert cells.loc["orca", "Execution Time (s)"].startswith("22.500")
    assert best.loc["orca", "Execution Time (s)"] and not best.loc["mip", "Execution Time (s)"]
    # Without a collision-free or successful episode in the scenario, nothing is marked.
    alone = paper_table(scores=_scores([r for r in rows if r["policy"] != "orca"]))
    assert alone.best.set_index(alone.cells["Method"]).loc["mip", "Execution Time (s)"]
    crashed = [dict(r, collision=1.0, success=0.0, timeout=0.0) for r in rows]
    none = paper_table(scores=_scores(crashed))
    assert not none.best["Timeout Rate (%)"].any() and not none.best["Execution Time (s)"].any()


def test_outcome_table_splits_collisions_by_fault():
    from mipcli.report.tables import OUTCOME_TABLE

    # A: of 4 episodes one collision, the robot moving into a person; B: two collisions, both a
    # person walking into the standing robot, and one episode that left the area.
    rows = [{"scenario": "S", "policy": "A", "collision": c, "collisions_at_fault": c, "collisions_not_at_fault": 0.0,
             "left_area": 0.0} for c in (1.0, 0.0, 0.0, 0.0)]
    rows += [{"scenario": "S", "policy": "B", "collision": c, "collisions_at_fault": 0.0, "collisions_not_at_fault": c,
              "left_area": a} for c, a in ((1.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.0, 0.0))]
    table = paper_table(scores=_scores(rows), columns=OUTCOME_TABLE)
    cells = table.cells.set_index(["Scenario", "Method"])
    assert cells.loc[("S", "A"), "At Fault (%)"].startswith("25.00 [")
    assert cells.loc[("S", "A"), "Not At Fault (%)"].startswith("0.00 [")
    assert cells.loc[("S", "B"), "Not At Fault (%)"].startswith("50.00 [")
    assert cells.loc[("S", "B"), "Left Area (%)"].startswith("25.00 [")
    best = table.best.set_index(table.cells["Method"])
    # B collides more often but never at fault: the at-fault column marks B, the total marks A.
    assert best.loc["B", "At Fault (%)"] and not best.loc["A", "At Fault (%)"]
    assert best.loc["A", "Collision Rate (%)"] and not best.loc["B", "Collision Rate (%)"]
