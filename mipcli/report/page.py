"""Report pages: a self-contained HTML page (figures embedded as PNG, SVG files beside it) and a
Markdown summary, for a set of scored episodes or for one episode."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from mipcli.metrics.aggregate import RATE_COLUMNS, summarise_scores
from mipcli.metrics.disturbance import disturbance_rank_correlation
from mipcli.metrics.episode import Episode
from mipcli.metrics.score import NUMERIC_COLUMNS, EpisodeScore
from mipcli.report import ablation, plots
from mipcli.report.driving import Driving, PlanCycles
from mipcli.report.tables import (
    EXTRA_GROUPS,
    EXTRA_TABLE,
    PAPER_GROUPS,
    PAPER_TABLE,
    RANKING_NOTE,
    Table,
    correlation_table,
    paper_group,
    paper_table,
)

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
table.scores { border-collapse: collapse; font-size: 12px; margin: 1em 0; }
table.scores th, table.scores td { border: 1px solid #ccc; padding: 3px 6px; text-align: right; }
table.scores th { background: #f0f0f0; }
div.wide { overflow-x: auto; }
table.scores td { white-space: nowrap; }
table.scores td.best { font-weight: bold; background: #eaf5ea; }
table.scores .ci { color: #777; font-size: 10px; font-weight: normal; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 12px; color: #555; }
.note { font-size: 12px; color: #666; }
.banner { border-left: 4px solid #c44e52; background: #fbeeee; padding: 0.6em 1em; }
"""


@dataclass
class Report:
    """What was written: the ``html`` and ``markdown`` paths and the figures."""

    html: Path
    markdown: Path
    figures: list[plots.FigureFile] = field(default_factory=list)


def _figure_html(fig: plots.FigureFile) -> str:
    data = base64.b64encode(fig.png_bytes).decode("ascii")
    axes = ";".join(",".join(str(v) for v in box) for box in fig.axes)
    return (f'<figure><img alt="{html.escape(fig.name)}" data-name="{html.escape(fig.name)}" data-axes="{axes}" '
            f'src="data:image/png;base64,{data}"><figcaption>{html.escape(fig.caption)} '
            f'(<a href="{html.escape(fig.svg.name)}">SVG</a>)</figcaption></figure>')


def _write(folder: Path, title: str, blocks_html: list[str], blocks_md: list[str]) -> tuple[Path, Path]:
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>\n"
            f"<h1>{html.escape(title)}</h1>\n" + "\n".join(blocks_html) + "\n</body></html>\n")
    html_path = folder / "index.html"
    md_path = folder / "summary.md"
    html_path.write_text(page)
    md_path.write_text(f"# {title}\n\n" + "\n".join(blocks_md))
    return html_path, md_path


def _table_blocks(heading: str, table: Table, note: str = "") -> tuple[str, str]:
    h = f"<h2>{html.escape(heading)}</h2>\n" + (f'<p class="note">{html.escape(note)}</p>\n' if note else "")
    m = f"## {heading}\n\n" + (f"{note}\n\n" if note else "")
    return h + table.to_html(), m + table.to_markdown() + "\n"


def _figure_blocks(fig: plots.FigureFile) -> tuple[str, str]:
    return _figure_html(fig), f"![{fig.caption}]({fig.png.name})\n\n"


