"""Risk-RRT's compiled tree growth against its numpy reference (mipcli/baselines/_risk_rrt_kernels.py)."""

import copy

import numpy as np
import pytest
from scipy.special import i0e as scipy_i0e

from mipcli.baselines import _risk_rrt_kernels as kernels
from mipcli.baselines.risk_rrt import _GL_NODES, _GL_WEIGHTS, RiskRRTConfig, RiskRRTPolicy, disc_probability
from mipcli.geometry import StaticMap
from mipcli.robot import UNICYCLE
from mipcli.types import Crowd, Observation, RobotState


def _corridor_obs(peds, vels, *, x=0.0, y=0.0, theta=0.0, t=0.0):
    """A 3 m wide corridor along x (walls at |y| >= 1.5) with a goal 8 m ahead."""
    walls = [np.array([[-4, 1.5], [12, 1.5], [12, 3], [-4, 3]]), np.array([[-4, -3], [12, -3], [12, -1.5], [-4, -1.5]])]
    smap = StaticMap.from_polygons(walls, bounds=(-4, -3, 12, 3), resolution=0.1)
    peds = np.asarray(peds, dtype=float).reshape(-1, 2)
    crowd = Crowd(ids=np.arange(len(peds)), positions=peds, velocities=np.asarray(vels, dtype=float).reshape(-1, 2))
    return Observation(time=t, robot=RobotState(t=t, x=x, y=y, theta=theta, v=0.8), robot_model=UNICYCLE,
                       goal=np.array([8.0, 0.0]), crowd=crowd, static_map=smap)


def test_i0e_matches_scipy_on_both_sides_of_the_series_limit():
    x = np.concatenate([np.linspace(0.0, 25.0, 501), np.geomspace(25.0, 5e4, 200), [19.999, 20.0, 20.001]])
    ours = np.array([kernels.i0e(v) for v in x])
    np.testing.assert_allclose(ours, scipy_i0e(x), rtol=1e-13, atol=0)


@pytest.mark.parametrize("sigma", [0.15, 0.6, 1.35])
def test_disc_probability_kernel_matches_the_numpy_quadrature(sigma):
    d = np.linspace(0.0, 6.0, 61)
    ours = np.array([kernels.disc_probability_one(v, sigma, 0.74, _GL_NODES, _GL_WEIGHTS) for v in d])
    np.testing.assert_allclose(ours, disc_probability(d, sigma, 0.74), rtol=1e-12, atol=1e-16)
    # Centred, it is the Rayleigh CDF; it falls with the distance.
    assert ours[0] == pytest.approx(1.0 - np.exp(-0.74**2 / (2 * sigma**2)), rel=1e-9)
    assert (np.diff(ours) <= 1e-15).all() and ours[-1] < 0.01


def test_node_risk_kernel_matches_the_policy_and_skips_only_negligible_pedestrians():
    # Two near pedestrians and one 40 sigma away, which the kernel skips.
    obs = _corridor_obs([(1.0, 0.2), (2.0, -0.5), (9.0, 0.0)], [(-0.5, 0.0), (0.0, 0.3), (-1.0, 0.0)])
    policy = RiskRRTPolicy()
    d_c = UNICYCLE.radius + 0.25 + UNICYCLE.safety_margin
    for xy, t in (((1.2, 0.0), 0.5), ((1.5, -0.2), 1.0), ((0.0, 0.0), 0.0), ((3.0, 1.0), 3.5)):
        expected = policy.node_risk(obs, np.array(xy), t)
        got = kernels.node_risk(xy[0], xy[1], t, obs.crowd.positions, obs.crowd.velocities, d_c, 0.15, 0.3,
                                _GL_NODES, _GL_WEIGHTS)
        assert got == pytest.approx(expected, rel=1e-12, abs=1e-16)
    assert policy.node_risk(obs, np.array([1.2, 0.0]), 0.5) > 0.3  # the scene is not trivially safe


