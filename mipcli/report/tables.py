"""Tables in the layout of the paper's Tables II-IV: scenario x method, one column per metric,
mean and a confidence interval, the best value of each column within a scenario marked.
Timeout rate and execution time are ranked over the episodes that did not collide and that
reached the goal (:data:`RANKING_NOTE`).

The paper reports freezing and frontal interactions as totals over a configuration's episodes;
so do these tables, with the per-episode mean beside the total.
"""

from __future__ import annotations

import html
from dataclasses import dataclass

import numpy as np
import pandas as pd

from mipcli.metrics.aggregate import COUNT_COLUMNS, summarise_scores


@dataclass(frozen=True)
class Column:
    """One table column: the score ``metric``, its ``title`` (with units), whether a larger value
    is better (``higher``; None: no best is marked), the number of decimals, and over which
    episodes the best is ranked (``rank_among``: "" all; "no_collision" or "success": only
    those episodes, so that a method is never best for ending early by colliding; see
    :func:`paper_table`)."""

    metric: str
    title: str
    higher: bool | None
    decimals: int = 2
    rank_among: str = ""


PAPER_TABLE = (
    Column("complete_ratio_pct", "Complete Ratio (%)", True),
    Column("success", "Success Rate (%)", True),
    Column("timeout", "Timeout Rate (%)", False, rank_among="no_collision"),
    Column("collision", "Collision Rate (%)", False),
    Column("freezing_count", "Freezing Num", False, 0),
    Column("jerk_m_per_s3", "Jerk (m/s^3)", False, 3),
    Column("frontal_interactions", "Frontal Interact Num", False, 0),
    Column("cumulative_density_s_per_m2", "Cumulative Density (s/m^2)", False, 3),
    Column("execution_time_s", "Execution Time (s)", False, 3, rank_among="success"),
)

EXTRA_TABLE = (
    Column("time_to_goal_s", "Time to Goal (s)", False),
    Column("pedestrians_met", "Peds Met", None, 1),
    Column("minor_flow_pedestrians_met", "Minor Flow Peds Met", None, 1),
    Column("min_distance_m", "Min Distance (m)", True),
    Column("path_length_m", "Path Length (m)", None),
    Column("path_irregularity_rad_per_m", "Path Irregularity (rad/m)", False, 3),
    Column("idp_realised_mean", "IDP realised mean", False, 3),
    Column("fdp_realised_mean", "FDP realised mean", False, 3),
    Column("idp_predicted_mean", "IDP predicted mean", False, 3),
    Column("fdp_predicted_mean", "FDP predicted mean", False, 3),
    Column("deviation_mean_m", "Ped Deviation mean (m)", False, 3),
    Column("deviation_max_m", "Ped Deviation max (m)", False, 3),
)

# The collision rate split by who moved into whom (mipcli.metrics.safety: at fault when the robot's
# speed towards the person exceeds the fault speed at contact) and the episodes that ended by leaving
# the scenario's area: a method is judged on what it did, not on being walked into while standing.
OUTCOME_TABLE = (
    Column("collision", "Collision Rate (%)", False),
    Column("collisions_at_fault", "At Fault (%)", False),
    Column("collisions_not_at_fault", "Not At Fault (%)", False),
    Column("left_area", "Left Area (%)", False),
)

# The extra metrics in two tables, so that each fits a 1280 px window beside the three key columns.
EXTRA_GROUPS = (
    ("collisions by fault, episodes that left the area", OUTCOME_TABLE),
    ("people met, distances, path shape", EXTRA_TABLE[:6]),
    ("disturbance (IDP, FDP, pedestrian deviation)", EXTRA_TABLE[6:]),
)


