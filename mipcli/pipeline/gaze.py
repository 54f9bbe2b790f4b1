"""``mip gaze`` on a log: tracks (+ camera) -> awareness per track (docs/perception.md, "Gaze and
awareness").

One pass after the transforms are loaded (:func:`mipcli.log.frames.load_frames`). The
newest ``/mip/tracks`` message is kept; each camera message is paired with it:

- ``/camera/detections`` (mip_msgs/ImageDetections, e.g. the simulator's): every tracked person is
  projected into the image (:mod:`mipcli.awareness.camera`, tracks moved to the camera's stamp with
  their velocity), paired with a box by IoU, and the box's face yaw (relative to the line of sight)
  becomes a world-frame head yaw, ``gaze = bearing(person -> camera) + face_yaw``;
- ``/camera/image`` (sensor_msgs/Image, or ``/camera/image/compressed``): the projected boxes are
  searched for faces with the Haar cascades (:mod:`mipcli.awareness.faces`), at most
  ``max_image_rate`` images per second.

Each tracks message then gets an ``/mip/awareness`` message at the same log time, using the head
yaws seen within ``camera_max_age`` seconds and the robot position from tf/odometry
(``robot_frame`` in the tracks' frame; the origin when the tracks are in the robot's own frame).
Without CameraInfo, a camera transform or decodable images the camera is left out with a warning
and the body-heading test alone decides.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

import numpy as np

from mipcli.awareness.camera import ProjectionConfig, heads_from_detections, heads_in_image, project_people
from mipcli.awareness.faces import FaceConfig, HeadOrientationEstimator, world_head_yaw
from mipcli.awareness.evaluation import score_awareness  # noqa: F401 - this runner's API
from mipcli.awareness.gaze import AwarenessConfig, AwarenessMemory, assess_awareness
from mipcli.errors import DataError
from mipcli.log.codecs.awareness import MSGTYPE as AWARENESS_MSGTYPE
from mipcli.log.codecs.awareness import awareness_to_msg
from mipcli.log.codecs.perception import camera_from_msg, image_detections_from_msg, image_from_msg
from mipcli.log.codecs.tracking import MSGTYPE as TRACKS_MSGTYPE
from mipcli.log.codecs.tracking import crowd_from_msg
from mipcli.log.frames import load_frames, message_stamp_ns
from mipcli.pipeline.sensor_topics import auto_camera
from mipcli.tf import TransformError

TOPICS = {
    "tracks": "/mip/tracks",
    "awareness": "/mip/awareness",
    "camera_detections": "/camera/detections",
    "image": "/camera/image",
    "image_compressed": "/camera/image/compressed",
    "camera_info": "/camera/camera_info",
    "tf": "/tf",
    "tf_static": "/tf_static",
    "odom": "/odom",
    "map": "/map",
}


@dataclass(kw_only=True)
class GazeConfig:
    """Parameters of ``mip gaze`` (TOML table ``[gaze]``, sub-tables ``awareness``, ``faces``,
    ``projection``).

    robot_frame: the robot's frame in tf/odometry (its origin is the robot position).
    camera_max_age: head yaws older than this (s) at a tracks message are not used.
    max_image_rate: raw images are searched for faces at most this often, Hz (<= 0: every image).
    use_images: search raw images for faces (false: only ImageDetections' face yaws).
    """

    awareness: AwarenessConfig = field(default_factory=AwarenessConfig)
    faces: FaceConfig = field(default_factory=FaceConfig)
    projection: ProjectionConfig = field(default_factory=ProjectionConfig)
    robot_frame: str = "base_link"
    camera_max_age: float = 0.3
    max_image_rate: float = 5.0
    use_images: bool = True

    def __post_init__(self) -> None:
        if not self.camera_max_age >= 0:
            raise ValueError(f"camera_max_age must be >= 0, not {self.camera_max_age!r}")


@dataclass(kw_only=True)
class GazeSummary:
    """What a run did: awareness messages written, people judged, aware counts, evidence counts,
    camera frames used, and the warnings (one line each)."""

    frames: int = 0
    people: int = 0
    aware: int = 0
    evidence: dict[str, int] = field(default_factory=lambda: {"none": 0, "body": 0, "head": 0, "both": 0})
    camera_frames: int = 0
    skipped: int = 0
    warnings: list[str] = field(default_factory=list)
    awareness: Any = None  # with run(..., collect=True): the awareness as a table (awareness_table's columns)
    tracks: Any = None  # and the tracks' positions at the same instants (id, t_s, x_m, y_m)


class _Warnings:
    def __init__(self, summary: GazeSummary, warn: Callable[[str], None] | None) -> None:
        self.summary, self.warn, self.seen = summary, warn, set()

    def once(self, key: str, text: str) -> None:
        if key in self.seen:
            return
        self.seen.add(key)
        self.summary.warnings.append(text)
        if self.warn is not None:
            self.warn(text)


# The camera roles in the order of sensor_topics.CAMERA_TYPES: raw images, compressed, boxes.
_CAMERA_ROLES = ("image", "image_compressed", "camera_detections")


def run(
    reader: Any,
    writer: Any,
    *,
    config: GazeConfig,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
    topics: dict[str, str] | None = None,
    warn: Callable[[str], None] | None = None,
    collect: bool = False,
) -> GazeSummary:
    """Judge every track's awareness and write ``/mip/awareness`` (plus every input message);
    ``collect`` keeps the awareness and track positions as tables in the summary (for
    :func:`score_awareness`)."""
    names = {**TOPICS, **(topics or {})}
    reader.check_types(names, skip=["awareness"])
    summary = GazeSummary()
    notes = _Warnings(summary, warn)
    reader.require(names["tracks"], TRACKS_MSGTYPE)
    buffer, _world = load_frames(reader, topics=names)
    names.update(auto_camera(reader, names, TOPICS, roles=_CAMERA_ROLES, note=lambda text: notes.once(text, text)))
    camera_topics = [names[k] for k in _CAMERA_ROLES if names[k] in reader.topics]
    if not camera_topics:
        notes.once("no-camera", f"no camera topic ({names['camera_detections']}, {names['image']} or "
                                f"{names['image_compressed']}): body-heading test only")
    elif names["camera_info"] not in reader.topics:
        notes.once("no-info", f"camera without {names['camera_info']}: tracks cannot be placed in the image, "
                              "so faces are not used (body-heading test only)")
    estimator: HeadOrientationEstimator | None = None
    camera = None
    tracks: tuple[float, str, Any] | None = None  # (time, frame, crowd) of the newest tracks message
    heads: dict[int, tuple[float, float, str]] = {}  # id -> (time seen, world head yaw, class)
    last_image_t = -np.inf
    memory = AwarenessMemory(config.awareness.memory)
    collected: list[Any] = []

    def robot_position(frame: str, t: float) -> np.ndarray | None:
        if frame == config.robot_frame.lstrip("/"):
            return np.zeros(2)
        try:
            return buffer.lookup(frame, config.robot_frame, t).translation[:2]
        except TransformError as exc:
            notes.once("robot", f"no robot pose ({config.robot_frame} in {frame}) at some tracks: {exc}; "
                                "those frames are skipped")
            return None

    def place_tracks(t_cam: float, cam_frame: str):
        """Tracks moved to the camera time, their predicted boxes, and the camera position."""
        t_tr, frame, crowd = tracks
        if len(crowd) == 0:
            return None
        try:
            cam_from_world = buffer.lookup(cam_frame, frame, t_cam).matrix()
            cam_xy = buffer.lookup(frame, cam_frame, t_cam).translation[:2]
        except TransformError as exc:
            notes.once("cam-tf", f"no transform between the camera frame {cam_frame} and {frame}: {exc}; "
                                 "camera frames without it are not used")
            return None
        positions = crowd.positions + crowd.velocities * (t_cam - t_tr)
        boxes, _ = project_people(positions=positions, cam_from_world=cam_from_world, camera=camera,
                                  config=config.projection)
        return crowd, positions, boxes, cam_xy

    messages = reader.messages()
    for m in progress(messages) if progress is not None else messages:
        writer.copy(m)
        topic = m.topic
        if topic == names["camera_info"]:
            try:
                camera = camera_from_msg(m.decode())
            except DataError as exc:
                notes.once("bad-info", f"{topic}: {exc.message}; faces are not used until a usable one arrives")
            continue
        if topic in camera_topics:
            if tracks is None or camera is None:
                continue
            is_image = topic != names["camera_detections"]
            if is_image and not config.use_images:
                continue
            msg = m.decode()
            t_cam = message_stamp_ns(msg, m.log_time_ns) * 1e-9
            if is_image and config.max_image_rate > 0 and t_cam - last_image_t < 1.0 / config.max_image_rate:
                continue
            cam_frame = str(msg.header.frame_id).lstrip("/") or camera.frame.lstrip("/")
            placed = place_tracks(t_cam, cam_frame)
            if placed is None:
                continue
            crowd, positions, boxes, cam_xy = placed
            visible = np.flatnonzero(np.isfinite(boxes).all(axis=1))
            if visible.size == 0:
                continue
            if is_image:
                try:
                    image = image_from_msg(msg)
                except DataError as exc:
                    notes.once(f"img-{topic}", f"{topic}: {exc.message}; images skipped")
                    continue
                last_image_t = t_cam
                if estimator is None:
                    estimator = HeadOrientationEstimator(config.faces)
                idx, rel, classes = heads_in_image(estimator, image, boxes, visible)
            else:
                dets = image_detections_from_msg(msg)
                idx, rel, classes = heads_from_detections(boxes, visible, dets["boxes"], dets["face_yaw"],
                                                          min_iou=config.projection.min_iou)
            if idx.size:
                world = world_head_yaw(positions=positions[idx], camera_xy=cam_xy, relative_yaw=rel)
                for i, yaw, cls in zip(crowd.ids[idx].tolist(), world.tolist(), classes.tolist()):
                    heads[int(i)] = (t_cam, float(yaw), str(cls))
            summary.camera_frames += 1
            continue
        if topic != names["tracks"]:
            continue
        msg = m.decode()
        t = message_stamp_ns(msg, m.log_time_ns) * 1e-9
        frame = str(msg.header.frame_id).lstrip("/")
        crowd = crowd_from_msg(msg)
        tracks = (t, frame, crowd)
        robot = robot_position(frame, t)
        if robot is None:
            summary.skipped += 1
            continue
        yaw = np.full(len(crowd), np.nan)
        cls = np.full(len(crowd), "", dtype=object)
        for k, i in enumerate(crowd.ids.tolist()):
            seen = heads.get(int(i))
            if seen is not None and abs(t - seen[0]) <= config.camera_max_age:
                yaw[k], cls[k] = seen[1], seen[2]
        result = assess_awareness(crowd=crowd, robot_xy=robot, head_yaw=yaw, head_class=cls, config=config.awareness)
        result = memory.update(result, time=t)
        writer.write(names["awareness"], AWARENESS_MSGTYPE,
                     awareness_to_msg(result, time=t, frame_id=frame, robot_xy=robot), m.log_time_ns)
        if collect:
            collected.append(result.to_frame().assign(t_s=t, x_m=crowd.positions[:, 0], y_m=crowd.positions[:, 1]))
        summary.frames += 1
        summary.people += len(result)
        summary.aware += int(result.aware.sum())
        for e in result.evidence.tolist():
            summary.evidence[e] += 1
    if summary.skipped:
        notes.once("skipped", f"{summary.skipped} tracks messages without a robot pose were skipped")
    if collect:
        import pandas as pd

        table = pd.concat(collected, ignore_index=True) if collected else pd.DataFrame(
            columns=["id", "aware", "evidence", "head_class", "head_yaw_rad", "body_heading_rad", "t_s", "x_m", "y_m"])
        summary.awareness = table.drop(columns=["x_m", "y_m"])
        summary.tracks = table[["id", "t_s", "x_m", "y_m"]]
    return summary


# -- evaluation against a simulator's ground truth ---------------------------------------------------
def awareness_table(reader: Any, *, topic: str = "/mip/awareness") -> "pd.DataFrame":
    """The awareness messages of a log as a table: ``id``, ``t_s``, ``aware``, ``evidence``,
    ``head_class``, ``head_yaw_rad``, ``body_heading_rad``."""
    import pandas as pd

    from mipcli.log.codecs.awareness import awareness_from_msg

    reader.require(topic, AWARENESS_MSGTYPE)
    parts = []
    for m in reader.messages(topics=[topic]):
        msg = m.decode()
        a = awareness_from_msg(msg)
        parts.append(pd.DataFrame({"id": a.ids, "t_s": message_stamp_ns(msg, m.log_time_ns) * 1e-9, "aware": a.aware,
                                   "evidence": a.evidence, "head_class": a.head_class, "head_yaw_rad": a.head_yaw,
                                   "body_heading_rad": a.body_heading}))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(
        columns=["id", "t_s", "aware", "evidence", "head_class", "head_yaw_rad", "body_heading_rad"])
