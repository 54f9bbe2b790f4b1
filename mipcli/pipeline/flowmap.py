"""``mip flowmap``: crowd flow fields and their prediction, written to a log (docs/flow.md).

From a log (:func:`run`): pass 1 reads the robot's odometry and the goals (for the grid, when it
follows the robot or spans its route); pass 2 copies every message through and, at the first
tracks message and then each 1/``output_rate`` s of track stamps, writes

- ``/mip/flow/current``: mip_msgs/FlowField, the kernel fields of the tracked people (one frame),
- ``/mip/flow/prediction``: mip_msgs/FlowField, the predicted frames over the horizon,
- ``/mip/flow/density_grid``: nav_msgs/OccupancyGrid, the current density scaled to 0..100 for
  Foxglove and RViz (100 at ``full_scale`` 1/m^2),

at the tracks message's log time. Pedestrians come from ``/mip/tracks``; a log without them but
with ``/mip/detections`` (or sensors) is first tracked in-process (:func:`prepare_tracks`); failing
that the simulator's ground truth ``/sim/pedestrians`` is used with a warning.

From a trajectory table (:func:`run_trajectories`): the table's people at each frame become
``/mip/tracks`` (so that later stages can read the recording as if a robot had tracked it) and the
flow fields are written at ``output_rate`` on one fixed grid covering the recording.
"""

from __future__ import annotations

import importlib
import sys
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
import pandas as pd

from mipcli.config import build, section, to_table
from mipcli.errors import DataError, MipError
from mipcli.flow import FlowConfig, flow_snapshot, model_description
from mipcli.geometry import StaticMap
from mipcli.log.codecs.flow import MSGTYPE as FLOW_MSGTYPE
from mipcli.log.codecs.flow import OCCUPANCY_GRID, density_grid_msg, flow_field_msg
from mipcli.log.codecs.sim import crowd_from_person_array
from mipcli.log.codecs.tracking import MSGTYPE as TRACKS_MSGTYPE
from mipcli.log.codecs.tracking import crowd_from_msg, tracks_to_msg
from mipcli.log.frames import message_stamp_ns
from mipcli.trajectories import crowd_at, frame_times
from mipcli.types import Crowd

TOPICS = {
    "tracks": "/mip/tracks",
    "pedestrians": "/sim/pedestrians",
    "detections": "/mip/detections",
    "odom": "/odom",
    "goal": "/goal_pose",
    "current": "/mip/flow/current",
    "prediction": "/mip/flow/prediction",
    "density_grid": "/mip/flow/density_grid",
}
OUTPUTS = ("current", "prediction", "density_grid")

# The stages that make tracks from what a log has: (role made, pipeline module, config class,
# TOML table, role needed, the command that makes it).
_TRACK_STAGES = (
    ("detections", "mipcli.pipeline.detect", "mipcli.perception.detector:DetectConfig", "detect", None,
     "mip detect"),
    ("tracks", "mipcli.pipeline.track", "mipcli.tracking:TrackerConfig", "track", "detections", "mip track"),
)


@dataclass(kw_only=True)
class FlowmapSummary:
    """What a run did: outputs written, where the pedestrians came from, stages run in-process,
    instants skipped (nothing to place a grid on), median compute time per output (ms), warnings."""

    outputs: int = 0
    track_frames: int = 0
    source: str = ""
    stages_run: list[str] = field(default_factory=list)
    skipped: int = 0
    compute_ms: list[float] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def median_ms(self) -> float:
        return float(np.median(self.compute_ms)) if self.compute_ms else 0.0