@dataclass
class Table:
    """A rendered table: ``cells`` (rows x columns of text), ``best`` (same shape, bool),
    ``columns`` (titles), ``data`` (the tidy numbers behind it)."""

    cells: pd.DataFrame
    best: pd.DataFrame
    data: pd.DataFrame
    title: str = ""

    def to_markdown(self) -> str:
        """GitHub Markdown; the best value of a column within a scenario is **bold**."""
        cols = list(self.cells.columns)
        lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for i in range(len(self.cells)):
            row = []
            for c in cols:
                text = str(self.cells.iloc[i][c])
                row.append(f"**{text}**" if self.best.iloc[i][c] else text)
            lines.append("| " + " | ".join(row) + " |")
        return "\n".join(lines) + "\n"

    def to_html(self) -> str:
        """An HTML table; best cells have class "best" (bold)."""
        cols = list(self.cells.columns)
        out = ['<div class="wide"><table class="scores">', "<thead><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cols)
               + "</tr></thead>", "<tbody>"]
        for i in range(len(self.cells)):
            tds = []
            for c in cols:
                cls = ' class="best"' if self.best.iloc[i][c] else ""
                tds.append(f"<td{cls}>{_cell_html(str(self.cells.iloc[i][c]))}</td>")
            out.append("<tr>" + "".join(tds) + "</tr>")
        out.append("</tbody></table></div>")
        return "\n".join(out)


def _cell_html(text: str) -> str:
    """A cell with its interval on a second, smaller line (the tables stay narrow)."""
    for opener in (" (", " ["):  # a count's "(mean [interval])" first, else a mean's "[interval]"
        main, sep, rest = text.partition(opener)
        if sep:
            return f'{html.escape(main)}<br><span class="ci">{opener.strip()}{html.escape(rest)}</span>'
    return html.escape(text)


def _format(value: float, lo: float, hi: float, decimals: int) -> str:
    if not np.isfinite(value):
        return "-"
    text = f"{value:.{decimals}f}"
    if np.isfinite(lo) and np.isfinite(hi):
        text += f" [{lo:.{decimals}f}, {hi:.{decimals}f}]"
    return text


def paper_table(
    *,
    scores: pd.DataFrame,
    columns: tuple[Column, ...] = PAPER_TABLE,
    scenario: str = "scenario",
    method: str = "policy",
    confidence: float = 0.95,
    title: str = "",
) -> Table:
    r"""Scenario x method table of ``columns`` from per-episode ``scores``.

    Each cell is the mean with its ``confidence`` interval (rates: percent with a Wilson
    interval; counts: the total over the episodes, then the per-episode mean and its interval in
    parentheses). Within each scenario the best mean of each column (highest or lowest as the
    column says, compared as printed; ties all marked) is flagged in ``best``. A column with no value reads "-".

    A column with ``rank_among`` is ranked on a subset of each method's episodes, not on the
    printed mean: "no_collision" ranks the timeout rate as the share of the episodes without a
    collision that timed out, :math:`100\,n_{timeout} / (n_{goal} + n_{timeout})` %;
    "success" ranks the execution time as the mean over the episodes that reached the goal. A
    method with no such episode gets no mark (it still counts as a competitor: the only method
    that reached the goal is marked best among two). A collision ends an episode early, before it can
    time out, so the printed timeout rate and execution time of a method that collides are low
    for the wrong reason; timeouts run to the limit, so among finished episodes they say nothing.
    """
    metrics = tuple(c.metric for c in columns if c.metric in scores.columns)
    summary = summarise_scores(scores=scores, by=(scenario, method), metrics=metrics, confidence=confidence)
    keys = summary[[scenario, method]].drop_duplicates().reset_index(drop=True)
    counts = scores.groupby([scenario, method], sort=True, dropna=False).size()
    cells, best, rank_values = [], [], []
    for _, key in keys.iterrows():
        row_cells = {"Scenario": key[scenario], "Method": key[method],
                     "Episodes": str(int(counts.loc[(key[scenario], key[method])]))}
        row_values = {}
        part = summary[(summary[scenario] == key[scenario]) & (summary[method] == key[method])].set_index("metric")
        for col in columns:
            if col.metric not in part.index:
                row_cells[col.title] = "-"
                row_values[col.title] = np.nan
                continue
            r = part.loc[col.metric]
            if r["kind"] == "count":
                text = "-" if r["episodes"] == 0 else f"{r['total']:.0f} ({_format(r['mean'], r['ci_low'], r['ci_high'], 2)})"
                value = r["mean"]  # per-episode, so configurations with fewer episodes compare fairly
            else:
                text = _format(r["mean"], r["ci_low"], r["ci_high"], col.decimals)
                value = r["mean"]
            row_cells[col.title] = text
            row_values[col.title] = value
        cells.append(row_cells)
        rank_values.append(row_values)
    cells_df = pd.DataFrame(cells)
    values = pd.DataFrame(rank_values)
    printed = values.copy()  # how many methods compete: those with a printed value
    for col in columns:
        if col.rank_among and col.title in values:
            values[col.title] = _ranked_subset(scores, keys, col, scenario=scenario, method=method)
    best_df = pd.DataFrame(False, index=cells_df.index, columns=cells_df.columns)
    for col in columns:
        if col.higher is None or col.title not in values:
            continue
        for _, idx in cells_df.groupby("Scenario", sort=False).groups.items():
            # Compared as printed, so that values shown equal are tied.
            v = values.loc[idx, col.title].astype(float).round(col.decimals if col.metric not in COUNT_COLUMNS else 2)
            if printed.loc[idx, col.title].notna().sum() < 2 or not v.notna().any():
                continue
            target = v.max() if col.higher else v.min()
            best_df.loc[idx, col.title] = (v == target) & v.notna()
    return Table(cells=cells_df, best=best_df, data=summary, title=title)


