"""Sampling the temporal pedestrian flow-influence field, and the flow likelihood h.

The flow prediction (``mipcli.flow``) answers ``query(xy, t) -> (rho, v)`` and
``query_with_gradient(xy, t) -> (rho, v, grad_rho, jac_v)`` with ``jac_v[..., a, b] = d v_a / d x_b``;
``t`` is a float or an array broadcastable to ``xy[..., 0]``; time is clipped to its horizon (the
last field holds beyond it) and rho = 0 outside its grid. Any object with these two methods will do.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Protocol, runtime_checkable

import numpy as np

try:  # the flow likelihood's per-point arithmetic is compiled where numba is installed
    import numba as _numba
except ImportError:  # pragma: no cover - numba is a core dependency
    _numba = None


@runtime_checkable
class FlowField(Protocol):
    def query(self, xy: np.ndarray, t) -> tuple[np.ndarray, np.ndarray]: ...

    def query_with_gradient(
        self, xy: np.ndarray, t
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...


def sample_flow(
    flow: FlowField | None, xy: np.ndarray, t: np.ndarray, *, gradient: bool = False
) -> tuple[np.ndarray, ...]:
    """rho (...), v (..., 2) [, grad_rho (..., 2), jac_v (..., 2, 2)] at points ``xy`` (..., 2)
    and times ``t`` (of the shape of ``xy[..., 0]``). ``flow=None`` is the empty crowd (rho = 0)."""
    xy = np.asarray(xy, dtype=float)
    shape = xy.shape[:-1]
    t = np.broadcast_to(np.asarray(t, dtype=float), shape)
    if flow is None:
        out = [np.zeros(shape), np.zeros(shape + (2,))]
        if gradient:
            out += [np.zeros(shape + (2,)), np.zeros(shape + (2, 2))]
        return tuple(out)
    ask = flow.query_with_gradient if gradient else flow.query
    return tuple(np.asarray(a, dtype=float) for a in ask(xy, t))


def envelope_rule(radius: float, points: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature over the robot's disc: offsets (K, 2) m and weights (K,) m^2 summing to its area.

    K = 7 is Radon's rule (centre weight 1/4, six points at radius r sqrt(2/3) weight 1/8 each,
    exact for polynomials of degree 3); K = 1 is the centre alone.
    """
    area = np.pi * radius * radius
    if points == 1:
        return np.zeros((1, 2)), np.array([area])
    ang = np.arange(6) * (np.pi / 3.0)
    ring = radius * np.sqrt(2.0 / 3.0) * np.column_stack([np.cos(ang), np.sin(ang)])
    offsets = np.vstack([[0.0, 0.0], ring])
    weights = area * np.array([0.25] + [0.125] * 6)
    return offsets, weights


