"""`mip score` and the log side of scoring: logs written with the real LogWriter, read back
through read_episode, scored by the CLI into CSV, Parquet and MCAP; bad logs give clear messages."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mipcli.cli import app, main
from mipcli.geometry import StaticMap
from mipcli.log import LogWriter, open_log
from mipcli.log.codecs.episode import read_episode, write_episode_log
from mipcli.metrics.table import read_table
from mipcli.pipeline.score import read_metrics
from mipcli.metrics import Episode, MetricsConfig, OutcomeRecord, score_episode
from mipcli.metrics.episode import RobotPath
from mipcli.metrics.synthetic import corridor_episode, straight_drive, walkers

NO_REALISED = MetricsConfig(realised_rate=0.0)
FAST = ["--set", "metrics.realised_rate=0"]  # the realised IDP/FDP have their own test


def _write(path, episode, **kwargs):
    with LogWriter(str(path), command="test") as writer:
        write_episode_log(writer, episode, **kwargs)
    return path


@pytest.fixture
def corridor_log(tmp_path):
    ep = corridor_episode(duration=40.0, count=15, seed=5)
    ep.outcome = OutcomeRecord(status="timeout", time=float(ep.robot.t[-1]), time_limit=40.0, scenario="NC-DT",
                               policy="straight", seed=5)
    ep.static_map = StaticMap.from_polygons([np.array([[-1, 4], [41, 4], [41, 5], [-1, 5]])],
                                            bounds=(-2, -6, 42, 6), resolution=0.1)
    ep.counterfactual = corridor_episode(duration=40.0, count=15, seed=5).pedestrians
    return ep, _write(tmp_path / "nc.mcap", ep)


def test_a_log_scores_exactly_like_the_episode_it_was_written_from(corridor_log):
    episode, path = corridor_log
    with open_log(str(path)) as reader:
        read = read_episode(reader).episode
    assert read.notes == []
    assert np.allclose(read.robot.xy, episode.robot.xy) and np.allclose(read.robot.theta, episode.robot.theta)
    assert np.array_equal(read.pedestrians.ids, episode.pedestrians.ids)
    assert read.outcome.status == "timeout" and read.scenario == "NC-DT" and read.seed == 5
    labels = ["episode", "scenario", "policy"]  # the log takes them from /sim/outcome
    ours = score_episode(episode=read, config=NO_REALISED).drop(columns=labels)
    theirs = score_episode(episode=episode, config=NO_REALISED).drop(columns=labels)
    pd.testing.assert_frame_equal(ours, theirs)
    assert ours.loc[0, "deviation_max_m"] == 0.0  # the counterfactual equals the run here


def test_cli_writes_csv_parquet_and_a_scored_log(corridor_log, tmp_path):
    _, path = corridor_log
    runner = CliRunner()
    csv = tmp_path / "s.csv"
    result = runner.invoke(app, ["score", str(path), str(path), "-o", str(csv), *FAST])
    assert result.exit_code == 0, result.output
    table = read_table(str(csv))
    assert len(table) == 2 and table.loc[0, "scenario"] == "NC-DT" and table.loc[0, "timeout"] == 1.0
    assert "realised scoring turned off" in table.loc[0, "missing"]
    pytest.importorskip("pyarrow")
    parquet = tmp_path / "s.parquet"
    assert runner.invoke(app, ["score", str(path), "-o", str(parquet), *FAST]).exit_code == 0
    pd.testing.assert_frame_equal(read_table(str(parquet)), read_table(str(csv)).iloc[:1], check_exact=False)
    scored = tmp_path / "scored.mcap"
    assert runner.invoke(app, ["score", str(path), "-o", str(scored), *FAST]).exit_code == 0
    with open_log(str(scored)) as reader:
        assert "/odom" in reader.topics  # one input: its messages are carried over
        metrics = read_metrics(reader)
    assert len(metrics) == 1 and metrics.loc[0, "timeout"] == 1.0
    # Scoring the scored log again replaces its metrics rather than adding a second record.
    again = tmp_path / "again.mcap"
    assert runner.invoke(app, ["score", str(scored), "-o", str(again), *FAST]).exit_code == 0
    with open_log(str(again)) as reader:
        assert reader.topics["/mip/metrics"].count == 1


def test_bad_logs_give_one_line_and_partial_rows(tmp_path, capsys):
    robot = straight_drive(length=8.0)
    peds = walkers(times=robot.t, starts=[[20.0, 2.0]], velocities=[[-1.0, 0.0]])
    no_odom = _write(tmp_path / "no_odom.mcap", Episode(robot=RobotPath(t=[], x=[], y=[], theta=[], v=[]),
                                                         pedestrians=peds, goal=np.array([8.0, 0.0])))
    one = RobotPath(t=robot.t[:1], x=robot.x[:1], y=robot.y[:1], theta=robot.theta[:1], v=robot.v[:1])
    single = _write(tmp_path / "single.mcap", Episode(robot=one))
    keep = (robot.t < 2.0) | (robot.t > 4.0)
    gap = RobotPath(t=robot.t[keep], x=robot.x[keep], y=robot.y[keep], theta=robot.theta[keep], v=robot.v[keep])
    gappy = _write(tmp_path / "gap.mcap", Episode(robot=gap, goal=np.array([8.0, 0.0])))
    present = np.zeros((robot.t.size, 1), dtype=bool)
    present[10] = True
    flicker = _write(tmp_path / "flicker.mcap", Episode(robot=robot, goal=np.array([8.0, 0.0]), pedestrians=walkers(
        times=robot.t, starts=[[3.0, 2.0]], velocities=[[0.0, 0.0]], present=present)))
    out = tmp_path / "bad.csv"
    code = main(["score", str(no_odom), str(single), str(gappy), str(flicker), "-o", str(out), "--set",
                 "metrics.realised_rate=0"])
    assert code == 0
    table = read_table(str(out)).set_index(pd.Index(["no_odom", "single", "gap", "flicker"]))
    assert table["partial"].tolist() == [True, True, True, False]  # the flicker has a logged velocity
    assert "no robot odometry" in table.loc["no_odom", "warnings"]
    assert "single sample" in table.loc["single", "warnings"]
    assert "gap(s) longer than 0.5 s" in table.loc["gap", "warnings"]
    assert "seen in a single frame" in table.loc["flicker", "warnings"]
    err = capsys.readouterr().err
    assert "no_odom.mcap: " in err and "(partial)" in err and "Traceback" not in err


def test_unusable_inputs_and_outputs_are_one_line_errors(corridor_log, tmp_path, capsys):
    _, path = corridor_log
    assert main(["score", str(tmp_path / "missing.mcap"), "-o", str(tmp_path / "s.csv")]) == 3
    assert main(["score", str(path), "-o", str(tmp_path / "nowhere" / "s.csv")]) == 5
    assert main(["score", str(path), "-o", str(tmp_path / "s.csv"), "--set", "metrics.jerk_rate=-1"]) == 6
    # A topic of the wrong type is named.
    with LogWriter(str(tmp_path / "wrong.mcap"), command="test") as writer:
        from mipcli.log.messages import pose_stamped

        writer.write("/odom", "geometry_msgs/msg/PoseStamped", pose_stamped(0.0, "map", 0.0, 0.0), 0)
    assert main(["score", str(tmp_path / "wrong.mcap"), "-o", str(tmp_path / "w.csv"), *FAST]) == 4
    err = capsys.readouterr().err
    assert "topic /odom has type geometry_msgs/msg/PoseStamped, expected nav_msgs/msg/Odometry" in err
    assert "Traceback" not in err
    assert not (tmp_path / "w.csv").exists()


def test_tracks_stand_in_for_ground_truth(tmp_path):
    ep = corridor_episode(duration=20.0, count=10, seed=2)
    path = _write(tmp_path / "tracks.mcap", ep, people_as_tracks=True)
    with open_log(str(path)) as reader:
        read = read_episode(reader).episode
    assert read.tracks is not None and read.pedestrians is read.tracks
    a = score_episode(episode=read, config=NO_REALISED)
    b = score_episode(episode=ep, config=NO_REALISED)
    assert a.loc[0, "frontal_interactions"] == b.loc[0, "frontal_interactions"]
    assert a.loc[0, "pedestrians_met"] == b.loc[0, "pedestrians_met"]


def test_realised_idp_and_fdp_with_the_planners_own_models(tmp_path):
    pytest.importorskip("mipcli.planning.planner")
    robot = straight_drive(length=6.0, speed=1.0)
    # Two people walking head-on toward the robot's lane: the driven path disturbs them.
    peds = walkers(times=robot.t, starts=[[7.0, 0.9], [9.0, -1.0]], velocities=[[-1.0, 0.0], [-1.2, 0.0]])
    path = _write(tmp_path / "e.mcap", Episode(robot=robot, pedestrians=peds, goal=np.array([8.0, 0.0])))
    out = tmp_path / "e.csv"
    assert main(["score", str(path), "-o", str(out), "--set", "metrics.realised_rate=0.5", "-q"]) == 0
    row = read_table(str(out)).iloc[0]
    assert np.isfinite(row["idp_realised_mean"]) and row["idp_realised_max"] >= row["idp_realised_mean"] >= 0
    assert np.isfinite(row["fdp_realised_mean"]) and row["fdp_realised_max"] >= row["fdp_realised_mean"]


def test_the_planners_predictions_are_read_from_its_candidates_topic(tmp_path):
    from mipcli.log.messages import header, new, path_msg

    robot = straight_drive(length=4.0)
    path = tmp_path / "plan.mcap"
    with LogWriter(str(path), command="test") as writer:
        write_episode_log(writer, Episode(robot=robot, goal=np.array([4.0, 0.0])))
        for k, (idp, fdp, chosen) in enumerate(((0.2, 1.0, 1), (0.6, 3.0, 0), (np.nan, np.nan, -1))):
            cands = [new("mip_msgs/msg/PlanCandidate", index=i, idp=idp + i, fdp=fdp + i, chosen=(i == chosen))
                     for i in range(2)]
            msg = new("mip_msgs/msg/PlanCandidates", header=header(0.1 * k, "map"), chosen=chosen, candidates=cands)
            writer.write("/mip/plan/candidates", "mip_msgs/msg/PlanCandidates", msg, int(1e8 * k))
            writer.write("/mip/plan/path", "nav_msgs/msg/Path", path_msg(0.1 * k, "map", robot.xy[k: k + 5]), int(1e8 * k))
    with open_log(str(path)) as reader:
        episode_log = read_episode(reader)
    plan = episode_log.episode.plan
    assert plan.idp[:2].tolist() == [1.2, 0.6] and plan.fdp[:2].tolist() == [2.0, 3.0] and np.isnan(plan.idp[2])
    assert len(episode_log.paths) == 3 and episode_log.paths[1][1].shape == (5, 2)
    row = score_episode(episode=episode_log.episode, config=NO_REALISED)
    assert row.loc[0, "idp_predicted_mean"] == pytest.approx(0.9) and row.loc[0, "fdp_predicted_max"] == 3.0
