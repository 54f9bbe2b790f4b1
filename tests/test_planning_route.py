"""Candidates that follow the static map's free path where walls block the straight line to the goal."""

from dataclasses import replace

import numpy as np

from mipcli.geometry import StaticMap
from mipcli.planning import candidates as cand_mod
from mipcli.planning.config import planner_config
from mipcli.planning.planner import Planner
from mipcli.robot import UNICYCLE
from mipcli.types import Crowd, Observation, RobotState

CFG = planner_config({"w_fdp": 0.0, "fdp": {"enabled": False}})
GOAL = np.array([7.0, -1.0])
START = np.array([0.0, -1.0])


def _walled_hall() -> StaticMap:
    # A 6 m wide hall with a wall across it at x = 3..3.5 from the lower wall up to y = 1.5: the
    # straight line from the start to the goal runs into it; the way round is past its top end.
    walls = [np.array([[-2, 3.0], [10, 3.0], [10, 3.5], [-2, 3.5]]),
             np.array([[-2, -3.0], [10, -3.0], [10, -3.5], [-2, -3.5]]),
             np.array([[3.0, -3.0], [3.5, -3.0], [3.5, 1.5], [3.0, 1.5]])]
    return StaticMap.from_polygons(walls, bounds=(-2, -3.5, 10, 3.5), resolution=0.05)


def _drive(config, static_map, *, cycles=40):
    """Run the planner in closed loop for ``cycles`` x 0.1 s, the robot following each choice's first step."""
    planner = Planner(config, UNICYCLE)
    x, y, th, v = START[0], START[1], 0.0, 0.0
    for k in range(cycles):
        obs = Observation(time=0.1 * k, robot=RobotState(t=0.1 * k, x=x, y=y, theta=th, v=v), robot_model=UNICYCLE,
                          goal=GOAL, crowd=Crowd.empty(), static_map=static_map, flow=None)
        decision = planner.plan(obs)
        assert not decision.fallback
        tr = decision.trajectory
        x, y, th, v = tr.xy[1, 0], tr.xy[1, 1], tr.theta[1], tr.v[1]
    return np.array([x, y])


def test_route_aim_goes_round_the_wall():
    smap = _walled_hall()
    guide = cand_mod.route_guide(smap, GOAL, robot=UNICYCLE, config=CFG.candidates)
    assert guide is not None
    aim = guide.aim(START, 4.8)
    # Past the wall's top end (y = 1.5 plus the clearance), before the wall, in sight of the robot.
    assert aim[1] > 1.5 and aim[0] < 3.0
    assert smap.segment_free(START, aim, guide.clearance)[0]
    # The free path is longer than the straight line, and the aim is closer to the goal along it.
    d_start, d_aim = guide.distance(np.stack([START, aim]))
    assert d_start > np.linalg.norm(GOAL - START) + 2.0
    assert d_start - d_aim > 0.9 * np.linalg.norm(aim - START)
    # Where the straight line keeps clear of the walls there is no aim.
    assert guide.aim(np.array([5.0, -1.0]), 4.8) is None


def test_planner_follows_the_route_round_the_wall():
    smap = _walled_hall()
    guide = cand_mod.route_guide(smap, GOAL, robot=UNICYCLE, config=CFG.candidates)
    off = replace(CFG, candidates=replace(CFG.candidates, route_guide=False))
    d0 = float(guide.distance(START[None])[0])
    d_on = float(guide.distance(_drive(CFG, smap)[None])[0])
    d_off = float(guide.distance(_drive(off, smap)[None])[0])
    # In 4 s the route-following robot gains more than 2 m along the free path; toward the
    # straight-line goal direction it gains under 1.5 m (measured: 2.8 m and 0.9 m).
    assert d0 - d_on > 2.0
    assert d0 - d_off < 1.5


def test_open_and_clear_scenes_are_unchanged():
    crowd = Crowd.empty()
    state = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.5)
    # No walls: no guide at all.
    assert cand_mod.route_guide(StaticMap.empty((-5, -5, 20, 5)), np.array([14.0, 0.0]), robot=UNICYCLE,
                                config=CFG.candidates) is None
    # A corridor whose straight line is clear: the same decision with and without the guide.
    walls = [np.array([[-3, 1.5], [25, 1.5], [25, 2.5], [-3, 2.5]]),
             np.array([[-3, -1.5], [25, -1.5], [25, -2.5], [-3, -2.5]])]
    smap = StaticMap.from_polygons(walls, bounds=(-4, -3, 26, 3), resolution=0.05)
    obs = Observation(time=0.0, robot=state, robot_model=UNICYCLE, goal=np.array([14.0, 0.0]), crowd=crowd,
                      static_map=smap, flow=None)
    off = replace(CFG, candidates=replace(CFG.candidates, route_guide=False))
    on_d, off_d = Planner(CFG, UNICYCLE).plan(obs), Planner(off, UNICYCLE).plan(obs)
    assert on_d.candidate_xy.shape == off_d.candidate_xy.shape
    np.testing.assert_array_equal(on_d.trajectory.xy, off_d.trajectory.xy)