def summary_report(*, scores: pd.DataFrame, folder: Path, title: str = "mip report") -> Report:
    """The report of many episodes: the paper-layout tables (scenario x method, mean [95 %
    interval], best per scenario in bold; one table per paper table the scenarios belong in: II
    without the minor counterflow, III with it, IV open terrain, then any other scenarios), the extra metrics, the rank correlation of
    predicted and true disturbance, for sweep variants the ablation figures
    (:mod:`mipcli.report.ablation`), the metric distributions per method and a list of partial or
    incomplete episodes."""
    folder.mkdir(parents=True, exist_ok=True)
    blocks_h, blocks_m = [], []
    n = len(scores)
    intro = (f"{n} episode(s), {scores['scenario'].nunique()} scenario(s), {scores['policy'].nunique()} method(s). "
             "Cells: mean [95 % confidence interval]; rates with a Wilson interval; freezing and frontal "
             "interactions as the total over the episodes (per-episode mean and interval in parentheses); "
             "the best value of each column within a scenario in bold.")
    blocks_h.append(f"<p>{html.escape(intro)}</p>")
    blocks_m.append(intro + "\n\n")
    groups = scores["scenario"].map(paper_group)
    for heading, key in PAPER_GROUPS:
        part = scores[groups == key]
        if len(part):
            h, m = _table_blocks(f"The paper's metrics, {heading}", paper_table(scores=part, columns=PAPER_TABLE),
                                 RANKING_NOTE)
            blocks_h.append(h)
            blocks_m.append(m)
    for heading, columns in EXTRA_GROUPS:
        h, m = _table_blocks(f"Beside them: {heading}", paper_table(scores=scores, columns=columns))
        blocks_h.append(h)
        blocks_m.append(m)
    correlation = disturbance_rank_correlation(scores=scores)
    if correlation["spearman_rho"].notna().any():
        h, m = _table_blocks("Predicted vs true disturbance (Spearman, across episodes)",
                             correlation_table(correlation=correlation),
                             "Predicted: the planner's IDP/FDP of its chosen trajectory (mean / max over cycles); "
                             "truth: pedestrian path deviation against the robot-absent counterfactual.")
        blocks_h.append(h)
        blocks_m.append(m)
    figures = []
    if ablation.has_sweeps(scores):  # methods like mip@robot.max_speed=1.5 (mip bench --sweep)
        section = ablation.ablation_section(scores, folder=folder)
        h, m = (_table_blocks("Ablation", section.table, section.note) if section.table is not None
                else (f"<h2>Ablation</h2>\n<p class=\"note\">{html.escape(section.note)}</p>", f"## Ablation\n\n{section.note}\n\n"))
        blocks_h.append(h)
        blocks_m.append(m)
        figures.extend(section.figures)  # drawn under the table, before the distributions
    # 0/1 outcomes have no distribution worth a box: their rates are in the table.
    per_episode = [(c.metric, c.title) for c in PAPER_TABLE + EXTRA_TABLE if c.metric not in RATE_COLUMNS]
    dist = plots.distribution_figure(scores=scores, metrics=per_episode)
    if dist is not None:
        figures.append(plots.save_figure(dist, folder=folder, name="distributions",
                                         caption="Per-episode values by method (box: quartiles; points: episodes)"))
    for fig in figures:
        h, m = _figure_blocks(fig)
        blocks_h.append(h)
        blocks_m.append(m)
    flagged = scores[scores["partial"].astype(bool) | (scores["warnings"].astype(str) != "")]
    if len(flagged):
        items = [f"{r['episode']}: {'partial; ' if r['partial'] else ''}{r['warnings']}" for _, r in flagged.iterrows()]
        blocks_h.append("<h2>Episodes with data problems</h2><ul>"
                        + "".join(f"<li>{html.escape(i)}</li>" for i in items) + "</ul>")
        blocks_m.append("## Episodes with data problems\n\n" + "".join(f"- {i}\n" for i in items) + "\n")
    # The numbers behind the tables, tidy (one row per scenario, method and metric), for scripts.
    summarise_scores(scores=scores).to_csv(folder / "summary.csv", index=False, float_format="%.10g")
    html_path, md_path = _write(folder, title, blocks_h, blocks_m)
    return Report(html=html_path, markdown=md_path, figures=figures)


_UNITS = (("_pct", "%"), ("_s_per_m2", "s/m^2"), ("_m_per_s3", "m/s^3"), ("_rad_per_m", "rad/m"), ("_s", "s"),
          ("_m", "m"))


def _value_rows(row: pd.Series) -> pd.DataFrame:
    rows = []
    for c in NUMERIC_COLUMNS:
        value = row[c]
        unit = next((u for suffix, u in _UNITS if c.endswith(suffix)), "")
        rows.append({"Metric": c, "Value": "-" if not np.isfinite(value) else f"{value:.4g}", "Unit": unit})
    return pd.DataFrame(rows)


