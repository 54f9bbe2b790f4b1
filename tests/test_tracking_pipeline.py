"""`mip track` on small logs: ego-motion from odometry, tracks in the world frame, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from mipcli.cli import main
from mipcli.errors import EXIT_DATA
from mipcli.log import LogWriter, open_log
from mipcli.log import messages as M
from mipcli.log.codecs.tracking import crowd_from_msg, msg_frame

DT = 0.1
PEOPLE0 = np.array([[6.0, 1.0], [8.0, -2.0]])  # odom frame at t = 0
PEOPLE_V = np.array([[-1.0, 0.0], [0.0, 0.6]])
ROBOT_V = 0.5  # m/s along +x, turning at OMEGA
OMEGA = 0.1


def _robot(t):
    # Unicycle with constant v and omega from the origin.
    yaw = OMEGA * t
    return np.array([ROBOT_V / OMEGA * np.sin(yaw), ROBOT_V / OMEGA * (1 - np.cos(yaw))]), yaw


def _detection_array(t, frame, xy):
    dets = [M.new("mip_msgs/msg/Detection", position=M.point(x, y), confidence=0.9, sources=1) for x, y in xy]
    return M.new("mip_msgs/msg/DetectionArray", header=M.header(t, frame), detections=dets)


def _write_log(path, *, odom=True, n=40, disorder=False, nan=False, t0=1000.0):
    rng = np.random.default_rng(0)
    with LogWriter(path) as w:
        for k in range(n):
            t = t0 + k * DT
            ns = int(round(t * 1e9))
            xy, yaw = _robot(k * DT)
            if odom:
                w.write("/odom", "nav_msgs/msg/Odometry", M.odometry(t, "odom", "base_link", xy[0], xy[1], yaw, ROBOT_V, OMEGA), ns)
            people = PEOPLE0 + PEOPLE_V * k * DT
            c, s = np.cos(yaw), np.sin(yaw)
            local = (people - xy) @ np.array([[c, -s], [s, c]])  # world -> base_link
            local = local + rng.normal(0.0, 0.03, local.shape)
            if nan and k == 5:
                local = np.vstack([local, [np.nan, 1.0]])
            stamp = t - 0.5 if disorder and k == 10 else t
            w.write("/mip/detections", "mip_msgs/msg/DetectionArray", _detection_array(stamp, "base_link", local), ns)
    return path


def _tracks(path):
    with open_log(path) as r:
        return [m.decode() for m in r.messages(topics=["/mip/tracks"])]


def test_tracks_are_in_the_world_frame_with_ego_motion(tmp_path, capsys):
    log = _write_log(tmp_path / "in.mcap")
    out = tmp_path / "out.mcap"
    assert main(["track", str(log), "-o", str(out), "-q"]) == 0
    msgs = _tracks(out)
    assert len(msgs) == 40
    last = msgs[-1]
    assert msg_frame(last) == "odom" and last.ego_motion
    crowd = crowd_from_msg(last)
    truth = PEOPLE0 + PEOPLE_V * 39 * DT
    assert len(crowd) == 2
    order = np.argsort(crowd.positions[:, 1])[::-1]  # person 0 has the larger y
    assert np.allclose(crowd.positions[order], truth, atol=0.1)
    # Velocities are the people's own, not the robot's reflected motion.
    assert np.allclose(crowd.velocities[order], PEOPLE_V, atol=0.15)
    with open_log(out) as r:  # every input message is kept
        assert r.topics["/odom"].count == 40 and r.topics["/mip/detections"].count == 40


def test_without_odometry_tracks_stay_in_the_detection_frame_with_a_warning(tmp_path, capsys):
    log = _write_log(tmp_path / "in.mcap", odom=False, n=10)
    out = tmp_path / "out.mcap"
    assert main(["track", str(log), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "base_link" in err and "not compensated" in err
    last = _tracks(out)[-1]
    assert msg_frame(last) == "base_link" and not last.ego_motion


def test_out_of_order_and_nan_detections_are_skipped_and_reported(tmp_path, capsys):
    log = _write_log(tmp_path / "in.mcap", n=20, disorder=True, nan=True)
    out = tmp_path / "out.mcap"
    assert main(["track", str(log), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "earlier than the previous" in err
    assert "non-finite" in err
    msgs = _tracks(out)
    assert len(msgs) == 19
    assert len(crowd_from_msg(msgs[-1])) == 2


def test_missing_detections_topic_is_a_data_error(tmp_path, capsys):
    path = tmp_path / "odom_only.mcap"
    with LogWriter(path) as w:
        w.write("/odom", "nav_msgs/msg/Odometry", M.odometry(1.0, "odom", "base_link", 0, 0, 0), 10**9)
    assert main(["track", str(path), "-o", str(tmp_path / "o.mcap")]) == EXIT_DATA
    assert "/mip/detections" in capsys.readouterr().err


def test_topic_override_reads_and_writes_other_names(tmp_path):
    src = _write_log(tmp_path / "in.mcap", n=8)
    renamed = tmp_path / "renamed.mcap"
    with open_log(src) as r, LogWriter(renamed) as w:
        for m in r.messages():
            w.copy(m, topic="/people/detections" if m.topic == "/mip/detections" else None)
    out = tmp_path / "out.mcap"
    assert main(["track", str(renamed), "-o", str(out), "-q", "--topic", "detections=/people/detections",
                 "--topic", "tracks=/people/tracks", "--set", "track.confirm_hits=2"]) == 0
    with open_log(out) as r:
        assert r.topics["/people/tracks"].count == 8


def test_truth_option_scores_tracks_against_ground_truth(tmp_path, capsys):
    # Ground truth at 20 Hz, detections (exact, in the world frame) at 10 Hz: a perfect tracker
    # misses only the frames before confirmation.
    path = tmp_path / "sim.mcap"
    with LogWriter(path) as w:
        for k in range(40):
            t = 10.0 + 0.05 * k
            ns = int(round(t * 1e9))
            people = PEOPLE0 + PEOPLE_V * (t - 10.0)
            persons = [M.new("mip_msgs/msg/Person", id=i, position=M.point(*p), velocity=M.vector3(*v))
                       for i, (p, v) in enumerate(zip(people, PEOPLE_V))]
            w.write("/sim/pedestrians", "mip_msgs/msg/PersonArray",
                    M.new("mip_msgs/msg/PersonArray", header=M.header(t, "map"), persons=persons), ns)
            if k % 2 == 0:
                w.write("/mip/detections", "mip_msgs/msg/DetectionArray", _detection_array(t, "map", people), ns + 1)
    out = tmp_path / "out.mcap"
    assert main(["track", str(path), "-o", str(out), "--truth", "/sim/pedestrians"]) == 0
    err = capsys.readouterr().err
    # 20 detection frames x 2 people = 40 truth positions; the first 2 frames are unconfirmed.
    assert "MOTA 0.900" in err and "IDF1 0.947" in err and "id switches 0" in err and "GT 40" in err


def test_within_range_keeps_rows_near_the_robot(tmp_path):
    import pandas as pd

    from mipcli.pipeline.track import within_range

    log = _write_log(tmp_path / "in.mcap", n=5)  # robot from the odom origin, 0.5 m/s
    table = pd.DataFrame({"id": [1, 2, 3, 4], "frame": [0, 0, 1, 1], "t_s": [1000.0, 1000.0, 1000.4, 99.0],
                          "x_m": [4.0, 6.0, 5.1, 0.0], "y_m": [0.0, 0.0, 0.0, 0.0]})
    with open_log(log) as r:
        kept = within_range(table, r, max_range=5.0, frame="odom")
    # Row 3: the robot has moved 0.2 m by t = 1000.4 s; row 4 has no robot pose at its time.
    assert kept["id"].tolist() == [1, 3]


def test_same_log_same_tracks(tmp_path):
    log = _write_log(tmp_path / "in.mcap", n=15)
    payloads = []
    for k in range(2):
        out = tmp_path / f"out{k}.mcap"
        assert main(["track", str(log), "-o", str(out), "-q"]) == 0
        with open_log(out) as r:
            payloads.append([bytes(m.data) for m in r.messages(topics=["/mip/tracks"])])
    assert payloads[0] == payloads[1] and len(payloads[0]) == 15


def test_tracker_on_the_simulator_fixture_ground_truth():
    # Tracker-only check on fixtures/nc_small.mcap: its /sim/pedestrians at 10 Hz with moderate
    # detection noise (docs/perception.md reports MOTA 0.910, IDF1 0.952, 4 id switches over
    # 48 people; the fixture is regenerated with the simulator, so the bounds leave a margin).
    from pathlib import Path

    from mipcli.pipeline.track import truth_table
    from mipcli.tracking import DetectionNoise, evaluate_tracker

    fixture = Path(__file__).resolve().parents[1] / "fixtures" / "nc_small.mcap"
    with open_log(fixture) as r:
        truth = truth_table(r)
    truth = truth[truth["frame"] % 2 == 0]
    m = evaluate_tracker(truth, noise=DetectionNoise(), seed=0).iloc[0]
    assert m["mota"] > 0.88 and m["idf1"] > 0.93 and m["id_switches"] <= 6