RANKING_NOTE = ("Timeout rate and execution time are marked best among the episodes that did not collide "
                "(the share of them that timed out) and that reached the goal (their mean execution time): "
                "a method that collides ends its episodes early, so its printed timeout rate and execution "
                "time are low for the wrong reason, and it is never marked best on them for that.")


def _ranked_subset(scores: pd.DataFrame, keys: pd.DataFrame, col: Column, *, scenario: str, method: str) -> np.ndarray:
    """Per row of ``keys``: the value ``col`` is ranked on (see :func:`paper_table`), NaN
    without episodes to rank (then no mark)."""
    out = np.full(len(keys), np.nan)
    for i, (_, key) in enumerate(keys.iterrows()):
        rows = scores[(scores[scenario] == key[scenario]) & (scores[method] == key[method])]
        if col.rank_among == "no_collision":
            keep = rows["collision"].to_numpy(dtype=float) == 0
            scale = 100.0  # rates print in percent
        elif col.rank_among == "success":
            keep = rows["success"].to_numpy(dtype=float) == 1
            scale = 1.0
        else:
            raise ValueError(f"rank_among={col.rank_among!r}: expected '', 'no_collision' or 'success'")
        v = rows[col.metric].to_numpy(dtype=float)[keep]
        v = v[np.isfinite(v)]
        if v.size:
            out[i] = scale * float(v.mean())
    return out


PAPER_GROUPS = (
    ("Table II layout: no minor counterflow", "no-cf"),
    ("Table III layout: with minor counterflow", "cf"),
    ("Table IV layout: open terrain", "open"),
    ("Other scenarios", "other"),
)


def paper_group(scenario: str) -> str:
    """Which of the paper's tables a scenario belongs in, by the built-in names: ``open``
    (OPEN-*: Table IV), ``cf`` (*-CF: with the minor counterflow, Table III), ``no-cf`` (NC, FI
    and BA without it, Table II), else ``other`` (user scenarios)."""
    name = str(scenario).upper()
    if name.startswith("OPEN"):
        return "open"
    if name.split("-")[0] in ("NC", "FI", "BA"):
        return "cf" if name.endswith("-CF") else "no-cf"
    return "other"


def correlation_table(*, correlation: pd.DataFrame) -> Table:
    """The rank correlations of :func:`mipcli.metrics.disturbance_rank_correlation` as a table."""
    rows = []
    for _, r in correlation.iterrows():
        rho = "-" if not np.isfinite(r["spearman_rho"]) else f"{r['spearman_rho']:.3f}"
        p = "-" if not np.isfinite(r["p_value"]) else f"{r['p_value']:.3g}"
        rows.append({"Predictor": r["predictor"], "Ground truth": r["target"], "Episodes": str(int(r["episodes"])),
                     "Spearman rho": rho, "p": p, "Note": r["note"]})
    cells = pd.DataFrame(rows, columns=["Predictor", "Ground truth", "Episodes", "Spearman rho", "p", "Note"])
    return Table(cells=cells, best=pd.DataFrame(False, index=cells.index, columns=cells.columns), data=correlation)


__all__ = ["Column", "RANKING_NOTE", "PAPER_TABLE", "EXTRA_TABLE", "OUTCOME_TABLE", "EXTRA_GROUPS", "PAPER_GROUPS", "Table", "paper_group", "paper_table", "correlation_table"]
