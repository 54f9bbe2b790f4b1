"""Report pages: every figure embedded and showing data, SVG beside each PNG, the Markdown
summary, `mip report` on tables and on a log, and a look at the page in headless Chromium."""

from __future__ import annotations

import io

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from mipcli.cli import main
from mipcli.geometry import StaticMap
from mipcli.log import LogWriter
from mipcli.log.codecs.episode import write_episode_log
from mipcli.metrics import COLUMNS, MetricsConfig, OutcomeRecord, PlanRecord, score_episode, score_episode_detailed
from mipcli.metrics.aggregate import RATE_COLUMNS
from mipcli.metrics.score import NUMERIC_COLUMNS
from mipcli.metrics.synthetic import corridor_episode
from mipcli.report import blank_axes, embedded_images, episode_report, page_shows_content, summary_report
from mipcli.report.check import find_chromium, layout_overflow
from mipcli.report.plots import save_figure

WALLS = [np.array([[-1, 3.5], [41, 3.5], [41, 4.5], [-1, 4.5]]), np.array([[-1, -3.5], [41, -3.5], [41, -4.5], [-1, -4.5]])]


def _episode(seed=1, duration=30.0):
    ep = corridor_episode(duration=duration, count=20, seed=seed)
    ep.static_map = StaticMap.from_polygons(WALLS, bounds=(-2, -6, 42, 6), resolution=0.1)
    ep.goal = np.array([30.0, 0.0])
    # One person walks 0.45 m ahead of the robot's front (0.75 m from its centre) from 5 to 8 s, so
    # the density in front is not 0 throughout (the corridor's lanes keep everyone else aside).
    peds = ep.pedestrians
    ahead = (peds.ids == peds.ids[0]) & (peds.row_t >= 5.0) & (peds.row_t <= 8.0)
    xy, theta = ep.robot.pose_at(peds.row_t[ahead])
    peds.xy[ahead] = xy + 0.75 * np.column_stack([np.cos(theta), np.sin(theta)])
    cf = corridor_episode(duration=duration, count=20, seed=seed).pedestrians
    cf.xy[:, 1] += 0.05 * np.sin(cf.row_t)  # a visible, known deviation
    ep.counterfactual = cf
    t = ep.robot.t[::10]
    ep.plan = PlanRecord(t=t, idp=0.5 + 0.1 * np.sin(t), fdp=1.0 + 0.05 * t)
    return ep


def _fake_scorer(observation, trajectory, config):
    # Stands in for the planner's models in page tests (they have their own tests).
    return float(len(observation.crowd)) / 10.0, float(np.ptp(trajectory.xy[:, 0]))


def _assert_every_plot_has_data(page_text, names):
    images = embedded_images(page_text)
    assert [n for n, _, _ in images] == names
    for name, png, boxes in images:
        assert boxes, name
        assert blank_axes(png, boxes) == [], name


def test_blank_axes_are_caught_and_drawn_ones_pass(tmp_path):
    fig = Figure(figsize=(4, 3))
    empty, drawn = fig.subplots(1, 2)
    drawn.plot([0, 1, 2], [0, 2, 1])
    for ax in (empty, drawn):
        ax._mip_data = True
    saved = save_figure(fig, folder=tmp_path, name="two")
    assert blank_axes(saved.png_bytes, saved.axes) == [0]
    assert (tmp_path / "two.svg").read_text().startswith("<?xml")


def test_episode_page_embeds_every_figure_with_data(tmp_path):
    ep = _episode()
    detail = score_episode_detailed(episode=ep, config=MetricsConfig(realised_rate=0.5), scorer=_fake_scorer,
                                    flow=lambda *args: "flow")
    paths = [(float(t), ep.robot.xy[i: i + 40]) for i, t in enumerate(ep.robot.t) if i % 10 == 0]
    report = episode_report(episode=ep, detail=detail, folder=tmp_path, paths=paths)
    page = report.html.read_text()
    _assert_every_plot_has_data(page, ["trajectories", "flow", "timeseries"])
    assert len(report.figures[2].axes) == 4  # speed, density, IDP, FDP
    for name in ("trajectories", "flow", "timeseries"):
        assert (tmp_path / f"{name}.svg").is_file() and (tmp_path / f"{name}.png").is_file()
    md = report.markdown.read_text()
    assert "![Robot and pedestrian trajectories over the map](trajectories.png)" in md
    assert "| deviation_max_m |" in md


