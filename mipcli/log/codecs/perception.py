"""Sensor messages -> perception inputs, and detections <-> ``mip_msgs/msg/DetectionArray``.

- :func:`cloud_from_msg` sensor_msgs/PointCloud2 -> :class:`~mipcli.perception.types.PointCloud`
  (x, y, z required; intensity and ring when present); :func:`cloud_to_msg` the reverse.
- :func:`scan_from_msg` / :func:`scan_to_msg` sensor_msgs/LaserScan.
- :func:`image_from_msg` sensor_msgs/Image or CompressedImage -> BGR (or grey) uint8 array;
  :func:`image_to_msg`, :func:`compressed_to_msg` for writing.
- :func:`camera_from_msg` / :func:`camera_info_to_msg` sensor_msgs/CameraInfo.
- :func:`detections_to_msg` / :func:`detections_from_msg` the detector output.

Malformed messages raise :class:`~mipcli.errors.DataError` with a one-line reason; the pipeline
skips such a message with a warning (the message itself is still copied to the output).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from mipcli.errors import DataError
from mipcli.log.messages import header, new, point, to_sec
from mipcli.perception.projection import CameraModel
from mipcli.perception.types import Detections3D, LaserScan, PointCloud

DETECTIONS_MSGTYPE = "mip_msgs/msg/DetectionArray"
DETECTION_MSGTYPE = "mip_msgs/msg/Detection"
CLOUD_MSGTYPE = "sensor_msgs/msg/PointCloud2"
SCAN_MSGTYPE = "sensor_msgs/msg/LaserScan"
IMAGE_MSGTYPE = "sensor_msgs/msg/Image"
COMPRESSED_MSGTYPE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO_MSGTYPE = "sensor_msgs/msg/CameraInfo"

# sensor_msgs/PointField datatypes.
_POINTFIELD_DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
_POINTFIELD_CODES = {np.dtype(v).str[1:]: k for k, v in _POINTFIELD_DTYPES.items()}


# ----------------------------------------------------------------------------------- PointCloud2
def cloud_from_msg(msg: Any) -> PointCloud:
    """The points of a PointCloud2 (any field layout, either byte order). Points with a
    non-finite coordinate are dropped (organised clouds mark missing returns with NaN)."""
    fields = {f.name: f for f in msg.fields}
    missing = [c for c in ("x", "y", "z") if c not in fields]
    frame = str(msg.header.frame_id)
    if missing:
        have = ", ".join(sorted(fields)) or "none"
        raise DataError(f"point cloud in frame {frame!r} has no {'/'.join(missing)} field (fields: {have})")
    n = int(msg.width) * int(msg.height)
    step = int(msg.point_step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if n == 0:
        return PointCloud(xyz=np.empty((0, 3)), frame=frame, t=to_sec(msg.header))
    if step <= 0 or data.size < n * step:
        raise DataError(f"point cloud in frame {frame!r} holds {data.size} bytes for {n} points of {step} bytes")
    order = ">" if msg.is_bigendian else "<"
    names, formats, offsets = [], [], []
    for name in ("x", "y", "z", "intensity", "ring"):
        f = fields.get(name)
        if f is None:
            continue
        code = _POINTFIELD_DTYPES.get(int(f.datatype))
        if code is None:
            raise DataError(f"point cloud field {name!r} has unknown datatype {f.datatype}")
        if int(f.offset) + np.dtype(code).itemsize > step:
            raise DataError(f"point cloud field {name!r} lies outside the {step}-byte point")
        names.append(name)
        formats.append(order + code)
        offsets.append(int(f.offset))
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": step})
    rows = int(msg.height)
    row_step = int(msg.row_step) or step * int(msg.width)
    if rows > 1 and row_step != step * int(msg.width):
        # Padded rows: take each row's points separately.
        raw = np.concatenate([data[r * row_step : r * row_step + step * int(msg.width)] for r in range(rows)])
    else:
        raw = data[: n * step]
    pts = np.frombuffer(raw.tobytes(), dtype=dtype, count=n)
    xyz = np.column_stack([pts["x"], pts["y"], pts["z"]]).astype(np.float64)
    ok = np.isfinite(xyz).all(axis=1)
    intensity = pts["intensity"].astype(np.float64)[ok] if "intensity" in names else None
    ring = pts["ring"].astype(np.int64)[ok] if "ring" in names else None
    return PointCloud(xyz=xyz[ok], intensity=intensity, ring=ring, frame=frame, t=to_sec(msg.header))


def cloud_to_msg(cloud: PointCloud) -> Any:
    """An unorganised little-endian PointCloud2: float32 x y z [intensity], uint16 ring."""
    n = len(cloud)
    cols = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if cloud.intensity is not None:
        cols.append(("intensity", "<f4"))
    if cloud.ring is not None:
        cols.append(("ring", "<u2"))
    arr = np.zeros(n, dtype=np.dtype(cols))
    arr["x"], arr["y"], arr["z"] = cloud.xyz[:, 0], cloud.xyz[:, 1], cloud.xyz[:, 2]
    if cloud.intensity is not None:
        arr["intensity"] = cloud.intensity
    if cloud.ring is not None:
        arr["ring"] = cloud.ring
    fields = [
        new("sensor_msgs/msg/PointField", name=name, offset=int(arr.dtype.fields[name][1]),
            datatype=_POINTFIELD_CODES[np.dtype(code).str[1:]], count=1)
        for name, code in cols
    ]
    return new(
        CLOUD_MSGTYPE, header=header(cloud.t, cloud.frame), height=1, width=n, fields=fields,
        is_bigendian=False, point_step=arr.dtype.itemsize, row_step=arr.dtype.itemsize * n,
        data=np.frombuffer(arr.tobytes(), dtype=np.uint8), is_dense=True,
    )


# ------------------------------------------------------------------------------------- LaserScan
def scan_from_msg(msg: Any) -> LaserScan:
    """A LaserScan (ranges as given; NaN/inf/out-of-limits readings are invalid, not dropped)."""
    ranges = np.asarray(msg.ranges, dtype=np.float64)
    if not np.isfinite(msg.angle_increment) or msg.angle_increment == 0:
        raise DataError(f"laser scan in frame {msg.header.frame_id!r} has angle_increment {msg.angle_increment}")
    return LaserScan(
        ranges=ranges, angle_min=float(msg.angle_min), angle_increment=float(msg.angle_increment),
        range_min=float(msg.range_min), range_max=float(msg.range_max) if msg.range_max > 0 else np.inf,
        frame=str(msg.header.frame_id), t=to_sec(msg.header),
    )


def scan_to_msg(scan: LaserScan) -> Any:
    return new(
        SCAN_MSGTYPE, header=header(scan.t, scan.frame), angle_min=scan.angle_min,
        angle_max=scan.angle_min + scan.angle_increment * (scan.ranges.size - 1),
        angle_increment=scan.angle_increment, range_min=scan.range_min,
        range_max=scan.range_max if np.isfinite(scan.range_max) else 1e9,
        scan_time=float(scan.scan_time), ranges=scan.ranges.astype(np.float32),
    )


# ----------------------------------------------------------------------------------------- images
_CHANNELS = {"mono8": 1, "8UC1": 1, "bgr8": 3, "rgb8": 3, "8UC3": 3, "bgra8": 4, "rgba8": 4, "8UC4": 4}
_BAYER = {
    "bayer_rggb8": cv2.COLOR_BayerBG2BGR, "bayer_bggr8": cv2.COLOR_BayerRG2BGR,
    "bayer_gbrg8": cv2.COLOR_BayerGR2BGR, "bayer_grbg8": cv2.COLOR_BayerGB2BGR,
}
SUPPORTED_ENCODINGS = tuple(sorted([*_CHANNELS, *_BAYER, "mono16", "16UC1", "yuv422", "uyvy", "yuv422_yuy2", "yuyv"]))


def image_from_msg(msg: Any) -> np.ndarray:
    """Pixels of an Image (encodings in ``SUPPORTED_ENCODINGS``) or CompressedImage (JPEG/PNG) as a
    BGR uint8 array (grey images stay single-channel; 16-bit grey is scaled by 1/256)."""
    if hasattr(msg, "format") and not hasattr(msg, "encoding"):
        buf = np.asarray(msg.data, dtype=np.uint8)
        img = cv2.imdecode(buf, cv2.IMREAD_COLOR) if buf.size else None
        if img is None:
            raise DataError(f"compressed image in frame {msg.header.frame_id!r} (format {msg.format!r}) cannot be decoded")
        return img
    enc = str(msg.encoding)
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if h == 0 or w == 0:
        raise DataError(f"image in frame {msg.header.frame_id!r} is empty ({w}x{h})")
    if data.size < h * step:
        raise DataError(f"image in frame {msg.header.frame_id!r} holds {data.size} bytes for {h} rows of {step}")
    rows = data[: h * step].reshape(h, step)
    if enc in _CHANNELS or enc in _BAYER:
        c = _CHANNELS.get(enc, 1)
        img = rows[:, : w * c].reshape(h, w, c) if c > 1 else rows[:, :w]
        if enc in _BAYER:
            return cv2.cvtColor(np.ascontiguousarray(img), _BAYER[enc])
        if enc == "rgb8":
            return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR)
        if enc == "rgba8":
            return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGBA2BGR)
        if enc in ("bgra8", "8UC4"):
            return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_BGRA2BGR)
        return np.ascontiguousarray(img)
    if enc in ("mono16", "16UC1"):
        order = ">" if msg.is_bigendian else "<"
        img16 = np.frombuffer(rows[:, : 2 * w].tobytes(), dtype=order + "u2").reshape(h, w)
        return (img16 >> 8).astype(np.uint8)
    if enc in ("yuv422", "uyvy", "yuv422_yuy2", "yuyv"):
        code = cv2.COLOR_YUV2BGR_UYVY if enc in ("yuv422", "uyvy") else cv2.COLOR_YUV2BGR_YUY2
        return cv2.cvtColor(np.ascontiguousarray(rows[:, : 2 * w].reshape(h, w, 2)), code)
    raise DataError(
        f"image in frame {msg.header.frame_id!r} has encoding {enc!r}, which the detector cannot read "
        f"(supported: {', '.join(SUPPORTED_ENCODINGS)})"
    )


def image_to_msg(image: np.ndarray, *, t: float, frame: str) -> Any:
    """An Image message, bgr8 (3 channels) or mono8."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    enc = "bgr8" if img.ndim == 3 else "mono8"
    return new(
        IMAGE_MSGTYPE, header=header(t, frame), height=img.shape[0], width=img.shape[1], encoding=enc,
        is_bigendian=0, step=img.shape[1] * (3 if img.ndim == 3 else 1), data=img.reshape(-1),
    )