@pytest.mark.parametrize("outside_occupied", [False, True])
def test_map_distance_kernel_matches_the_static_map(outside_occupied):
    walls = [np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.4], [0.0, 0.4]])]
    smap = StaticMap.from_polygons(walls, bounds=(-2, -1, 3, 2), resolution=0.1)
    smap = StaticMap(occupied=smap.occupied, resolution=smap.resolution, origin=smap.origin,
                     outside_occupied=outside_occupied)
    pts = np.random.default_rng(3).uniform([-3.0, -2.0], [4.0, 3.0], size=(400, 2))  # inside and beyond the grid
    got = np.array([kernels.map_distance(x, y, smap.sdf, smap.origin[0], smap.origin[1], smap.resolution,
                                         outside_occupied) for x, y in pts])
    np.testing.assert_allclose(got, smap.distance(pts), rtol=0, atol=1e-12)


def _same_tree(a, b):
    assert a["states"].shape == b["states"].shape
    np.testing.assert_array_equal(a["parents"], b["parents"])
    np.testing.assert_array_equal(a["controls"], b["controls"])
    np.testing.assert_allclose(a["states"], b["states"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["logp"], b["logp"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(a["score"], b["score"], rtol=0, atol=1e-12)


def test_compiled_tree_is_the_numpy_tree_over_consecutive_cycles():
    # Walkers coming down the corridor and one standing at the wall: three cycles, each seeded with
    # the previous branch, the robot moved along what the last one chose.
    peds = [(2.5, 0.3), (3.5, -0.6), (5.0, 0.0), (4.0, 1.1), (6.5, -0.9)]
    vels = [(-0.9, 0.0), (-1.1, 0.1), (-1.0, -0.1), (0.0, 0.0), (-0.8, 0.2)]
    compiled, reference = RiskRRTPolicy(), RiskRRTPolicy()
    compiled.reset(robot=UNICYCLE, seed=7)
    reference.reset(robot=UNICYCLE, seed=7)
    # A previous branch to replay from the root: three straight edges at 0.8 m/s.
    straight = np.array([[0.8, 0.0], [0.8, 0.0], [0.8, 0.0]])
    compiled._previous, reference._previous = straight.copy(), straight.copy()
    x = y = theta = 0.0
    for cycle in range(3):
        t = 0.1 * cycle
        obs = _corridor_obs(np.asarray(peds) + t * np.asarray(vels), vels, x=x, y=y, theta=theta, t=t)
        ours, theirs = compiled.grow(obs), reference._grow_numpy(obs)
        if cycle == 0:  # the replayed branch comes first, node after node
            np.testing.assert_array_equal(ours["controls"][1:4], straight)
            np.testing.assert_array_equal(ours["parents"][1:4], [0, 1, 2])
        _same_tree(ours, theirs)
        assert len(ours["states"]) > 50  # in a 3 m corridor most of the 1000 attempts aim into the walls
        assert compiled._rng.bit_generator.state == reference._rng.bit_generator.state  # the same draws consumed
        assert (obs.static_map.distance(ours["states"][:, :2]) > UNICYCLE.radius).all()  # no node in a wall
        assert ours["logp"].min() < -1e-3  # some nodes near the walkers carry risk
        traj = compiled.act(obs)
        reference = copy.deepcopy(compiled)  # act grew another tree: both continue from its state
        x, y, theta = traj.xy[1, 0], traj.xy[1, 1], traj.theta[1]


def test_act_is_the_same_with_and_without_numba(monkeypatch):
    obs = _corridor_obs([(2.0, 0.2), (3.0, -0.4)], [(-1.0, 0.0), (-0.6, 0.0)])
    compiled = RiskRRTPolicy(RiskRRTConfig(nodes=120))
    compiled.reset(robot=UNICYCLE, seed=2)
    fallback = copy.deepcopy(compiled)
    first = compiled.act(obs)
    monkeypatch.setattr(kernels, "HAVE_NUMBA", False)
    second = fallback.act(obs)
    np.testing.assert_allclose(first.xy, second.xy, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(first.v, second.v)
