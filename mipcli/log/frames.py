"""Frames, stamps and static maps from logs: the message-level side of mipcli.tf and mipcli.timing.

- :func:`message_stamp_ns`: a message's time by the policy of :mod:`mipcli.timing` (header stamp,
  log time when absent or zero).
- :func:`load_transforms`: a :class:`~mipcli.tf.TransformBuffer` filled from ``/tf`` and
  ``/tf_static`` (one pass over those topics only).
- :func:`world_frame`: ``map`` when the log has a ``/map`` grid or a ``map`` frame, else ``odom``;
  :func:`point_to_world` maps a user coordinate given in ``--frame`` into it.
- :func:`static_map_from_grid`, :func:`load_map_yaml`, :func:`load_static_map`: a
  :class:`~mipcli.geometry.StaticMap` from a nav_msgs/OccupancyGrid (topic) or a ROS map_server
  YAML + image (``--map``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from mipcli.errors import DataError, InputError
from mipcli.geometry import StaticMap
from mipcli.log.messages import to_ns, yaw_from_quaternion
from mipcli.log.reader import LogReader, Message
from mipcli.tf import Transform, TransformBuffer, TransformError

TF_TOPICS = ("/tf", "/tf_static")
MAP_TOPIC = "/map"
# The topics load_frames reads, by role (a runner passes its remapped names; other roles are ignored).
FRAME_TOPICS = {"tf": "/tf", "tf_static": "/tf_static", "odom": "/odom"}


def message_stamp_ns(msg: Any, log_time_ns: int) -> int:
    """Header stamp (ns) of a decoded message, or ``log_time_ns`` without a header or with stamp 0."""
    header = getattr(msg, "header", None)
    if header is not None and hasattr(header, "stamp"):
        ns = to_ns(header.stamp)
        if ns > 0:
            return ns
    return int(log_time_ns)


def message_stamp(message: Message, decoded: Any | None = None) -> float:
    """Seconds of a log message by the time policy (decodes it unless ``decoded`` is given)."""
    msg = message.decode() if decoded is None else decoded
    return message_stamp_ns(msg, message.log_time_ns) * 1e-9


def add_tf_message(buffer: TransformBuffer, msg: Any, *, static: bool, log_time_ns: int = 0) -> int:
    """Add every TransformStamped of a tf2_msgs/TFMessage; returns how many."""
    for tr in msg.transforms:
        t_ns = to_ns(tr.header.stamp) or int(log_time_ns)
        translation = np.array([tr.transform.translation.x, tr.transform.translation.y, tr.transform.translation.z])
        q = tr.transform.rotation
        rotation = np.array([q.x, q.y, q.z, q.w])
        if not np.all(np.isfinite(rotation)) or np.linalg.norm(rotation) < 1e-9:
            raise DataError(f"transform {tr.header.frame_id} -> {tr.child_frame_id} has an invalid rotation {rotation}")
        buffer.set_transform(tr.header.frame_id, tr.child_frame_id, t_ns * 1e-9, Transform(translation, rotation), static=static)
    return len(msg.transforms)


def load_transforms(
    reader: LogReader, *, topics: Iterable[str] = TF_TOPICS, tolerance: float = 0.1
) -> TransformBuffer:
    """A transform buffer with every transform of the log's tf topics (``/tf_static`` is static)."""
    buffer = TransformBuffer(tolerance=tolerance)
    present = [t for t in topics if t in reader.topics]
    for m in reader.messages(topics=present):
        if m.msgtype != "tf2_msgs/msg/TFMessage":
            raise DataError(f"topic {m.topic} has type {m.msgtype}, expected tf2_msgs/msg/TFMessage")
        add_tf_message(buffer, m.decode(), static=m.topic.endswith("_static"), log_time_ns=m.log_time_ns)
    return buffer


def load_frames(reader: Any, *, topics: dict[str, str] | None = None) -> tuple[TransformBuffer, str]:
    """The log's transform buffer (``/tf``, ``/tf_static``, plus the odometry edge
    ``header.frame_id -> child_frame_id`` of ``/odom`` where tf lacks it) and its world frame
    (:func:`world_frame`). ``topics`` renames the roles of :data:`FRAME_TOPICS` (a runner passes
    all its names; other roles are ignored)."""
    names = {**FRAME_TOPICS, **(topics or {})}
    buffer = load_transforms(reader, topics=(names["tf"], names["tf_static"]))
    if names["odom"] in reader.topics:
        add_odometry(buffer, reader, topic=names["odom"])
    return buffer, world_frame(reader, buffer)


def add_odometry(buffer: TransformBuffer, reader: Any, *, topic: str = "/odom") -> int:
    """Add the poses of a nav_msgs/Odometry topic as the dynamic edge ``frame_id -> child_frame_id``
    unless tf already has a parent for the child (then tf's samples are kept). Returns the samples
    added."""
    added = 0
    kept: dict[str, bool] = {}
    for m in reader.messages(topics=[topic]):
        msg = m.decode()
        parent, child = str(msg.header.frame_id).lstrip("/"), str(msg.child_frame_id).lstrip("/")
        if not parent or not child or parent == child:
            continue
        if child not in kept:
            kept[child] = buffer.parent(child) is None
        if not kept[child]:
            continue
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        rotation = np.array([q.x, q.y, q.z, q.w])
        if not (np.isfinite(rotation).all() and np.linalg.norm(rotation) > 1e-9 and np.isfinite([p.x, p.y, p.z]).all()):
            continue
        try:
            buffer.set_transform(parent, child, message_stamp_ns(msg, m.log_time_ns) * 1e-9,
                                 Transform(np.array([p.x, p.y, p.z]), rotation))
        except TransformError:
            kept[child] = False
            continue
        added += 1
    return added


