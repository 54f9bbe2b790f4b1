"""Reports of scored episodes: paper-layout tables (Tables II-IV), matplotlib figures (PNG + SVG),
a self-contained HTML page and a Markdown summary; and the checks that every plot shows data.

- :func:`summary_report` many episodes (scenario x method tables, distributions, correlation);
- :func:`episode_report` one episode (trajectories, flow fields, time series);
- :mod:`mipcli.report.tables`, :mod:`mipcli.report.plots`, :mod:`mipcli.report.check`;
- :mod:`mipcli.report.driving` who drove the robot, and the planner's braking cycles;
- :mod:`mipcli.report.ablation` the paper's ablation figures (Figs. 8-10) from sweep variants.
"""

from mipcli.report.ablation import ablation_numbers, parse_variant, sweep_series
from mipcli.report.check import blank_axes, embedded_images, layout_overflow, page_shows_content, screenshot
from mipcli.report.page import Report, episode_report, summary_report
from mipcli.report.tables import EXTRA_TABLE, PAPER_TABLE, Column, Table, correlation_table, paper_table

__all__ = [
    "Column",
    "EXTRA_TABLE",
    "PAPER_TABLE",
    "Report",
    "Table",
    "ablation_numbers",
    "blank_axes",
    "correlation_table",
    "embedded_images",
    "episode_report",
    "layout_overflow",
    "page_shows_content",
    "paper_table",
    "parse_variant",
    "screenshot",
    "summary_report",
    "sweep_series",
]
