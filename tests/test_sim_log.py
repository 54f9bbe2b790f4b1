"""``mip simulate``: topics, decoding, byte-identical reruns, bad input; the sim codecs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mipcli.cli import main
from mipcli.log import open_log
from mipcli.log.codecs import sim as codec
from mipcli.sim.sensors import PointCloud

SMALL = str(Path(__file__).resolve().parents[1] / "fixtures" / "sim_small.toml")
EXPECTED = {
    "/tf", "/tf_static", "/map", "/goal_pose", "/odom", "/sim/pedestrians", "/sim/counterfactual/pedestrians",
    "/sim/outcome", "/cmd_vel", "/mip/plan/path", "/lidar/points", "/scan", "/camera/camera_info", "/camera/detections",
}


def test_simulate_writes_every_topic_and_they_decode(tmp_path, capsys):
    out = tmp_path / "ep.mcap"
    code = main(["simulate", "NC-DT-CF", "-o", str(out), "--seed", "3", "--duration", "1", "--counterfactual", "--config", SMALL, "--quiet"])
    assert code == 0, capsys.readouterr().err
    with open_log(str(out)) as reader:
        assert set(reader.topics) == EXPECTED
        assert reader.topics["/sim/pedestrians"].count == 21  # 1 s at 20 Hz, both ends
        people = [codec.persons_from_msg(m.decode()) for m in reader.messages(topics=["/sim/pedestrians"])]
        outcome = codec.outcome_from_msg(next(reader.messages(topics=["/sim/outcome"])).decode())
        cloud = next(reader.messages(topics=["/lidar/points"])).decode()
        det = codec.detections_from_msg(next(reader.messages(topics=["/camera/detections"])).decode())
    assert people[0]["id"].size > 10 and set(people[0]["flow"]) <= {"main", "counterflow"}
    assert outcome["scenario"] == "NC-DT-CF" and outcome["seed"] == 3 and outcome["outcome"] == "timeout"
    assert outcome["counterfactual"] is True
    pts, ring = codec.pointcloud_from_msg(cloud)
    assert pts.shape[0] > 1000 and ring.max() == 7  # the 8-beam fixture lidar
    assert det["boxes"].shape[1] == 4 and det["width"] == 640


def test_same_seed_gives_the_same_bytes(tmp_path, monkeypatch):
    def run(folder: str, seed: int) -> bytes:
        d = tmp_path / folder
        d.mkdir()
        monkeypatch.chdir(d)
        assert main(["simulate", "NC-UT-CF", "-o", "ep.mcap", "--seed", str(seed), "--duration", "0.6", "--config", SMALL, "--quiet"]) == 0
        return (d / "ep.mcap").read_bytes()

    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    a, b, c = run("a", 5), run("b", 5), run("c", 6)
    assert a == b
    assert a != c


def test_sensor_selection_and_listing(tmp_path, capsys):
    out = tmp_path / "bench.mcap"
    assert main(["simulate", "BA-UT", "-o", str(out), "--duration", "0.5", "--sensors", "none", "--quiet"]) == 0
    with open_log(str(out)) as reader:
        assert not {"/lidar/points", "/scan", "/camera/detections", "/sim/counterfactual/pedestrians"} & set(reader.topics)
    capsys.readouterr()
    assert main(["simulate", "--list"]) == 0
    listing = capsys.readouterr().out
    assert "NC-UT-CF" in listing and "OPEN-HIGH-DT" in listing


@pytest.mark.parametrize(
    ("args", "code", "text"),
    [
        (["simulate", "NOPE-DT"], 3, "unknown scenario 'NOPE-DT'"),
        (["simulate", "NC-DT", "--sensors", "radar"], 6, "unknown sensor(s) radar"),
        (["simulate", "NC-DT", "--policy", "teleport"], 6, "unknown policy 'teleport'"),
        (["simulate", "NC-DT", "--robot", "tank"], 6, "unknown robot preset 'tank'"),
        (["simulate", "NC-DT", "--set", "sim.dt=0.03"], 6, "whole number"),
        (["simulate"], 6, "give a SCENARIO"),
    ],
)
def test_bad_input_is_one_line(tmp_path, capsys, args, code, text):
    assert main([*args, "-o", str(tmp_path / "x.mcap"), "--quiet"]) == code
    err = capsys.readouterr().err.strip()
    assert text in err and "\n" not in err
    assert not (tmp_path / "x.mcap").exists()


def test_pointcloud_codec_round_trip():
    pts = np.array([[1.0, 2.0, -1.4, 30.0], [3.5, -0.5, 0.2, 80.0]], dtype=np.float32)
    msg = codec.pointcloud_msg(PointCloud(t=1.5, frame_id="lidar", points=pts, ring=np.array([0, 7], dtype=np.uint16), truth_id=np.array([-1, 2])))
    back, ring = codec.pointcloud_from_msg(msg)
    assert np.array_equal(back, pts) and ring.tolist() == [0, 7]
    assert msg.point_step == 18 and msg.row_step == 36


def test_camera_extrinsics_follow_the_optical_convention():
    from scipy.spatial.transform import Rotation

    from mipcli.pipeline.simulate import _mount_transform

    q = _mount_transform("base_link", "camera", (0.2, 0.0, 1.4, 0.0), optical=True).transform.rotation
    rot = Rotation.from_quat([q.x, q.y, q.z, q.w])
    np.testing.assert_allclose(rot.apply([0, 0, 1]), [1, 0, 0], atol=1e-12)  # optical z = forward
    np.testing.assert_allclose(rot.apply([1, 0, 0]), [0, -1, 0], atol=1e-12)  # optical x = right
    np.testing.assert_allclose(rot.apply([0, 1, 0]), [0, 0, -1], atol=1e-12)  # optical y = down