def prepare_tracks(
    reader: Any, *, config: dict[str, Any], workdir: Path, stack: ExitStack, warn: Callable[[str], None],
    topics: dict[str, str] | None = None, summary: FlowmapSummary | None = None,
) -> Any:
    """When the log lacks ``/mip/tracks``, run detection (if the log lacks detections too) and
    tracking in-process with their tables of ``config``, chaining temporary logs in ``workdir``.
    A stage that cannot run is reported by ``warn`` with the missing topic and the command that
    makes it. Returns the reader to read tracks from."""
    from mipcli.log import LogWriter, open_log

    names = {**TOPICS, **(topics or {})}
    reader.check_types(names, skip=())
    if names["tracks"] in reader.topics:
        return reader
    for role, module_name, cfg_spec, table, needs, command in _TRACK_STAGES:
        if names[role] in reader.topics or (needs is not None and names[needs] not in reader.topics):
            continue
        module_path, _, cls_name = cfg_spec.partition(":")
        try:
            module = importlib.import_module(module_name)
            cfg_cls = getattr(importlib.import_module(module_path), cls_name)
        except (ImportError, AttributeError):
            warn(f"the log has no {names[role]} and this installation cannot make it in-process; run `{command}` first")
            return reader
        params = build(cfg_cls, section(config, table), where=table)
        out = workdir / f"{table}.mcap"
        try:
            with LogWriter.derived(out, reader, command=table, params=to_table(params), replaces=[names[role]],
                                   argv=["mip", *sys.argv[1:]]) as writer:
                module.run(reader, writer, config=params, warn=lambda text, s=table: warn(f"{s}: {text}"))
        except MipError as exc:
            warn(f"could not make {names[role]} in-process ({exc.message}); run `{command}` first")
            return reader
        reader = stack.enter_context(open_log(out)).stands_for(reader)
        if summary is not None:
            summary.stages_run.append(table)
    return reader


def _newest(samples: list[tuple[float, np.ndarray]], t: float) -> np.ndarray | None:
    """The newest sample at or before ``t`` (samples sorted by time), else the first one."""
    if not samples:
        return None
    times = np.array([s[0] for s in samples])
    k = int(np.searchsorted(times, t, side="right")) - 1
    return samples[max(k, 0)][1]


def _poses(reader: Any, topic: str, msgtype: str) -> list[tuple[float, np.ndarray]]:
    if topic not in reader.topics or reader.topics[topic].msgtype != msgtype:
        return []
    out = []
    for m in reader.messages(topics=[topic]):
        msg = m.decode()
        p = msg.pose.pose.position if msgtype == "nav_msgs/msg/Odometry" else msg.pose.position
        out.append((message_stamp_ns(msg, m.log_time_ns) * 1e-9, np.array([float(p.x), float(p.y)])))
    out.sort(key=lambda s: s[0])
    return out


def _write_fields(
    writer: Any, names: dict[str, str], *, crowd: Crowd, t: float, log_time_ns: int, frame_id: str,
    config: FlowConfig, static_map: StaticMap | None, robot: np.ndarray | None, goal: np.ndarray | None,
    region: tuple[float, float, float, float] | None, full_scale: float, summary: FlowmapSummary,
) -> None:
    import time

    start = time.perf_counter()
    try:
        current, prediction = flow_snapshot(
            crowd=crowd, t=t, config=config, static_map=static_map, robot=robot, goal=goal, region=region,
        )
    except DataError as exc:
        if summary.skipped == 0:
            summary.warnings.append(f"t={t:.2f} s: {exc.message}; no flow written then")
        summary.skipped += 1
        return
    summary.compute_ms.append(1e3 * (time.perf_counter() - start))
    kernel = dict(frame_id=frame_id, kernel_radius=config.radius, people=len(crowd))
    writer.write(names["current"], FLOW_MSGTYPE,
                 flow_field_msg(current, kind="current", model="kernel density and mean velocity", **kernel),
                 log_time_ns)
    writer.write(names["prediction"], FLOW_MSGTYPE,
                 flow_field_msg(prediction, kind="prediction", model=model_description(config), **kernel),
                 log_time_ns)
    writer.write(names["density_grid"], OCCUPANCY_GRID,
                 density_grid_msg(current.grid, current.rho[0], t=t, frame_id=frame_id, full_scale=full_scale),
                 log_time_ns)
    summary.outputs += 1


