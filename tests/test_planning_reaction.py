"""Awareness from motion (safety.creep_evidence = "reaction"): the minimal predicted distance and
who has been seen raising it (mipcli.planning.reaction; docs/method.md, "Passive safety")."""

import numpy as np
import pytest

from mipcli.errors import ConfigError
from mipcli.planning.config import PlannerConfig, SafetyConfig, planner_config
from mipcli.planning.planner import Planner
from mipcli.planning.reaction import ReactionMemory, minimal_predicted_distance
from mipcli.robot import UNICYCLE
from mipcli.types import Crowd, Observation, RobotState


def test_minimal_predicted_distance_of_a_straight_walk():
    pos = np.array([[5.0, 0.0], [5.0, 1.0], [5.0, 0.0], [3.0, 4.0]])
    vel = np.array([[-1.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    # head-on 0 m; passing 1 m to the side; walking away and standing: the distance now
    np.testing.assert_allclose(minimal_predicted_distance(pos, vel, np.zeros(2)), [0.0, 1.0, 5.0, 5.0], atol=1e-12)


def test_a_walker_is_reacting_once_it_raises_its_mpd_and_stays_so_for_the_memory():
    mem = ReactionMemory(window=2.0, rise=0.3, memory=3.0)
    robot = np.zeros(2)
    flags = []
    for k in range(60):  # 0.1 s steps: straight at the robot for 3 s, then sidestepping at 0.6 m/s
        t = 0.1 * k
        lateral = 0.0 if t < 3.0 else 0.6
        y = 0.0 if t < 3.0 else 0.6 * (t - 3.0)
        flags.append(bool(mem.update(ids=np.array([7]), positions=np.array([[8.0 - 1.2 * t, y]]),
                                     velocities=np.array([[-1.2, lateral]]), robot_xy=robot, t=t)[0]))
    first = flags.index(True)
    assert not any(flags[:30])  # a straight course at the robot is no evidence, however long
    # Turning away moves the MPD at once (to about 2 m): seen within 0.1-0.6 s of the sidestep.
    assert 31 <= first <= 36 and all(flags[first:])


def test_noise_is_not_a_reaction_but_a_sidestep_through_it_is():
    rng = np.random.default_rng(0)
    robot = np.zeros(2)

    def run(lateral_speed):
        mem = ReactionMemory()
        seen = []
        for k in range(50):  # walking at the robot from 7 m, tracked with the simulator's noise
            t = 0.1 * k
            true_vy = 0.0 if t < 2.5 else lateral_speed
            pos = np.array([[7.0 - 1.3 * t, true_vy * max(t - 2.5, 0.0)]]) + rng.normal(0, 0.05, (1, 2))
            vel = np.array([[-1.3, true_vy]]) + rng.normal(0, 0.1, (1, 2))
            seen.append(bool(mem.update(ids=np.array([1]), positions=pos, velocities=vel, robot_xy=robot, t=t)[0]))
        return seen

    assert not any(run(0.0))
    assert any(run(0.8)[25:])
    # Standing people keep the flag they are given; the memory expires.
    mem = ReactionMemory(window=2.0, rise=0.3, memory=0.5)
    got = mem.update(ids=np.array([8, 9]), positions=np.array([[2.0, 0.0], [2.0, 1.0]]),
                     velocities=np.zeros((2, 2)), robot_xy=robot, t=10.0, standing_flags=np.array([True, False]))
    assert got.tolist() == [True, False]


def _head_on_planner(evidence: str):
    # A walker 3.5 m ahead walking straight at the robot at 1.2 m/s, facing it (judged aware by the
    # heading test): contact in about 1.4 s if the robot stood; the robot heads for a goal behind them.
    # The post-check over the whole horizon (4 s) and a 2 s safe zone, so that the creep rules alone
    # decide how fast the robot may drive at the walker.
    cfg = PlannerConfig(safety=SafetyConfig(creep_evidence=evidence, aware_creep_speed=0.8, safe_fraction=0.5,
                                            post_check_horizon=4.0))
    planner = Planner(cfg)
    crowd = Crowd(ids=np.array([3]), positions=np.array([[3.5, 0.0]]), velocities=np.array([[-1.2, 0.0]]),
                  aware=np.array([True]))
    obs = Observation(time=0.0, robot=RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.0), robot_model=UNICYCLE,
                      goal=np.array([10.0, 0.0]), crowd=crowd)
    return planner.plan(obs)


def test_a_walker_keeping_a_straight_course_at_the_robot_is_met_at_rest():
    heading = _head_on_planner("heading").candidates
    reaction = _head_on_planner("reaction").candidates

    def fastest_survivor(table):  # along the walker's line (paths round them survive either way)
        ok = (table.dropped == "") & (table.end_y.abs() < 0.5)
        return float(table.end_x[ok].max())

    # Trusting the heading, the robot may drive at up to 0.8 m/s toward the walker (2.88 m in 4 s);
    # waiting for a reaction, only a creep as toward the unaware survives (0.15 m/s: 0.58 m).
    assert fastest_survivor(heading) > 2.5
    assert fastest_survivor(reaction) < 0.2 * 4.0
    with pytest.raises(ConfigError, match="creep_evidence"):
        planner_config({"safety": {"creep_evidence": "guess"}})
