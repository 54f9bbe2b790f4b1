"""``mip score``: every episode metric of one or more logs (docs/metrics.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mipcli.commands._common import (
    check_paths,
    ConfigOpt,
    QuietOpt,
    SetOpt,
    TopicOpt,
    derived_writer,
    full_config,
    open_input,
    progress,
    remaps,
    say,
    stage_params,
)
from mipcli.config import section, to_table
from mipcli.log import LogWriter
from mipcli.metrics.table import TABLE_SUFFIXES, check_table_output, write_table
from mipcli.pipeline import score as pipeline
from mipcli.metrics import MetricsConfig, disturbance_rank_correlation
from mipcli.robot import robot_from_config

EXAMPLES = """Examples:
mip score sim.mcap -o scores.csv
mip score bench/episodes/*/*/*.mcap -o scores.parquet
"""


def _planner_config(tables: dict):
    try:
        from mipcli.planning import planner_config  # noqa: PLC0415 - optional stage
    except (ImportError, AttributeError):
        return None
    return planner_config(section(tables, "planner"))


def _flow_predictor(tables: dict):
    try:
        from mipcli.flow import FlowConfig  # noqa: PLC0415 - optional stage
    except ImportError:
        return None
    from mipcli.config import build
    from mipcli.metrics.intrusiveness import default_flow_predictor

    return default_flow_predictor(build(FlowConfig, section(tables, "flow"), where="flow"))


def register(app: typer.Typer) -> None:
    @app.command(epilog=EXAMPLES)
    def score(
        logs: Annotated[list[str], typer.Argument(metavar="LOG", help="Episode logs (MCAP, rosbag2 folder, "
                                                  "ROS 1 bag, or - for standard input).", show_default=False)],
        output: Annotated[str, typer.Option("-o", "--output", metavar="OUT",
                                            help="scores.csv or scores.parquet (a table, one row per episode), or "
                                            "OUT.mcap / - (an MCAP log with /mip/metrics: with one input, the "
                                            "input's messages plus the metrics; with several, the metrics only).")],
        metrics_only: Annotated[bool, typer.Option("--metrics-only", help="With one input and an MCAP output, "
                                                   "write only /mip/metrics, not a copy of the input.")] = False,
        config: ConfigOpt = None,
        set_: SetOpt = None,
        topic: TopicOpt = None,
        quiet: QuietOpt = False,
    ) -> None:
        """Score episodes: every metric of docs/metrics.md, one row per log.

        The paper's nine metrics, people met, distances, path shape, the predicted and realised
        IDP/FDP and, with a counterfactual, the true disturbance.
        """
        params = stage_params(MetricsConfig, "metrics", config, set_)
        check_paths(None if Path(output).suffix.lower() in TABLE_SUFFIXES else output, *logs)
        tables = full_config(config, set_)
        model = robot_from_config(section(tables, "robot")) if "robot" in tables else None
        planner_cfg = _planner_config(tables)
        flow = _flow_predictor(tables) if params.realised_rate > 0 else None
        names = remaps(topic, defaults=pipeline.TOPICS)
        as_table = Path(output).suffix.lower() in TABLE_SUFFIXES
        if as_table:
            check_table_output(output, inputs=logs)
        rows = []

        def score_each(writer=None):
            for log in progress(logs, total=len(logs), description="scoring", quiet=quiet):
                with open_input(log) as reader:
                    row, episode_log = pipeline.score_log(reader, config=params, model=model,
                                                          planner_config=planner_cfg, topics=names, flow=flow)
                rows.append(row)
                if writer is not None:
                    pipeline.write_metrics(writer, row, log_time_ns=episode_log.end_log_time_ns)

        if as_table:
            score_each()
        elif len(logs) == 1 and not metrics_only:
            with open_input(logs[0]) as reader, derived_writer(output, reader, "score", to_table(params),
                                                              replaces=[pipeline.METRICS_TOPIC]) as writer:
                row, _ = pipeline.score_log(reader, config=params, model=model, planner_config=planner_cfg,
                                            topics=names, copy_to=writer, flow=flow)
                rows.append(row)
        else:
            with LogWriter(output, command="score", params=to_table(params), argv=["mip", "score", *logs]) as writer:
                score_each(writer)
        import pandas as pd

        scores = pd.concat(rows, ignore_index=True)
        if as_table:
            write_table(scores, output, inputs=logs)
        for _, r in scores.iterrows():
            flag = " (partial)" if r["partial"] else ""
            why = next((part.split(": ", 1)[1] for part in r["missing"].split("; ")
                        if part.startswith("success")), "")
            outcome = r["outcome"] or (f"outcome unknown ({why})" if why else "outcome unknown")
            say(f"mip score: {r['episode']}: {outcome}{flag}", quiet=quiet)
            if r["warnings"]:
                say(f"mip score: warning: {r['episode']}: {r['warnings']}", quiet=quiet)
        correlation = disturbance_rank_correlation(scores=scores)
        for _, c in correlation[correlation["spearman_rho"].notna()].iterrows():
            say(f"mip score: Spearman {c['predictor']} vs {c['target']}: rho = {c['spearman_rho']:.3f} "
                f"(p = {c['p_value']:.3g}, {c['episodes']} episodes)", quiet=quiet)
