"""``mip report`` over logs and score tables: the scores of many inputs, and one episode's page.

Logs are read through :mod:`mipcli.log` (the episode, its ``/mip/metrics`` rows, its flow fields,
the planner's cycles); tables through :mod:`mipcli.metrics.table`; :mod:`mipcli.report` draws from
the plain data.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from mipcli.errors import DataError
from mipcli.log import open_log
from mipcli.log.codecs.episode import TOPICS, chosen_disturbance, has_episode, read_episode
from mipcli.log.codecs.fast import header_stamp_ns, is_little_endian
from mipcli.log.codecs.flow import prediction_from_msg
from mipcli.log.codecs.planning import plan_cycle_from_msg
from mipcli.log.reader import LogReader
from mipcli.metrics.table import is_table, read_table
from mipcli.pipeline.score import METRICS_TOPIC, read_metrics
from mipcli.report.driving import PlanCycles, who_drove


def load_scores(
    paths: Iterable[str],
    *,
    score_missing: Callable[[LogReader], Any] | None = None,
    warn: Callable[[str], None] = lambda text: None,
) -> Any:
    """Score rows of many inputs as one DataFrame: score tables as they are, logs by their
    /mip/metrics records; a log without metrics is scored with ``score_missing(reader)`` (a
    one-row DataFrame) when given, else it is a DataError."""
    import pandas as pd

    frames = []
    for path in paths:
        if is_table(path):
            frames.append(read_table(path))
            continue
        with open_log(path) as reader:
            rows = read_metrics(reader)
            if rows.empty:
                if score_missing is None:
                    raise DataError(f"{reader.display}: no {METRICS_TOPIC} topic; run mip score on it first")
                warn(f"{reader.display} has no {METRICS_TOPIC}: scoring it now")
                rows = score_missing(reader)
            frames.append(rows)
    if not frames:
        raise DataError("no scores to report")
    return pd.concat(frames, ignore_index=True)


def flow_field_at(reader: LogReader, time: float, *, topic: str = "/mip/flow/current",
                  tolerance: float = 1.0) -> Any:
    """The flow stage's field (a :class:`mipcli.flow.FlowPrediction`, first frame = the current
    field) of the ``topic`` message nearest to ``time`` (s, within ``tolerance``), or None when the
    log has none there. Only that message is decoded."""
    if topic not in reader.topics:
        return None
    reader.require(topic, "mip_msgs/msg/FlowField")
    best, best_dt = None, tolerance
    for m in reader.messages(topics=[topic]):
        # The stamp is in the CDR header; read only the header's time from the raw bytes.
        stamp = header_stamp_ns(m.data) if is_little_endian(m.data) else m.log_time_ns
        dt = abs((stamp if stamp > 0 else m.log_time_ns) * 1e-9 - time)
        if dt <= best_dt:
            best, best_dt = m, dt
    if best is None:
        return None
    return prediction_from_msg(best.decode())


def record_cycles(cycles: PlanCycles, decoder: Callable[[Any], Any] = chosen_disturbance) -> Callable[[Any], Any]:
    """A ``plan_decoder`` for :func:`mipcli.log.codecs.episode.read_episode` that records each
    ``/mip/plan/candidates`` message in ``cycles`` and then hands it to ``decoder`` (one decode
    serves both)."""

    def decode(msg: Any) -> Any:
        cycles.add(**plan_cycle_from_msg(msg))
        return decoder(msg)

    return decode


def episode_page(reader: LogReader, *, folder: Any, params: Any, topics: dict[str, str] | None = None,
                 model: Any = None, title: str | None = None) -> tuple[Any, Any]:
    """The page of the episode in ``reader`` (scores, trajectories, flow fields, the planner's
    cycles): (:class:`mipcli.report.Report`, :class:`mipcli.report.driving.Driving`)."""
    from mipcli.metrics import score_episode_detailed
    from mipcli.report import episode_report

    cycles = PlanCycles()
    episode_log = read_episode(reader, topics=topics, model=model, plan_decoder=record_cycles(cycles))
    detail = score_episode_detailed(episode=episode_log.episode, config=params)
    outcome = episode_log.episode.outcome
    driving = who_drove(provenance=reader.provenance, outcome_policy=outcome.policy if outcome else "")
    page = episode_report(episode=episode_log.episode, detail=detail, folder=folder, paths=episode_log.paths,
                          title=title, flow_field=lambda t: flow_field_at(reader, t), driving=driving,
                          cycles=cycles, density_radius=params.density_radius)
    return page, driving


__all__ = ["TOPICS", "load_scores", "flow_field_at", "record_cycles", "episode_page", "has_episode", "is_table"]
