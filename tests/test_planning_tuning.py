"""The closed-loop failure modes fixed by the tuning (docs/method.md, "Closed-loop tuning"), each
on a small deterministic scene."""

import numpy as np
import pytest

from mipcli.geometry import StaticMap
from mipcli.planning import candidates as cm
from mipcli.planning import safety
from mipcli.planning.config import CandidateConfig, NIDConfig, planner_config
from mipcli.planning.nid import sample_nid
from mipcli.planning.planner import Planner
from mipcli.robot import UNICYCLE
from mipcli.types import Crowd, Observation, RobotState

NO_FDP = planner_config({"w_fdp": 0.0, "fdp": {"enabled": False}})


def _corridor(length=30.0, width=3.0):
    walls = [np.array([[-2, -0.5], [length, -0.5], [length, 0.0], [-2, 0.0]]),
             np.array([[-2, width], [length, width], [length, width + 0.5], [-2, width + 0.5]])]
    return StaticMap.from_polygons(walls, bounds=(-2, -1, length, width + 1), resolution=0.1)


def test_post_check_does_not_blame_a_standing_robot():
    # someone walks past the stopped robot at 0.5 m: a stop must not fail the post-check (it did,
    # and the cycle fell back to braking); driving into a standing person still does.
    crowd = Crowd(ids=[1, 2], positions=[[-3.0, 0.5], [3.0, -3.0]], velocities=[[1.2, 0.0], [0.0, 0.0]])
    nid = sample_nid(crowd=crowd, times=0.1 * np.arange(1, 41), config=NIDConfig(m=4), rng=np.random.default_rng(0))
    state = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.0)
    c = cm.rollout_to_targets(state=state, robot=UNICYCLE, targets=np.array([[0.0, 0.0], [3.0, -3.0]]),
                              config=CandidateConfig())
    argmax = np.zeros((2, 2), dtype=np.int64)
    strict = safety.post_check_collisions(cands=c, nid=nid, argmax=argmax, robot=UNICYCLE, horizon=4.0,
                                          closing_only=False)
    assert strict.tolist() == [True, True]
    hit = safety.post_check_collisions(cands=c, nid=nid, argmax=argmax, robot=UNICYCLE, horizon=4.0)
    assert hit.tolist() == [False, True]


def test_corridor_has_candidates_beside_the_straight_line_at_full_reach():
    # In a 3 m corridor the 22.5 deg polar grid leaves only the straight line at full reach;
    # the lanes add end points beside it.
    smap = _corridor()
    state = RobotState(t=0.0, x=2.0, y=1.5, theta=0.0, v=1.0)
    reach = 1.2 * 4.0
    for lanes, expected in (((), 1), ((0.4, 0.8), 5)):
        cfg = CandidateConfig(lane_offsets=lanes)
        c = cm.generate_candidates(state=state, robot=UNICYCLE, goal=np.array([28.0, 1.5]), config=cfg,
                                   static_map=smap)
        ok = safety.static_clear(c, smap, UNICYCLE, 0.05)
        far = ok & (c.xy[:, -1, 0] - state.x > 0.9 * reach)
        assert far.sum() >= expected
        assert np.unique(np.round(c.xy[far, -1, 1], 1)).size >= expected


def test_robot_behind_a_coflow_walker_keeps_moving():
    # A pedestrian 2 m ahead walks the same way at 1.0 m/s: the robot must follow or pass, not stop.
    smap = _corridor()
    crowd = Crowd(ids=[1], positions=[[4.0, 1.5]], velocities=[[1.0, 0.0]], aware=[False])
    obs = Observation(time=0.0, robot=RobotState(t=0.0, x=2.0, y=1.5, theta=0.0, v=1.0), robot_model=UNICYCLE,
                      goal=np.array([28.0, 1.5]), crowd=crowd, static_map=smap)
    d = Planner(NO_FDP, UNICYCLE).plan(obs)
    assert not d.fallback
    assert d.candidates.kind[d.chosen] != "stop"
    assert d.trajectory.xy[-1, 0] - 2.0 > 2.0


