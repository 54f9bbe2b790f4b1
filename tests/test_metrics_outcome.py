"""Collisions (the robot model's one definition), minimum distance and the episode outcome."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mipcli.geometry import StaticMap
from mipcli.metrics import Episode, OutcomeRecord, RobotPath, classify_outcome, first_collision, min_pedestrian_distance
from mipcli.metrics import MetricsConfig, score_episode
from mipcli.metrics.synthetic import straight_drive, walkers
from mipcli.robot import HUNTER_SE, UNICYCLE

NO_REALISED = MetricsConfig(realised_rate=0.0)


def test_collision_uses_the_robot_models_distance():
    robot = straight_drive(length=10.0)
    # A person standing at (5, d): the closest centre distance is d.
    d_safe = UNICYCLE.collision_distance + 0.01
    d_hit = UNICYCLE.collision_distance - 0.01
    for d, hit in ((d_safe, False), (d_hit, True)):
        peds = walkers(times=robot.t, starts=[[5.0, d]], velocities=[[0.0, 0.0]])
        found = first_collision(robot=robot, model=UNICYCLE, pedestrians=peds)
        assert (found is not None) == hit
        assert min_pedestrian_distance(robot=robot, pedestrians=peds) == pytest.approx(d, abs=1e-9)
    # The larger Hunter SE collides where the small base does not.
    peds = walkers(times=robot.t, starts=[[5.0, d_safe]], velocities=[[0.0, 0.0]])
    found = first_collision(robot=robot, model=HUNTER_SE, pedestrians=peds)
    assert found is not None and found.kind == "pedestrian" and found.pedestrian == 0


def test_wall_contact_is_a_collision():
    robot = straight_drive(length=10.0, y=0.0)
    wall = np.array([[6.0, -2.0], [7.0, -2.0], [7.0, 2.0], [6.0, 2.0]])
    m = StaticMap.from_polygons([wall], bounds=(-2, -4, 12, 4), resolution=0.05)
    found = first_collision(robot=robot, model=UNICYCLE, static_map=m)
    assert found is not None and found.kind == "wall"
    # Contact when the footprint's front edge (0.3 m ahead of the centre) reaches the face at x = 6.
    assert found.time == pytest.approx(6.0 - 0.3, abs=0.11)
    # Driving along a wall 0.3 m beside the centre: the 0.25 m half-width clears it (the
    # circumscribed 0.39 m disc would not), so this is no collision, as in the simulator.
    side = np.array([[-2.0, 0.3], [12.0, 0.3], [12.0, 1.0], [-2.0, 1.0]])
    m = StaticMap.from_polygons([side], bounds=(-2, -4, 12, 4), resolution=0.05)
    assert first_collision(robot=robot, model=UNICYCLE, static_map=m) is None
    assert first_collision(robot=straight_drive(length=10.0, y=0.1), model=UNICYCLE, static_map=m).kind == "wall"


def test_derived_outcomes():
    robot = straight_drive(length=10.0)
    reached = classify_outcome(robot=robot, goal=np.array([10.0, 0.0]), collision=None)
    assert (reached.status, reached.source) == ("goal", "derived")
    assert reached.t_end == pytest.approx(9.5, abs=0.11)  # within 0.5 m of the goal (one sample)
    short = classify_outcome(robot=robot, goal=np.array([20.0, 0.0]), collision=None)
    assert short.status == "timeout"
    unknown = classify_outcome(robot=robot, goal=None, collision=None)
    assert unknown.status is None and "no goal" in unknown.note
    logged = classify_outcome(robot=robot, goal=None, collision=None,
                              logged=OutcomeRecord(status="timeout", time=7.0, time_limit=7.0))
    assert (logged.status, logged.t_end, logged.source) == ("timeout", 7.0, "log")


def test_a_collision_ends_the_episode():
    robot = straight_drive(length=10.0)
    peds = walkers(times=robot.t, starts=[[4.0, 0.2]], velocities=[[0.0, 0.0]])
    row = score_episode(episode=Episode(robot=robot, pedestrians=peds, goal=np.array([10.0, 0.0])), config=NO_REALISED)
    assert row.loc[0, "outcome"] == "collision"
    assert row.loc[0, "collision"] == 1.0 and row.loc[0, "success"] == 0.0
    # The robot reaches x = 4 - 0.74 (contact distance) after about 3.3 s, and stops counting there.
    assert row.loc[0, "execution_time_s"] == pytest.approx(4.0 - np.sqrt(UNICYCLE.collision_distance**2 - 0.04),
                                                           abs=0.11)
    assert row.loc[0, "path_length_m"] < 3.4


@settings(max_examples=30, deadline=None)
@given(
    goal_x=st.floats(2.0, 30.0),
    ped_y=st.floats(-2.0, 2.0),
    ped_x=st.floats(0.0, 20.0),
    limit=st.sampled_from([0.0, 8.0]),
)
def test_exactly_one_outcome_per_episode(goal_x, ped_y, ped_x, limit):
    robot = straight_drive(length=12.0)
    peds = walkers(times=robot.t, starts=[[ped_x, ped_y]], velocities=[[0.0, 0.0]])
    logged = None if limit == 0.0 else OutcomeRecord(status="timeout", time=8.0, time_limit=8.0)
    row = score_episode(episode=Episode(robot=robot, pedestrians=peds, goal=np.array([goal_x, 0.0]), outcome=logged),
                        config=NO_REALISED)
    total = row.loc[0, ["success", "timeout", "collision"]].sum()
    assert total == 1.0
    # The split of a collision by fault and the left-area outcome never add a second outcome.
    assert row.loc[0, ["collisions_at_fault", "collisions_not_at_fault"]].sum() == row.loc[0, "collision"]
    assert row.loc[0, "left_area"] == 0.0


def test_the_robot_driving_into_a_standing_person_is_at_fault():
    robot = straight_drive(length=10.0, speed=1.0)
    peds = walkers(times=robot.t, starts=[[4.0, 0.0]], velocities=[[0.0, 0.0]])
    hit = first_collision(robot=robot, model=UNICYCLE, pedestrians=peds)
    assert hit is not None and hit.at_fault
    assert hit.robot_closing == pytest.approx(1.0, abs=1e-9) and hit.pedestrian_closing == pytest.approx(0.0)
    row = score_episode(episode=Episode(robot=robot, pedestrians=peds, goal=np.array([10.0, 0.0])), config=NO_REALISED)
    assert (row.loc[0, "collision"], row.loc[0, "collisions_at_fault"], row.loc[0, "collisions_not_at_fault"]) \
        == (1.0, 1.0, 0.0)


def test_a_person_walking_into_a_standing_or_retreating_robot_is_not_its_fault():
    t = np.arange(0.0, 6.0, 0.1)
    for v_robot in (0.0, -0.3):  # standing, then backing away from the person at 0.3 m/s
        robot = RobotPath(t=t, x=v_robot * t, y=np.zeros(t.size), theta=np.zeros(t.size), v=np.full(t.size, v_robot))
        peds = walkers(times=t, starts=[[5.0, 0.0]], velocities=[[-1.2, 0.0]])
        hit = first_collision(robot=robot, model=UNICYCLE, pedestrians=peds)
        assert hit is not None and not hit.at_fault
        assert hit.robot_closing == pytest.approx(v_robot, abs=1e-9)
        assert hit.pedestrian_closing == pytest.approx(1.2, abs=1e-9)
        row = score_episode(episode=Episode(robot=robot, pedestrians=peds, goal=np.array([-10.0, 0.0])),
                            config=NO_REALISED)
        assert (row.loc[0, "collisions_at_fault"], row.loc[0, "collisions_not_at_fault"]) == (0.0, 1.0)
    # Creeping forward below the threshold is still standing; above it the robot is at fault.
    for v_robot, fault in ((0.05, False), (0.2, True)):
        robot = RobotPath(t=t, x=v_robot * t, y=np.zeros(t.size), theta=np.zeros(t.size), v=np.full(t.size, v_robot))
        peds = walkers(times=t, starts=[[5.0, 0.0]], velocities=[[-1.2, 0.0]])
        assert first_collision(robot=robot, model=UNICYCLE, pedestrians=peds).at_fault == fault
    # Without logged speeds the robot's velocity comes from its positions.
    robot = RobotPath(t=t, x=np.zeros(t.size), y=np.zeros(t.size), theta=np.zeros(t.size), v=np.full(t.size, np.nan))
    assert not first_collision(robot=robot, model=UNICYCLE, pedestrians=walkers(
        times=t, starts=[[5.0, 0.0]], velocities=[[-1.2, 0.0]])).at_fault


def test_left_area_is_an_outcome_of_its_own():
    robot = straight_drive(length=6.0)
    logged = OutcomeRecord(status="left_area", time=6.0, time_limit=60.0)
    row = score_episode(episode=Episode(robot=robot, goal=np.array([10.0, 0.0]), outcome=logged), config=NO_REALISED)
    assert row.loc[0, "outcome"] == "left_area"
    assert row.loc[0, ["success", "timeout", "collision", "left_area"]].tolist() == [0.0, 0.0, 0.0, 1.0]
    assert row.loc[0, "execution_time_s"] == pytest.approx(6.0)


def test_body_gap_is_measured_to_the_footprint_not_the_circumscribed_circle():
    # A standing unicycle (0.6 m x 0.5 m box, circumscribed radius 0.39 m) facing +x; people at 0.7 m
    # centre distance: a counted collision (below 0.74 m) wherever they stand, but beside the long
    # side 0.7 - 0.25 - 0.25 = 0.2 m of air is left, ahead of the nose 0.7 - 0.3 - 0.25 = 0.15 m, and
    # off a corner (0.7 m along the diagonal) 0.7 - 0.39 - 0.25 = 0.06 m.
    from mipcli.metrics.safety import footprint_gaps

    t = np.arange(0.0, 1.0, 0.1)
    robot = RobotPath(t=t, x=np.zeros(t.size), y=np.zeros(t.size), theta=np.zeros(t.size), v=np.zeros(t.size))
    corner = 0.7 * np.array([0.3, 0.25]) / np.hypot(0.3, 0.25)
    peds = walkers(times=t, starts=[[0.0, 0.7], [0.7, 0.0], corner, [0.0, 0.1]], velocities=[[0.0, 0.0]] * 4)
    gaps = footprint_gaps(robot=robot, pedestrians=peds, model=UNICYCLE).reshape(4, t.size).T  # rows person by person
    np.testing.assert_allclose(gaps[0], [0.2, 0.15, 0.7 - np.hypot(0.3, 0.25) - 0.25, -0.4], atol=1e-9)
    # Turned by 90 degrees the side and the nose swap.
    robot = RobotPath(t=t, x=np.zeros(t.size), y=np.zeros(t.size), theta=np.full(t.size, np.pi / 2), v=np.zeros(t.size))
    gaps = footprint_gaps(robot=robot, pedestrians=peds, model=UNICYCLE).reshape(4, t.size).T  # rows person by person
    np.testing.assert_allclose(gaps[0, :2], [0.15, 0.2], atol=1e-9)
    # The score reports the smallest gap beside the centre-distance collision.
    peds = walkers(times=t, starts=[[0.0, 0.7]], velocities=[[0.0, 0.0]])
    row = score_episode(episode=Episode(robot=robot, pedestrians=peds, goal=np.array([5.0, 0.0])), config=NO_REALISED)
    assert row.loc[0, "collision"] == 1.0 and row.loc[0, "min_body_gap_m"] == pytest.approx(0.15, abs=1e-9)
