"""``mip track``: multi-target tracking of the detections of a log (docs/perception.md, "Tracking")."""

from __future__ import annotations

from typing import Optional

import typer

from mipcli.commands._common import (
    check_paths,
    ConfigOpt,
    LogArg,
    OutputOpt,
    QuietOpt,
    SetOpt,
    TopicOpt,
    derived_writer,
    open_input,
    progress,
    remaps,
    say,
    stage_params,
)
from mipcli.config import to_table
from mipcli.pipeline import track as pipeline
from mipcli.tracking import TrackerConfig

EXAMPLES = """Examples:
mip track detected.mcap -o tracked.mcap
mip detect sim.mcap -o - | mip track - -o tracked.mcap --truth /sim/pedestrians --truth-range 8
"""


def register(app: typer.Typer) -> None:
    @app.command(epilog=EXAMPLES)
    def track(
        log: LogArg,
        output: OutputOpt = "-",
        config: ConfigOpt = None,
        set_: SetOpt = None,
        topic: TopicOpt = None,
        quiet: QuietOpt = False,
        truth: Optional[str] = typer.Option(
            None, "--truth", metavar="TOPIC",
            help="Score the tracks against a ground-truth PersonArray topic of the input (e.g. /sim/pedestrians): "
            "MOTA, IDF1, id switches on stderr.", show_default=False),
        match_distance: float = typer.Option(0.5, "--match-distance", metavar="M",
                                             help="With --truth: a track matches a true person within M metres."),
        truth_range: Optional[float] = typer.Option(
            None, "--truth-range", metavar="M",
            help="With --truth: score only people and tracks within M metres of the robot (the sensors' reach).",
            show_default=False),
    ) -> None:
        """Track pedestrians: /mip/detections -> /mip/tracks.

        World-frame constant-velocity Kalman filters with gated nearest-neighbour association;
        parameters: the [track] table of --config (mipcli.tracking.TrackerConfig).
        """
        params = stage_params(TrackerConfig, "track", config, set_)
        names = remaps(topic, defaults=pipeline.TOPICS)
        check_paths(output, log)
        with open_input(log) as reader, derived_writer(
            output, reader, "track", to_table(params), replaces=[names["tracks"]]
        ) as writer:
            summary = pipeline.run(
                reader, writer, config=params, topics=names,
                progress=lambda items: progress(items, total=reader.message_count, description="tracking", quiet=quiet),
                warn=lambda text: say(f"mip track: warning: {text}", quiet=quiet),
                collect=truth is not None,
            )
            if truth is not None:
                table, tracks = pipeline.truth_table(reader, topic=truth), summary.tracks
                if truth_range is not None:  # both sides, so that tracks beyond the range are not FPs
                    table, tracks = (pipeline.within_range(d, reader, max_range=truth_range, frame=summary.frame_id,
                                                           topics=names) for d in (table, tracks))
                scores = pipeline.score_tracks(tracks, table, match_distance=match_distance,
                                               frame_times=summary.frame_times)
                row = scores.iloc[0]
                within = "" if truth_range is None else f" within {truth_range:g} m"
                say(f"mip track: vs {truth}{within} at {match_distance:g} m: MOTA {row['mota']:.3f}, IDF1 {row['idf1']:.3f}, "
                    f"id switches {int(row['id_switches'])}, FP {int(row['fp'])}, FN {int(row['fn'])}, GT {int(row['gt'])}")
        say(f"mip track: {summary.frames} frames, {summary.track_ids} tracks, frame {summary.frame_id or '-'}",
            quiet=quiet)