def hermite_basis(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite coefficients at fractions ``tau`` (S,) of a step.

    Position p(tau) = A[:, 0] p0 + A[:, 1] dt v0 + A[:, 2] p1 + A[:, 3] dt v1 and velocity
    v(tau) = (B[:, 0] p0 + B[:, 1] dt v0 + B[:, 2] p1 + B[:, 3] dt v1) / dt. This is the posterior
    mean of the constant-velocity (white-noise-on-acceleration) GP between two support states.
    """
    s = np.asarray(tau, dtype=float)
    s2, s3 = s * s, s * s * s
    a = np.stack([2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2], axis=-1)
    b = np.stack([6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s], axis=-1)
    return a, b


def interpolate(states: np.ndarray, dt, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities (B, N, S, 2) inside each of the N steps of ``states`` (B, N+1, 4);
    ``dt`` a float or one step per path (B,); ``tau`` (S,) fractions of the step."""
    return _interpolate(states, dt, *hermite_basis(tau))


def _interpolate(states: np.ndarray, dt, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dt = np.broadcast_to(np.asarray(dt, dtype=float), states.shape[:1])[:, None, None, None]
    # Per step the four Hermite inputs [p0, dt v0, p1, dt v1] as rows: (B, N, 4, 2).
    support = np.stack([states[:, :-1, :2], states[:, :-1, 2:], states[:, 1:, :2], states[:, 1:, 2:]], axis=2)
    support[:, :, 1::2] *= dt
    return a @ support, (b @ support) / dt


@lru_cache(maxsize=16)
def _step_basis(time_samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    tau = (np.arange(time_samples) + 0.5) / time_samples
    a, b = hermite_basis(tau)
    for arr in (tau, a, b):
        arr.setflags(write=False)
    return tau, a, b


def flow_influence(
    *,
    flow: FlowField | None,
    states: np.ndarray,
    t0,
    dt,
    robot_radius: float,
    time_samples: int,
    envelope_points: int,
    speed_epsilon: float,
    jacobian: bool = False,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Flow likelihood h of every step of B paths (eq. "flow_disturbance" of the paper).

    h_i = int_{t_{i-1}}^{t_i} int_{disc(p(t), r)} rho_0(x, t) phi(xi_v(t) - v_0(x, t)) dx dt,
    phi(u) = sqrt(|u|^2 + eps^2) - eps, by the midpoint rule with ``time_samples`` points per step
    (p, xi_v from the GP interpolation) and the disc rule of :func:`envelope_rule`. Units: persons
    m (persons/m^2 * m/s * m^2 * s). ``states`` (B, N+1, 4) [x, y, vx, vy] at t0 + i dt; ``t0`` and
    ``dt`` floats or one per path (B,).

    Returns h (B, N) and, with ``jacobian``, dh/d(x_{i-1}, x_i) (B, N, 8).
    """
    states = np.asarray(states, dtype=float)
    n_paths, n_wp = states.shape[:2]
    n_steps = n_wp - 1
    tau, a, b = _step_basis(time_samples)
    dt = np.broadcast_to(np.asarray(dt, dtype=float), (n_paths,))
    t0 = np.broadcast_to(np.asarray(t0, dtype=float), (n_paths,))
    pos, vel = _interpolate(states, dt, a, b)  # (B, N, S, 2)
    offsets, weights = envelope_rule(robot_radius, envelope_points)
    pts = pos[..., None, :] + offsets  # (B, N, S, K, 2)
    frac = np.arange(n_steps)[:, None] + tau[None, :]  # (N, S)
    times = t0[:, None, None] + frac[None] * dt[:, None, None]  # (B, N, S)
    tt = np.broadcast_to(times[..., None], pts.shape[:-1])
    res = sample_flow(flow, pts, tt, gradient=jacobian)
    rho, v0 = res[0], res[1]
    scale = dt / time_samples  # (B,)
    h = np.empty((n_paths, n_steps))
    jac = np.empty((n_paths, n_steps, 8) if jacobian else (0, 0, 8))
    grad_rho, jac_v = (res[2], res[3]) if jacobian else (np.empty((0,) * 4 + (2,)), np.empty((0,) * 4 + (2, 2)))
    # One compiled pass: at these sizes (16 paths x 40 steps x 2 points) numpy's dozen temporaries
    # cost more than the arithmetic; same operations in the same order as the formula below.
    _influence_kernel(np.ascontiguousarray(vel), np.ascontiguousarray(rho), np.ascontiguousarray(v0),
                      np.ascontiguousarray(grad_rho), np.ascontiguousarray(jac_v), weights, scale,
                      float(speed_epsilon), float(speed_epsilon) ** 2, a, b, dt, jacobian, h, jac)
    return h, (jac if jacobian else None)


def _influence_py(vel, rho, v0, grad_rho, jac_v, weights, scale, eps, eps2, a, b, dt, jacobian, h, jac):
    """h and its Jacobian from the flow samples (flow_influence), per path p, step n, point s, k:

    du = v(tau_s) - v0, phi = sqrt(|du|^2 + eps^2) - eps, h_pn = scale_p sum_s sum_k w_k rho phi;
    dh/dp(tau_s) = scale_p sum_k w_k (grad_rho phi - rho jac_v^T du / root),
    dh/dv(tau_s) = scale_p sum_k w_k rho du / root; p(tau), v(tau) linear in [p0, dt v0, p1, dt v1]
    (columns of a, and of b / dt), so dh/d(x_{n-1}, x_n) (8,) = [p0, v0, p1, v1] of sum_s."""
    n_paths, n_steps, n_s, n_k = rho.shape
    jp = np.zeros((4, 2))
    jv = np.zeros((4, 2))
    dp = np.zeros(2)
    dv = np.zeros(2)
    for p in range(n_paths):
        sc = scale[p]
        d = dt[p]
        for n in range(n_steps):
            total = 0.0
            jp[:] = 0.0
            jv[:] = 0.0
            for s in range(n_s):
                acc = 0.0
                dp[:] = 0.0
                dv[:] = 0.0
                for k in range(n_k):
                    du0 = vel[p, n, s, 0] - v0[p, n, s, k, 0]
                    du1 = vel[p, n, s, 1] - v0[p, n, s, k, 1]
                    root = np.sqrt(du0 * du0 + du1 * du1 + eps2)
                    phi = root - eps
                    r = rho[p, n, s, k]
                    acc += (r * phi) * weights[k]
                    if jacobian:
                        g0 = du0 / root
                        g1 = du1 / root
                        for c in range(2):
                            jt = jac_v[p, n, s, k, 0, c] * g0 + jac_v[p, n, s, k, 1, c] * g1
                            dp[c] += (grad_rho[p, n, s, k, c] * phi - r * jt) * weights[k]
                        dv[0] += (r * g0) * weights[k]
                        dv[1] += (r * g1) * weights[k]
                total += acc
                if jacobian:
                    for c in range(2):
                        xp = dp[c] * sc
                        xv = dv[c] * sc
                        for q in range(4):
                            jp[q, c] += a[s, q] * xp
                            jv[q, c] += b[s, q] * xv
            h[p, n] = sc * total
            if jacobian:
                for c in range(2):
                    jac[p, n, c] = jp[0, c] + jv[0, c] / d  # p0
                    jac[p, n, 2 + c] = jp[1, c] * d + jv[1, c]  # v0 (its column carries dt)
                    jac[p, n, 4 + c] = jp[2, c] + jv[2, c] / d  # p1
                    jac[p, n, 6 + c] = jp[3, c] * d + jv[3, c]  # v1


_influence_kernel = _numba.njit(cache=True)(_influence_py) if _numba is not None else _influence_py
