"""The compiled crowd step and perception (mipcli.sim._kernels.crowd_step, crowd_perceive) against
the numpy path they replace."""

from __future__ import annotations

import numpy as np
import pytest

from mipcli.sim import _kernels
from mipcli.sim.crowd import CrowdParams, CrowdSim, RobotObstacle
from mipcli.sim.scenario import load_scenario
from mipcli.sim.social_force import SocialForceParams

pytestmark = pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="the compiled step needs numba")


def _pair(name: str, seed: int, sf: SocialForceParams = SocialForceParams()) -> tuple[CrowdSim, CrowdSim]:
    sc = load_scenario(name)
    make = lambda: CrowdSim.create(sc, seed=seed, t_start=-20.0, t_end=10.0, dt=0.05, sf=sf,  # noqa: E731
                                   params=CrowdParams(), pedestrian_radius=0.25)
    compiled, numpy_path = make(), make()
    numpy_path.compiled = False
    return compiled, numpy_path


# A weak wall force (1 instead of 10 m/s^2) so that the wall guard has steps to undo in BA's bottleneck.
@pytest.mark.parametrize(("name", "sf"), [("BA-UT", SocialForceParams(factor_obstacle=1.0)), ("ROAD-DT-CF", SocialForceParams())])
def test_compiled_step_matches_the_numpy_path(name, sf, monkeypatch):
    """20 s of warm-up around the parked robot, then 10 s with the robot driving through the crowd:
    the same people, positions, velocities, yaws, gait phases and waypoints within 1e-9 at every step.
    The scenes cover what the step does: walls and the wall guard's slide (BA's bottleneck),
    groups and riders (ROAD), the parked robot's path term, the contact push and the aware's
    avoidance term."""
    slides = []
    original = CrowdSim._slide
    monkeypatch.setattr(CrowdSim, "_slide", lambda self, idx, *a: (slides.append(idx.size), original(self, idx, *a))[1])
    a, b = _pair(name, seed=4, sf=sf)
    sc = a.scenario
    x0, y0, th = sc.robot_start
    heading = np.array([np.cos(th), np.sin(th)])
    parked = RobotObstacle(xy=np.array([x0, y0]), velocity=np.zeros(2), radius=0.39, parked_clearance=0.64, heading=th)
    aware_steps = removed = 0
    for k in range(600):
        if k < 400:
            robot, everyone = parked, True
        else:
            robot, everyone = RobotObstacle(xy=np.array([x0, y0]) + 0.05 * (k - 400) * 0.8 * heading, velocity=0.8 * heading,
                                            radius=0.39), False
        before = set(a.ids.tolist())
        for sim in (a, b):
            sim.step(robot, everyone_avoids=everyone)
            sim.update_perception(robot, everyone_sees=everyone)
        removed += len(before - set(a.ids.tolist()))
        assert np.array_equal(a.ids, b.ids), k
        for field in ("pos", "vel", "yaw", "gait", "slow_time"):
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=0, atol=1e-9, err_msg=f"{field} at step {k}")
        assert np.array_equal(a.wp, b.wp)
        assert np.array_equal(a.aware, b.aware) and np.array_equal(a.since, b.since) and np.array_equal(a.seen, b.seen)
        np.testing.assert_allclose(a.gaze, b.gaze, rtol=0, atol=1e-9, err_msg=f"gaze at step {k}")
        aware_steps += int(k >= 400 and a.aware.any())
    assert aware_steps > 50 and removed > 0
    if name == "BA-UT":
        assert sum(slides) > 0  # the wall guard's slide ran (numpy path) and was matched
    else:
        s = a.schedule
        assert (s.group[a.ids] >= 0).sum() >= 2 and (s.kind[: a.cursor] == 1).any()


def test_compiled_step_follows_replaced_parameters():
    """The kernel's parameter vector is rebuilt when a parameter object is replaced, so a changed
    model parameter takes effect (here: no wall force, people drift into the walls' guard)."""
    from dataclasses import replace

    a, b = _pair("NC-DT", seed=1)
    for sim in (a, b):
        for _ in range(100):
            sim.step(None)
        sim.sf = replace(sim.sf, factor_obstacle=0.0, relaxation_time=2.0)
        for _ in range(100):
            sim.step(None)
    np.testing.assert_allclose(a.pos, b.pos, rtol=0, atol=1e-9)
    c, _ = _pair("NC-DT", seed=1)
    for _ in range(200):
        c.step(None)
    assert np.abs(c.pos - a.pos).max() > 1e-3


def test_fork_of_a_compiled_crowd_is_independent():
    a, _ = _pair("NC-UT", seed=2)
    for _ in range(100):
        a.step(None)
    f = a.fork()
    robot = RobotObstacle(xy=a.pos[0] + np.array([0.6, 0.0]), velocity=np.zeros(2), radius=0.39)
    before = a.pos.copy()
    for _ in range(20):
        f.step(robot)
    assert np.array_equal(a.pos, before)
    for _ in range(20):
        a.step(None)
    g = a.fork()  # the unforked original and a fork stepped alike stay identical
    a.step(None)
    g.step(None)
    assert np.array_equal(a.pos, g.pos) and np.array_equal(a.vel, g.vel)


def test_without_numba_the_numpy_functions_give_the_same_crowd(monkeypatch):
    """With numba absent (simulated) every term comes from the numpy reference functions (k-d tree
    pairs, vectorised wall distances): 10 s of NC-UT with a driving robot agree with the kernel."""
    from mipcli.sim import crowd, social_force

    a, b = _pair("NC-UT", seed=5)
    robot = RobotObstacle(xy=np.array([15.0, 1.5]), velocity=np.array([-0.6, 0.0]), radius=0.39)
    for _ in range(200):
        a.step(robot)
        a.update_perception(robot)
    monkeypatch.setattr(crowd, "HAVE_NUMBA", False)
    monkeypatch.setattr(social_force, "HAVE_NUMBA", False)
    b.compiled = True  # asks for the kernel, which is not there
    for _ in range(200):
        b.step(robot)
        b.update_perception(robot)
    assert np.array_equal(a.ids, b.ids) and a.aware.any()
    np.testing.assert_allclose(a.pos, b.pos, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.vel, b.vel, rtol=0, atol=1e-9)
