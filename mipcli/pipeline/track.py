"""``mip track`` on a log: detections -> tracks in the world frame (docs/perception.md, "Tracking").

Two passes over the input. The first reads ``/tf_static``, ``/tf`` and ``/odom`` into a
:class:`~mipcli.tf.TransformBuffer` (odometry adds the edge ``header.frame_id ->
child_frame_id``, e.g. ``odom -> base_link``, where ``/tf`` lacks it) and picks the world frame
(:func:`mipcli.log.frames.world_frame`: ``map`` when the log has a ``/map`` grid or a ``map``
frame, else ``odom``). The second streams every
message through to the output and, for each ``/mip/detections`` message, brings the detections
into the world frame at their stamp (positions by the transform, covariances rotated,
``C' = R C R^T``), steps the tracker and writes ``/mip/tracks`` at the same log time.

Logs without a way into the world frame are tracked in the detections' own frame, with a warning
that names it (``TrackedPersonArray.ego_motion`` is then false: a moving robot's own motion then
shows in the tracks). Detection messages earlier than the previous one are skipped and counted,
detections with NaN positions are dropped and counted; neither stops the run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

import numpy as np

from mipcli.errors import DataError
from mipcli.log.codecs.perception import detections_from_msg
from mipcli.log.codecs.tracking import MSGTYPE as TRACKS_MSGTYPE
from mipcli.log.codecs.tracking import tracks_to_msg
from mipcli.log.frames import add_odometry, load_frames, message_stamp_ns  # noqa: F401 - add_odometry: this runner's API before
from mipcli.tf import TransformError
from mipcli.timing import OrderGuard
from mipcli.tracking.evaluation import rows_within_range, score_tracks  # noqa: F401 - score_tracks is this runner's API
from mipcli.tracking.tracker import Tracker, TrackerConfig

DETECTIONS_MSGTYPE = "mip_msgs/msg/DetectionArray"
TOPICS = {
    "detections": "/mip/detections",
    "tracks": "/mip/tracks",
    "tf": "/tf",
    "tf_static": "/tf_static",
    "odom": "/odom",
    "map": "/map",
}


@dataclass(kw_only=True)
class TrackSummary:
    """What a run did: frames tracked, distinct track ids, the frame tracked in, and the problems
    met (each a one-line warning, also counted)."""

    frames: int = 0
    track_ids: int = 0
    frame_id: str = ""
    ego_motion: bool = True
    out_of_order: int = 0
    dropped_detections: int = 0
    untransformable: int = 0
    warnings: list[str] = field(default_factory=list)
    tracks: Any = None  # the tracks as a trajectory table when run(..., collect=True)
    frame_times: Any = None  # and the time (s) of every tracks frame, a Series indexed by frame


def run(
    reader: Any,
    writer: Any,
    *,
    config: TrackerConfig,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
    topics: dict[str, str] | None = None,
    warn: Callable[[str], None] | None = None,
    collect: bool = False,
) -> TrackSummary:
    """Track the detections of ``reader`` and write ``/mip/tracks`` (plus every input message) to
    ``writer``; see the module docstring. ``topics`` overrides topic names by role
    (:data:`TOPICS`); ``warn`` receives each warning once; ``collect`` keeps the tracks as a
    trajectory table in ``summary.tracks`` (for scoring, :func:`score_tracks`)."""
    names = {**TOPICS, **(topics or {})}
    reader.check_types(names, skip=["tracks"])
    summary = TrackSummary()

    def note(text: str) -> None:
        summary.warnings.append(text)
        if warn is not None:
            warn(text)

    reader.require(names["detections"], DETECTIONS_MSGTYPE)
    buffer, world = load_frames(reader, topics=names)
    guard = OrderGuard()
    tracker = Tracker(config)
    r_default = np.eye(2) * config.measurement_std**2
    frame_id: str | None = None
    ids: set[int] = set()
    rows: list[np.ndarray] = []
    times: list[float] = []
    messages = reader.messages()
    for m in progress(messages) if progress is not None else messages:
        writer.copy(m)
        if m.topic != names["detections"]:
            continue
        msg = m.decode()
        t = message_stamp_ns(msg, m.log_time_ns) * 1e-9
        source = str(msg.header.frame_id).lstrip("/") or "unknown"
        if frame_id is None:  # the first frame decides the tracking frame for the whole log
            if source == world or source in ("map", "odom") or buffer.can_transform(world, source, t):
                # Detections already in a world frame (map or odom) are tracked there as they are.
                frame_id, summary.ego_motion = (source if source in ("map", "odom") else world), True
            else:
                frame_id, summary.ego_motion = source, False
                note(f"{names['detections']}: no transform from {source} to the world frame {world} (from "
                     f"{names['tf']}, {names['tf_static']} or {names['odom']}); tracking in the detections' frame "
                     f"{source}, so the robot's own motion is not compensated")
            summary.frame_id = frame_id
        dets = detections_from_msg(msg)
        pos, cov, conf = dets.positions[:, :2], dets.covariances.copy(), dets.confidence
        # A detector that leaves the covariance at zero gives none: use the tracker's default.
        cov[~np.any(cov != 0, axis=(1, 2))] = r_default
        if source != frame_id:
            try:
                tf = buffer.lookup(frame_id, source, t)
            except TransformError as exc:
                summary.untransformable += 1
                if summary.untransformable == 1:
                    note(f"{names['detections']}: skipping detections that cannot be brought into {frame_id} ({exc})")
                continue
            rot = tf.matrix()[:2, :2]
            pos = tf.apply(pos) if len(pos) else pos
            cov = rot @ cov @ rot.T
        if not guard.accept(names["detections"], t):
            summary.out_of_order += 1
            if summary.out_of_order == 1:
                note(f"{names['detections']}: skipping detection messages stamped earlier than the previous one "
                     f"(first at t={t:.3f} s)")
            continue
        try:
            out = tracker.step(time=t, positions=pos, covariances=cov, confidences=conf)
        except DataError as exc:  # a non-finite stamp
            note(f"{names['detections']}: {exc.message}; message skipped")
            continue
        if out.dropped:
            if summary.dropped_detections == 0:
                note(f"{names['detections']}: dropping detections with non-finite positions or covariances")
            summary.dropped_detections += out.dropped
        ids.update(out.crowd.ids.tolist())
        if collect:
            times.append(t)
            c = out.crowd
            rows.append(np.column_stack([c.ids, np.full(len(c), summary.frames), np.full(len(c), t), c.positions,
                                         c.velocities]))
        summary.frames += 1
        writer.write(names["tracks"], TRACKS_MSGTYPE, tracks_to_msg(out, frame_id=frame_id, ego_motion=summary.ego_motion),
                     m.log_time_ns)
    summary.track_ids = len(ids)
    if collect:
        import pandas as pd

        table = np.vstack(rows) if rows else np.empty((0, 7))
        summary.tracks = pd.DataFrame(table, columns=["id", "frame", "t_s", "x_m", "y_m", "vx_mps", "vy_mps"]).astype(
            {"id": np.int64, "frame": np.int64})
        summary.frame_times = pd.Series(times, index=np.arange(len(times)), dtype=float)
    if summary.out_of_order > 1:
        note(f"{names['detections']}: {summary.out_of_order} messages out of time order were skipped")
    if summary.dropped_detections > 1:
        note(f"{names['detections']}: {summary.dropped_detections} detections with non-finite values were dropped")
    return summary


# -- evaluation against a simulator's ground truth ---------------------------------------------------
def truth_table(reader: Any, *, topic: str = "/sim/pedestrians") -> "pd.DataFrame":
    """The ground truth of a log (mip_msgs/PersonArray) as a trajectory table: ``id``, ``frame``
    (message index), ``t_s``, ``x_m``, ``y_m``, ``vx_mps``, ``vy_mps``, ``aware``, ``gaze_yaw_rad``."""
    import pandas as pd

    from mipcli.log.codecs.sim import persons_from_msg

    reader.require(topic, "mip_msgs/msg/PersonArray")
    parts = []
    for k, m in enumerate(reader.messages(topics=[topic])):
        msg = m.decode()
        d = persons_from_msg(msg)
        t = message_stamp_ns(msg, m.log_time_ns) * 1e-9
        parts.append(pd.DataFrame({"id": d["id"], "frame": k, "t_s": t, "x_m": d["x"], "y_m": d["y"],
                                   "vx_mps": d["vx"], "vy_mps": d["vy"], "aware": d["aware"],
                                   "gaze_yaw_rad": d["gaze_yaw"]}))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(
        columns=["id", "frame", "t_s", "x_m", "y_m", "vx_mps", "vy_mps", "aware", "gaze_yaw_rad"])


def tracks_table(reader: Any, *, topic: str = "/mip/tracks") -> "pd.DataFrame":
    """The tracks of a log as a trajectory table: ``id``, ``frame`` (message index), ``t_s``,
    ``x_m``, ``y_m``, ``vx_mps``, ``vy_mps``."""
    import pandas as pd

    from mipcli.log.codecs.tracking import crowd_from_msg

    reader.require(topic, TRACKS_MSGTYPE)
    parts = []
    for k, m in enumerate(reader.messages(topics=[topic])):
        msg = m.decode()
        c = crowd_from_msg(msg)
        t = message_stamp_ns(msg, m.log_time_ns) * 1e-9
        parts.append(pd.DataFrame({"id": c.ids, "frame": k, "t_s": t, "x_m": c.positions[:, 0], "y_m": c.positions[:, 1],
                                   "vx_mps": c.velocities[:, 0], "vy_mps": c.velocities[:, 1]}))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(
        columns=["id", "frame", "t_s", "x_m", "y_m", "vx_mps", "vy_mps"])


def within_range(
    table: "pd.DataFrame", reader: Any, *, max_range: float, frame: str, robot_frame: str = "base_link",
    topics: dict[str, str] | None = None,
) -> "pd.DataFrame":
    """The rows of a trajectory table (truth or tracks) within ``max_range`` m of the robot
    (``robot_frame`` in ``frame``, from the log's tf/odometry at each row's time): what a sensor of
    that range could see. Rows at times without a robot pose are dropped."""
    buffer, _ = load_frames(reader, topics=topics)

    def robot_at(t: float) -> np.ndarray | None:
        try:
            return buffer.lookup(frame, robot_frame, t).translation[:2]
        except TransformError:
            return None

    return rows_within_range(table, robot_at, max_range=max_range)
