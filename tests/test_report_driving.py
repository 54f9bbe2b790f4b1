"""Who drove the robot, and a replayed plan: `mip report` of a log that `mip plan` replayed over a
run driven by another policy says so at the top and shades the cycles where the planner braked."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mipcli.cli import main
from mipcli.geometry import StaticMap
from mipcli.log import LogWriter, open_log
from mipcli.log.codecs.planning import CANDIDATE_MSGTYPE, CANDIDATES_MSGTYPE
from mipcli.log.messages import header, new
from mipcli.log.codecs.episode import write_episode_log
from mipcli.metrics import OutcomeRecord
from mipcli.metrics.synthetic import corridor_episode
from mipcli.report import embedded_images
from mipcli.pipeline.report import record_cycles
from mipcli.report.driving import PlanCycles, who_drove

SIMULATE = {"command": "simulate", "params": {"policy": "straight", "seed": 3}}
PLAN = {"command": "plan", "params": {"rate": 10.0}}


def test_who_drove_reads_the_outcome_then_the_simulate_step():
    assert who_drove(provenance=[SIMULATE], outcome_policy="orca").driver == "orca"  # the outcome first
    closed_loop = who_drove(provenance=[dict(SIMULATE, params={"policy": "mip"})], outcome_policy="mip")
    assert (closed_loop.driver, closed_loop.replayed) == ("mip", False)
    assert closed_loop.banner() == "The robot was driven by the mip policy (/sim/outcome)."
    replay = who_drove(provenance=[SIMULATE, {"command": "detect"}, PLAN], outcome_policy="")
    assert (replay.driver, replay.source, replay.replayed) == ("straight", "the simulate step's parameters", True)
    assert replay.banner().startswith("The plan was not executed: the robot was driven by the straight policy;")
    # A simulate step after the replay did not drive what the plan saw; an import did.
    imported = who_drove(provenance=[{"command": "import"}, PLAN, SIMULATE])
    assert imported.replayed and imported.driver == "the recorded robot (an imported log)"
    unknown = who_drove(provenance=[PLAN])
    assert unknown.replayed and "whatever recorded the log" in unknown.banner()
    assert who_drove(provenance=[]).banner() == ""


def _candidate(kind, speeds, *, chosen=True, dt=0.1):
    """A candidate along +x at the given speed per step (m/s)."""
    x = np.concatenate([[0.0], np.cumsum(np.asarray(speeds, float) * dt)])
    return SimpleNamespace(kind=kind, chosen=chosen, t=np.arange(x.size) * dt, x=x, y=np.zeros_like(x))


def _cycle(t, candidate, *, fallback=False):
    stamp = SimpleNamespace(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp), fallback=fallback,
                           candidates=[] if candidate is None else [candidate, _candidate("free", [2.0] * 40, chosen=False)])


def test_plan_cycles_find_stops_slowdowns_and_fallbacks():
    cycles = PlanCycles()
    decode = record_cycles(cycles, lambda msg: ("decoded", msg.fallback))
    assert decode(_cycle(0.0, _candidate("goal", [1.0] * 40))) == ("decoded", False)
    decode(_cycle(0.1, _candidate("stop", [0.0] * 40)))
    decode(_cycle(0.2, _candidate("face", [1.0, 0.9, 0.8, 0.7, 0.6, 0.5] + [0.5] * 34)))  # 1.0 -> 0.5 m/s
    decode(_cycle(0.3, _candidate("face", [1.0] * 5 + [0.95] * 35)))  # within the margin: not braking
    decode(_cycle(0.4, None, fallback=True))
    assert len(cycles) == 5 and cycles.kind == ["goal", "stop", "face", "face", ""]
    assert cycles.planned_speed[:4] == pytest.approx([1.0, 0.0, 0.5, 0.95])
    assert np.isnan(cycles.planned_speed[4]) and cycles.fallback == [False, False, False, False, True]
    assert cycles.braked().tolist() == [False, True, True, False, True]
    assert cycles.period() == pytest.approx(0.1)


def test_plan_cycles_work_on_plain_arrays():
    cycles = PlanCycles()
    path_t = np.arange(41) * 0.1
    cycles.add(t=1.0, fallback=False, kind="goal", path_t=path_t, path_x=np.minimum(path_t, 0.5), path_y=np.zeros(41))
    cycles.add(t=1.2, fallback=True)
    assert cycles.kind == ["goal", ""] and cycles.fallback == [False, True]
    assert cycles.start_speed[0] == pytest.approx(1.0) and cycles.planned_speed[0] == pytest.approx(0.0)
    assert cycles.braked().tolist() == [True, True] and cycles.period() == pytest.approx(0.2)


WALLS = [np.array([[-1, 3.5], [41, 3.5], [41, 4.5], [-1, 4.5]]), np.array([[-1, -3.5], [41, -3.5], [41, -4.5], [-1, -4.5]])]


def _replayed_log(tmp_path):
    """A 10 s run driven by `straight`, then a `plan` step that added a decision every 0.5 s: the
    planner chose to stop at 2.0 s, slowed to 0.4 m/s at 4.5 s and fell back to braking at 7.0 s."""
    ep = corridor_episode(duration=10.0, count=15, seed=2)
    ep.static_map = StaticMap.from_polygons(WALLS, bounds=(-2, -6, 42, 6), resolution=0.1)
    ep.goal = np.array([30.0, 0.0])
    ep.outcome = OutcomeRecord(status="timeout", time=float(ep.robot.t[-1]), time_limit=10.0, scenario="NC",
                               policy="straight", seed=2)
    driven = tmp_path / "driven.mcap"
    with LogWriter(str(driven), command="simulate", params={"policy": "straight"}) as writer:
        write_episode_log(writer, ep)
    planned = tmp_path / "planned.mcap"
    with open_log(str(driven)) as reader, LogWriter.derived(str(planned), reader, command="plan", params={}) as writer:
        for m in reader.messages():
            writer.copy(m)
        for t in np.arange(0.0, 10.0, 0.5):
            speeds = {2.0: [0.0] * 40, 4.5: [0.8, 0.6, 0.4] + [0.4] * 37}.get(float(t), [0.8] * 40)
            fallback = float(t) == 7.0
            x = np.concatenate([[0.0], np.cumsum(np.asarray(speeds) * 0.1)]) + float(ep.robot.pose_at(np.array([t]))[0][0, 0])
            items = [] if fallback else [new(CANDIDATE_MSGTYPE, index=0, kind="stop" if t == 2.0 else "goal", face=-1,
                                             t=np.arange(41) * 0.1, x=x, y=np.zeros(41), idp=0.1, fdp=0.2,
                                             dropped="", chosen=True)]
            msg = new(CANDIDATES_MSGTYPE, header=header(float(t), "map"), chosen=-1 if fallback else 0,
                      fallback=fallback, candidates=items)
            writer.write("/mip/plan/candidates", CANDIDATES_MSGTYPE, msg, int(round(t * 1e9)))
    return driven, planned


def test_report_of_a_replayed_plan_says_it_was_not_executed(tmp_path, capsys):
    driven, planned = _replayed_log(tmp_path)
    fast = ["--set", "metrics.realised_rate=0"]
    assert main(["report", str(planned), "-o", str(tmp_path / "page"), *fast]) == 0
    page = (tmp_path / "page" / "index.html").read_text()
    top = page.index('<p class="banner">')
    assert top < page.index("<h2>Scores</h2>")
    assert ("The plan was not executed: the robot was driven by the straight policy; the planner&#x27;s choices "
            "(mip plan, replayed over the log) are shown but did not move the robot.") in page
    assert "The planner braked in 3 of 20 cycles (at 2.0, 4.5, 7.0 s since the start), 1 of them braking fallbacks" in page
    assert "driven by straight" in page and "policy straight" not in page
    md = (tmp_path / "page" / "summary.md").read_text()
    assert "> **The plan was not executed: the robot was driven by the straight policy;" in md
    assert "not executed" in (tmp_path / "page" / "timeseries.svg").read_text()  # the planned-speed legend
    assert "The plan was not executed" in capsys.readouterr().err
    # The run itself, without the replay: it names its driver and warns of nothing.
    assert main(["report", str(driven), "-o", str(tmp_path / "driven"), *fast]) == 0
    page = (tmp_path / "driven" / "index.html").read_text()
    assert 'class="banner"' not in page and "driven by straight" in page
    assert "not executed" not in (tmp_path / "driven" / "timeseries.svg").read_text()


def test_a_density_panel_that_stays_at_zero_is_left_out_and_said(tmp_path):
    _, planned = _replayed_log(tmp_path)
    # Nobody within 0.5 m ahead: everyone is moved 3 m to the side of the robot's lane.
    with open_log(str(planned)) as reader:
        from mipcli.log.codecs.episode import read_episode
        from mipcli.metrics import MetricsConfig, score_episode_detailed
        from mipcli.report import episode_report

        episode = read_episode(reader).episode
    episode.pedestrians.xy[:, 1] = np.where(episode.pedestrians.xy[:, 1] >= 0, 3.0, -3.0)
    detail = score_episode_detailed(episode=episode, config=MetricsConfig(realised_rate=0))
    assert (detail.density["density_per_m2"] == 0).all()
    report = episode_report(episode=episode, detail=detail, folder=tmp_path / "flat", density_radius=0.5)
    series = report.figures[-1]
    assert series.name == "timeseries" and len(series.axes) == 3  # speed, IDP, FDP: no density
    assert "no density panel: no pedestrians within 0.5 m ahead of the robot at any time" in series.caption
    assert [name for name, _, _ in embedded_images(report.html.read_text())][-1] == "timeseries"
