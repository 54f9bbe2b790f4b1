"""Candidates (motion primitives toward ITT faces and free space) and the safety checks."""

import numpy as np
import pytest

from mipcli.planning import candidates as cm
from mipcli.planning import safety
from mipcli.planning.config import CandidateConfig, NIDConfig, SafetyConfig
from mipcli.planning.nid import sample_nid
from mipcli.planning.triangulation import triangulate
from mipcli.robot import HUNTER_SE, UNICYCLE
from mipcli.types import Crowd, RobotState, Trajectory

CFG = CandidateConfig()


def _state(v=0.5, **kw):
    return RobotState(t=0.0, x=kw.get("x", 0.0), y=kw.get("y", 0.0), theta=kw.get("theta", 0.0), v=v)


@pytest.mark.parametrize("robot", [UNICYCLE, HUNTER_SE])
def test_primitives_respect_the_robot_limits(robot):
    targets = np.array([[4.0, 0.0], [2.0, 2.0], [0.0, 3.0], [-2.0, 0.5], [1.0, -1.0]])
    c = cm.rollout_to_targets(state=_state(), robot=robot, targets=targets, config=CFG)
    dt = CFG.dt
    assert c.xy.shape == (5, 41, 2)
    assert (c.v <= 1.2 + 1e-9).all() and (c.v >= 0).all()
    acc = np.diff(c.v, axis=1) / dt
    assert (acc <= robot.max_accel + 1e-9).all() and (acc >= -robot.max_decel - 1e-9).all()
    if robot.kinematics == "ackermann":
        assert (np.abs(c.steer) <= robot.max_steer + 1e-9).all()
        assert (np.abs(np.diff(c.steer, axis=1)) <= robot.max_steer_rate * dt + 1e-9).all()
    else:
        assert (np.abs(c.omega) <= robot.max_yaw_rate + 1e-9).all()
    # the reachable targets ahead are reached at the end of the horizon
    assert np.linalg.norm(c.xy[0, -1] - targets[0]) < 0.1
    if robot.kinematics == "unicycle":
        assert np.linalg.norm(c.xy[1, -1] - targets[1]) < 0.2


def test_targets_fill_faces_and_free_space():
    crowd_xy = 0.7 * np.array([[3.0, -1.5], [3.0, 1.5], [5.0, 0.0], [6.0, 2.0], [6.5, -2.0]])
    tri = triangulate(points=crowd_xy, goal=np.array([10.0, 0.0]))
    pts, kind, face = cm.candidate_targets(state=_state(), robot=UNICYCLE, goal=np.array([10.0, 0.0]), config=CFG,
                                           triangulation=tri)
    assert kind[0] == cm.KIND_GOAL and kind[1] == cm.KIND_STOP
    in_faces = kind == cm.KIND_FACE
    assert in_faces.sum() >= 3 * 3  # the three crowd faces are within reach, 3 points each
    assert (tri.find_face(pts[in_faces]) == face[in_faces]).all()
    assert (tri.pedestrian_vertices_per_face[face[in_faces]] == 3).all()
    free = kind == cm.KIND_FREE
    f = tri.find_face(pts[free])
    assert not ((f >= 0) & (tri.pedestrian_vertices_per_face[np.maximum(f, 0)] == 3)).any()
    reach = 1.2 * 4.0
    assert (np.linalg.norm(pts, axis=1) <= reach + 1e-9).all()


def test_previous_choice_is_continued_from_now():
    t = np.arange(0.0, 4.01, 0.1)
    prev = Trajectory(t=t, xy=np.stack([0.8 * t, 0 * t], 1), theta=0 * t, v=np.full(t.size, 0.8))
    state = RobotState(t=1.0, x=0.82, y=0.02, theta=0.0, v=0.8)
    c = cm.continue_trajectory(previous=prev, state=state, robot=UNICYCLE, config=CFG)
    assert c.kind[0] == cm.KIND_PREVIOUS
    np.testing.assert_allclose(c.xy[0, 0], [0.82, 0.02])
    np.testing.assert_allclose(c.xy[0, 30] - c.xy[0, 0], [2.4, 0.0], atol=1e-9)  # t = 4.0 of the old plan
    np.testing.assert_allclose(c.xy[0, -1] - c.xy[0, 0], [3.2, 0.0], atol=1e-6)  # continued 1 s at 0.8 m/s


