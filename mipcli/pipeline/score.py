"""``mip score`` over logs: read an episode through :mod:`mipcli.log.codecs.episode`, score it
with :mod:`mipcli.metrics`, write the score rows as ``/mip/metrics`` messages
(:mod:`mipcli.log.codecs.metrics`). Score tables (CSV/Parquet) are :mod:`mipcli.metrics.table`.
"""

from __future__ import annotations

from typing import Any

from mipcli.log.codecs import metrics as codec
from mipcli.log.codecs.episode import TOPICS, EpisodeLog, read_episode
from mipcli.log.reader import LogReader
from mipcli.robot import RobotModel

METRICS_TOPIC = codec.TOPIC


def score_log(
    reader: LogReader,
    *,
    config: Any = None,
    model: RobotModel | None = None,
    planner_config: Any = None,
    topics: dict[str, str] | None = None,
    copy_to: Any = None,
    scorer: Any = None,
    flow: Any = True,
) -> tuple[Any, EpisodeLog]:
    """Read and score one log: (one-row DataFrame, the EpisodeLog). With ``copy_to`` (an open
    LogWriter), every message is copied through as it streams by and the scores are appended
    on the metrics topic at the log's last log time."""
    from mipcli.metrics import MetricsConfig, score_episode_detailed

    on_message = copy_to.copy if copy_to is not None else None
    episode_log = read_episode(reader, topics=topics, model=model, on_message=on_message)
    detail = score_episode_detailed(episode=episode_log.episode, config=config or MetricsConfig(),
                                    planner_config=planner_config, scorer=scorer, flow=flow)
    if copy_to is not None:
        write_metrics(copy_to, detail.row, log_time_ns=episode_log.end_log_time_ns)
    return detail.row, episode_log


def write_metrics(writer: Any, rows: Any, *, log_time_ns: int, topic: str | None = None) -> None:
    """Each score row as an EpisodeMetrics message on ``topic`` (default /mip/metrics)."""
    for _, row in rows.iterrows():
        msg = codec.row_to_msg(row, time=log_time_ns * 1e-9)
        writer.write(topic or codec.TOPIC, codec.MSGTYPE, msg, log_time_ns)


def read_metrics(reader: LogReader, *, topic: str | None = None) -> Any:
    """The score rows of a log's metrics topic as a DataFrame (empty when it has none)."""
    topic = topic or codec.TOPIC
    rows = []
    if topic in reader.topics:
        reader.require(topic, codec.MSGTYPE)
        rows = [codec.msg_to_row(m.decode()) for m in reader.messages(topics=[topic])]
    return codec.rows_to_frame(rows)


__all__ = ["TOPICS", "METRICS_TOPIC", "score_log", "write_metrics", "read_metrics"]
