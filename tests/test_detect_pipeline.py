"""`mip detect` on logs: synchronisation, world frame, every sensor, missing sensors, bad input,
training, and the codec."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _perception_scenes import lidar_scene, leg_scan
from test_perception_lidar import PEOPLE, _trained_classifier

from mipcli.cli import main
from mipcli.errors import DataError
from mipcli.log import LogWriter, open_log
from mipcli.log.codecs import perception as codec
from mipcli.log.messages import header, new, tf_message, transform_stamped
from mipcli.pipeline import detect as pipeline
from mipcli.perception import CameraModel, Detections3D, PointCloud
from mipcli.perception.detector import DetectConfig, PedestrianDetector

REPO_FIXTURE = Path(__file__).resolve().parent.parent / "fixtures" / "nc_small.mcap"
CAMERA = CameraModel(k=[[300, 0, 160], [0, 300, 120], [0, 0, 1]], width=320, height=240, frame="camera")
SPEED = 1.0  # m/s along odom x


def _static_tf(t: float):
    cam = transform_stamped(t, "base_link", "camera", 0.2, 0.0, 0.0, z=1.0)
    # Optical frame: z forward, x right, y down (quaternion (-0.5, 0.5, -0.5, 0.5)).
    cam.transform.rotation.x, cam.transform.rotation.y, cam.transform.rotation.z, cam.transform.rotation.w = -0.5, 0.5, -0.5, 0.5
    return tf_message([
        transform_stamped(t, "base_link", "lidar", 0.0, 0.0, 0.0, z=1.0),
        transform_stamped(t, "base_link", "laser", 0.0, 0.0, 0.0, z=0.3),
        cam,
    ])


def write_log(path, *, frames=5, cloud_fn=None, scan=True, image_encoding="bgr8", camera_info=True, camera_tf=True,
              lidar=True, scan_nan=0):
    """A small log: the robot drives along odom x at SPEED; PEOPLE stand still in odom."""
    with LogWriter(path) as w:
        tf = _static_tf(0.0)
        if not camera_tf:
            tf.transforms = tf.transforms[:2]
        w.write("/tf_static", "tf2_msgs/msg/TFMessage", tf, 0)
        for k in range(frames):
            t = 0.1 * k
            ns = int(round(t * 1e9))
            x = SPEED * t
            w.write("/tf", "tf2_msgs/msg/TFMessage", tf_message([transform_stamped(t, "odom", "base_link", x, 0.0)]), ns)
            local = PEOPLE - [x, 0.0]
            if lidar:
                cloud = lidar_scene(k, people=tuple(map(tuple, local)))
                cloud.t = t
                msg = codec.cloud_to_msg(cloud) if cloud_fn is None else cloud_fn(cloud)
                w.write("/lidar/points", codec.CLOUD_MSGTYPE, msg, ns)
            if scan:
                legs = [tuple(p + d) for p in local for d in ((0, 0.12), (0, -0.12))]
                s = leg_scan(legs=legs, nan_every=scan_nan)
                s.t = t + 0.01
                w.write("/scan", codec.SCAN_MSGTYPE, codec.scan_to_msg(s), ns + 10_000_000)
            if image_encoding:
                img = codec.image_to_msg(np.full((240, 320, 3), 90, np.uint8), t=t + 0.02, frame="camera")
                img.encoding = image_encoding
                w.write("/camera/image", codec.IMAGE_MSGTYPE, img, ns + 20_000_000)
                if camera_info:
                    w.write("/camera/camera_info", codec.CAMERA_INFO_MSGTYPE, codec.camera_info_to_msg(CAMERA, t=t + 0.02), ns + 20_000_000)
    return path


def _run(path, tmp_path, **kw):
    warnings = []
    out = tmp_path / "out.mcap"
    # These logs have 5 frames: the laser background's default warm-up (1 s) would leave the
    # laser nothing to detect in; 3 scans keep two frames of legs.
    config = DetectConfig()
    config.laser.min_static_time = 0.0
    det = PedestrianDetector(config, lidar_classifier=_trained_classifier(), leg_classifier=_leg_clf())
    with open_log(path) as reader, LogWriter.derived(out, reader, command="detect", replaces=["/mip/detections"]) as writer:
        summary = pipeline.run(reader, writer, config=config, warn=warnings.append, detector=det, **kw)
    return summary, warnings, out


_LEG = None


def _leg_clf():
    global _LEG
    if _LEG is None:
        from test_perception_laser import _synthetic_leg_classifier

        _LEG = _synthetic_leg_classifier()
    return _LEG


def _read_detections(out):
    with open_log(out) as r:
        return [codec.detections_from_msg(m.decode()) for m in r.messages(topics=["/mip/detections"])], r.message_count


def test_every_sensor_fused_in_the_world_frame(tmp_path):
    path = write_log(tmp_path / "in.mcap")
    summary, warnings, out = _run(path, tmp_path)
    dets, count = _read_detections(out)
    assert summary.frames == 5 and summary.primary == "/lidar/points" and summary.frame_id == "odom"
    assert len(dets) == 5
    for d in dets:
        assert d.frame == "odom"
        dist = np.hypot(d.positions[:, None, 0] - PEOPLE[None, :, 0], d.positions[:, None, 1] - PEOPLE[None, :, 1])
        # Every person found where they stand in the world, once.
        assert (dist.min(axis=0) < 0.15).all() and len(d) == len(PEOPLE)
    # The laser saw the people within its range too and agreed with the lidar.
    assert summary.by_source["laser"] > 0 and summary.by_source["lidar"] == 20
    # Nothing lost: every input message is in the output, plus one detection message per frame.
    with open_log(path) as r:
        assert count == r.message_count + 5


def test_cloud_without_xyz_is_skipped_with_a_message(tmp_path):
    def no_xyz(cloud):
        msg = codec.cloud_to_msg(cloud)
        for f, name in zip(msg.fields, "abc"):
            f.name = name
        return msg

    path = write_log(tmp_path / "in.mcap", cloud_fn=no_xyz)
    summary, warnings, out = _run(path, tmp_path)
    assert any("no x/y/z field" in w and "/lidar/points" in w for w in warnings)
    # The laser still gives detections for those frames.
    assert summary.frames == 5 and summary.by_source["lidar"] == 0 and summary.by_source["laser"] > 0


def test_strange_image_encoding_and_nan_ranges_are_reported(tmp_path):
    path = write_log(tmp_path / "in.mcap", image_encoding="32FC3", scan_nan=5)
    summary, warnings, _ = _run(path, tmp_path)
    assert any("encoding '32FC3'" in w for w in warnings)
    assert sum("NaN" in w for w in warnings) == 1
    assert summary.frames == 5 and summary.by_source["lidar"] == 20


def test_camera_without_camera_info_or_tf(tmp_path):
    path = write_log(tmp_path / "a.mcap", camera_info=False)
    summary, warnings, _ = _run(path, tmp_path)
    assert any("no /camera/camera_info" in w for w in warnings)
    path = write_log(tmp_path / "b.mcap", camera_tf=False)
    summary, warnings, _ = _run(path, tmp_path)
    assert any("no transform from camera" in w for w in warnings)
    assert summary.frames == 5


def test_missing_sensors_are_named_and_laser_alone_works(tmp_path):
    path = write_log(tmp_path / "in.mcap", lidar=False, image_encoding="")
    summary, warnings, out = _run(path, tmp_path)
    assert any("no /lidar/points" in w and "/camera/image" in w for w in warnings)
    assert summary.primary == "/scan" and summary.frames == 5
    dets, _ = _read_detections(out)
    # Within the laser's 8 m reach: people at (4, 1) and (3, -4), (6, -2) ... all but (-5, 3) behind the wall? all in range.
    assert all(d.frame == "odom" and np.all(d.sources == 4) for d in dets)


def test_log_without_any_sensor_is_a_data_error(tmp_path):
    path = tmp_path / "empty.mcap"
    with LogWriter(path) as w:
        w.write("/tf_static", "tf2_msgs/msg/TFMessage", _static_tf(0.0), 0)
    with pytest.raises(DataError, match="no sensor"):
        _run(path, tmp_path)


def test_without_tf_detections_stay_in_the_sensor_frame(tmp_path):
    path = tmp_path / "in.mcap"
    with LogWriter(path) as w:
        cloud = lidar_scene(0)
        w.write("/lidar/points", codec.CLOUD_MSGTYPE, codec.cloud_to_msg(cloud), 1_000_000_000)
    summary, warnings, out = _run(path, tmp_path)
    dets, _ = _read_detections(out)
    assert dets[0].frame == "lidar" and len(dets[0]) == len(PEOPLE)
    assert any("detections written in lidar" in w for w in warnings)


def test_codec_roundtrips_and_image_encodings():
    d = Detections3D(positions=[[1, 2, 0]], confidence=[0.7], sources=[3], heights=[1.7], num_points=[12], frame="map", t=2.5)
    back = codec.detections_from_msg(codec.detections_to_msg(d))
    assert np.allclose(back.positions, d.positions) and back.sources[0] == 3 and back.num_points[0] == 12
    assert back.t == pytest.approx(2.5) and back.frame == "map"
    img = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)
    msg = codec.image_to_msg(img, t=0.0, frame="c")
    assert np.array_equal(codec.image_from_msg(msg), img)
    msg.encoding = "rgb8"
    assert np.array_equal(codec.image_from_msg(msg), img[:, :, ::-1])
    mono = codec.image_to_msg(img[:, :, 0], t=0.0, frame="c")
    assert codec.image_from_msg(mono).shape == (4, 6)
    comp = codec.compressed_to_msg(np.full((16, 16, 3), 200, np.uint8), t=0.0, frame="c")
    assert codec.image_from_msg(comp).shape == (16, 16, 3)
    comp.data = np.zeros(10, np.uint8)
    with pytest.raises(DataError, match="cannot be decoded"):
        codec.image_from_msg(comp)
    info = codec.camera_info_to_msg(CAMERA, t=0.0)
    assert np.allclose(codec.camera_from_msg(info).k, CAMERA.k)
    info.k = np.zeros(9)
    with pytest.raises(DataError, match="uncalibrated"):
        codec.camera_from_msg(info)


def test_cloud_codec_reads_other_layouts():
    cloud = PointCloud(xyz=np.array([[1.0, 2, 3], [np.nan, 0, 0]]), intensity=np.array([5.0, 6.0]), frame="l", t=0.0)
    msg = codec.cloud_to_msg(cloud)
    back = codec.cloud_from_msg(msg)
    assert len(back) == 1 and back.intensity[0] == 5.0  # the NaN point is dropped
    # Big-endian float64 fields with padding.
    arr = np.zeros(2, dtype=np.dtype({"names": ["x", "y", "z"], "formats": [">f8"] * 3, "offsets": [0, 8, 16], "itemsize": 32}))
    arr["x"], arr["y"], arr["z"] = [1, 2], [3, 4], [5, 6]
    fields = [new("sensor_msgs/msg/PointField", name=n, offset=o, datatype=8, count=1) for n, o in (("x", 0), ("y", 8), ("z", 16))]
    msg = new(codec.CLOUD_MSGTYPE, header=header(0.0, "l"), height=1, width=2, fields=fields, is_bigendian=True,
              point_step=32, row_step=64, data=np.frombuffer(arr.tobytes(), np.uint8))
    back = codec.cloud_from_msg(msg)
    assert np.allclose(back.xyz, [[1, 3, 5], [2, 4, 6]]) and back.intensity is None
    msg.data = msg.data[:40]
    with pytest.raises(DataError, match="bytes"):
        codec.cloud_from_msg(msg)


def test_cli_detects_on_the_simulator_fixture_and_trains(tmp_path):
    if not REPO_FIXTURE.is_file():
        pytest.skip("fixtures/nc_small.mcap is missing")
    model = tmp_path / "lidar.npz"
    assert main(["detect", "--train", str(REPO_FIXTURE), "-o", str(model), "--quiet"]) == 0
    out = tmp_path / "det.mcap"
    assert main(["detect", str(REPO_FIXTURE), "-o", str(out), "--lidar-model", str(model), "--quiet"]) == 0
    with open_log(out) as r:
        assert r.topics["/mip/detections"].count == r.topics["/lidar/points"].count
        assert r.provenance[-1]["command"] == "detect"
    # --train without a model file name, or a missing log: one-line errors, documented exit codes.
    assert main(["detect", "--train", str(REPO_FIXTURE), "-o", "-", "--quiet"]) == 6
    assert main(["detect", str(tmp_path / "missing.mcap"), "-o", str(out), "--quiet"]) == 3


def test_topic_override_reads_a_differently_named_sensor(tmp_path, capsys):
    path = tmp_path / "velodyne.mcap"
    with LogWriter(path) as w:
        w.write("/velodyne_points", codec.CLOUD_MSGTYPE, codec.cloud_to_msg(lidar_scene(0)), 1_000_000_000)
        w.write("/ouster/points", codec.CLOUD_MSGTYPE, codec.cloud_to_msg(lidar_scene(1)), 1_000_000_000)
    out = tmp_path / "out.mcap"
    # Two clouds, neither the default: exit code 4 (DataError), one line naming both with the fix.
    assert main(["detect", str(path), "-o", str(out)]) == 4
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.endswith(
        "no /lidar/points, and the log has 2 PointCloud2 topics (/ouster/points, /velodyne_points): "
        "choose with --topic lidar=/ouster/points")
    assert main(["detect", str(path), "-o", str(out), "--quiet", "--topic", "lidar=/velodyne_points",
                 "--topic", "detections=/people"]) == 0
    with open_log(out) as r:
        assert r.topics["/people"].count == 1 and "/mip/detections" not in r.topics
    # A name the user gave is used as given, never replaced by another topic of its type.
    with pytest.raises(DataError, match="no sensor.*use --topic lidar=/ouster/points or --topic lidar=/velodyne_points"):
        _run(path, tmp_path, topics={"lidar": "/lidar"})


def _renamed(path, tmp_path, *renames):
    """The log at ``path`` with topics renamed (``mip import --rename OLD=NEW``)."""
    out = tmp_path / f"renamed_{len(list(tmp_path.iterdir()))}.mcap"
    args = ["import", str(path), "-o", str(out), "--quiet"]
    for r in renames:
        args += ["--rename", r]
    assert main(args) == 0
    return out


def _copied(path, out, copies):
    """The log at ``path`` with each topic of ``copies`` written under each of its new names."""
    with open_log(path) as reader, LogWriter(out) as w:
        for m in reader.messages():
            for topic in copies.get(m.topic, [m.topic]):
                w.write(topic, m.msgtype, m.decode(), m.log_time_ns)
    return out


def test_the_only_sensor_of_a_type_is_read_under_another_name(tmp_path, capsys):
    base = write_log(tmp_path / "in.mcap")
    expected, _, out = _run(base, tmp_path)
    want, _ = _read_detections(out)
    # A robot's names for the same three sensors: each default absent, each the only one of its type.
    path = _renamed(base, tmp_path, "/lidar/points=/velodyne_points", "/scan=/front_laser/scan",
                    "/camera/image=/cam0/image_raw", "/camera/camera_info=/cam0/camera_info")
    summary, warnings, out = _run(path, tmp_path)
    assert summary.sensors == ["/velodyne_points", "/front_laser/scan", "/cam0/image_raw"]
    assert [w for w in warnings if "reading" in w] == [
        "no /lidar/points; reading /velodyne_points, the log's only PointCloud2 topic (--topic lidar=TOPIC for another)",
        "no /scan; reading /front_laser/scan, the log's only LaserScan topic (--topic scan=TOPIC for another)",
        "no /camera/image; reading /cam0/image_raw, the log's only Image topic (--topic image=TOPIC for another)",
        "no /camera/camera_info; reading /cam0/camera_info, the log's only CameraInfo topic "
        "(--topic camera_info=TOPIC for another)",
    ]
    assert not any("the log has no" in w for w in warnings)
    got, _ = _read_detections(out)
    assert summary.by_source == expected.by_source and len(got) == len(want) == 5
    for a, b in zip(got, want):
        assert np.allclose(a.positions, b.positions)
    # The same through the CLI: one note each on stderr, exit 0.
    assert main(["detect", str(path), "-o", str(tmp_path / "cli.mcap")]) == 0
    err = capsys.readouterr().err
    assert err.count("mip detect: warning: no /scan; reading /front_laser/scan") == 1


def test_several_candidates_are_a_data_error_naming_them(tmp_path):
    two = _copied(write_log(tmp_path / "in.mcap", lidar=False, image_encoding=""), tmp_path / "two_lasers.mcap",
                  {"/scan": ["/front_scan", "/rear_scan"]})
    with pytest.raises(DataError, match=r"no /scan, and the log has 2 LaserScan topics \(/front_scan, /rear_scan\): "
                                        r"choose with --topic scan=/front_scan \(several lasers: --topic scan=A,B\)"):
        _run(two, tmp_path)
    summary, _, _ = _run(two, tmp_path, topics={"scan": "/rear_scan"})
    assert summary.sensors == ["/rear_scan"] and summary.frames == 5
    # Two CameraInfo topics: the one in the camera's namespace is its own.
    path = _renamed(write_log(tmp_path / "cam.mcap"), tmp_path, "/camera/image=/cam0/image_raw",
                    "/camera/camera_info=/cam0/camera_info")
    with_other = _copied(path, tmp_path / "cam2.mcap", {"/cam0/camera_info": ["/cam0/camera_info", "/cam1/camera_info"]})
    summary, warnings, _ = _run(with_other, tmp_path)
    assert "/cam0/image_raw" in summary.sensors
    assert ("no /camera/camera_info; reading /cam0/camera_info, the CameraInfo topic beside the camera's "
            "(--topic camera_info=TOPIC for another)") in warnings


def test_show_config_round_trips(tmp_path, capsys):
    import tomllib

    from mipcli.config import build

    assert main(["detect", "--show-config"]) == 0
    text = capsys.readouterr().out
    table = tomllib.loads(text)["detect"]
    assert build(DetectConfig, table, where="detect") == DetectConfig()
    assert table["lidar"]["strict"]["min_height"] == 1.2 and table["lidar"]["fine"]["strict"] is False


def test_several_lasers_fused(tmp_path):
    path = tmp_path / "two_lasers.mcap"
    with LogWriter(path) as w:
        w.write("/tf_static", "tf2_msgs/msg/TFMessage", tf_message([
            transform_stamped(0.0, "base_link", "front", 0.3, 0.0, 0.0),
            transform_stamped(0.0, "base_link", "rear", -0.3, 0.0, np.pi),
        ]), 0)
        for k in range(3):
            t = 0.1 * k
            ns = int(round(t * 1e9))
            w.write("/tf", "tf2_msgs/msg/TFMessage", tf_message([transform_stamped(t, "odom", "base_link", 0.0, 0.0)]), ns)
            for topic, frame in (("/front_scan", "front"), ("/rear_scan", "rear")):
                s = leg_scan(legs=((2.0, 0.12), (2.0, -0.12)), wall_x=6.0)
                s.frame, s.t = frame, t + (0.0 if frame == "front" else 0.01)
                w.write(topic, codec.SCAN_MSGTYPE, codec.scan_to_msg(s), ns + (0 if frame == "front" else 10_000_000))
    warnings = []
    out = tmp_path / "out.mcap"
    # Three scans: too few for the static background, which waits for its first 3 (off here).
    cfg = DetectConfig()
    cfg.laser.history = 0
    det = PedestrianDetector(cfg, leg_classifier=_leg_clf())
    with open_log(path) as reader, LogWriter.derived(out, reader, command="detect", replaces=["/mip/detections"]) as writer:
        summary = pipeline.run(reader, writer, config=cfg, warn=warnings.append, detector=det,
                               topics={"scan": "/front_scan,/rear_scan"})
    assert summary.primary == "/front_scan" and summary.sensors == ["/front_scan", "/rear_scan"]
    dets, _ = _read_detections(out)
    assert len(dets) == 3
    for d in dets:
        # One person 2.3 m ahead of the robot (front laser), one 2.3 m behind (rear laser).
        assert sorted(np.round(d.positions[:, 0], 1).tolist()) == [-2.3, 2.3]


def test_camera_model_option_places_boxes_on_the_ground(tmp_path):
    from test_perception_camera import FAKE_ROWS, fake_yolo_onnx

    model = fake_yolo_onnx(tmp_path / "yolo.onnx", FAKE_ROWS)
    cam = CameraModel(k=[[500, 0, 640], [0, 500, 360], [0, 0, 1]], width=1280, height=720, frame="camera")
    path = tmp_path / "camera_only.mcap"
    with LogWriter(path) as w:
        tf = transform_stamped(0.0, "base_link", "camera", 0.0, 0.0, 0.0, z=1.0)
        tf.transform.rotation.x, tf.transform.rotation.y, tf.transform.rotation.z, tf.transform.rotation.w = -0.5, 0.5, -0.5, 0.5
        w.write("/tf_static", "tf2_msgs/msg/TFMessage", tf_message([tf]), 0)
        w.write("/tf", "tf2_msgs/msg/TFMessage", tf_message([transform_stamped(1.0, "odom", "base_link", 0.0, 0.0)]), 10**9)
        w.write("/camera/camera_info", codec.CAMERA_INFO_MSGTYPE, codec.camera_info_to_msg(cam, t=1.0), 10**9)
        w.write("/camera/image", codec.IMAGE_MSGTYPE, codec.image_to_msg(np.zeros((720, 1280, 3), np.uint8), t=1.0, frame="camera"), 10**9)
    out = tmp_path / "out.mcap"
    assert main(["detect", str(path), "-o", str(out), "--camera-model", str(model), "--quiet"]) == 0
    dets, _ = _read_detections(out)
    assert len(dets) == 1 and len(dets[0]) == 1 and dets[0].frame == "odom"
    d = dets[0]
    # Box bottom row 560 = 200 px below the centre: the ground 1 m below the camera, 2.5 m ahead.
    assert np.allclose(d.positions[0], [2.5, 0.0, 0.0], atol=1e-6)
    assert d.sources[0] == 2 and d.confidence[0] == pytest.approx(0.855 * 0.7, abs=1e-6)


def test_gaze_reads_the_only_camera_under_another_name(tmp_path, capsys):
    from test_gaze_pipeline import _awareness
    from test_gaze_pipeline import _write as write_gaze_log

    base = write_gaze_log(tmp_path / "gaze.mcap")
    path = _renamed(base, tmp_path, "/camera/detections=/front/detections", "/camera/camera_info=/front/camera_info")
    assert main(["gaze", str(base), "-o", str(tmp_path / "a.mcap"), "-q"]) == 0
    assert main(["gaze", str(path), "-o", str(tmp_path / "b.mcap")]) == 0
    err = capsys.readouterr().err
    assert "no /camera/detections; reading /front/detections, the log's only ImageDetections topic" in err
    assert "no /camera/camera_info; reading /front/camera_info" in err and "body-heading test only" not in err
    a, b = _awareness(tmp_path / "a.mcap")[-1], _awareness(tmp_path / "b.mcap")[-1]
    assert b.evidence.tolist() == a.evidence.tolist() and "both" in b.evidence.tolist()
    assert np.array_equal(a.head_yaw, b.head_yaw, equal_nan=True)
    two = _copied(path, tmp_path / "two.mcap", {"/front/detections": ["/front/detections", "/rear/detections"]})
    assert main(["gaze", str(two), "-o", str(tmp_path / "c.mcap")]) == 4
    assert "choose with --topic camera_detections=/front/detections" in capsys.readouterr().err