def test_summary_page_tables_distributions_and_correlation(tmp_path):
    rows = []
    for seed in range(4):
        for policy in ("mip", "straight"):
            ep = _episode(seed=seed, duration=20.0 + 5 * seed)
            ep.policy, ep.scenario = policy, "NC-DT"
            rows.append(score_episode(episode=ep, config=MetricsConfig(realised_rate=0)))
    scores = pd.concat(rows, ignore_index=True)
    report = summary_report(scores=scores, folder=tmp_path, title="grid")
    page = report.html.read_text()
    _assert_every_plot_has_data(page, ["distributions"])
    assert "Table II layout: no minor counterflow" in page and "Spearman" in page
    # Table II (NC-DT), the outcomes by fault, the extra metrics (2), the correlation
    assert page.count('<table class="scores">') == 5
    assert "At Fault (%)" in page
    md = report.markdown.read_text()
    assert md.startswith("# grid") and "| NC-DT | mip | 4 |" in md
    tidy = pd.read_csv(tmp_path / "summary.csv")
    row = tidy[(tidy["policy"] == "mip") & (tidy["metric"] == "timeout")].iloc[0]
    assert row["episodes"] == 4 and row["mean"] == pytest.approx(100.0 * row["total"] / 4)
    assert (scores[scores["policy"] == "mip"]["timeout"].sum()) == row["total"]


def test_cli_report_on_a_table_and_on_a_log(tmp_path, capsys):
    ep = _episode(duration=15.0)
    ep.outcome = OutcomeRecord(status="timeout", time=float(ep.robot.t[-1]), time_limit=15.0, scenario="NC",
                               policy="straight", seed=1)
    log = tmp_path / "e.mcap"
    with LogWriter(str(log), command="test") as writer:
        write_episode_log(writer, ep)
    fast = ["--set", "metrics.realised_rate=0"]
    assert main(["report", str(log), "-o", str(tmp_path / "page"), *fast]) == 0
    _assert_every_plot_has_data((tmp_path / "page" / "index.html").read_text(), ["trajectories", "flow", "timeseries"])
    table = tmp_path / "s.csv"
    assert main(["score", str(log), "-o", str(table), *fast]) == 0
    assert main(["report", str(table), str(table), "-o", str(tmp_path / "summary"), *fast]) == 0
    assert "| NC | straight | 2 |" in (tmp_path / "summary" / "summary.md").read_text()
    # A log without /mip/metrics among several is scored on the way.
    assert main(["report", str(log), str(table), "-o", str(tmp_path / "mixed"), *fast]) == 0
    assert "| NC | straight | 2 |" in (tmp_path / "mixed" / "summary.md").read_text()
    assert main(["report", str(table), "-o", str(tmp_path / "no" / "such")]) == 5
    err = capsys.readouterr().err
    assert "has no /mip/metrics: scoring it now" in err and "Traceback" not in err


def _bench_scores(methods=("mip", "straight", "orca", "dwa", "social-force"), episodes=4):
    """A bench-sized score table: two scenarios, several methods, every metric with a value
    (wide cells), `straight` colliding in every episode."""
    rng = np.random.default_rng(5)
    rows = []
    for scenario in ("NC-DT", "NC-UT-CF"):
        for policy in methods:
            for e in range(episodes):
                status = "collision" if policy == "straight" else ("goal", "timeout")[e % 2]
                row = {c: 0.0 if c in RATE_COLUMNS else float(rng.uniform(0.0, 99.0)) for c in NUMERIC_COLUMNS}
                row.update(scenario=scenario, policy=policy, episode=f"{scenario}/{policy}/{e}", seed=float(e),
                           outcome=status, outcome_source="log", partial=False, warnings="", missing="",
                           success=float(status == "goal"), timeout=float(status == "timeout"),
                           collision=float(status == "collision"),
                           execution_time_s={"collision": 3.0, "timeout": 60.0}.get(status, 40.0 + e))
                rows.append(row)
    return pd.DataFrame(rows, columns=COLUMNS)


