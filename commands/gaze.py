"""``mip gaze``: per-track awareness of the robot from body heading and faces (docs/perception.md,
"Gaze and awareness")."""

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
from mipcli.pipeline import gaze as pipeline
from mipcli.pipeline.track import truth_table

EXAMPLES = """Examples:
mip gaze tracked.mcap -o aware.mcap
mip gaze tracked.mcap -o aware.mcap --truth /sim/pedestrians
"""


def register(app: typer.Typer) -> None:
    @app.command(epilog=EXAMPLES)
    def gaze(
        log: LogArg,
        output: OutputOpt = "-",
        config: ConfigOpt = None,
        set_: SetOpt = None,
        topic: TopicOpt = None,
        quiet: QuietOpt = False,
        truth: Optional[str] = typer.Option(
            None, "--truth", metavar="TOPIC",
            help="Score the awareness against a ground-truth PersonArray topic of the input (e.g. /sim/pedestrians): "
            "accuracy, precision and recall of 'aware' per evidence on stderr.", show_default=False),
    ) -> None:
        """Judge whether each tracked person is aware of the robot: /mip/tracks -> /mip/awareness.

        Uses the body heading and, where the log has them, camera boxes or images; each judgement
        names the evidence used (body, head, both, none). Parameters: the [gaze] table of --config.
        """
        params = stage_params(pipeline.GazeConfig, "gaze", config, set_)
        names = remaps(topic, defaults=pipeline.TOPICS)
        check_paths(output, log)
        with open_input(log) as reader, derived_writer(
            output, reader, "gaze", to_table(params), replaces=[names["awareness"]]
        ) as writer:
            s = pipeline.run(
                reader, writer, config=params, topics=names,
                progress=lambda items: progress(items, total=reader.message_count, description="gaze", quiet=quiet),
                warn=lambda text: say(f"mip gaze: warning: {text}", quiet=quiet),
                collect=truth is not None,
            )
            if truth is not None:
                scores = pipeline.score_awareness(s.awareness, s.tracks, truth_table(reader, topic=truth))
                say(f"mip gaze: vs {truth}:\n" + scores.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
        ev = ", ".join(f"{k} {v}" for k, v in s.evidence.items())
        say(f"mip gaze: {s.frames} frames, {s.aware} of {s.people} person-frames aware; evidence: {ev}; "
            f"{s.camera_frames} camera frames used", quiet=quiet)
