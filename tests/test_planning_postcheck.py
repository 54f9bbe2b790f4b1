"""The post-check judges contacts against where people would walk without the robot."""

import numpy as np
import pytest

from mipcli.planning import safety
from mipcli.planning.config import planner_config
from mipcli.planning.planner import Planner, expected_paths
from mipcli.robot import UNICYCLE
from mipcli.types import Crowd, Observation, RobotState


def _obs(pos, vel, aware, v=1.0):
    crowd = Crowd(ids=np.arange(len(pos)), positions=np.asarray(pos, float), velocities=np.asarray(vel, float),
                  aware=aware)
    return Observation(time=0.0, robot=RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=v), robot_model=UNICYCLE,
                       goal=np.array([14.0, 0.0]), crowd=crowd, static_map=None, flow=None)


def _cfg(reference, wasserstein="exact"):
    return planner_config({"w_fdp": 0.0, "fdp": {"enabled": False}, "idp": {"wasserstein": wasserstein},
                           "safety": {"post_check_reference": reference, "post_check_horizon": 4.0}})


@pytest.mark.parametrize("aware", [True, False])
def test_driving_at_speed_through_a_walkers_path_fails_the_post_check(aware):
    # A walker 6 m ahead comes at the robot; the straight path to the goal meets them at about 2.7 s.
    # Against the TID argmax an aware walker has already stepped aside, so that check never fires
    # for them; against their robot-absent path it does, aware or not.
    obs = _obs([[6.0, 0.0]], [[-1.0, 0.0]], aware=[aware])
    got = {}
    for reference in ("tid", "absent"):
        table = Planner(_cfg(reference), UNICYCLE).plan(obs).candidates
        goal = table[table.kind == "goal"].iloc[0]
        assert goal.passive_safe  # the safe zone and braking are clear: only the post-check can see it
        got[reference] = bool(goal.post_collision)
    assert got["absent"]
    assert got["tid"] == (not aware)


def test_chosen_path_keeps_clear_of_an_aware_walkers_unreacting_path():
    obs = _obs([[6.0, 0.0]], [[-1.0, 0.0]], aware=[True])
    decision = Planner(_cfg("absent"), UNICYCLE).plan(obs)
    tr = decision.trajectory
    walker = np.array([6.0, 0.0]) + np.outer(tr.t, [-1.0, 0.0])
    assert np.linalg.norm(tr.xy - walker, axis=1).min() > UNICYCLE.collision_distance
    assert tr.xy[-1, 0] > 2.0


def test_creeping_at_an_aware_walkers_path_passes_but_not_at_an_unaware_ones():
    # The robot drives at 0.3 m/s toward a standing person 1.2 m ahead: someone who sees it steps
    # round a creeping robot (aware_creep_speed = 0.4 m/s), someone who may not must meet it at rest.
    from mipcli.planning import candidates as cm
    from mipcli.planning.config import CandidateConfig, NIDConfig
    from mipcli.planning.nid import sample_nid

    crowd = Crowd(ids=[1], positions=[[1.2, 0.0]], velocities=[[0.0, 0.0]])
    nid = sample_nid(crowd=crowd, times=0.1 * np.arange(1, 41), config=NIDConfig(m=4), rng=np.random.default_rng(0))
    c = cm.rollout_to_targets(state=RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.3), robot=UNICYCLE,
                              targets=np.array([[1.2, 0.0]]), config=CandidateConfig(max_speed=0.3))
    assert c.v.max() <= 0.3 + 1e-9
    kw = dict(cands=c, paths=nid.mean[None], positions=nid.positions, robot=UNICYCLE, horizon=4.0, times=nid.times)
    assert not safety.path_contacts(**kw, still=np.array([0.4]))[0]
    assert safety.path_contacts(**kw, still=np.array([1e-3]))[0]


def test_expected_paths_are_the_weighted_mean_of_the_samples():
    rng = np.random.default_rng(0)
    samples = rng.normal(size=(2, 5, 3, 2))
    logw = np.log(rng.random((2, 5)))
    w = np.exp(logw) / np.exp(logw).sum(axis=1, keepdims=True)
    want = (w[:, :, None, None] * samples).sum(axis=1)
    np.testing.assert_allclose(expected_paths(logw, samples), want, atol=1e-12)
    np.testing.assert_allclose(expected_paths(np.zeros((2, 5)), samples), samples.mean(axis=1), atol=1e-12)


def test_creeping_at_an_aware_walker_needs_time_for_them_to_react():
    # A walker 1.3 m ahead comes at the creeping robot (0.3 m/s) at 1.2 m/s: they meet within
    # about 0.4 s, too soon to step round it, so creeping is allowed only with aware_creep_after 0;
    # from 2.5 m away (meeting after about 1.2 s) it is allowed with the default 0.5 s.
    from mipcli.planning import candidates as cm
    from mipcli.planning.config import CandidateConfig, NIDConfig, SafetyConfig
    from mipcli.planning.nid import sample_nid

    def verdict(distance, after):
        crowd = Crowd(ids=[1], positions=[[distance, 0.0]], velocities=[[-1.2, 0.0]])
        nid = sample_nid(crowd=crowd, times=0.1 * np.arange(1, 41), config=NIDConfig(m=4),
                         rng=np.random.default_rng(0))
        c = cm.rollout_to_targets(state=RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.3), robot=UNICYCLE,
                                  targets=np.array([[1.2, 0.0]]), config=CandidateConfig())
        assert c.v.max() <= 0.31
        return bool(safety.passive_safe(cands=c, robot=UNICYCLE, nid=nid, static_map=None, aware=np.array([True]),
                                        config=SafetyConfig(aware_creep_after=after))[0])

    assert verdict(1.3, 0.0) and not verdict(1.3, 0.5)
    assert verdict(2.5, 0.5)
    np.testing.assert_allclose(safety.creep_limits(np.array([0.1, 0.4, 0.5, 2.0]), SafetyConfig()),
                               [1e-3, 1e-3, 0.4, 0.4])
