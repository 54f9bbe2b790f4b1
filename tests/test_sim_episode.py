"""Episodes: determinism, the counterfactual, outcomes, kinematics, the tracker and the built-in policies."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mipcli.errors import ConfigError
from mipcli.policies import available_policies, make_policy
from mipcli.robot import HUNTER_SE, UNICYCLE
from mipcli.sim import (
    ObservationParams,
    PurePursuitTracker,
    SimParams,
    integrate,
    list_scenarios,
    load_scenario,
    run_episode,
)
from mipcli.types import RobotState, Trajectory, VelocityCommand

FAST = SimParams(tracker="pure-pursuit")

FAR = """
name = "FAR"
bounds = [0, -1, 30, 120]
time_limit = 20.0
warmup = 10.0
distracted_fraction = 0.0
obstacles = [[[0, -0.5], [30, -0.5], [30, 0], [0, 0]], [[0, 3], [30, 3], [30, 3.5], [0, 3.5]]]
[[flows]]
name = "main"
rate = 1.0
source = [[0.5, 0.4], [0.5, 2.6]]
route = [[29.5, 1.5, 2.2]]
[[flows]]
name = "back"
rate = 0.4
source = [[29.5, 0.4], [29.5, 2.6]]
route = [[0.5, 1.5, 2.2]]
[modes.AWAY]
start = [5, 100, 0]
goal = [25, 100]
[modes.IN]
start = [28, 1.5, 3.14159]
goal = [2, 1.5]
"""

EMPTY = """
name = "EMPTY"
bounds = [-2, -5, 22, 5]
time_limit = 30.0
warmup = 0.0
obstacles = [[[12, -5], [13, -5], [13, -1], [12, -1]]]
[[flows]]
name = "none"
rate = 1e-6
source = [[-1, 4], [-1, 4.5]]
route = [[-1.5, 4.5]]
[modes.OPEN]
start = [0, 0, 0.5]
goal = [20, 0]
[modes.WALL]
start = [10, -3, 0]
goal = [20, -3]
"""


@pytest.fixture(scope="module")
def far_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("sc") / "far.toml"
    p.write_text(FAR)
    return p


@pytest.fixture(scope="module")
def empty_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("sc") / "empty.toml"
    p.write_text(EMPTY)
    return p


def _same_frames(a, b) -> bool:
    return len(a) == len(b) and all(
        np.array_equal(x.ids, y.ids) and np.array_equal(x.positions, y.positions) and np.array_equal(x.velocities, y.velocities)
        for x, y in zip(a, b)
    )


def test_counterfactual_is_identical_when_the_robot_is_far_from_everyone(far_file):
    ep = run_episode(f"{far_file}:AWAY", policy="straight", seed=11, duration=15.0, counterfactual=True, params=FAST)
    assert ep.counterfactual is not None and len(ep.crowd[-1]) > 10
    assert _same_frames(ep.crowd, ep.counterfactual)
    assert not any(f.aware.any() for f in ep.crowd)


def test_counterfactual_differs_only_through_the_robot(far_file):
    ep = run_episode(f"{far_file}:IN", policy="social-force", seed=11, duration=10.0, counterfactual=True, params=FAST)
    real, cf = ep.crowd_table(), ep.crowd_table(counterfactual=True)
    merged = real.merge(cf, on=["t", "id"], suffixes=("", "_cf"))
    deviation = np.hypot(merged.x - merged.x_cf, merged.y - merged.y_cf)
    assert deviation.max() > 0.2  # someone made room for the robot
    # ... and the first to deviate were aware of the robot (or touching it), nobody else.
    first_t = merged.t[deviation > 0].min()
    first = merged[(merged.t == first_t) & (deviation > 0)]
    k = int(round(first_t / 0.05)) - 1
    frame, robot = ep.crowd[k], ep.robot[k]
    idx = np.searchsorted(frame.ids, first.id.to_numpy())
    touching = np.hypot(frame.positions[idx, 0] - robot.x, frame.positions[idx, 1] - robot.y) < 2.0
    assert (frame.aware[idx] | touching).all()


def test_same_seed_same_episode_and_another_seed_another():
    a = run_episode("NC-UT-CF", policy="straight", seed=2, duration=3.0, params=FAST)
    b = run_episode("NC-UT-CF", policy="straight", seed=2, duration=3.0, params=FAST)
    c = run_episode("NC-UT-CF", policy="straight", seed=3, duration=3.0, params=FAST)
    assert _same_frames(a.crowd, b.crowd)
    assert [(s.x, s.y, s.theta) for s in a.robot] == [(s.x, s.y, s.theta) for s in b.robot]
    assert not _same_frames(a.crowd, c.crowd)


def test_straight_reaches_the_goal_in_the_time_its_speed_profile_allows(empty_file):
    ep = run_episode(f"{empty_file}:OPEN", policy="straight", seed=0, params=FAST)
    assert ep.outcome.outcome == "goal"
    # 20 m at 1.2 m/s after a turn of 0.5 rad and a 1.2 s ramp-up: about 17-19 s.
    assert 16.7 < ep.outcome.time < 19.5
    assert ep.outcome.final_goal_distance <= 0.5
    assert max(s.v for s in ep.robot) <= UNICYCLE.max_speed + 1e-9


def test_driving_into_a_wall_is_a_collision(empty_file):
    ep = run_episode(f"{empty_file}:WALL", policy="straight", seed=0, params=FAST)
    assert ep.outcome.outcome == "collision" and ep.outcome.collision_with == "wall"
    assert 11.95 < ep.robot[-1].x + UNICYCLE.footprint_array()[:, 0].max() < 12.1


def test_driving_into_oncoming_people_is_a_pedestrian_collision():
    ep = run_episode("NC-UT-CF", policy="straight", seed=1, params=FAST)
    assert ep.outcome.outcome == "collision" and ep.outcome.collision_with == "pedestrian"
    last = ep.crowd[-1]
    i = list(last.ids).index(ep.outcome.collision_person_id)
    d = math.hypot(last.positions[i, 0] - ep.robot[-1].x, last.positions[i, 1] - ep.robot[-1].y)
    assert d < UNICYCLE.collision_distance


def test_unicycle_limits_and_exact_arc():
    s = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0)
    for _ in range(5):
        s = integrate(s, VelocityCommand(v=5.0, omega=0.0), UNICYCLE, 0.1)
    assert s.v == pytest.approx(0.5)  # 1 m/s^2 for 0.5 s
    s = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=1.0, omega=1.0)
    s2 = integrate(s, VelocityCommand(v=1.0, omega=1.0), UNICYCLE, math.pi / 2)
    assert (s2.x, s2.y, s2.theta) == pytest.approx((1.0, 1.0, math.pi / 2))


def test_ackermann_cannot_turn_tighter_than_its_minimum_radius():
    s = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=1.0, steer=HUNTER_SE.max_steer)
    for _ in range(200):
        s = integrate(s, VelocityCommand(v=1.0, omega=10.0), HUNTER_SE, 0.01)
    assert s.steer == pytest.approx(HUNTER_SE.max_steer)
    assert s.omega == pytest.approx(1.0 / HUNTER_SE.min_turning_radius, rel=1e-6)


def test_pure_pursuit_follows_a_straight_and_a_curved_path():
    tracker = PurePursuitTracker(UNICYCLE)
    t = np.linspace(0, 10, 101)
    line = Trajectory(t=t, xy=np.stack([t * 1.0, np.ones_like(t)], axis=1), theta=np.zeros_like(t), v=np.full_like(t, 1.0))
    s = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0)
    for k in range(80):
        s = integrate(s, tracker.command(state=s, trajectory=line), UNICYCLE, 0.1)
    assert abs(s.y - 1.0) < 0.05 and s.x > 6.0
    r = 3.0
    ang = t / r
    circle = Trajectory(t=t, xy=np.stack([r * np.sin(ang), r - r * np.cos(ang)], axis=1), theta=ang, v=np.full_like(t, 1.0))
    s = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0)
    err = []
    for k in range(60):
        s = integrate(s, tracker.command(state=s, trajectory=circle), UNICYCLE, 0.1)
        err.append(abs(math.hypot(s.x, s.y - r) - r))
    assert max(err[10:]) < 0.15


def test_builtin_policies_are_registered():
    names = available_policies()
    assert "straight" in names and "social-force" in names
    assert make_policy("straight", {"speed": 0.5}).params.speed == 0.5
    with pytest.raises(ConfigError, match="unknown key"):
        make_policy("straight", {"sped": 0.5})


def test_observation_awareness_is_estimated_unless_truth_is_asked():
    seen = {}

    class Spy:
        name = "spy"

        def reset(self, *, robot, seed):
            pass

        def act(self, observation):
            seen.setdefault("crowds", []).append(observation.crowd)
            return VelocityCommand(v=0.0, omega=0.0)

    truth = SimParams(tracker="pure-pursuit", observation=ObservationParams(true_awareness=True, true_gaze=True, position_noise=0.0, velocity_noise=0.0))
    ep = run_episode("NC-UT-CF", policy=Spy(), seed=4, duration=2.0, params=truth)
    crowd, frame = seen["crowds"][-1], ep.crowd[-3]
    idx = np.searchsorted(frame.ids, crowd.ids)
    assert np.array_equal(crowd.aware, frame.aware[idx])
    assert np.array_equal(crowd.positions, frame.positions[idx])
    assert all(len(h) >= 2 for h in crowd.histories)
    seen.clear()
    run_episode("NC-UT-CF", policy=Spy(), seed=4, duration=2.0, params=FAST)
    est = seen["crowds"][-1]
    assert np.isnan(est.gaze).all()
    # The estimate is the field-of-view test on the tracks; the truth adds the memory of a robot
    # that has left the view and the late noticing of distracted people: they differ.
    assert est.ids.size == crowd.ids.size and not np.array_equal(est.aware, crowd.aware)


def test_bad_arguments():
    with pytest.raises(ConfigError, match="unknown sensor"):
        run_episode("NC-DT", policy="straight", seed=0, sensors=("radar",), duration=1.0)
    with pytest.raises(ConfigError, match="duration must be positive"):
        run_episode("NC-DT", policy="straight", seed=0, duration=0.0)
    with pytest.raises(ConfigError, match="unknown policy"):
        run_episode("NC-DT", policy="nope", seed=0, duration=1.0)
    with pytest.raises(ValueError, match="whole number"):
        SimParams(dt=0.03)
    assert load_scenario("NC-DT").static_map().is_occupied(np.array([5.0, -0.25]))


def test_an_ackermann_robot_reaches_the_goal_within_its_steering_limits(empty_file):
    ep = run_episode(f"{empty_file}:OPEN", policy="straight", seed=0, robot=HUNTER_SE, params=FAST)
    assert ep.outcome.outcome == "goal"
    assert max(abs(s.steer) for s in ep.robot) <= HUNTER_SE.max_steer + 1e-12
    steer_rates = np.abs(np.diff([s.steer for s in ep.robot])) / FAST.dt
    assert steer_rates.max() <= HUNTER_SE.max_steer_rate + 1e-9


def test_a_policy_can_ask_for_true_awareness():
    seen = []

    class Honest:
        name = "honest"
        true_awareness = True

        def reset(self, *, robot, seed):
            pass

        def act(self, observation):
            seen.append(observation.crowd)
            return VelocityCommand(v=0.0, omega=0.0)

    ep = run_episode("NC-UT-CF", policy=Honest(), seed=4, duration=1.0, params=FAST)
    frame = ep.crowd[-3]
    idx = np.searchsorted(frame.ids, seen[-1].ids)
    assert np.array_equal(seen[-1].aware, frame.aware[idx])


class _Constant:
    """A policy that holds one command (v, omega) the whole episode."""

    def __init__(self, v: float = 0.0, omega: float = 0.0):
        self.name, self.v, self.omega = "constant", v, omega

    def reset(self, *, robot, seed):
        pass

    def act(self, observation):
        return VelocityCommand(v=self.v, omega=self.omega)


def test_leaving_the_bounds_ends_the_episode_as_left_area_in_the_log_and_the_score(empty_file, tmp_path):
    from typer.testing import CliRunner

    from mipcli.cli import app
    from mipcli.log import LogWriter
    from mipcli.metrics.table import read_table
    from mipcli.pipeline.simulate import write_episode

    # Heading 0.5 rad at 1 m/s from (0, 0): the centre crosses y = 5 (the bounds) after about 10.4 s.
    ep = run_episode(f"{empty_file}:OPEN", policy=_Constant(v=1.0), seed=0, params=FAST)
    assert ep.outcome.outcome == "left_area"
    assert ep.robot[-1].y > 5.0 and ep.robot[-2].y <= 5.0
    assert 10.0 < ep.outcome.time < 11.5
    log = tmp_path / "left.mcap"
    with LogWriter(str(log)) as writer:
        write_episode(ep, writer, sensors=())
    out = tmp_path / "s.csv"
    result = CliRunner().invoke(app, ["score", str(log), "-o", str(out), "--set", "metrics.realised_rate=0"])
    assert result.exit_code == 0, result.output
    row = read_table(str(out)).iloc[0]
    assert row["outcome"] == "left_area" and row["outcome_source"] == "log"
    assert [row[c] for c in ("success", "timeout", "collision", "left_area")] == [0.0, 0.0, 0.0, 1.0]
    # The report's trajectory plot shows the part of the path beyond the map, not clipped at it.
    from mipcli.log import open_log
    from mipcli.log.codecs.episode import read_episode
    from mipcli.report.plots import trajectory_figure

    with open_log(str(log)) as reader:
        scored = read_episode(reader).episode
    ax = trajectory_figure(episode=scored).axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    r = scored.robot
    assert x0 <= r.x.min() and r.x.max() <= x1 and y0 <= r.y.min() and r.y.max() <= y1
    assert r.y.max() > scored.static_map.bounds[3]


UT_SCENARIOS = [n for n in list_scenarios()["name"] if "-UT" in n]


@pytest.mark.parametrize("name", UT_SCENARIOS)
def test_nobody_starts_in_the_path_of_the_standing_robot(name):
    # At t = 0 nobody is within the collision distance of the robot's first 2 m ahead, and a
    # robot that stands still is not hit in its first second (time to start moving).
    sc = load_scenario(name)
    x0, y0, th = sc.robot_start
    axis = np.array([math.cos(th), math.sin(th)])
    for seed in range(3):
        ep = run_episode(sc, policy=_Constant(), seed=seed, duration=1.0, params=FAST)
        rel = ep.crowd[0].positions - np.array([x0, y0])
        along = np.clip(rel @ axis, 0.0, 2.0)
        gap = np.hypot(*(rel - along[:, None] * axis).T)
        assert gap.size == 0 or gap.min() > UNICYCLE.collision_distance, (name, seed)
        assert ep.outcome.outcome == "timeout", (name, seed, ep.outcome)