@pytest.mark.slow
@pytest.mark.skipif(find_chromium() is None, reason="no headless Chromium on this machine (.ci/run installs it)")
def test_the_pages_render_in_chromium_and_fit_a_1280_px_window(tmp_path):
    from matplotlib import image

    ep = _episode(duration=15.0)
    detail = score_episode_detailed(episode=ep, config=MetricsConfig(realised_rate=0.5), scorer=_fake_scorer,
                                    flow=lambda *args: "flow")
    page = episode_report(episode=ep, detail=detail, folder=tmp_path / "episode")
    bench = summary_report(scores=_bench_scores(), folder=tmp_path / "bench", title="mip bench")
    for report, height in ((page, 1800), (bench, 2400)):
        shot = tmp_path / f"{report.html.parent.name}.png"
        layout = layout_overflow(report.html, width=1280, height=height, png=shot)
        assert layout["over"] == [] and layout["scroll_width"] <= layout["width"] == 1280, (report.html, layout)
        assert page_shows_content(shot)
        assert image.imread(io.BytesIO(shot.read_bytes()), format="png").shape[:2] == (height, 1280)
    # The check can fail: without the scrolling boxes the widest table sticks out of the page.
    bare = tmp_path / "bench" / "bare.html"
    bare.write_text(bench.html.read_text().replace("div.wide { overflow-x: auto; }", "")
                    .replace("<table", '<table style="white-space: nowrap"'))
    layout = layout_overflow(bare, width=1280)
    assert layout["scroll_width"] > 1280 and any(o.startswith(("div.wide", "table")) for o in layout["over"]), layout


def test_the_flow_figure_draws_the_logs_own_flow_field(tmp_path):
    from mipcli.flow import FlowGrid, FlowPrediction
    from mipcli.log import open_log
    from mipcli.log.codecs.flow import flow_field_msg
    from mipcli.log.codecs.episode import read_episode
    from mipcli.pipeline.report import flow_field_at

    ep = _episode(duration=10.0)
    grid = FlowGrid(origin=(0.0, -3.0), resolution=0.5, shape=(12, 80))
    rho = np.zeros((1, 12, 80), np.float32)
    rho[0, 6, 10:30] = 2.0  # a dense stripe the estimator from the people would not draw
    field = FlowPrediction(t0=4.0, times=np.array([4.0]), grid=grid, rho=rho, v=np.zeros((1, 12, 80, 2), np.float32))
    log = tmp_path / "flow.mcap"
    with LogWriter(str(log), command="test") as writer:
        write_episode_log(writer, ep)
        msg = flow_field_msg(field, frame_id="map", kind="current", kernel_radius=0.7, people=20, model="test")
        writer.write("/mip/flow/current", "mip_msgs/msg/FlowField", msg, int(4e9))
    with open_log(str(log)) as reader:
        assert flow_field_at(reader, 4.3) is not None and flow_field_at(reader, 9.0) is None
        episode_log = read_episode(reader)
        detail = score_episode_detailed(episode=episode_log.episode, config=MetricsConfig(realised_rate=0))
        report = episode_report(episode=episode_log.episode, detail=detail, folder=tmp_path / "page",
                                flow_field=lambda t: field)
    _assert_every_plot_has_data(report.html.read_text(), ["trajectories", "flow", "timeseries"])
    assert "the log's flow field" in (tmp_path / "page" / "flow.svg").read_text()
