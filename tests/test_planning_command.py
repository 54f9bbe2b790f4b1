"""`mip plan` and the planning codec: replay of the simulated fixture, outputs, bad inputs."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mipcli.cli import app, main
from mipcli.log import LogWriter, open_log
from mipcli.log.codecs.planning import candidates_from_msg, candidates_to_msg, decision_messages
from mipcli.log.messages import TYPESTORE, odometry, pose_stamped
from mipcli.pipeline import plan as pipeline
from mipcli.planning.config import planner_config
from mipcli.planning.planner import Planner
from mipcli.robot import UNICYCLE
from mipcli.types import Crowd, Observation, RobotState

FIXTURE = Path(__file__).resolve().parent.parent / "fixtures" / "nc_small.mcap"
FAST = planner_config({"w_fdp": 0.0, "fdp": {"enabled": False}, "nid": {"m": 8}})


def _decision():
    crowd = Crowd(ids=[3, 4], positions=[[4.0, 0.5], [6.0, -1.0]], velocities=[[-1.0, 0.0], [0.0, 0.5]])
    obs = Observation(time=2.0, robot=RobotState(t=2.0, x=0.0, y=0.0, theta=0.0, v=0.5), robot_model=UNICYCLE,
                      goal=np.array([10.0, 0.0]), crowd=crowd)
    return Planner(FAST, UNICYCLE).plan(obs)


def test_candidates_message_round_trip():
    d = _decision()
    msg = candidates_to_msg(d, time=2.0, frame_id="map")
    raw = TYPESTORE.serialize_cdr(msg, "mip_msgs/msg/PlanCandidates")
    back = TYPESTORE.deserialize_cdr(raw, "mip_msgs/msg/PlanCandidates")
    table, timings = candidates_from_msg(back)
    cols = ["candidate", "kind", "face", "static_ok", "passive_safe", "post_collision", "dropped", "chosen"]
    assert table[cols].equals(d.candidates[cols].reset_index(drop=True))
    for c in ("end_x", "end_y", "idp", "fdp", "cost", "effective_cost"):
        np.testing.assert_allclose(table[c], d.candidates[c], equal_nan=True)
    assert set(timings) == set(d.timings) and timings["total"] == pytest.approx(d.timings["total"])
    assert back.chosen == d.chosen and list(back.notes) == d.notes
    topics = [t for t, _, _ in decision_messages(d, time=2.0, frame_id="map", include_path=True)]
    assert topics == ["/mip/plan/path", "/mip/plan/candidates", "/mip/plan/markers"]
    markers = decision_messages(d, time=2.0, frame_id="map")[-1][2]
    assert len(markers.markers) == len(d.candidates) + 1
    assert sum(m.ns == "chosen" for m in markers.markers) == 1


def test_pipeline_plans_the_fixture_at_the_rate(tmp_path):
    if not FIXTURE.exists():
        pytest.skip("fixtures/nc_small.mcap not built")
    out = tmp_path / "planned.mcap"
    with open_log(FIXTURE) as reader, LogWriter.derived(out, reader, command="plan",
                                                        replaces=list(pipeline.TOPICS[k] for k in ("path", "candidates", "markers"))) as w:
        summary = pipeline.run(reader, w, config=FAST, robot=UNICYCLE, rate=5.0)
    assert summary.goal_source == "/goal_pose"
    assert summary.pedestrian_source == "/sim/pedestrians"  # no tracks in the fixture
    assert 19 <= summary.cycles <= 22  # 4 s of odometry at 5 Hz
    with open_log(out) as r:
        counts = {t: r.topics[t].count for t in ("/mip/plan/path", "/mip/plan/candidates", "/mip/plan/markers")}
        assert set(counts.values()) == {summary.cycles}
        first = next(r.messages(topics=["/mip/plan/candidates"])).decode()
        table, timings = candidates_from_msg(first)
        assert len(table) >= 20 and "total" in timings
        assert r.topics["/odom"].count == 81  # everything else passes through


def test_cli_plan_show_config_and_goal(tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["plan", "--show-config", "--set", "planner.nid.m=16"])
    assert res.exit_code == 0, res.output
    cfg = tomllib.loads(res.stdout)["planner"]
    assert cfg["nid"]["m"] == 16 and cfg["idp"]["wasserstein"] == "exact" and "options" in cfg["fdp"]
    if not FIXTURE.exists():
        pytest.skip("fixtures/nc_small.mcap not built")
    out = tmp_path / "p.mcap"
    res = runner.invoke(app, ["plan", str(FIXTURE), "-o", str(out), "--goal", "30,1.5", "--rate", "2", "-q",
                              "--set", "planner.w_fdp=0", "--set", "planner.nid.m=8"])
    assert res.exit_code == 0, res.output
    with open_log(out) as r:
        msgs = [m.decode() for m in r.messages(topics=["/mip/plan/path"])]
    assert 8 <= len(msgs) <= 10
    assert msgs[0].header.frame_id == "map" and len(msgs[0].poses) == 41


def _tiny_log(path: Path, *, odom: bool = True, goal=(5.0, 0.0)):
    with LogWriter(str(path), command="test") as w:
        w.write("/goal_pose", "geometry_msgs/msg/PoseStamped", pose_stamped(0.0, "odom", *goal), 0)
        if odom:
            for k in range(5):
                t = 0.1 * k
                w.write("/odom", "nav_msgs/msg/Odometry", odometry(t, "odom", "base_link", 0.2 * k, 0.0, 0.0, 1.0),
                        int(t * 1e9))
    return path


def test_cli_plan_bad_inputs(tmp_path, capsys):
    out = str(tmp_path / "o.mcap")
    assert main(["plan", str(_tiny_log(tmp_path / "a.mcap", odom=False)), "-o", out]) == 4
    assert "no odometry" in capsys.readouterr().err
    assert main(["plan", str(tmp_path / "missing.mcap"), "-o", out]) == 3
    assert main(["plan", str(_tiny_log(tmp_path / "b.mcap")), "-o", out, "--goal", "x"]) == 6
    assert main(["plan"]) == 6  # no LOG
    box = tmp_path / "box.mcap"
    _tiny_log(box, goal=(5.0, 0.0))
    # no pedestrians at all: plans toward the goal, with a warning naming the command that makes tracks
    capsys.readouterr()
    assert main(["plan", str(box), "-o", out]) == 0
    assert "mip track" in capsys.readouterr().err
    with open_log(out) as r:
        path = [m.decode() for m in r.messages(topics=["/mip/plan/path"])][-1]
    assert path.poses[-1].pose.position.x > 1.5


def test_goal_inside_obstacle_is_a_data_error(tmp_path):
    from mipcli.errors import DataError
    from mipcli.geometry import StaticMap

    smap = StaticMap.from_polygons([np.array([[4, -1], [6, -1], [6, 1], [4, 1]])], bounds=(-2, -3, 8, 3))
    with open_log(_tiny_log(tmp_path / "g.mcap")) as reader, LogWriter(str(tmp_path / "o.mcap")) as w:
        with pytest.raises(DataError, match="inside an obstacle"):
            pipeline.run(reader, w, config=FAST, robot=UNICYCLE, static_map=smap)