def test_braking_candidate_stops_at_full_deceleration():
    b = cm.braking_candidate(state=_state(v=1.0), robot=UNICYCLE, config=CFG)
    assert b.v[0, 5] == pytest.approx(0.0) and b.v[0, 4] == pytest.approx(0.2)
    assert b.xy[0, -1, 0] == pytest.approx(UNICYCLE.braking_distance(1.0), abs=0.11)


def test_passive_safety_ignores_contacts_while_stopped_or_receding():
    # someone walks into the robot from behind: staying stopped is passively safe (the contact
    # happens while the robot is at rest), driving ahead away from them too; ramming a standing
    # person is not.
    crowd = Crowd(ids=[1, 2], positions=[[-3.0, 0.0], [2.0, 2.0]], velocities=[[1.2, 0.0], [0.0, 0.0]])
    nid = sample_nid(crowd=crowd, times=0.1 * np.arange(1, 41), config=NIDConfig(m=16), rng=np.random.default_rng(0))
    state = _state(v=0.0)
    stop = cm.rollout_to_targets(state=state, robot=UNICYCLE, targets=np.zeros((1, 2)), config=CFG)
    ram = cm.rollout_to_targets(state=state, robot=UNICYCLE, targets=np.array([[2.0, 2.0]]), config=CFG)
    side = cm.rollout_to_targets(state=state, robot=UNICYCLE, targets=np.array([[4.0, -2.0]]), config=CFG)
    c = cm.CandidateSet.concatenate([stop, ram, side])
    two_seconds = dict(safe_fraction=0.5)  # a 2 s safe zone: the ram reaches the person before braking ends
    ok = safety.passive_safe(cands=c, robot=UNICYCLE, config=SafetyConfig(mode="samples", **two_seconds), nid=nid,
                             static_map=None)
    assert ok.tolist() == [True, False, True]
    reach = safety.passive_safe(cands=c, robot=UNICYCLE, config=SafetyConfig(mode="reachable", **two_seconds),
                                nid=nid, static_map=None)
    assert reach[0] and not reach[1]
    # With the default 1 s safe zone the same ram is still passively safe now: braking from the end
    # of its first second stops the robot about 1.3 m short of the contact, which a later cycle must then avoid.
    assert safety.passive_safe(cands=c, robot=UNICYCLE, config=SafetyConfig(mode="samples"), nid=nid,
                               static_map=None).tolist() == [True, True, True]
    assert (reach <= ok).all()  # the reachable set is the stricter test
    mean = safety.passive_safe(cands=c, robot=UNICYCLE, config=SafetyConfig(mode="mean"), nid=nid, static_map=None)
    assert (ok <= mean).all()  # the means alone are the most lenient test


def test_post_check_against_argmax_trajectories():
    crowd = Crowd(ids=[1], positions=[[3.0, 0.0]], velocities=[[0.0, 0.0]])
    nid = sample_nid(crowd=crowd, times=0.1 * np.arange(1, 41), config=NIDConfig(m=8), rng=np.random.default_rng(0))
    c = cm.rollout_to_targets(state=_state(v=0.0), robot=UNICYCLE, targets=np.array([[4.0, 0.0], [0.0, 3.0]]),
                              config=CFG)
    hit = safety.post_check_collisions(cands=c, nid=nid, argmax=np.zeros((2, 1), dtype=np.int64), robot=UNICYCLE,
                                       horizon=4.0)
    assert hit.tolist() == [True, False]