def run(
    reader: Any,
    writer: Any,
    *,
    config: FlowConfig,
    static_map: StaticMap | None = None,
    goal: np.ndarray | None = None,
    topics: dict[str, str] | None = None,
    full_scale: float = 4.0,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
    warn: Callable[[str], None] | None = None,
    summary: FlowmapSummary | None = None,
) -> FlowmapSummary:
    """Write the flow topics for the pedestrians of ``reader`` (module docstring). ``goal`` (2,)
    overrides the log's ``/goal_pose`` for a route grid; ``full_scale`` is the density (1/m^2)
    shown as 100 in the density grid."""
    names = {**TOPICS, **(topics or {})}
    reader.check_types(names, skip=OUTPUTS)
    summary = summary or FlowmapSummary()

    def note(text: str) -> None:
        summary.warnings.append(text)
        if warn is not None:
            warn(text)

    if names["tracks"] in reader.topics:
        reader.require(names["tracks"], TRACKS_MSGTYPE)
        source, decode = names["tracks"], crowd_from_msg
    elif names["pedestrians"] in reader.topics:
        reader.require(names["pedestrians"], "mip_msgs/msg/PersonArray")
        source, decode = names["pedestrians"], crowd_from_person_array
        note(f"the log has no {names['tracks']}: using the simulator's ground truth {source} "
             f"(run `mip detect` and `mip track` for what a robot would see)")
    else:
        raise DataError(
            f"the log has no {names['tracks']} (run `mip track` on a log with {names['detections']}, or `mip detect` "
            f"then `mip track` on a log with sensors) and no {names['pedestrians']}; nothing to build flow from"
        )
    summary.source = source
    odom = _poses(reader, names["odom"], "nav_msgs/msg/Odometry")
    goals = [] if goal is not None else _poses(reader, names["goal"], "geometry_msgs/msg/PoseStamped")
    period = 1.0 / config.output_rate
    next_t = -np.inf
    messages = reader.messages()
    for m in progress(messages) if progress is not None else messages:
        writer.copy(m)
        if m.topic != source:
            continue
        msg = m.decode()
        t = message_stamp_ns(msg, m.log_time_ns) * 1e-9
        summary.track_frames += 1
        if t < next_t - 1e-9:
            continue
        next_t = t + period
        _write_fields(
            writer, names, crowd=decode(msg), t=t, log_time_ns=m.log_time_ns,
            frame_id=str(msg.header.frame_id).lstrip("/") or "map", config=config, static_map=static_map,
            robot=_newest(odom, t), goal=goal if goal is not None else _newest(goals, t), region=None,
            full_scale=full_scale, summary=summary,
        )
    if summary.skipped:
        note(f"{summary.skipped} output instants had no pedestrians and no robot or map to place the grid on; skipped")
    if summary.outputs == 0:
        raise DataError(f"{source} has no message to build flow from")
    return summary


def run_trajectories(
    table: pd.DataFrame,
    writer: Any,
    *,
    config: FlowConfig,
    static_map: StaticMap | None = None,
    frame_id: str = "map",
    window_s: float = 0.4,
    full_scale: float = 4.0,
    topics: dict[str, str] | None = None,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
) -> FlowmapSummary:
    """Write ``/mip/tracks`` at every frame of a trajectory table (velocities: causal difference
    over ``window_s``) and the flow topics at ``config.output_rate`` on a grid covering the whole
    recording (``config.margin`` around it, or the static map)."""
    names = {**TOPICS, **(topics or {})}
    summary = FlowmapSummary(source="trajectories")
    if len(table) == 0:
        raise DataError("the trajectory table has no rows")
    lo = table[["x_m", "y_m"]].min().to_numpy() - config.margin
    hi = table[["x_m", "y_m"]].max().to_numpy() + config.margin
    region = None if static_map is not None else (lo[0], lo[1], hi[0], hi[1])
    period = 1.0 / config.output_rate
    next_t = -np.inf
    times = frame_times(table)
    for t in progress(times) if progress is not None else times:
        t = float(t)
        crowd = crowd_at(table, t, window_s=window_s)
        log_time_ns = int(round(t * 1e9))
        writer.write(names["tracks"], TRACKS_MSGTYPE, tracks_to_msg(crowd, frame_id=frame_id, time=t), log_time_ns)
        summary.track_frames += 1
        if t < next_t - 1e-9:
            continue
        next_t = t + period
        _write_fields(
            writer, names, crowd=crowd, t=t, log_time_ns=log_time_ns, frame_id=frame_id, config=config,
            static_map=static_map, robot=None, goal=None, region=region, full_scale=full_scale, summary=summary,
        )
    return summary
