"""FDP back end: GP prior, flow likelihood, obstacle hinge, and the banded Levenberg-Marquardt solver."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import least_squares

from mipcli.geometry import StaticMap
from mipcli.planning.fdp import FDPConfig, MapProblem, envelope_rule, flow_influence, prior_matrices, solve_map
from mipcli.planning.fdp.analytic import BlobFlow, LaneFlow, SumFlow
from mipcli.planning.fdp.field import interpolate
from mipcli.planning.fdp.gp import _whitener, free_mask, linearise, residual_vector

R = 0.39


def test_prior_matrices_and_whitener():
    phi, q = prior_matrices(0.5, 2.0)
    np.testing.assert_allclose(phi, [[1, 0, 0.5, 0], [0, 1, 0, 0.5], [0, 0, 1, 0], [0, 0, 0, 1]])
    np.testing.assert_allclose(q[0, 0], 2.0 * 0.125 / 3)
    np.testing.assert_allclose(q[0, 2], 2.0 * 0.25 / 2)
    np.testing.assert_allclose(q[2, 2], 2.0 * 0.5)
    _, w = _whitener(np.array([0.5, 0.1]), 2.0)
    for k, d in enumerate((0.5, 0.1)):
        np.testing.assert_allclose(w[k].T @ w[k], np.linalg.inv(prior_matrices(d, 2.0)[1]), rtol=1e-10)


def test_envelope_rule_integrates_the_disc():
    off, w = envelope_rule(0.4, 7)
    assert w.sum() == pytest.approx(np.pi * 0.16)
    # Exact for |x|^2 and |x|^4 over the disc (degree <= 4 radial moments).
    r2 = (off**2).sum(1)
    assert (w * r2).sum() == pytest.approx(np.pi * 0.4**4 / 2)
    assert (w * r2**2).sum() == pytest.approx(np.pi * 0.4**6 / 3)


def test_interpolation_is_the_cubic_through_the_support_states():
    # A cubic p(t) = t^3 - t is reproduced exactly from its values and slopes at 0 and 1.
    f = lambda t: np.stack([t**3 - t, 2 * t], -1)  # noqa: E731
    df = lambda t: np.stack([3 * t**2 - 1, 2 + 0 * t], -1)  # noqa: E731
    ts = np.array([0.0, 1.0])
    states = np.concatenate([f(ts), df(ts)], -1)[None]
    pos, vel = interpolate(states, 1.0, np.array([0.25, 0.5, 0.9]))
    np.testing.assert_allclose(pos[0, 0], f(np.array([0.25, 0.5, 0.9])))
    np.testing.assert_allclose(vel[0, 0], df(np.array([0.25, 0.5, 0.9])))


def test_flow_likelihood_values():
    # Robot standing still in a uniform crowd of density 2 walking at 1 m/s: h = dt * area * 2 * (1 - eps + ...).
    flow = LaneFlow(width=1e6, density=2.0, speed=1.0)
    states = np.zeros((1, 3, 4))
    h, _ = flow_influence(flow=flow, states=states, t0=0.0, dt=0.5, robot_radius=R, time_samples=2,
                          envelope_points=7, speed_epsilon=1e-9)
    np.testing.assert_allclose(h, 0.5 * np.pi * R**2 * 2.0 * 1.0, rtol=1e-6)
    # Moving with the flow: no disturbance; against it: twice the relative speed.
    states[..., 2] = 1.0
    states[0, :, 0] = [0.0, 0.5, 1.0]
    h, _ = flow_influence(flow=flow, states=states, t0=0.0, dt=0.5, robot_radius=R, time_samples=2,
                          envelope_points=7, speed_epsilon=1e-9)
    np.testing.assert_allclose(h, 0.0, atol=1e-8)
    states[..., 2] = -1.0
    states[0, :, 0] = [0.0, -0.5, -1.0]
    h, _ = flow_influence(flow=flow, states=states, t0=0.0, dt=0.5, robot_radius=R, time_samples=2,
                          envelope_points=7, speed_epsilon=1e-9)
    np.testing.assert_allclose(h, 0.5 * np.pi * R**2 * 2.0 * 2.0, rtol=1e-6)
    # Outside the field (rho = 0) there is nothing to disturb.
    assert flow_influence(flow=None, states=states, t0=0.0, dt=0.5, robot_radius=R, time_samples=1,
                          envelope_points=1, speed_epsilon=0.05)[0].sum() == 0.0


def _problem(flow, smap, cfg, n=8, start=(0.0, 0.2, 1.0, 0.0), goal=(8.0, 0.0)):
    dt = 1.0
    return MapProblem(
        start=np.array([start], dtype=float), goal=np.array([goal], dtype=float), t0=np.array([1.0]),
        dt=np.array([dt]), n_steps=n, flow=flow, static_map=smap, robot_radius=R, config=cfg,
    )


def _straight(problem, wiggle=0.0):
    n = problem.n_steps
    s = np.linspace(0, 1, n + 1)
    a, b = problem.start[0, :2], problem.goal[0]
    x = np.zeros((1, n + 1, 4))
    x[0, :, :2] = a + (b - a) * s[:, None]
    x[0, :, 1] += wiggle * np.sin(np.pi * s)
    x[0, :, 2:] = (b - a) / (n * problem.dt[0])
    x[0, 0] = problem.start[0]
    return x


FLOW = SumFlow(
    (
        BlobFlow(center=(4.0, -3.0), velocity=(0.0, 0.6), sigma=1.2, people=8.0),
        LaneFlow(point=(0.0, 1.5), direction=(-1.0, 0.2), width=0.7, density=1.5, speed=1.2),
    )
)


def test_jacobian_matches_finite_differences():
    # A wall filling y > 0.5 across the map: its distance field is linear below it, so the map's
    # bilinear interpolant and its central-difference gradient are exact and comparable to FD.
    smap = StaticMap.from_polygons([np.array([[-5.0, 0.5], [15.0, 0.5], [15.0, 6.0], [-5.0, 6.0]])],
                                   bounds=(-2, -4, 10, 4), resolution=0.05)
    cfg = FDPConfig()
    prob = _problem(FLOW, smap, cfg)
    x = _straight(prob, wiggle=0.3)
    x[0, 2:5, 2] = 1.4  # above the speed limit at a few waypoints
    r, jac, _ = linearise(prob, x, np.array([0]))
    assert (r[0, :, 5:-1] > 0).any()  # the obstacle hinge is active somewhere
    assert (r[0, :, -1] > 0).any()  # and the speed hinge
    eps = 1e-6
    for step in (1, 3, 5):
        for col in range(8):
            state, comp = (step if col < 4 else step + 1), col % 4
            xp, xm = x.copy(), x.copy()
            xp[0, state, comp] += eps
            xm[0, state, comp] -= eps
            rp, _, _ = linearise(prob, xp, np.array([0]), jacobian=False)
            rm, _, _ = linearise(prob, xm, np.array([0]), jacobian=False)
            num = (rp[0, step] - rm[0, step]) / (2 * eps)
            np.testing.assert_allclose(jac[0, step, :, col], num, rtol=1e-5, atol=1e-5)


def test_no_flow_no_walls_gives_the_constant_velocity_line():
    cfg = FDPConfig()
    prob = _problem(None, None, cfg, start=(0.0, 0.0, 1.0, 0.0), goal=(8.0, 0.0))
    sol = solve_map(prob, _straight(prob, wiggle=0.8))
    expected = _straight(prob)
    np.testing.assert_allclose(sol.states, expected, atol=1e-6)
    assert sol.cost[0] == pytest.approx(0.0, abs=1e-10)
    assert sol.fdp[0] == 0.0 and sol.converged[0]


def test_solver_reaches_the_least_squares_optimum():
    # The flow residual (an integral of rho |dv|) makes convergence slow near the optimum; both
    # solvers need a few hundred evaluations to agree to 1e-6.
    cfg = FDPConfig(max_iterations=500, tolerance=1e-14)
    prob = _problem(FLOW, None, cfg, n=6)
    init = _straight(prob, wiggle=0.2)
    sol = solve_map(prob, init)
    mask = free_mask(prob.n_steps)
    ref = least_squares(lambda z: residual_vector(prob, z, init[0]), init[0].reshape(-1)[mask], method="trf",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12)
    assert sol.cost[0] == pytest.approx(ref.cost, rel=1e-6)
    got = sol.states[0].reshape(-1)[mask]
    np.testing.assert_allclose(got, ref.x, atol=2e-3)
    # The flow term moved the path: the optimum disturbs less than the straight line.
    h0, _ = flow_influence(flow=FLOW, states=_straight(prob), t0=1.0, dt=1.0, robot_radius=R, time_samples=2,
                           envelope_points=7, speed_epsilon=cfg.speed_epsilon)
    assert sol.fdp[0] < 0.8 * h0.sum()


def test_obstacle_factor_keeps_the_path_out_of_a_wall():
    # A wall just above the straight line, and a counterflow lane just below it pushing the path
    # up: without the hinge the optimum runs into the wall.
    smap = StaticMap.from_polygons([np.array([[2.0, 0.25], [6.0, 0.25], [6.0, 3.0], [2.0, 3.0]])],
                                   bounds=(-2, -5, 10, 5), resolution=0.05)
    lane = LaneFlow(point=(0.0, -0.9), direction=(-1.0, 0.0), width=0.6, density=2.0, speed=1.0)
    prob = _problem(lane, smap, FDPConfig(), start=(0.0, 0.0, 1.0, 0.0), goal=(8.0, 0.0))
    init = _straight(prob)
    taus = np.linspace(0, 1, 21)

    def clearance(states):
        pos, _ = interpolate(states, 1.0, taus)
        return float((smap.distance(pos) - R).min())

    assert clearance(init) < 0.0
    sol = solve_map(prob, init)
    assert clearance(sol.states) > 0.0
    off = solve_map(dataclasses.replace(prob, config=FDPConfig(sigma_obstacle=1e9)), init)
    assert clearance(off.states) < -0.1
    # The hinge costs little disturbance: the path still leaves the lane, by less.
    assert sol.fdp[0] >= off.fdp[0]


def test_batched_problems_are_solved_independently():
    cfg = FDPConfig()
    single = [_problem(FLOW, None, cfg, start=s) for s in ((0.0, 0.2, 1.0, 0.0), (0.0, -1.0, 0.5, 0.5))]
    sols = [solve_map(p, _straight(p, 0.1)) for p in single]
    both = MapProblem(
        start=np.vstack([p.start for p in single]), goal=np.vstack([p.goal for p in single]),
        t0=np.array([1.0, 1.0]), dt=np.array([1.0, 1.0]), n_steps=8, flow=FLOW, static_map=None,
        robot_radius=R, config=cfg,
    )
    joint = solve_map(both, np.vstack([_straight(p, 0.1) for p in single]))
    for k in range(2):
        np.testing.assert_allclose(joint.states[k], sols[k].states[0], atol=1e-12)
        assert joint.iterations[k] == sols[k].iterations[0]


def test_speed_limit_factor_caps_the_path_speed():
    # A fast stream (2 m/s) along the way: matching it would disturb least, but the robot's top
    # speed is 1.2 m/s.
    lane = LaneFlow(point=(0.0, 0.0), direction=(1.0, 0.0), width=3.0, density=1.5, speed=2.0)
    tight = dict(max_iterations=60, tolerance=1e-8)
    prob = _problem(lane, None, FDPConfig(max_speed=1e6, **tight), start=(0.0, 0.0, 1.0, 0.0), goal=(12.0, 0.0))
    fast = solve_map(prob, _straight(prob))
    capped = solve_map(dataclasses.replace(prob, config=FDPConfig(**tight)), _straight(prob))
    top = lambda s: float(np.linalg.norm(s.states[0, :, 2:], axis=1).max())  # noqa: E731
    assert top(fast) > 1.4
    assert top(capped) < 1.2 + 0.1


@pytest.mark.parametrize("points", [1, 7])
def test_compiled_flow_likelihood_matches_the_numpy_formula(points, monkeypatch):
    # h and dh/dx of the compiled per-point pass against the formula written with numpy arrays
    # (phi of the relative speed, the disc rule, the midpoint rule, the Hermite columns), and the
    # compiled pass against the same function run uncompiled.
    from mipcli.planning.fdp import field

    states = np.zeros((2, 6, 4))
    states[:, :, 0] = np.linspace(0.0, 5.0, 6)
    states[1, :, 1] = 0.3 * np.sin(np.arange(6.0))
    states[:, :, 2] = 1.0
    states[1, :, 3] = 0.2
    dt = np.array([0.5, 0.7])
    kw = dict(flow=FLOW, states=states, t0=1.0, dt=dt, robot_radius=R, time_samples=2, envelope_points=points,
              speed_epsilon=0.1, jacobian=True)
    h, jac = flow_influence(**kw)
    tau, a, b = field._step_basis(2)
    pos, vel = field._interpolate(states, dt, a, b)
    off, w = envelope_rule(R, points)
    pts = pos[..., None, :] + off
    times = 1.0 + (np.arange(5)[:, None] + tau)[None] * dt[:, None, None]
    rho, v0, grad, jv = FLOW.query_with_gradient(pts, np.broadcast_to(times[..., None], pts.shape[:-1]))
    du = vel[..., None, :] - v0
    root = np.sqrt((du**2).sum(-1) + 0.01)
    phi = root - 0.1
    scale = (dt / 2)[:, None]
    np.testing.assert_allclose(h, scale * (rho * phi * w).sum(axis=(2, 3)), rtol=1e-12, atol=1e-15)
    g = du / root[..., None]
    dp = ((grad * phi[..., None] - rho[..., None] * np.einsum("bnskac,bnska->bnskc", jv, g)) * w[:, None]).sum(3)
    dv = (rho[..., None] * g * w[:, None]).sum(3)
    jp = np.einsum("sq,bnsc->bnqc", a, dp * scale[..., None, None])
    jvv = np.einsum("sq,bnsc->bnqc", b, dv * scale[..., None, None])
    d = dt[:, None, None]
    want = np.stack([jp[:, :, 0] + jvv[:, :, 0] / d, jp[:, :, 1] * d + jvv[:, :, 1],
                     jp[:, :, 2] + jvv[:, :, 2] / d, jp[:, :, 3] * d + jvv[:, :, 3]], axis=2).reshape(2, 5, 8)
    np.testing.assert_allclose(jac, want, rtol=1e-12, atol=1e-15)
    assert np.abs(jac).max() > 1e-3 and h.min() > 0
    monkeypatch.setattr(field, "_influence_kernel", field._influence_py)
    h2, jac2 = flow_influence(**kw)
    np.testing.assert_array_equal(h, h2)
    np.testing.assert_array_equal(jac, jac2)