def episode_report(
    *,
    episode: Episode,
    detail: EpisodeScore,
    folder: Path,
    paths: list[tuple[float, np.ndarray]] | None = None,
    title: str | None = None,
    flow_field: object | None = None,
    driving: Driving | None = None,
    cycles: PlanCycles | None = None,
    density_radius: float = 0.5,
) -> Report:
    """The page of one episode: who drove the robot, its scores (every metric, missing ones with
    the reason), the trajectories over the map, the density and velocity fields with the chosen
    path at the busiest moment, and speed, density in front, IDP and FDP over time.

    ``flow_field``: a FlowPrediction to draw, or a callable time -> FlowPrediction | None (the
    log's own /mip/flow/current near the chosen instant); None estimates the fields from the
    people. ``driving`` (:func:`mipcli.report.driving.who_drove`): the driver, and for a replay
    the warning at the top that the plan was not executed; ``cycles``: the planner's decisions,
    whose braking cycles are counted under it and shaded in the speed panel.
    ``density_radius`` (m): the density region's radius, for the words that replace an empty
    density panel."""
    folder.mkdir(parents=True, exist_ok=True)
    row = detail.row.iloc[0]
    if not title:
        labels = [str(row[c]) for c in ("scenario", "policy") if row[c]]
        if np.isfinite(row["seed"]):
            labels.append(f"seed {int(row['seed'])}")
        name = row["episode"] if row["episode"] not in ("", "-") else " / ".join(labels) or "(unnamed)"
        title = f"Episode {name}"
    driving = driving or Driving(driver=str(row["policy"] or ""), source="/sim/outcome" if row["policy"] else "")
    labels = (f"scenario {row['scenario'] or '-'}, driven by {driving.driver or 'an unknown policy'}, seed "
              f"{'-' if not np.isfinite(row['seed']) else int(row['seed'])}, outcome {row['outcome'] or 'unknown'} "
              f"({row['outcome_source']})" + (", PARTIAL" if row["partial"] else ""))
    blocks_h, blocks_m = [], []
    warning = _replay_warning(driving, cycles, t0=float(episode.robot.t[0]) if len(episode.robot) else 0.0)
    if warning:
        blocks_h.append(f'<p class="banner"><strong>{html.escape(warning[0])}</strong>'
                        + "".join(f"<br>{html.escape(w)}" for w in warning[1:]) + "</p>")
        blocks_m.append("> **" + warning[0] + "**" + "".join(f"\n> {w}" for w in warning[1:]) + "\n\n")
    blocks_h.append(f"<p>{html.escape(labels)}</p>")
    blocks_m.append(labels + "\n\n")
    values = _value_rows(row)
    table = Table(cells=values, best=pd.DataFrame(False, index=values.index, columns=values.columns), data=values)
    h, m = _table_blocks("Scores", table)
    blocks_h.append(h)
    blocks_m.append(m)
    for heading, text in (("Missing", row["missing"]), ("Warnings", row["warnings"])):
        if text:
            items = text.split("; ")
            blocks_h.append(f"<h3>{heading}</h3><ul>" + "".join(f"<li>{html.escape(i)}</li>" for i in items) + "</ul>")
            blocks_m.append(f"### {heading}\n\n" + "".join(f"- {i}\n" for i in items) + "\n")
    figures = []
    if len(episode.robot) or episode.pedestrians is not None:
        figures.append(plots.save_figure(plots.trajectory_figure(episode=episode, detail=detail, title=title),
                                         folder=folder, name="trajectories",
                                         caption="Robot and pedestrian trajectories over the map"))
    instant = plots.busiest_instant(episode=episode)
    field = flow_field(instant) if callable(flow_field) and instant is not None else flow_field
    if instant is not None:
        figures.append(plots.save_figure(plots.flow_figure(episode=episode, time=instant, paths=paths, field=field),
                                         folder=folder, name="flow",
                                         caption=f"Crowd density and velocity with the chosen path (t = {instant:.1f} s, "
                                                 "most people near the robot)"))
    series = plots.timeseries_figure(episode=episode, detail=detail, cycles=cycles,
                                     replayed=driving.replayed)
    if series is not None:
        caption = "Speed (freezing shaded"
        if cycles is not None and len(cycles):
            caption += ("; the planner's speed and its braking cycles"
                        + (", not executed" if driving.replayed else "") + ")")
        else:
            caption += ")"
        caption += ", density in front, IDP and FDP over time"
        if plots.density_in_front_is_empty(detail):
            caption += (f"; no density panel: no pedestrians within {density_radius:g} m ahead of the robot "
                        "at any time")
        figures.append(plots.save_figure(series, folder=folder, name="timeseries", caption=caption))
    for fig in figures:
        h, m = _figure_blocks(fig)
        blocks_h.append(h)
        blocks_m.append(m)
    html_path, md_path = _write(folder, title, blocks_h, blocks_m)
    return Report(html=html_path, markdown=md_path, figures=figures)


def _replay_warning(driving: Driving, cycles: PlanCycles | None, *, t0: float) -> list[str]:
    """The lines of the box at the top of an episode page: for a replay, that the plan was not
    executed and in which cycles (s since ``t0``, the robot's first state) the planner would
    have braked; else nothing."""
    if not driving.replayed:
        return []
    lines = [driving.banner()]
    if cycles is not None and len(cycles):
        braked = cycles.braked()
        fallback = np.asarray(cycles.fallback, bool)
        t = np.asarray(cycles.t, float) - t0
        shown = ", ".join(f"{v:.1f}" for v in t[braked][:12]) + (", ..." if braked.sum() > 12 else "")
        lines.append(f"The planner braked in {int(braked.sum())} of {len(cycles)} cycles"
                     + (f" (at {shown} s since the start)" if braked.any() else "")
                     + f", {int(fallback.sum())} of them braking fallbacks (no candidate survived); "
                     "the speed panel shades them over the speed the robot actually drove.")
    return lines


__all__ = ["Report", "summary_report", "episode_report"]