def world_frame(reader: LogReader, buffer: TransformBuffer | None = None) -> str:
    """The planning frame: ``map`` when the log has a ``/map`` grid or a ``map`` frame, else ``odom``."""
    if MAP_TOPIC in reader.topics:
        return "map"
    if buffer is None:
        buffer = load_transforms(reader)
    return "map" if buffer.has_frame("map") else "odom"


def point_to_world(
    xy: tuple[float, float], *, frame: str | None, world: str, buffer: TransformBuffer, t: float
) -> tuple[float, float]:
    """A user coordinate (``--goal X,Y`` with ``--frame``) in the world frame at time ``t`` (s).

    ``frame`` None or equal to ``world`` returns ``xy`` unchanged; otherwise the point is mapped
    through ``T_world_frame`` at ``t`` (a TransformError when the frames are not connected).
    """
    if frame is None or frame.lstrip("/") == world:
        return float(xy[0]), float(xy[1])
    out = buffer.lookup(world, frame, t).apply(np.array([[float(xy[0]), float(xy[1])]]))
    return float(out[0, 0]), float(out[0, 1])


def static_map_from_grid(grid: Any, *, occupied_threshold: int = 65) -> StaticMap:
    """StaticMap of a nav_msgs/OccupancyGrid (row 0 = lowest y; -1 unknown counts as free)."""
    info = grid.info
    yaw = yaw_from_quaternion(info.origin.orientation)
    if abs(math.remainder(yaw, 2 * math.pi)) > 1e-6:
        raise DataError(f"occupancy grid origin is rotated by {yaw:.3f} rad; only axis-aligned maps are supported")
    h, w = int(info.height), int(info.width)
    data = np.asarray(grid.data, dtype=np.int8)
    if data.size != h * w:
        raise DataError(f"occupancy grid has {data.size} cells, expected {h} x {w} = {h * w}")
    return StaticMap.from_occupancy(
        data.reshape(h, w),
        resolution=float(info.resolution),
        origin=(float(info.origin.position.x), float(info.origin.position.y)),
        occupied_threshold=occupied_threshold,
    )


def static_map_from_log(reader: LogReader, *, topic: str = MAP_TOPIC) -> StaticMap | None:
    """The last OccupancyGrid on ``topic`` (maps are latched: usually one), or None if absent."""
    if topic not in reader.topics:
        return None
    reader.require(topic, "nav_msgs/msg/OccupancyGrid")
    last = None
    for m in reader.messages(topics=[topic]):
        last = m
    return static_map_from_grid(last.decode()) if last is not None else None


def load_map_yaml(path: str | Path) -> StaticMap:
    """A ROS map_server map (YAML + PGM/PNG image) as a StaticMap.

    map_server semantics: p = (255 - v) / 255 (or v / 255 with ``negate: 1``); a pixel is
    occupied when p > occupied_thresh; image row 0 is the top (highest y), so rows are flipped
    to the grid's row-0-lowest convention. ``origin`` is the lower-left pixel corner (x, y, yaw).
    """
    import cv2
    from ruamel.yaml import YAML, YAMLError

    path = Path(path)
    if not path.is_file():
        raise InputError(f"--map {path}: no such file")
    try:
        meta = YAML(typ="safe").load(path.read_text())
    except (YAMLError, UnicodeDecodeError) as exc:
        raise InputError(f"--map {path}: not valid YAML: {exc}") from None
    if not isinstance(meta, dict):
        raise InputError(f"--map {path}: not a map_server YAML (expected keys image, resolution, origin)")
    missing = [k for k in ("image", "resolution", "origin") if k not in meta]
    if missing:
        raise InputError(f"--map {path}: missing key(s) {', '.join(missing)}")
    image_path = (path.parent / str(meta["image"])).resolve()
    img = cv2.imread(str(image_path), cv2.IMREAD_GRAYSCALE | cv2.IMREAD_ANYDEPTH) if image_path.is_file() else None
    if img is None:
        raise InputError(f"--map {path}: image {meta['image']} is missing or unreadable")
    try:
        origin = [float(v) for v in meta["origin"]]
        resolution = float(meta["resolution"])
        occupied = float(meta.get("occupied_thresh", 0.65))
        negate = int(meta.get("negate", 0))
    except (TypeError, ValueError) as exc:
        raise InputError(f"--map {path}: bad value: {exc}") from None
    if len(origin) < 2 or resolution <= 0:
        raise InputError(f"--map {path}: origin needs x, y and resolution must be > 0")
    if len(origin) > 2 and abs(origin[2]) > 1e-6:
        raise DataError(f"--map {path}: rotated map origins (yaw {origin[2]}) are not supported")
    scale = float(np.iinfo(img.dtype).max) if img.dtype.kind == "u" else 255.0
    p = img.astype(float) / scale if negate else (scale - img.astype(float)) / scale
    return StaticMap(occupied=(p > occupied)[::-1].copy(), resolution=resolution, origin=(origin[0], origin[1]))


def load_static_map(
    reader: LogReader | None, *, map_path: str | Path | None = None, topic: str = MAP_TOPIC
) -> StaticMap | None:
    """``--map`` when given, else the log's ``/map`` grid, else None (no static obstacles known)."""
    if map_path is not None:
        return load_map_yaml(map_path)
    if reader is None:
        return None
    return static_map_from_log(reader, topic=topic)


__all__ = [
    "TF_TOPICS",
    "FRAME_TOPICS",
    "load_frames",
    "add_odometry",
    "MAP_TOPIC",
    "message_stamp_ns",
    "message_stamp",
    "add_tf_message",
    "load_transforms",
    "world_frame",
    "point_to_world",
    "static_map_from_grid",
    "static_map_from_log",
    "load_map_yaml",
    "load_static_map",
]