def compressed_to_msg(image: np.ndarray, *, t: float, frame: str, quality: int = 90) -> Any:
    """A JPEG CompressedImage message."""
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise DataError("image cannot be JPEG-encoded")
    return new(COMPRESSED_MSGTYPE, header=header(t, frame), format="jpeg", data=buf.reshape(-1))


def camera_from_msg(msg: Any) -> CameraModel:
    """Intrinsics of a CameraInfo (plumb_bob / rational_polynomial distortion: the first five)."""
    k = np.asarray(msg.k, dtype=float).reshape(3, 3)
    if not np.isfinite(k).all() or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise DataError(f"camera info of frame {msg.header.frame_id!r} is uncalibrated (K = {k.reshape(-1).tolist()})")
    d = np.asarray(msg.d, dtype=float)
    if msg.distortion_model not in ("", "plumb_bob", "rational_polynomial"):
        d = np.zeros(0)
    return CameraModel(k=k, d=d, width=int(msg.width), height=int(msg.height), frame=str(msg.header.frame_id))


def camera_info_to_msg(camera: CameraModel, *, t: float) -> Any:
    p = np.zeros((3, 4))
    p[:, :3] = camera.k
    return new(
        CAMERA_INFO_MSGTYPE, header=header(t, camera.frame), height=camera.height, width=camera.width,
        distortion_model="plumb_bob", d=np.resize(camera.d, 5) if camera.d.size else np.zeros(5),
        k=camera.k.reshape(-1), r=np.eye(3).reshape(-1), p=p.reshape(-1),
    )