def test_standing_robot_steps_aside_from_an_unaware_walker():
    # The goal is 1 m ahead and an unaware pedestrian walks straight at the standing robot: staying
    # put is passively safe and cheapest (the contact would happen at rest, but the simulator and
    # the people still count it); with prefer_no_contact over 2 s the robot steps out of their
    # way. (The default looks 1 s ahead and sees this walker only when no step aside is quick
    # enough: the trade-off measured in docs/benchmark.md, "The no-contact preference's horizon".)
    crowd = Crowd(ids=[1], positions=[[3.0, 0.0]], velocities=[[-1.2, 0.0]], aware=[False])
    obs = Observation(time=0.0, robot=RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.0), robot_model=UNICYCLE,
                      goal=np.array([1.0, 0.0]), crowd=crowd, static_map=None)
    results = {}
    for prefer in (False, True):
        cfg = planner_config({"w_fdp": 0.0, "fdp": {"enabled": False},
                              "safety": {"prefer_no_contact": prefer, "contact_horizon": 2.0}})
        d = Planner(cfg, UNICYCLE).plan(obs)
        walker = np.array([3.0, 0.0]) + np.outer(d.trajectory.t, [-1.2, 0.0])
        within = d.trajectory.t <= cfg.safety.contact_horizon + 1e-9  # the walker arrives at t = 1.9 s
        results[prefer] = np.linalg.norm(d.trajectory.xy - walker, axis=1)[within].min()
    assert results[False] < UNICYCLE.collision_distance
    assert results[True] > UNICYCLE.collision_distance


def test_being_caught_up_with_from_behind_is_not_the_robots_collision():
    # A fast walker closes in from behind while the robot drives on toward its goal: driving on is
    # passively safe (stopping would not avoid the contact); the same walker met head-on is not.
    from mipcli.planning.config import SafetyConfig

    state = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.3)
    on = cm.rollout_to_targets(state=state, robot=UNICYCLE, targets=np.array([[1.5, 0.0]]), config=CandidateConfig())
    verdicts = []
    for start, velocity in (([-1.5, 0.0], [1.9, 0.0]), ([3.0, 0.0], [-1.9, 0.0])):
        crowd = Crowd(ids=[1], positions=[start], velocities=[velocity])
        nid = sample_nid(crowd=crowd, times=0.1 * np.arange(1, 41), config=NIDConfig(m=4), rng=np.random.default_rng(0))
        verdicts.append(bool(safety.passive_safe(cands=on, robot=UNICYCLE, config=SafetyConfig(mode="mean"), nid=nid,
                                                 static_map=None)[0]))
    assert verdicts == [True, False]


def test_compiled_and_numpy_contact_rules_agree(monkeypatch):
    from mipcli.planning.config import SafetyConfig

    rng = np.random.default_rng(1)
    state = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.5)
    c = cm.rollout_to_targets(state=state, robot=UNICYCLE, targets=rng.uniform(-4, 4, (40, 2)),
                              config=CandidateConfig())
    crowd = Crowd(ids=np.arange(6), positions=rng.uniform(-4, 4, (6, 2)), velocities=rng.uniform(-1.5, 1.5, (6, 2)))
    nid = sample_nid(crowd=crowd, times=0.1 * np.arange(1, 41), config=NIDConfig(m=8), rng=np.random.default_rng(0))
    compiled = safety.passive_safe(cands=c, robot=UNICYCLE, config=SafetyConfig(mode="samples", safe_fraction=0.5), nid=nid,
                                   static_map=None)
    monkeypatch.setattr(safety, "_numba", None)
    plain = safety.passive_safe(cands=c, robot=UNICYCLE, config=SafetyConfig(mode="samples", safe_fraction=0.5), nid=nid,
                                static_map=None)
    assert 0 < compiled.sum() < len(compiled)
    assert (compiled == plain).all()
