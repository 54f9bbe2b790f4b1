"""``mip detect`` on a log: sensor messages -> ``/mip/detections`` (docs/perception.md).

One pass over the log copies every message through and gathers sensor frames. The primary sensor
(the lidar when the log has one, else the laser, else the camera) sets the output times; each
primary message is fused with the nearest-in-time message of every other sensor within
``sync_tolerance`` s (the time policy's pairing rule), so a primary message waits until every
other sensor has been seen past its stamp (or 1 s of log time has passed, or the log ends).

Detections are written in the world frame (``map``, else ``odom``) when tf reaches it from the
primary sensor at that time, else in the primary sensor's frame (with a warning). A sensor the log
lacks is reported and the others are used; a message that cannot be used (a cloud without x/y/z,
an image of an unknown encoding, a camera without CameraInfo or tf) is skipped with a warning
naming it and is still copied to the output.

:func:`collect_training` is the ``--train`` side: labelled logs -> training sets.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

import numpy as np

from mipcli.errors import DataError, MipError
from mipcli.log.codecs.perception import (
    CAMERA_INFO_MSGTYPE,
    CLOUD_MSGTYPE,
    COMPRESSED_MSGTYPE,
    DETECTIONS_MSGTYPE,
    IMAGE_MSGTYPE,
    SCAN_MSGTYPE,
    camera_from_msg,
    cloud_from_msg,
    detections_to_msg,
    image_detections_from_msg,
    image_from_msg,
    scan_from_msg,
)
from mipcli.log.frames import load_frames, message_stamp_ns, static_map_from_log
from mipcli.pipeline.sensor_topics import auto_camera, auto_topic
from mipcli.perception.detector import CameraView, DetectConfig, PedestrianDetector, make_camera_detector
from mipcli.perception.projection import transform_points
from mipcli.perception.training import LabelConfig, TrainingSet, add_cloud_examples, add_scan_examples
from mipcli.perception.types import SOURCE_CAMERA, SOURCE_LASER, SOURCE_LIDAR, ImageBoxes
from mipcli.tf import TransformBuffer, TransformError

BOXES_MSGTYPE = "mip_msgs/msg/ImageDetections"
PERSONS_MSGTYPE = "mip_msgs/msg/PersonArray"
POSES_MSGTYPE = "geometry_msgs/msg/PoseArray"

TOPICS = {
    "lidar": "/lidar/points",
    "scan": "/scan",
    "image": "/camera/image",
    "compressed": "/camera/image/compressed",
    "boxes": "/camera/detections",
    "camera_info": "/camera/camera_info",
    "truth": "/sim/pedestrians",
    "legs": "/leg_cluster_positions",
    "tf": "/tf",
    "tf_static": "/tf_static",
    "odom": "/odom",
    "map": "/map",
    "detections": "/mip/detections",
}

_MAX_WAIT_NS = 1_000_000_000
_WARN_LIMIT = 3


@dataclass(kw_only=True)
class DetectSummary:
    """What a run did: frames written, detections per source, the sensors used, the frame of the
    output and every problem met (one-line warnings; repeated ones counted in ``skipped``)."""

    frames: int = 0
    detections: int = 0
    by_source: dict[str, int] = field(default_factory=lambda: {"lidar": 0, "camera": 0, "laser": 0})
    sensors: list[str] = field(default_factory=list)
    primary: str = ""
    frame_id: str = ""
    skipped: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


class _Notes:
    def __init__(self, summary: DetectSummary, warn: Callable[[str], None] | None):
        self.summary = summary
        self.warn = warn
        self._seen: dict[str, int] = {}

    def __call__(self, key: str, text: str, *, limit: int = _WARN_LIMIT) -> None:
        n = self._seen.get(key, 0) + 1
        self._seen[key] = n
        self.summary.skipped[key] = n
        if n <= limit:
            line = text if n < limit or limit == 1 else f"{text} (further such warnings counted only)"
            self.summary.warnings.append(line)
            if self.warn is not None:
                self.warn(line)


_SENSOR_TYPES = {
    "lidar": (CLOUD_MSGTYPE, "PointCloud2"), "scan": (SCAN_MSGTYPE, "LaserScan"), "image": (IMAGE_MSGTYPE, "Image"),
    "compressed": (COMPRESSED_MSGTYPE, "CompressedImage"), "boxes": (BOXES_MSGTYPE, "ImageDetections"),
    "camera_info": (CAMERA_INFO_MSGTYPE, "CameraInfo"),
}
# The camera roles in the order of sensor_topics.CAMERA_TYPES: raw images, compressed, boxes.
_CAMERA_ROLES = ("image", "compressed", "boxes")


def _sensors(reader: Any, names: dict[str, str], note: _Notes) -> dict[str, str]:
    """Which sensor roles the log has, role -> topic (type-checked).

    A role whose default topic is absent reads the log's one topic of its type, with a note
    (:func:`~mipcli.pipeline.sensor_topics.auto_topic`; several are a DataError): the lidar,
    the laser, the camera (raw images, else compressed, else boxes, when the log has none of the
    three default topics and none was renamed) and its CameraInfo (among several, the one in the
    camera's namespace).
    """
    present = {}
    expected = {role: msgtype for role, (msgtype, _) in _SENSOR_TYPES.items()}
    for role, msgtype in expected.items():
        # Several lasers: --topic scan=/front_scan,/rear_scan (roles scan, scan#1, ...).
        topics = [t.strip() for t in names[role].split(",")] if role == "scan" else [names[role]]
        for k, topic in enumerate(t for t in topics if t):
            info = reader.topics.get(topic)
            if info is None or info.count == 0:
                continue
            if info.msgtype != msgtype:
                raise DataError(f"topic {topic} has type {info.msgtype}, expected {msgtype} (use --topic {role}=... for another topic)")
            present[role if k == 0 or role != "scan" else f"scan#{k}"] = topic

    def pick(role: str, **kw: Any) -> None:
        msgtype, kind = _SENSOR_TYPES[role]
        topic = auto_topic(reader, role=role, name=names[role], default=TOPICS[role], msgtypes=[msgtype], kind=kind,
                           note=lambda text: note(f"auto {role}", text, limit=1), **kw)
        if topic is not None:
            present[role] = topic

    if "lidar" not in present:
        pick("lidar")
    if "scan" not in present:
        pick("scan", hint=" (several lasers: --topic scan=A,B)")
    present.update(auto_camera(reader, names, TOPICS, roles=_CAMERA_ROLES,
                               note=lambda text: note(f"auto {text}", text, limit=1)))
    return present


def run(
    reader: Any,
    writer: Any,
    *,
    config: DetectConfig,
    topics: dict[str, str] | None = None,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
    warn: Callable[[str], None] | None = None,
    detector: PedestrianDetector | None = None,
) -> DetectSummary:
    """Detect pedestrians in ``reader`` and write ``/mip/detections`` (plus every input message)."""
    names = {**TOPICS, **(topics or {})}
    reader.check_types(names, skip=["detections"])
    summary = DetectSummary()
    note = _Notes(summary, warn)
    sensors = _sensors(reader, names, note)
    camera_role = "image" if "image" in sensors else "compressed" if "compressed" in sensors else "boxes" if "boxes" in sensors else None
    scan_roles = sorted((r for r in sensors if r.startswith("scan")), key=lambda r: (len(r), r))
    roles = (["lidar"] if "lidar" in sensors else []) + scan_roles + ([camera_role] if camera_role else [])
    if not roles:
        kinds = {CLOUD_MSGTYPE: "lidar", SCAN_MSGTYPE: "scan", IMAGE_MSGTYPE: "image", COMPRESSED_MSGTYPE: "compressed"}
        hints = [f"--topic {kinds[i.msgtype]}={t}" for t, i in sorted(reader.topics.items()) if i.msgtype in kinds]
        hint = f"; the log has sensor topics under other names: use {' or '.join(hints)}" if hints else ""
        raise DataError(
            f"the log has no sensor to detect people with: none of {names['lidar']} (PointCloud2), "
            f"{names['scan']} (LaserScan), {names['image']} / {names['compressed']} (Image) or "
            f"{names['boxes']} (ImageDetections){hint}"
        )
    summary.sensors = [sensors[r] for r in roles]
    missing = [names["lidar"]] if "lidar" not in sensors else []
    if not scan_roles:
        missing.append(names["scan"])
    if camera_role is None:
        missing.append(names["image"])
    if missing:
        note("missing", f"the log has no {', '.join(missing)}: detecting with {', '.join(summary.sensors)} only")
    if camera_role and "camera_info" not in sensors:
        note("camera_info", f"{sensors[camera_role]}: no {names['camera_info']} in the log, so camera boxes cannot be "
                            "placed in 3-D; the camera is not used")
        roles.remove(camera_role)
        camera_role = None
        if not roles:
            raise DataError(f"the only sensor, {summary.sensors[-1]}, is a camera without {names['camera_info']}")
    primary = roles[0]
    summary.primary = sensors[primary]
    buffer, world = load_frames(reader, topics=names)
    static_map = None
    if config.use_map and names["map"] in reader.topics:
        try:
            static_map = static_map_from_log(reader, topic=names["map"])
        except MipError as exc:
            note("map", f"{names['map']}: {exc.message}; detecting without the static map")
    det = detector or PedestrianDetector(config)
    camera_detector = make_camera_detector(config) if camera_role in ("image", "compressed") else None
    secondaries = roles[1:]
    topic_role = {sensors[r]: r for r in roles}
    info_topic = sensors.get("camera_info", names["camera_info"])
    state = _State(config=config, buffer=buffer, world=world, note=note, summary=summary, names={**names, **sensors},
                   static_map=static_map,
                   detector=det, camera_detector=camera_detector, camera_role=camera_role, writer=writer)
    pending: deque = deque()
    recent: dict[str, deque] = {r: deque() for r in secondaries}
    newest: dict[str, int] = {}
    tol_ns = int(config.sync_tolerance * 1e9)
    messages = reader.messages()
    if progress is not None:
        messages = progress(messages)
    last_log_ns = 0
    for m in messages:
        writer.copy(m)
        last_log_ns = max(last_log_ns, m.log_time_ns)
        if m.topic == info_topic and camera_role:
            try:
                state.camera = camera_from_msg(m.decode())
            except MipError as exc:
                note("camera_info_bad", f"{info_topic}: {exc.message}; skipped")
            continue
        role = topic_role.get(m.topic)
        if role is None:
            continue
        try:
            decoded = m.decode()
        except Exception as exc:  # noqa: BLE001 - an undecodable message is skipped, not fatal
            note(f"undecodable {m.topic}", f"{m.topic}: message at log time {m.log_time_ns * 1e-9:.3f} s cannot be decoded ({exc}); skipped")
            continue
        stamp = message_stamp_ns(decoded, m.log_time_ns)
        newest[role] = max(newest.get(role, stamp), stamp)
        if role == primary:
            pending.append((stamp, decoded, state.camera, m.log_time_ns))
        else:
            recent[role].append((stamp, decoded, state.camera, m.log_time_ns))
        # Forget secondary messages too old to pair with anything still pending.
        horizon = (pending[0][0] if pending else stamp) - tol_ns
        for r in secondaries:
            q = recent[r]
            while len(q) > 1 and q[0][0] < horizon and q[1][0] <= horizon + tol_ns:
                q.popleft()
        while pending and all(newest.get(r, -1) > pending[0][0] + tol_ns for r in secondaries) or (
            pending and last_log_ns - pending[0][3] > _MAX_WAIT_NS
        ):
            state.process(pending.popleft(), primary, {r: recent[r] for r in secondaries}, tol_ns, last_log_ns)
    while pending:
        state.process(pending.popleft(), primary, {r: recent[r] for r in secondaries}, tol_ns, last_log_ns)
    return summary


@dataclass
class _State:
    config: DetectConfig
    buffer: TransformBuffer
    world: str
    note: _Notes
    summary: DetectSummary
    names: dict[str, str]
    detector: PedestrianDetector
    camera_detector: Any
    camera_role: str | None
    writer: Any
    static_map: Any = None
    camera: Any = None
    images_seen: int = 0

    def pose(self, target: str, source: str, t: float) -> np.ndarray | None:
        if source == target:
            return np.eye(4)
        try:
            return self.buffer.lookup(target, source, t).matrix()
        except TransformError:
            return None

    def process(self, item, primary: str, recent: dict[str, deque], tol_ns: int, log_ns: int) -> None:
        stamp, msg, camera, _ = item
        t = stamp * 1e-9
        decoded: dict[str, tuple] = {primary: (msg, camera)}
        for role, q in recent.items():
            best = min(q, key=lambda e: (abs(e[0] - stamp), e[0]), default=None)
            if best is not None and abs(best[0] - stamp) <= tol_ns:
                decoded[role] = (best[1], best[2])
        # Reference frame: the world when tf reaches it from the primary sensor, else that sensor.
        primary_msg = decoded[primary][0]
        source_frame = str(primary_msg.header.frame_id).lstrip("/")
        ref = self.world
        if self.pose(ref, source_frame, t) is None:
            ref = source_frame
            self.note("no_world", f"{self.summary.primary}: no transform from {source_frame} to {self.world} at {t:.3f} s; "
                                  f"detections written in {source_frame}")
        cloud = cloud_to_ref = None
        scans = []
        cameras = []
        ground_z = 0.0 if ref == self.world else None
        for role, (m, cam) in decoded.items():
            topic = self.names[role]
            try:
                if role == "lidar":
                    cloud = cloud_from_msg(m)
                    cloud.frame = cloud.frame.lstrip("/")
                    cloud_to_ref = self.pose(ref, cloud.frame, t)
                    if cloud_to_ref is None:
                        self.note("lidar_tf", f"{topic}: no transform from {cloud.frame} to {ref} at {t:.3f} s; cloud skipped")
                        cloud = None
                elif role.startswith("scan"):
                    scan = scan_from_msg(m)
                    scan.frame = scan.frame.lstrip("/")
                    bad = int((~np.isfinite(scan.ranges)).sum())
                    if bad:
                        # REP 117: NaN/inf mean "no return"; worth saying once, not per scan.
                        self.note("scan_nan", f"{topic}: {bad} of {scan.ranges.size} ranges are NaN/inf at {t:.3f} s "
                                              "(no return); such readings are ignored", limit=1)
                    to_ref = self.pose(ref, scan.frame, t)
                    if to_ref is None:
                        self.note("scan_tf", f"{topic}: no transform from {scan.frame} to {ref} at {t:.3f} s; scan skipped")
                    else:
                        scans.append((scan, to_ref))
                else:
                    view = self.camera_view(role, m, cam, ref, t)
                    if view is not None:
                        cameras.append(view)
            except MipError as exc:
                self.note(f"bad {topic}", f"{topic}: {exc.message}; message at {t:.3f} s skipped")
        if cloud is None and not scans and not cameras:
            return
        result = self.detector.detect(t=t, frame=ref, cloud=cloud, cloud_to_ref=cloud_to_ref, scans=scans,
                                      cameras=cameras, ground_z=ground_z,
                                      static_map=self.static_map if ref == self.world else None)
        dets = result.detections
        self.writer.write(self.names["detections"], DETECTIONS_MSGTYPE, detections_to_msg(dets), max(log_ns, 0))
        self.summary.frames += 1
        self.summary.detections += len(dets)
        self.summary.frame_id = ref
        for flag, name in ((SOURCE_LIDAR, "lidar"), (SOURCE_CAMERA, "camera"), (SOURCE_LASER, "laser")):
            self.summary.by_source[name] += int(np.count_nonzero(dets.sources & flag))

    def camera_view(self, role: str, m: Any, cam: Any, ref: str, t: float) -> CameraView | None:
        topic = self.names[role]
        # CameraInfo may be logged just after its image: the latest one seen so far will do.
        cam = cam if cam is not None else self.camera
        if cam is None:
            self.note("no_camera_info", f"{topic}: no {self.names['camera_info']} received before {t:.3f} s; image skipped")
            return None
        frame = (str(m.header.frame_id) or cam.frame).lstrip("/")
        to_ref = self.pose(ref, frame, t)
        if to_ref is None:
            self.note("camera_tf", f"{topic}: no transform from {frame} to {ref} at {t:.3f} s; image skipped")
            return None
        if role == "boxes":
            d = image_detections_from_msg(m)
            keep = np.array([label in ("person", "rider", "") for label in d["labels"]], dtype=bool).reshape(-1)
            boxes = ImageBoxes(boxes=d["boxes"][keep], scores=d["scores"][keep], frame=frame, t=t)
        else:
            self.images_seen += 1
            if (self.images_seen - 1) % max(self.config.camera_every, 1):
                return None
            image = image_from_msg(m)
            boxes = self.camera_detector.detect(image, frame=frame, t=t)
        return CameraView(boxes=boxes, camera=cam, to_ref=to_ref)


# ------------------------------------------------------------------------------------- training
@dataclass(kw_only=True)
class TrainingSummary:
    frames: int = 0
    warnings: list[str] = field(default_factory=list)


def collect_training(
    reader: Any,
    *,
    lidar_set: TrainingSet | None,
    leg_set: TrainingSet | None,
    config: DetectConfig,
    labels: LabelConfig,
    leg_labels: LabelConfig,
    negatives: bool = False,
    topics: dict[str, str] | None = None,
    warn: Callable[[str], None] | None = None,
) -> TrainingSummary:
    """Add the labelled candidates of one log to the training sets.

    Lidar clouds are labelled by ``/sim/pedestrians`` (world-frame ground truth brought into the
    lidar frame with tf at the cloud's stamp; the nearest truth message within ``sync_tolerance``);
    laser scans by ``/leg_cluster_positions`` (leg_tracker's annotations, a PoseArray in the laser
    frame, the nearest in log time: those bags leave the annotation stamps at 0); a log without leg
    annotations but with ``/sim/pedestrians`` labels the segments within ``labels.match_radius`` of
    a person as legs. With ``negatives`` the log shows nobody: every candidate is a negative.
    """
    names = {**TOPICS, **(topics or {})}
    out = TrainingSummary()
    tol = config.sync_tolerance
    have = set(reader.topics)
    leg_from_truth = leg_set is not None and not negatives and names["legs"] not in have and names["truth"] in have
    need_tf = (lidar_set is not None and names["lidar"] in have) or leg_from_truth
    buffer, _ = load_frames(reader, topics=names) if need_tf else (None, "")
    truth_times, truth = [], []
    leg_times, legs = [], []
    if not negatives:
        if names["truth"] in have:
            for m in reader.messages(topics=[names["truth"]]):
                msg = m.decode()
                truth_times.append(message_stamp_ns(msg, m.log_time_ns) * 1e-9)
                pts = np.array([(p.position.x, p.position.y, p.position.z) for p in msg.persons], dtype=float).reshape(-1, 3)
                truth.append((str(msg.header.frame_id).lstrip("/"), pts))
        if names["legs"] in have:
            for m in reader.messages(topics=[names["legs"]]):
                msg = m.decode()
                # leg_tracker's annotation bags leave the PoseArray stamp at 0 and log each one right
                # before its scan: pair them by log time.
                leg_times.append(m.log_time_ns * 1e-9)
                legs.append(np.array([(p.position.x, p.position.y) for p in msg.poses], dtype=float).reshape(-1, 2))
    wanted = [t for t, s in ((names["lidar"], lidar_set), (names["scan"], leg_set)) if s is not None and t in have]
    scan_topics = {names["scan"]}
    if leg_set is not None and names["scan"] not in have:
        # Training bags (leg_tracker's) name their scans otherwise: use every LaserScan topic.
        scan_topics = {t for t, info in reader.topics.items() if info.msgtype == SCAN_MSGTYPE}
        wanted += sorted(scan_topics)
        if scan_topics and warn is not None:
            warn(f"{reader.display}: no {names['scan']}; training on its LaserScan topics {', '.join(sorted(scan_topics))}")
    if not wanted:
        raise DataError(f"{reader.display}: no {names['lidar']} or {names['scan']} to train on")

    def truth_in(sensor_frame: str, t: float) -> np.ndarray | None:
        """The true people (n, 2) in the sensor's frame at t, from the nearest truth message
        within the sync tolerance (None without one)."""
        j = _nearest(truth_times, t, tol)
        if j < 0:
            return None
        frame, pts = truth[j]
        return transform_points(buffer.lookup(sensor_frame.lstrip("/"), frame, t).matrix(), pts)[:, :2]

    for m in reader.messages(topics=wanted):
        msg = m.decode()
        t = message_stamp_ns(msg, m.log_time_ns) * 1e-9
        try:
            if m.topic == names["lidar"] and lidar_set is not None:
                cloud = cloud_from_msg(msg)
                people = None
                if not negatives:
                    people = truth_in(cloud.frame, t)
                    if people is None:
                        continue
                add_cloud_examples(lidar_set, cloud, people, config=config.lidar, labels=labels)
            else:
                scan = scan_from_msg(msg)
                people = None
                scan_labels = leg_labels
                if leg_from_truth:
                    # No leg annotations (a simulator log): a segment near a person is one of
                    # their legs.
                    people = truth_in(scan.frame, t)
                    if people is None:
                        continue
                    scan_labels = labels
                elif not negatives:
                    j = _nearest(leg_times, m.log_time_ns * 1e-9, tol)
                    if j < 0:
                        continue
                    people = legs[j]
                add_scan_examples(leg_set, scan, people, config=config.laser, labels=scan_labels)
            out.frames += 1
        except (MipError, TransformError) as exc:
            text = f"{m.topic}: frame at {t:.3f} s not used for training ({getattr(exc, 'message', exc)})"
            out.warnings.append(text)
            if warn is not None and len(out.warnings) <= _WARN_LIMIT:
                warn(text)
    return out


def _nearest(times: list[float], t: float, tol: float) -> int:
    if not times:
        return -1
    a = np.asarray(times)
    j = int(np.argmin(np.abs(a - t)))
    return j if abs(a[j] - t) <= tol else -1


# ----------------------------------------------------------------------------------- evaluation
def evaluate_against_truth(
    reader: Any,
    *,
    radius: float = 0.3,
    max_range: float = 20.0,
    min_points: int = 5,
    sources: int = 0xFF,
    topics: dict[str, str] | None = None,
) -> "Any":
    """Score a detected log (``mip detect`` output of a simulated log) against its ground truth.

    For each ``/mip/detections`` message: the nearest ``/sim/pedestrians`` message in time (within
    0.05 s) and lidar cloud, counted by :func:`~mipcli.perception.evaluation.detection_counts`
    (people within ``max_range`` m, those with ``min_points`` returns visible, the detections with a
    source in the bit mask ``sources`` matched within ``radius`` m). Returns a tidy DataFrame, one
    row per frame: t, n_truth, n_visible, tp, fp, fn.
    """
    import pandas as pd

    from mipcli.log.codecs.perception import detections_from_msg
    from mipcli.perception.evaluation import detection_counts

    names = {**TOPICS, **(topics or {})}
    buffer, _ = load_frames(reader, topics=names)
    truth_t, truth = [], []
    for m in reader.messages(topics=[names["truth"]]):
        msg = m.decode()
        truth_t.append(message_stamp_ns(msg, m.log_time_ns) * 1e-9)
        truth.append((str(msg.header.frame_id).lstrip("/"), np.array([(p.position.x, p.position.y) for p in msg.persons], dtype=float).reshape(-1, 2)))
    clouds: dict[int, Any] = {}
    for m in reader.messages(topics=[names["lidar"]]):
        msg = m.decode()
        clouds[message_stamp_ns(msg, m.log_time_ns)] = cloud_from_msg(msg)
    cloud_stamps = np.array(sorted(clouds))
    rows = []
    for m in reader.messages(topics=[names["detections"]]):
        dets = detections_from_msg(m.decode())
        j = _nearest(truth_t, dets.t, 0.05)
        if j < 0 or cloud_stamps.size == 0:
            continue
        frame, people = truth[j]
        k = int(np.argmin(np.abs(cloud_stamps - dets.t * 1e9)))
        cloud = clouds[int(cloud_stamps[k])]
        to_world = buffer.lookup(frame, cloud.frame.lstrip("/"), dets.t).matrix()
        if dets.frame != frame:
            dets = dets.transformed(buffer.lookup(frame, dets.frame, dets.t).matrix(), frame=frame)
        counts = detection_counts(dets.positions[(dets.sources & sources) > 0, :2], people,
                                  points=transform_points(to_world, cloud.xyz), origin=to_world[:2, 3],
                                  radius=radius, max_range=max_range, min_points=min_points)
        rows.append({"t": dets.t, **counts})
    return pd.DataFrame(rows, columns=["t", "n_truth", "n_visible", "tp", "fp", "fn"])
