"""Risk-RRT (Fulgenzi, Spalanzani, Laugier and Tay, "Risk based motion planning and navigation in
uncertain dynamic environment", INRIA research report 2010; Fulgenzi et al. ICRA 2009).

A partial motion planner: each control cycle a rapidly-exploring random tree is grown in
(position, time) from the robot's state for a fixed node budget, with kinematically feasible edges
(constant (v, omega) arcs of ``edge_time`` s). Each node n at time t_n carries the risk of
collision with every predicted pedestrian. Pedestrians are predicted as isotropic Gaussians around
their constant-velocity motion with a spread growing in time, sigma(t) = sigma_0 + g t, so the
probability that pedestrian i is within the collision distance d_c of the node is exactly

    P_i(n) = F_ncx2( d_c^2 / sigma^2 ; k = 2, lambda = |x_n - mu_i(t_n)|^2 / sigma^2 )

(the non-central chi-square distribution of the scaled squared distance), evaluated as the
radial integral P = int_0^{d_c} (rho / sigma^2) exp(-(rho^2 + d^2) / (2 sigma^2)) I_0(rho d / sigma^2) drho
(d the distance of node and mean) by 24-point Gauss-Legendre quadrature, which is exact to
about 1e-6 here and some hundred times faster than scipy's ncx2.cdf. The node's risk is
r(n) = 1 - prod_i (1 - P_i(n)), and a path's probability of success is the product of (1 - r)
along it. The executed partial path is the branch to the node maximising

    score(n) = w_risk * log P_success(n) - |x_n - goal| - w_length * length(n),

i.e. the trade-off between progress toward the goal and risk of the original paper.

The tree of a cycle is grown by one compiled call (:mod:`mipcli.baselines._risk_rrt_kernels`,
numba) over preallocated arrays; :meth:`RiskRRTPolicy._grow_numpy` is the same loop in numpy, the
reference it is tested against and the path taken without numba. Both give the same tree for a
seed (about 15x apart in CPU time).

Simplifications (docs/baselines.md): the tree is regrown every cycle (seeded by the previously
chosen branch) instead of being pruned and re-weighted in place, and pedestrian prediction is the
Gaussian constant-velocity model instead of learnt Gaussian-process motion patterns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import i0e

from mipcli.baselines import _risk_rrt_kernels as _kernels
from mipcli.types import Observation, Trajectory


@dataclass(frozen=True, kw_only=True)
class RiskRRTConfig:
    """Parameters of Risk-RRT (TOML table ``[policy.risk-rrt]``)."""

    nodes: int = 250
    edge_time: float = 0.5  # s per edge
    max_depth_time: float = 4.0  # s, nodes beyond this are not extended
    goal_bias: float = 0.2
    sample_radius: float = 6.0  # m around the robot-goal segment
    sigma0: float = 0.15  # m
    sigma_growth: float = 0.3  # m/s
    risk_weight: float = 1.0  # m per unit of log-probability
    length_weight: float = 0.1
    speeds: tuple[float, ...] = (0.4, 0.8, 1.2)  # m/s, capped by the robot's max speed
    yaw_rates: int = 7  # evenly spaced in [-max, max]
    dt: float = 0.1  # s, output sampling


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(24)


def disc_probability(distance: np.ndarray, sigma: float, radius: float) -> np.ndarray:
    """P(|X - c| < radius) for X ~ N(mu, sigma^2 I_2) with |mu - c| = ``distance`` (any shape)."""
    d = np.asarray(distance, dtype=float)[..., None]
    rho = 0.5 * radius * (_GL_NODES + 1.0)
    # i0e(x) = exp(-x) I0(x) keeps the Bessel term finite: exp(-(rho - d)^2 / 2s^2) i0e(rho d / s^2).
    f = rho / sigma**2 * np.exp(-((rho - d) ** 2) / (2 * sigma**2)) * i0e(rho * d / sigma**2)
    return np.clip(0.5 * radius * (f * _GL_WEIGHTS).sum(axis=-1), 0.0, 1.0)


class RiskRRTPolicy:
    name = "risk-rrt"

    def __init__(self, config: RiskRRTConfig | None = None):
        self.config = config or RiskRRTConfig()
        self._rng = np.random.default_rng(0)
        self._previous: np.ndarray | None = None  # controls (k, 2) of the last chosen branch

    def reset(self, *, robot, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._previous = None

    # -- pieces ---------------------------------------------------------------------------------
    def _controls(self, obs: Observation) -> np.ndarray:
        robot = obs.robot_model
        speeds = np.unique(np.minimum(np.asarray(self.config.speeds), robot.max_speed))
        if robot.kinematics == "ackermann":
            steer = np.linspace(-robot.max_steer, robot.max_steer, self.config.yaw_rates)
            vv, ss = np.meshgrid(speeds, steer, indexing="ij")
            return np.stack([vv.ravel(), vv.ravel() * np.tan(ss.ravel()) / robot.wheelbase], axis=1)
        w = np.linspace(-robot.max_yaw_rate, robot.max_yaw_rate, self.config.yaw_rates)
        vv, ww = np.meshgrid(speeds, w, indexing="ij")
        return np.stack([vv.ravel(), ww.ravel()], axis=1)

    @staticmethod
    def _arc(state: np.ndarray, control: np.ndarray, times: np.ndarray) -> np.ndarray:
        """States (T, 3) x, y, theta along constant (v, omega) from ``state`` at relative ``times``."""
        x, y, th = state
        v, w = control
        if abs(w) < 1e-6:
            return np.stack([x + v * np.cos(th) * times, y + v * np.sin(th) * times, np.full_like(times, th)], axis=1)
        th_t = th + w * times
        return np.stack([x + v / w * (np.sin(th_t) - np.sin(th)), y - v / w * (np.cos(th_t) - np.cos(th)), th_t], axis=1)

    @staticmethod
    def _place(local: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Arcs computed from the origin (..., 3), moved to start at ``state`` (x, y, theta)."""
        c, s = np.cos(state[2]), np.sin(state[2])
        out = np.empty_like(local)
        out[..., 0] = state[0] + c * local[..., 0] - s * local[..., 1]
        out[..., 1] = state[1] + s * local[..., 0] + c * local[..., 1]
        out[..., 2] = state[2] + local[..., 2]
        return out

    def node_risk(self, obs: Observation, xy: np.ndarray, t: float) -> float:
        """r(n) = 1 - prod_i (1 - P_i(n)) at position ``xy`` and relative time ``t`` s."""
        crowd = obs.crowd
        if not len(crowd):
            return 0.0
        cfg = self.config
        sigma = cfg.sigma0 + cfg.sigma_growth * t
        mu = crowd.positions + crowd.velocities * t
        d_c = obs.robot_model.radius + crowd.radius + obs.robot_model.safety_margin
        d = np.linalg.norm(mu - xy, axis=1)
        p = disc_probability(d, sigma, d_c)
        return float(1.0 - np.prod(1.0 - p))

    # -- the planner ----------------------------------------------------------------------------
    def grow(self, obs: Observation) -> dict[str, np.ndarray]:
        """This cycle's tree: ``states`` (n, 3), ``times``, ``parents`` (-1 at the root), ``logp``
        (log P_success), ``score`` and ``controls`` (n, 2) of the edge into each node. Compiled
        (:func:`mipcli.baselines._risk_rrt_kernels.grow_tree`) where numba is present, else
        :meth:`_grow_numpy`; both consume the generator alike."""
        if not _kernels.HAVE_NUMBA:
            return self._grow_numpy(obs)
        cfg = self.config
        controls = self._controls(obs)
        root = np.array([obs.robot.x, obs.robot.y, obs.robot.theta])
        edge_t = np.linspace(cfg.dt, cfg.edge_time, int(round(cfg.edge_time / cfg.dt)))
        goal = np.asarray(obs.goal, dtype=float)[:2]
        local_ends = np.stack([self._arc(np.zeros(3), c, edge_t)[-1] for c in controls])  # (C, 3)
        previous = np.zeros((0, 2)) if self._previous is None else np.ascontiguousarray(self._previous, dtype=float)
        size = max(cfg.nodes, 1 + len(previous))
        states, times, parents = np.zeros((size, 3)), np.zeros(size), np.full(size, -1, dtype=np.int64)
        logp, length, ctrl = np.zeros(size), np.zeros(size), np.zeros((size, 2))
        states[0] = root
        lo = np.minimum(root[:2], goal) - cfg.sample_radius
        hi = np.maximum(root[:2], goal) + cfg.sample_radius
        # At most 4 nodes attempts of 3 doubles each; the generator then advances by those used only.
        before = self._rng.bit_generator.state
        draws = self._rng.random(12 * cfg.nodes)
        crowd = obs.crowd
        d_c = obs.robot_model.radius + crowd.radius + obs.robot_model.safety_margin
        smap = obs.static_map
        sdf = np.ascontiguousarray(smap.sdf, dtype=float) if smap is not None else np.zeros((1, 1))
        origin = np.asarray(smap.origin if smap is not None else (0.0, 0.0), dtype=float)
        n, used = _kernels.grow_tree(
            root, goal, np.ascontiguousarray(controls, dtype=float), local_ends, previous, edge_t, float(cfg.edge_time),
            float(cfg.max_depth_time), int(cfg.nodes), float(cfg.goal_bias), lo, hi, draws,
            np.ascontiguousarray(crowd.positions, dtype=float), np.ascontiguousarray(crowd.velocities, dtype=float),
            float(d_c), float(cfg.sigma0), float(cfg.sigma_growth), _GL_NODES, _GL_WEIGHTS, smap is not None, sdf, origin,
            float(smap.resolution) if smap is not None else 1.0, bool(smap.outside_occupied) if smap is not None else False,
            float(obs.robot_model.radius), states, times, parents, logp, length, ctrl)
        self._rng.bit_generator.state = before
        self._rng.random(used)
        S = states[:n]
        score = cfg.risk_weight * logp[:n] - np.linalg.norm(S[:, :2] - goal, axis=1) - cfg.length_weight * length[:n]
        return {"states": S, "times": times[:n], "parents": parents[:n], "logp": logp[:n], "score": score,
                "controls": ctrl[:n]}

    def _grow_numpy(self, obs: Observation) -> dict[str, np.ndarray]:
        """:meth:`grow` in numpy, one node at a time (the reference of the compiled kernel)."""
        cfg = self.config
        controls = self._controls(obs)
        root = np.array([obs.robot.x, obs.robot.y, obs.robot.theta])
        states, times, parents, logp, length, ctrl = [root], [0.0], [-1], [0.0], [0.0], [np.zeros(2)]
        edge_t = np.linspace(cfg.dt, cfg.edge_time, int(round(cfg.edge_time / cfg.dt)))
        goal = np.asarray(obs.goal, dtype=float)[:2]
        # Every arc is a rigid motion of the same arc from the origin: compute those once.
        local_arcs = np.stack([self._arc(np.zeros(3), c, edge_t) for c in controls])  # (C, T, 3)

        def extend(parent: int, control: np.ndarray) -> bool:
            arc = self._arc(states[parent], control, edge_t)
            if obs.static_map is not None and (obs.static_map.distance(arc[:, :2]) <= obs.robot_model.radius).any():
                return False
            t_new = times[parent] + cfg.edge_time
            risk = self.node_risk(obs, arc[-1, :2], t_new)
            if risk >= 1.0 - 1e-12:
                return False
            states.append(arc[-1])
            times.append(t_new)
            parents.append(parent)
            logp.append(logp[parent] + np.log1p(-risk))
            length.append(length[parent] + control[0] * cfg.edge_time)
            ctrl.append(control)
            return True

        # Seed with the previous branch, shifted by one cycle, so a good plan is not lost.
        if self._previous is not None:
            node = 0
            for control in self._previous:
                if times[node] + cfg.edge_time > cfg.max_depth_time or not extend(node, control):
                    break
                node = len(states) - 1
        lo = np.minimum(root[:2], goal) - cfg.sample_radius
        hi = np.maximum(root[:2], goal) + cfg.sample_radius
        used: set[tuple[int, int]] = set()  # (parent, control): the same arc twice adds nothing
        attempts = 0
        while len(states) < cfg.nodes and attempts < 4 * cfg.nodes:
            attempts += 1
            target = goal if self._rng.random() < cfg.goal_bias else self._rng.uniform(lo, hi)
            S = np.asarray(states)
            open_ = np.asarray(times) + cfg.edge_time <= cfg.max_depth_time + 1e-9
            if not open_.any():
                break
            d = np.where(open_, np.linalg.norm(S[:, :2] - target, axis=1), np.inf)
            parent = int(np.argmin(d))
            # Of the feasible arcs from the nearest node, the one ending closest to the sample.
            ends = self._place(local_arcs[:, -1], S[parent])[:, :2]
            for k in np.argsort(np.linalg.norm(ends - target, axis=1), kind="stable"):
                if (parent, int(k)) in used:
                    continue
                used.add((parent, int(k)))
                if extend(parent, controls[k]):
                    break
        S = np.asarray(states)
        score = cfg.risk_weight * np.asarray(logp) - np.linalg.norm(S[:, :2] - goal, axis=1) - cfg.length_weight * np.asarray(length)
        return {
            "states": S,
            "times": np.asarray(times),
            "parents": np.asarray(parents),
            "logp": np.asarray(logp),
            "score": score,
            "controls": np.asarray(ctrl),
        }

    def act(self, obs: Observation) -> Trajectory:
        cfg = self.config
        tree = self.grow(obs)
        best = int(np.argmax(tree["score"]))
        branch = []
        node = best
        while node > 0:
            branch.append(node)
            node = int(tree["parents"][node])
        branch.reverse()
        self._previous = tree["controls"][branch][1:] if len(branch) > 1 else None
        pts, th, v = [np.array([obs.robot.x, obs.robot.y])], [obs.robot.theta], [obs.robot.v]
        edge_t = np.linspace(cfg.dt, cfg.edge_time, int(round(cfg.edge_time / cfg.dt)))
        state = np.array([obs.robot.x, obs.robot.y, obs.robot.theta])
        for node in branch:
            arc = self._arc(state, tree["controls"][node], edge_t)
            pts.extend(arc[:, :2])
            th.extend(arc[:, 2])
            v.extend([tree["controls"][node][0]] * len(arc))
            state = arc[-1]
        if not branch:  # nothing safe to grow: stop where we are
            pts.append(pts[0])
            th.append(th[0])
            v.append(0.0)
        n = len(pts)
        return Trajectory(t=obs.time + np.arange(n) * cfg.dt, xy=np.asarray(pts), theta=np.asarray(th), v=np.asarray(v))
