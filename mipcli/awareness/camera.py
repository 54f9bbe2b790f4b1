"""Placing tracked people in a camera image and pairing them with person boxes (pinhole model).

A point ``P_w`` of the world frame maps to the camera's optical frame (z forward, x right, y down)
by the transform ``T_cam_world``: ``P_c = T_cam_world P_w``, and to pixels by the pinhole model with
distortion of :class:`mipcli.perception.projection.CameraModel` (only for ``Z_c > min_depth``).

A tracked person at ``(x, y)`` is a box from their feet ``(x, y, 0)`` to the top of the head
``(x, y, person_height)``, ``person_width * fx / Z_c`` pixels wide. Detected boxes are paired with
these predicted boxes by a minimum-cost assignment on ``1 - IoU``, pairs below ``min_iou`` left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from mipcli.awareness.faces import head_class_of_yaw
from mipcli.perception.projection import CameraModel


@dataclass(kw_only=True)
class ProjectionConfig:
    """person_height, person_width: the box a tracked person fills, m; min_depth: nearer points are
    not projected, m; min_iou: the least overlap of a detected and a predicted box to pair them."""

    person_height: float = 1.7
    person_width: float = 0.5
    min_depth: float = 0.3
    min_iou: float = 0.2


def project_people(
    *, positions: np.ndarray, cam_from_world: np.ndarray, camera: CameraModel, config: ProjectionConfig | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Predicted boxes (n, 4) of (u_min, v_min, u_max, v_max) px, NaN where the person is behind the
    camera or entirely outside the image, and the depths (n,) m. ``cam_from_world`` is the 4x4
    ``T_cam_world``; ``camera`` the intrinsics (with distortion, :class:`CameraModel`)."""
    c = config or ProjectionConfig()
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    n = p.shape[0]
    m = np.asarray(cam_from_world, dtype=float).reshape(4, 4)
    feet = np.column_stack([p, np.zeros(n)]) @ m[:3, :3].T + m[:3, 3]
    heads = np.column_stack([p, np.full(n, c.person_height)]) @ m[:3, :3].T + m[:3, 3]
    ok = (feet[:, 2] > c.min_depth) & (heads[:, 2] > c.min_depth)
    uv_f, _ = camera.project(feet, min_depth=c.min_depth)
    uv_h, _ = camera.project(heads, min_depth=c.min_depth)
    depth = 0.5 * (feet[:, 2] + heads[:, 2])
    u = 0.5 * (uv_f[:, 0] + uv_h[:, 0])
    half = 0.5 * c.person_width * camera.fx / np.where(ok, depth, 1.0)
    boxes = np.column_stack([u - half, np.minimum(uv_h[:, 1], uv_f[:, 1]), u + half, np.maximum(uv_h[:, 1], uv_f[:, 1])])
    visible = ok & (boxes[:, 2] > 0) & (boxes[:, 0] < camera.width) & (boxes[:, 3] > 0) & (boxes[:, 1] < camera.height)
    boxes[~visible] = np.nan
    return boxes, depth


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, m) intersection over union of boxes (u_min, v_min, u_max, v_max); 0 where NaN."""
    a = np.asarray(a, dtype=float).reshape(-1, 4)[:, None, :]
    b = np.asarray(b, dtype=float).reshape(-1, 4)[None, :, :]
    iw = np.clip(np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0]), 0, None)
    ih = np.clip(np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1]), 0, None)
    inter = iw * ih
    union = (a[..., 2] - a[..., 0]) * (a[..., 3] - a[..., 1]) + (b[..., 2] - b[..., 0]) * (b[..., 3] - b[..., 1]) - inter
    iou = np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)
    return np.nan_to_num(iou, nan=0.0)


def match_boxes(predicted: np.ndarray, detected: np.ndarray, *, min_iou: float = 0.2) -> np.ndarray:
    """(n,) index of the detected box paired with each predicted box, -1 where none."""
    out = np.full(np.asarray(predicted).reshape(-1, 4).shape[0], -1, dtype=np.int64)
    if out.size == 0 or np.asarray(detected).size == 0:
        return out
    iou = box_iou(predicted, detected)
    rows, cols = linear_sum_assignment(1.0 - iou)
    keep = iou[rows, cols] >= min_iou
    out[rows[keep]] = cols[keep]
    return out


def heads_in_image(estimator: Any, image: np.ndarray, boxes: np.ndarray,
                   visible: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Head yaws that ``estimator`` (a :class:`~mipcli.awareness.faces.HeadOrientationEstimator`)
    reads in ``image`` inside the predicted ``boxes`` (n, 4) px of the tracks ``visible`` (indices):
    (track indices, yaw relative to the line of sight rad, head class), heads of class "unknown"
    left out."""
    b = boxes[visible]
    xywh = np.column_stack([b[:, 0], b[:, 1], b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]])
    observed = estimator.observe(image, xywh)
    rel = np.array([o.yaw for o in observed], dtype=float)
    classes = np.array([o.head_class for o in observed], dtype=object)
    keep = np.array([c != "unknown" for c in classes], dtype=bool)
    return visible[keep], rel[keep], classes[keep]


def heads_from_detections(boxes: np.ndarray, visible: np.ndarray, detected: np.ndarray, face_yaw: np.ndarray, *,
                          min_iou: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Head yaws of a camera detector's boxes ``detected`` (m, 4) px with their ``face_yaw`` (m,)
    rad (NaN: no face), given to the tracks ``visible`` whose predicted ``boxes`` they overlap
    (:func:`match_boxes`, IoU >= ``min_iou``): (track indices, relative yaw rad, head class of
    :func:`~mipcli.awareness.faces.head_class_of_yaw`), tracks without a face left out."""
    pair = match_boxes(boxes[visible], detected, min_iou=min_iou)
    ok = pair >= 0
    idx = visible[ok]
    rel = face_yaw[pair[ok]]
    seen = np.isfinite(rel)
    idx, rel = idx[seen], rel[seen]
    return idx, rel, head_class_of_yaw(rel)
