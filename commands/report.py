"""``mip report``: tables and plots of scored episodes, or the page of one episode (docs/report.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mipcli.commands._common import ConfigOpt, QuietOpt, SetOpt, TopicOpt, full_config, open_input, remaps, say
from mipcli.commands._common import stage_params
from mipcli.config import section
from mipcli.errors import OutputError
from mipcli.log.codecs.episode import read_episode
from mipcli.metrics import MetricsConfig, score_episode_detailed
from mipcli.pipeline import report as pipeline
from mipcli.report import summary_report
from mipcli.robot import robot_from_config


EXAMPLES = """Examples:
mip report scores.csv -o report/ --title "NC-UT, 5 episodes"
mip report planned.mcap -o episode/
"""


def _output_folder(output: str) -> Path:
    folder = Path(output)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"-o {output}: exists and is not a folder")
    if not folder.parent.is_dir():
        raise OutputError(f"-o {output}: its parent folder {folder.parent} does not exist")
    folder.mkdir(exist_ok=True)
    return folder


def register(app: typer.Typer) -> None:
    @app.command(epilog=EXAMPLES)
    def report(
        inputs: Annotated[list[str], typer.Argument(metavar="SCORES", help="Score tables (.csv, .parquet) or "
                                                    "logs with /mip/metrics (mip score's output); a single episode "
                                                    "log gives that episode's page.", show_default=False)],
        output: Annotated[str, typer.Option("-o", "--output", metavar="FOLDER",
                                            help="Folder for index.html, summary.md and the figures (PNG + SVG).")],
        title: Annotated[str, typer.Option("--title", metavar="TEXT", help="Title of the page (default: \"mip report\", or \"Episode NAME\" for one episode).", show_default=False)] = "",
        config: ConfigOpt = None,
        set_: SetOpt = None,
        topic: TopicOpt = None,
        quiet: QuietOpt = False,
    ) -> None:
        """Write an HTML + Markdown report of scored episodes, or the page of one episode.

        For score tables: the paper's Tables II-IV layout (scenario x method, mean [95 % CI], best
        in bold), metric distributions and the predicted-vs-true disturbance correlation. For one
        episode log: its trajectories, flow fields, and speed / IDP / FDP over time.
        """
        params = stage_params(MetricsConfig, "metrics", config, set_)
        tables = full_config(config, set_)
        model = robot_from_config(section(tables, "robot")) if "robot" in tables else None
        names = remaps(topic, defaults=pipeline.TOPICS)
        folder = _output_folder(output)
        if len(inputs) == 1 and not pipeline.is_table(inputs[0]):
            with open_input(inputs[0]) as reader:
                if pipeline.has_episode(reader, topics=names):
                    page, driving = pipeline.episode_page(reader, folder=folder, params=params, topics=names,
                                                          model=model, title=title or None)
                    if driving.replayed:
                        say(f"mip report: {driving.banner()}", quiet=quiet)
                    say(f"mip report: {page.html} ({len(page.figures)} figures)", quiet=quiet)
                    return

        def score_now(reader):
            episode_log = read_episode(reader, topics=names, model=model)
            return score_episode_detailed(episode=episode_log.episode, config=params).row

        scores = pipeline.load_scores(inputs, score_missing=score_now,
                                      warn=lambda text: say(f"mip report: {text}", quiet=quiet))
        page = summary_report(scores=scores, folder=folder, title=title or "mip report")
        say(f"mip report: {page.html} ({len(scores)} episodes, {len(page.figures)} figures)", quiet=quiet)
