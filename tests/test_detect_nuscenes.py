"""Real lidar + camera: the nuScenes frame of ../shared/data/nuscenes_frame (skipped when absent).

Checks the projection (the lidar points of each annotated pedestrian fall inside its 2-D box), the
3-D detector's recall on pedestrians with enough points, camera-lidar association and fusion,
and ``mip detect`` on the frame turned into a small log."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from _nuscenes_frame import load_frame, projection_check
from scipy.spatial.transform import Rotation

from mipcli.cli import main
from mipcli.log import LogWriter, open_log
from mipcli.log.codecs import perception as codec
from mipcli.log.messages import header, new, tf_message
from mipcli.perception import CameraModel, HogConfig, HogPeopleDetector, PointCloud, detect_lidar, transform_points
from mipcli.perception.detector import CameraView, DetectConfig, PedestrianDetector, load_lidar_classifier

pytestmark = pytest.mark.shared_data


@pytest.fixture(scope="module")
def frame():
    from conftest import shared_data_path

    root = shared_data_path()
    if root is None or not (root / "nuscenes_frame" / "frame.json").is_file():
        pytest.skip("shared nuscenes_frame is not available")
    return load_frame(root / "nuscenes_frame")


def _cloud(frame) -> PointCloud:
    p = frame.points
    return PointCloud(xyz=p[:, :3], intensity=p[:, 3], ring=p[:, 4], frame="lidar")


def test_lidar_points_of_each_pedestrian_project_inside_its_box(frame):
    checked, inside, total = projection_check(frame)
    assert checked >= 30  # pedestrians seen by two cameras count twice
    assert inside == total > 100


def test_lidar_detector_recall_on_pedestrians_with_enough_points(frame):
    dets, lf = detect_lidar(_cloud(frame), load_lidar_classifier(DetectConfig()))
    ctr = frame.boxes[:, :2]
    enough = frame.num_points >= 10
    d_strict = np.hypot(lf.strict.centroids[:, None, 0] - ctr[None, :, 0], lf.strict.centroids[:, None, 1] - ctr[None, :, 1])
    d_det = np.hypot(dets.positions[:, None, 0] - ctr[None, :, 0], dets.positions[:, None, 1] - ctr[None, :, 1])
    # Segmentation: every pedestrian with >= 10 returns is one strict cluster (within 0.4 m).
    assert (d_strict[:, enough].min(axis=0) < 0.4).all()
    # Classification (the shipped SVM never saw nuScenes): at least half of them.
    assert (d_det[:, enough].min(axis=0) < 0.5).sum() >= enough.sum() / 2


def test_structure_rules_cut_false_detections_and_keep_the_pedestrians(frame):
    """Groups longer than 5 m (a hedge line, its pieces joined across gaps < bridge_gap) and
    clusters floating above max_bottom (the car's own roof, foliage) are no people: precision
    0.08 -> >= 0.5 on this frame (7 detections), the same pedestrians with >= 10 returns. One
    frame is a check, not a benchmark."""
    from mipcli.perception.lidar import LidarConfig, StaticConfig, StrictClusterConfig

    ctr = frame.boxes[:, :2]
    enough = frame.num_points >= 10
    clf = load_lidar_classifier(DetectConfig())

    def score(static, strict=None):
        config = LidarConfig(static=static, strict=strict or StrictClusterConfig())
        dets, _ = detect_lidar(_cloud(frame), clf, config=config)
        d = np.hypot(dets.positions[:, None, 0] - ctr[None, :, 0], dets.positions[:, None, 1] - ctr[None, :, 1])
        return (d.min(axis=1) < 0.5).mean(), int((d[:, enough].min(axis=0) < 0.5).sum())

    inf = float("inf")
    p_old, r_old = score(StaticConfig(max_group_extent=inf, bridge_gap=0.0), StrictClusterConfig(max_bottom=inf))
    p_mid, r_mid = score(StaticConfig(bridge_gap=0.0, min_range=1.0), StrictClusterConfig(max_bottom=inf))
    p_new, r_new = score(StaticConfig())
    assert r_new == r_mid == r_old == enough.sum()
    assert p_mid >= 3 * p_old and p_mid >= 0.2
    assert p_new >= 0.5 and p_new > 2 * p_mid


def test_annotated_boxes_associate_with_their_pedestrians(frame):
    cam = frame.cameras["CAM_BACK"]
    from mipcli.perception import ImageBoxes

    boxes = ImageBoxes(boxes=cam["boxes2d"], scores=np.full(len(cam["boxes2d"]), 0.9))
    det = PedestrianDetector(DetectConfig())
    view = CameraView(boxes=boxes, camera=CameraModel(k=cam["k"], width=1600, height=900), to_ref=np.linalg.inv(cam["lidar2cam"]))
    res = det.detect(t=0.0, frame="lidar", cloud=_cloud(frame), cameras=[view])
    cam_dets = res.camera[0]
    assert len(res.matches[0]) == len(boxes) == 4
    ctr = frame.boxes[:, :2]
    d = np.hypot(cam_dets.positions[:, None, 0] - ctr[None, :, 0], cam_dets.positions[:, None, 1] - ctr[None, :, 1])
    assert (d.min(axis=1) < 0.5).all()
    fused = res.detections
    with_camera = fused.subset((fused.sources & 2) > 0)
    assert len(with_camera) == 4


def test_hog_boxes_fuse_with_lidar_clusters(frame):
    cam = frame.cameras["CAM_BACK"]
    img = cv2.imread(str(cam["image"]))
    cfg = DetectConfig(hog=HogConfig(resize=2.0, min_confidence=0.05))
    boxes = HogPeopleDetector(cfg.hog).detect(img)
    view = CameraView(boxes=boxes, camera=CameraModel(k=cam["k"], width=1600, height=900), to_ref=np.linalg.inv(cam["lidar2cam"]))
    res = PedestrianDetector(cfg).detect(t=0.0, frame="lidar", cloud=_cloud(frame), cameras=[view])
    ctr = frame.boxes[:, :2]
    fused = res.detections
    cam_src = fused.subset((fused.sources & 2) > 0)
    d = np.hypot(cam_src.positions[:, None, 0] - ctr[None, :, 0], cam_src.positions[:, None, 1] - ctr[None, :, 1])
    assert len(cam_src) >= 2 and (d.min(axis=1) < 0.5).sum() >= 2


def _transform(parent, child, matrix, t=0.0):
    q = Rotation.from_matrix(np.asarray(matrix)[:3, :3]).as_quat()  # x y z w
    tr = new("geometry_msgs/msg/TransformStamped", header=header(t, parent), child_frame_id=child)
    tr.transform.translation.x, tr.transform.translation.y, tr.transform.translation.z = map(float, matrix[:3, 3])
    tr.transform.rotation.x, tr.transform.rotation.y, tr.transform.rotation.z, tr.transform.rotation.w = map(float, q)
    return tr


def test_mip_detect_on_the_frame_as_a_log(frame, tmp_path):
    cam = frame.cameras["CAM_BACK"]
    t = 100.0
    log = tmp_path / "nuscenes.mcap"
    with LogWriter(log) as w:
        w.write("/tf_static", "tf2_msgs/msg/TFMessage", tf_message([
            _transform("base_link", "lidar", frame.lidar2ego), _transform("base_link", "cam_back", cam["cam2ego"])]), 0)
        w.write("/tf", "tf2_msgs/msg/TFMessage", tf_message([_transform("odom", "base_link", np.eye(4), t)]), int(t * 1e9))
        cloud = _cloud(frame)
        cloud.t = t
        w.write("/lidar/points", codec.CLOUD_MSGTYPE, codec.cloud_to_msg(cloud), int(t * 1e9))
        jpeg = np.frombuffer(cam["image"].read_bytes(), np.uint8)
        w.write("/camera/image/compressed", codec.COMPRESSED_MSGTYPE,
                new(codec.COMPRESSED_MSGTYPE, header=header(t, "cam_back"), format="jpeg", data=jpeg), int(t * 1e9))
        info = codec.camera_info_to_msg(CameraModel(k=cam["k"], width=1600, height=900, frame="cam_back"), t=t)
        w.write("/camera/camera_info", codec.CAMERA_INFO_MSGTYPE, info, int(t * 1e9))
        w.write("/tf", "tf2_msgs/msg/TFMessage", tf_message([_transform("odom", "base_link", np.eye(4), t + 1)]), int((t + 1) * 1e9))
    out = tmp_path / "det.mcap"
    code = main(["detect", str(log), "-o", str(out), "--quiet", "--set", "detect.hog.resize=2.0",
                 "--set", "detect.hog.min_confidence=0.05"])
    assert code == 0
    with open_log(out) as r:
        msgs = [codec.detections_from_msg(m.decode()) for m in r.messages(topics=["/mip/detections"])]
    assert len(msgs) == 1 and msgs[0].frame == "odom"
    dets = msgs[0]
    # Pedestrians in the ego (= odom) frame.
    peds = transform_points(frame.lidar2ego, frame.boxes[:, :3])[:, :2]
    d = np.hypot(dets.positions[:, None, 0] - peds[None, :, 0], dets.positions[:, None, 1] - peds[None, :, 1])
    found = d.min(axis=0) < 0.5
    assert found[frame.num_points >= 10].sum() >= 2
    assert ((dets.sources & 2) > 0).sum() >= 2