# ------------------------------------------------------------------------------------- detections
def detections_to_msg(dets: Detections3D) -> Any:
    """A DetectionArray stamped ``dets.t`` in ``dets.frame``."""
    items = [
        new(
            DETECTION_MSGTYPE,
            position=point(*dets.positions[i]),
            covariance=np.ascontiguousarray(dets.covariances[i]).reshape(4),
            confidence=float(dets.confidence[i]),
            sources=int(dets.sources[i]),
            height=float(dets.heights[i]),
            num_points=int(dets.num_points[i]),
        )
        for i in range(len(dets))
    ]
    return new(DETECTIONS_MSGTYPE, header=header(dets.t, dets.frame), detections=items)


def detections_from_msg(msg: Any) -> Detections3D:
    d = msg.detections
    n = len(d)
    return Detections3D(
        positions=np.array([(x.position.x, x.position.y, x.position.z) for x in d], dtype=float).reshape(n, 3),
        confidence=np.array([x.confidence for x in d], dtype=float),
        sources=np.array([x.sources for x in d], dtype=np.uint8),
        covariances=np.array([np.asarray(x.covariance, dtype=float).reshape(2, 2) for x in d]).reshape(n, 2, 2),
        heights=np.array([x.height for x in d], dtype=float),
        num_points=np.array([x.num_points for x in d], dtype=np.int64),
        frame=str(msg.header.frame_id),
        t=to_sec(msg.header),
    )


def image_detections_from_msg(msg: Any) -> dict[str, np.ndarray]:
    """An ``mip_msgs/ImageDetections`` message as arrays: ``boxes`` (n, 4) px (u_min, v_min,
    u_max, v_max), ``scores`` (n,), ``labels`` (n,) str, ``face_yaw`` (n,) rad relative to the
    line of sight (NaN: face not visible)."""
    d = msg.detections
    return {
        "boxes": np.array([(x.u_min, x.v_min, x.u_max, x.v_max) for x in d], dtype=float).reshape(-1, 4),
        "scores": np.array([x.score for x in d], dtype=float),
        "labels": np.array([str(x.label) for x in d], dtype=object),
        "face_yaw": np.array([x.face_yaw for x in d], dtype=float),
    }
