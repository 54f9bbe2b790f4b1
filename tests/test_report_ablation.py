"""The ablation figures (mipcli.report.ablation): the variant names of `mip bench --sweep` read
back, the numbers behind the paper's Figs. 8-10 from scores with known outcomes, the refusals,
and the summary page's Ablation section only when there are sweeps."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from mipcli.bench.grid import SWEEP_ALIASES, EpisodeSpec, parse_sweep
from mipcli.metrics import COLUMNS
from mipcli.metrics.aggregate import RATE_COLUMNS
from mipcli.metrics.score import NUMERIC_COLUMNS
from mipcli.report import blank_axes, embedded_images, summary_report
from mipcli.report import ablation as A

# Per max-speed value: outcomes of its 10 episodes (5 in each scenario), the execution times of
# its goals, and freezing / frontal counts per episode.
POINTS = {
    1.0: {"outcomes": ["goal"] * 6 + ["timeout"] * 4, "times": [40.0, 42.0, 44.0, 46.0, 48.0, 50.0],
          "freezing": [2, 1, 0, 3, 1, 2, 0, 1, 2, 1], "frontal": [0, 0, 1, 0, 0, 1, 0, 0, 0, 1]},
    1.5: {"outcomes": ["goal"] * 8 + ["timeout", "collision"], "times": [30.0, 31.0, 32.0, 33.0, 34.0, 35.0, 36.0, 37.0],
          "freezing": [0] * 10, "frontal": [1, 2, 1, 2, 1, 2, 1, 2, 1, 2]},
    2.0: {"outcomes": ["collision"] * 9 + ["goal"], "times": [25.0],
          "freezing": [0] * 10, "frontal": [3] * 10},
}


def _row(scenario, policy, e, outcome, time, freezing, frontal):
    row = {c: 0.0 if c in RATE_COLUMNS else 1.0 for c in NUMERIC_COLUMNS}
    row.update(scenario=scenario, policy=policy, episode=f"{scenario}/{policy}/{e}", seed=float(e), outcome=outcome,
               outcome_source="log", partial=False, warnings="", missing="", success=float(outcome == "goal"),
               timeout=float(outcome == "timeout"), collision=float(outcome == "collision"), execution_time_s=time,
               freezing_count=float(freezing), frontal_interactions=float(frontal))
    return row


def _scores(points=POINTS, key="robot.max_speed", baseline=False):
    rows = []
    for value, p in points.items():
        times = iter(p["times"])
        for e, outcome in enumerate(p["outcomes"]):
            t = next(times) if outcome == "goal" else {"timeout": 60.0, "collision": 5.0}[outcome]
            rows.append(_row(("NC-DT", "FI-DT")[e % 2], f"mip@{key}={value}", e, outcome, t, p["freezing"][e],
                             p["frontal"][e]))
    if baseline:
        for e in range(4):  # 3 goals of 4 in the sweep's scenarios, and a row of another scenario
            rows.append(_row(("NC-DT", "FI-DT")[e % 2], "mip", e, "goal" if e < 3 else "timeout", 38.0 + e, 1, 1))
        rows.append(_row("BA-UT", "mip", 9, "collision", 2.0, 0, 9))
        rows.append(_row("NC-DT", "orca", 0, "goal", 41.0, 0, 0))
    return pd.DataFrame(rows, columns=COLUMNS)


def _get(numbers, value, metric, point="sweep"):
    r = numbers[(numbers["value"] == value) & (numbers["metric"] == metric) & (numbers["point"] == point)]
    assert len(r) == 1, (value, metric, point)
    return r.iloc[0]


def test_variant_names_of_the_bench_read_back_with_the_shorthands_and_dotted_keys():
    assert A.parse_variant("mip") == ("mip", ())
    assert A.parse_variant("mip@max_speed=1.5") == ("mip", (("robot.max_speed", 1.5),))
    assert A.parse_variant("mip@horizon=0") == ("mip", (("planner.candidates.horizon", 0),))
    assert A.parse_variant("mip@ratio=5") == ("mip", (("planner.w_idp", 5),))
    assert A.parse_variant("mip@planner.candidates.max_speed=2.25") == ("mip", (("planner.candidates.max_speed", 2.25),))
    assert A.parse_variant("orca@sim.dt=0.05,robot.max_speed=2") == ("orca", (("sim.dt", 0.05), ("robot.max_speed", 2)))
    assert A.SWEEP_ALIASES == SWEEP_ALIASES
    # What the bench writes is what the report reads.
    keys = [parse_sweep("max_speed=1.0,2.25"), parse_sweep("ratio=3")]
    spec = EpisodeSpec(scenario="NC-DT", policy="mip", episode=0, seed=1,
                       overrides=((keys[0][0], keys[0][1][1]), (keys[1][0], keys[1][1][0])))
    assert A.parse_variant(spec.variant) == ("mip", (("robot.max_speed", 2.25), ("planner.w_idp", 3)))


def test_rates_are_the_known_shares_with_wilson_intervals():
    numbers = A.ablation_numbers(_scores())
    assert set(numbers["series"]) == {"mip: robot.max_speed"}
    assert set(numbers["scenarios"]) == {"FI-DT,NC-DT"}  # pooled, named
    r = _get(numbers, 1.0, "success")
    assert (r["count"], r["episodes"], r["mean"]) == (6, 10, 60.0)
    # Wilson 95 % for 6 of 10, worked by hand: centre 0.5723, half-width 0.2596.
    assert r["ci_low"] == pytest.approx(31.27, abs=0.01) and r["ci_high"] == pytest.approx(83.18, abs=0.01)
    assert _get(numbers, 1.5, "timeout")["mean"] == 10.0
    assert _get(numbers, 2.0, "collision")["mean"] == 90.0
    zero = _get(numbers, 1.0, "collision")
    assert zero["mean"] == 0.0 and zero["ci_low"] == 0.0 and zero["ci_high"] == pytest.approx(27.75, abs=0.01)


def test_execution_time_is_over_the_goals_only_with_a_t_interval():
    numbers = A.ablation_numbers(_scores())
    times = np.array(POINTS[1.0]["times"])
    r = _get(numbers, 1.0, "execution_time_s")
    low, high = stats.t.interval(0.95, times.size - 1, loc=times.mean(), scale=times.std(ddof=1) / np.sqrt(times.size))
    assert r["episodes"] == 6 and r["mean"] == pytest.approx(45.0)
    assert (r["ci_low"], r["ci_high"]) == pytest.approx((low, high))
    one = _get(numbers, 2.0, "execution_time_s")  # one goal: its time, no interval
    assert one["mean"] == 25.0 and np.isnan(one["ci_low"]) and np.isnan(one["ci_high"])


def test_freezing_and_frontal_interactions_per_episode_with_intervals_cut_at_zero():
    numbers = A.ablation_numbers(_scores())
    freezing = np.array(POINTS[1.0]["freezing"], float)
    r = _get(numbers, 1.0, "freezing")
    half = stats.t.ppf(0.975, 9) * freezing.std(ddof=1) / np.sqrt(10)
    assert r["mean"] == pytest.approx(1.3) and r["count"] == 13
    assert (r["ci_low"], r["ci_high"]) == pytest.approx((1.3 - half, 1.3 + half))
    frontal = _get(numbers, 1.0, "frontal interactions")
    assert frontal["mean"] == pytest.approx(0.3) and frontal["ci_low"] == 0.0  # 0.3 - 0.35 cut at 0
    flat = _get(numbers, 2.0, "frontal interactions")
    assert (flat["mean"], flat["ci_low"], flat["ci_high"]) == (3.0, 3.0, 3.0)


def test_the_figures_plot_the_numbers():
    numbers = A.ablation_numbers(_scores())
    fig = A.rates_figure(numbers)
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.lines}
    assert list(lines["success"].get_xdata()) == [1.0, 1.5, 2.0]
    assert list(lines["success"].get_ydata()) == [60.0, 80.0, 10.0]
    assert list(lines["collision"].get_ydata()) == [0.0, 10.0, 90.0]
    bars = A.execution_time_figure(numbers).axes[0].patches
    assert [b.get_height() for b in bars] == pytest.approx([45.0, 33.5, 25.0])
    paired = A.interactions_figure(numbers).axes[0].patches
    assert [b.get_height() for b in paired] == pytest.approx([1.3, 0.0, 0.0, 0.3, 1.5, 3.0])


def test_the_unswept_method_is_the_default_values_point_over_the_sweeps_scenarios_only():
    numbers = A.ablation_numbers(_scores(baseline=True))
    default = A.default_value("robot.max_speed", "mip")
    assert default == 1.2  # the unicycle's top speed
    b = _get(numbers, default, "success", point="baseline")
    assert b["method"] == "mip" and b["scenarios"] == "FI-DT,NC-DT"  # BA-UT is not in the sweep
    assert (b["count"], b["episodes"]) == (3, 4)
    assert set(numbers["method"]) == {"mip", "mip@robot.max_speed=1.0", "mip@robot.max_speed=1.5",
                                      "mip@robot.max_speed=2.0"}  # orca is no part of mip's sweep
    assert "baseline" not in set(A.ablation_numbers(_scores(baseline=True), baseline=False)["point"])
    # A key without a known default (a policy table of another policy) gets no baseline point.
    assert A.default_value("planner.w_idp", "orca") is None
    assert A.default_value("planner.candidates.horizon", "mip") == 4.0
    # The default's value gets its tick beside the swept ones (1.2 between 1.0 and 1.5).
    ax = A.rates_figure(numbers).axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1.0", "1.2", "1.5", "2.0"]
    # An integral default among integer sweep values reads like them (the IDP:FDP ratio's 5).
    assert A._ticks_with_default([(1.0, 1), (3.0, 3), (9.0, 9)], 5.0) == [(1.0, 1), (3.0, 3), (5.0, 5), (9.0, 9)]
    assert A._ticks_with_default([(1.0, 1), (3.0, 3)], 3.0) == [(1.0, 1), (3.0, 3)]


def test_a_product_sweep_gives_one_series_per_value_of_the_other_parameter():
    rows = []
    for speed in (1.0, 2.0):
        for horizon in (2, 4):
            for e in range(2):
                rows.append(_row("NC-DT", f"mip@robot.max_speed={speed},planner.candidates.horizon={horizon}", e,
                                 "goal", 30.0 + horizon + e, 0, 0))
    rows.append(_row("NC-DT", "mip", 0, "goal", 30.0, 0, 0))
    numbers = A.ablation_numbers(pd.DataFrame(rows, columns=COLUMNS))
    assert sorted(set(numbers["series"])) == [
        "mip: planner.candidates.horizon (robot.max_speed=1.0)",
        "mip: planner.candidates.horizon (robot.max_speed=2.0)",
        "mip: robot.max_speed (planner.candidates.horizon=2)",
        "mip: robot.max_speed (planner.candidates.horizon=4)",
    ]
    assert "baseline" not in set(numbers["point"])  # the unswept method is another configuration
    assert len(A.rates_figure(numbers).axes) == 4


@pytest.mark.parametrize(("scores", "message"), [
    (pd.DataFrame({"scenario": ["NC-DT"], "policy": ["mip@robot.max_speed=1"]}), "no column success"),
    (_scores().assign(policy="mip@max_speed"), "is not key=value"),
    (_scores().assign(policy="mip@speed=1"), "must be section.key"),
    (_scores().assign(policy="mip@robot.max_speed=1,sim.dt=0.1,planner.w_idp=2"), "overrides 3 parameters"),
    (_scores().assign(policy="mip@robot.max_speed=1.5"), "no swept parameter"),
    (pd.concat([_scores(), _scores({2: POINTS[2.0]})]), "are the same sweep point"),
])
def test_tables_that_are_no_ablation_are_refused_with_the_reason(scores, message):
    with pytest.raises(A.AblationError, match=message):
        A.ablation_numbers(scores)


def test_the_summary_page_has_an_ablation_section_only_with_sweeps(tmp_path):
    report = summary_report(scores=_scores(baseline=True), folder=tmp_path / "sweep")
    page = report.html.read_text()
    assert "<h2>Ablation</h2>" in page and "## Ablation" in report.markdown.read_text()
    names = [n for n, _, _ in embedded_images(page)]
    assert names[:3] == ["ablation_rates", "ablation_execution_time", "ablation_interactions"]
    for name, png, boxes in embedded_images(page):
        assert boxes and blank_axes(png, boxes) == [], name
    saved = pd.read_csv(tmp_path / "sweep" / "ablation.csv")
    assert len(saved) == 4 * 6  # three points and the baseline, six metrics each
    assert "60 [31.3, 83.2] (6/10)" in report.markdown.read_text()  # the table beside the figures

    plain = summary_report(scores=_scores(baseline=True).query("policy in ('mip', 'orca')"), folder=tmp_path / "plain")
    assert "Ablation" not in plain.html.read_text() and not (tmp_path / "plain" / "ablation.csv").exists()

    single = summary_report(scores=_scores().query("policy == 'mip@robot.max_speed=1.5'"), folder=tmp_path / "single")
    assert "No ablation figures: no swept parameter" in single.html.read_text()


def test_mip_report_over_two_sweep_tables_draws_one_panel_per_parameter(tmp_path):
    from mipcli.cli import main

    speed = _scores()
    horizon = _scores({0: POINTS[1.0], 4: POINTS[1.5]}, key="horizon")
    speed.to_csv(tmp_path / "speed.csv", index=False)
    horizon.to_csv(tmp_path / "horizon.csv", index=False)
    assert main(["report", str(tmp_path / "speed.csv"), str(tmp_path / "horizon.csv"), "-o", str(tmp_path / "out"),
                 "--quiet"]) == 0
    numbers = pd.read_csv(tmp_path / "out" / "ablation.csv")
    assert list(dict.fromkeys(numbers["parameter"])) == ["robot.max_speed", "planner.candidates.horizon"]
    r = numbers[(numbers["parameter"] == "planner.candidates.horizon") & (numbers["value"] == 0)
                & (numbers["metric"] == "success")].iloc[0]
    assert (r["count"], r["episodes"]) == (6, 10)
    page = (tmp_path / "out" / "index.html").read_text()
    for name, png, boxes in embedded_images(page):
        assert len(boxes) == (2 if name.startswith("ablation") else len(boxes)), name
        assert blank_axes(png, boxes) == [], name
