"""IDP: NID sampling, pairwise cost, IBR (PID / TID), groups and the restricted solve, Wasserstein."""

from dataclasses import replace

import numpy as np
import pytest

from mipcli.planning import idp
from mipcli.planning.config import IDPConfig, NIDConfig
from mipcli.planning.nid import NIDSamples, sample_nid
from mipcli.types import Crowd

TIMES = 0.1 * np.arange(1, 41)


def _crowd(pos, vel, aware=None):
    pos = np.asarray(pos, float).reshape(-1, 2)
    return Crowd(ids=np.arange(len(pos)), positions=pos, velocities=np.asarray(vel, float).reshape(-1, 2), aware=aware)


def _nid(crowd, m=16, seed=0):
    return sample_nid(crowd=crowd, times=TIMES, config=NIDConfig(m=m), rng=np.random.default_rng(seed))


def _random_scene(seed, n=12, extent=(8.0, 5.0)):
    rng = np.random.default_rng(seed)
    pos = rng.uniform([-extent[0], -extent[1]], extent, (n, 2))
    vel = rng.normal(0, 0.8, (n, 2))
    return _crowd(pos, vel, aware=rng.random(n) < 0.7)


def _fan(K=12, speed=1.0):
    ang = np.linspace(-1.2, 1.2, K)
    return np.stack([np.outer(speed * TIMES, np.cos(ang)).T, np.outer(speed * TIMES, np.sin(ang)).T], -1)


# --- NID ---------------------------------------------------------------------------------------
def test_nid_mean_is_constant_velocity_and_spread_grows():
    crowd = _crowd([[1.0, 2.0]], [[1.0, 0.5]])
    nid = _nid(crowd, m=64)
    assert nid.samples.shape == (1, 64, 40, 2)
    np.testing.assert_allclose(nid.samples[0, 0], [1.0, 2.0] + np.outer(TIMES, [1.0, 0.5]), atol=1e-12)
    spread = np.linalg.norm(nid.samples[0] - nid.samples[0, :1], axis=-1).std(axis=0)
    assert spread[-1] > 3 * spread[4] > 0


def test_nid_seeded_and_deterministic():
    crowd = _random_scene(1, n=5)
    a, b, c = _nid(crowd, seed=3), _nid(crowd, seed=3), _nid(crowd, seed=4)
    np.testing.assert_array_equal(a.samples, b.samples)
    assert not np.allclose(a.samples[:, 1:], c.samples[:, 1:])


def test_nid_uses_history_when_velocity_unknown():
    hist = np.array([[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [1.0, 1.0, 0.0]])
    crowd = Crowd(ids=[7], positions=[[1.0, 0.0]], velocities=[[np.nan, np.nan]], histories=[hist])
    nid = _nid(crowd)
    np.testing.assert_allclose(nid.velocities[0], [1.0, 0.0])


# --- pairwise cost -----------------------------------------------------------------------------
def _psi_direct(a, b, cfg):
    d = np.linalg.norm(a - b, axis=-1)
    if d.min() > cfg.d_cut:
        return 0.0
    k = np.arange(d.size)
    return cfg.c_ped * np.max(cfg.gamma ** k * np.exp(-cfg.b * (d - cfg.th_peer)))


@pytest.mark.parametrize("use_numba", [True, False])
def test_pairwise_psi_matches_the_formula(use_numba):
    crowd = _crowd([[0, 0], [2.0, 0.3], [6.0, -1.0]], [[1, 0], [-1, 0], [0, 0.2]])
    nid = _nid(crowd, m=6)
    cfg = IDPConfig()
    pairs = np.array([[0, 1], [0, 2], [1, 2]])
    psi = idp.pairwise_psi(nid=nid, pairs=pairs, config=cfg, use_numba=use_numba)
    for p, (i, j) in enumerate(pairs):
        for y in range(6):
            for z in range(6):
                expect = _psi_direct(nid.samples[i, y], nid.samples[j, z], cfg)
                assert psi[p, y, z] == pytest.approx(expect, rel=1e-5, abs=1e-12)


def test_candidate_pairs_never_miss_an_interacting_pair():
    crowd = _random_scene(5, n=15, extent=(12.0, 8.0))
    nid = _nid(crowd)
    cfg = IDPConfig()
    kept = {tuple(p) for p in idp.candidate_pairs(nid, cfg.d_cut)}
    iu, ju = np.triu_indices(15, 1)
    allp = np.stack([iu, ju], 1)
    psi = idp.pairwise_psi(nid=nid, pairs=allp, config=cfg)
    interacting = {tuple(p) for p, v in zip(allp, psi.reshape(len(allp), -1).max(1)) if v > 0}
    assert interacting <= kept
    assert len(kept) < len(allp)  # the bound does skip far pairs


# --- IBR ---------------------------------------------------------------------------------------
def _reference_ibr(nid, cfg, unary, rounds):
    """Plain Gauss-Seidel best response over all pedestrians with dense psi, a fixed number of
    rounds: w_i = exp(-gamma_i) / mean exp(-gamma_i) from the NID prior each round."""
    n, m = nid.n, nid.m
    iu, ju = np.triu_indices(n, 1)
    pairs = np.stack([iu, ju], 1)
    psi = idp.pairwise_psi(nid=nid, pairs=pairs, config=cfg)
    full = np.zeros((n, n, m, m))
    for p, (i, j) in enumerate(pairs):
        full[i, j] = psi[p]
        full[j, i] = psi[p].T
    logw = np.zeros((n, m))
    for _ in range(rounds):
        for i in range(n):
            w = np.exp(logw)
            gam = unary[i] + sum(full[i, j] @ w[j] / m for j in range(n) if j != i)
            new = -gam
            logw[i] = new - np.log(np.mean(np.exp(new - new.max()))) - new.max()
    return logw


def _costs(nid, robot, aware, cfg=None):
    return idp.robot_costs(nid, robot, config=cfg or IDPConfig(), threshold=0.74, aware=aware)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_grouped_solve_equals_dense_reference(seed):
    crowd = _random_scene(seed, n=9)
    nid = _nid(crowd, m=8, seed=seed)
    cfg = IDPConfig(epsilon=0.0, tolerance=0.0, max_rounds=6, precision="float64")
    model = idp.build_peer_model(nid=nid, config=cfg)
    ref = _reference_ibr(nid, cfg, np.zeros((nid.n, nid.m)), 6)
    np.testing.assert_allclose(model.pid_logw, ref, atol=1e-9)
    costs = _costs(nid, _fan(5), crowd.aware, cfg)
    tid = idp.solve_tid(model, robot=costs, restricted=False)
    for k in range(5):
        np.testing.assert_allclose(tid.logw[k], _reference_ibr(nid, cfg, costs[k], 6), atol=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_restricted_solve_matches_full_solve(seed):
    # Two clusters far apart plus random people: several interaction groups.
    rng = np.random.default_rng(100 + seed)
    pos = np.vstack([rng.uniform([-3, -2], [3, 2], (6, 2)), rng.uniform([20, -2], [26, 2], (6, 2)),
                     rng.uniform([-10, 10], [30, 20], (4, 2))])
    crowd = _crowd(pos, rng.normal(0, 0.7, (16, 2)), aware=rng.random(16) < 0.8)
    nid = _nid(crowd, m=12, seed=seed)
    cfg = IDPConfig(precision="float64", tid_solver="full")
    model = idp.build_peer_model(nid=nid, config=cfg)
    assert len(model.groups) >= 3
    costs = _costs(nid, _fan(10, speed=1.2), crowd.aware, cfg)
    restricted = idp.solve_tid(model, robot=costs)
    full = idp.solve_tid(model, robot=costs, restricted=False)
    np.testing.assert_allclose(restricted.logw, full.logw, atol=1e-9)
    w_r, _ = idp.wasserstein(model, restricted)
    w_f, _ = idp.wasserstein(model, full)
    np.testing.assert_allclose(idp.idp_values(w_r), idp.idp_values(w_f), atol=1e-9)
    # the far cluster is never touched by a robot fanning out from the origin
    assert not restricted.touched[:, 6:12].any()


def test_cutoff_changes_idp_by_less_than_a_millimetre():
    crowd = _random_scene(7, n=10)
    nid = _nid(crowd, m=12)
    costs = _costs(nid, _fan(8), crowd.aware)
    out = []
    for d_cut in (3.0, 1e6):
        cfg = IDPConfig(d_cut=d_cut, epsilon=0.0, tolerance=0.0, max_rounds=10, precision="float64",
                        wasserstein="exact")
        model = idp.build_peer_model(nid=nid, config=cfg)
        tid = idp.solve_tid(model, robot=costs, restricted=False)
        out.append(idp.idp_values(idp.wasserstein(model, tid, only_max=False)[0]))
    np.testing.assert_allclose(out[0], out[1], atol=1e-3)


def test_float32_products_match_float64():
    crowd = _random_scene(3, n=12)
    nid = _nid(crowd, m=16)
    costs = _costs(nid, _fan(6), crowd.aware)
    res = []
    for precision in ("float64", "float32"):
        cfg = IDPConfig(precision=precision, wasserstein="exact")
        model = idp.build_peer_model(nid=nid, config=cfg)
        tid = idp.solve_tid(model, robot=costs)
        res.append(idp.idp_values(idp.wasserstein(model, tid, only_max=False)[0]))
    np.testing.assert_allclose(res[0], res[1], atol=2e-3)


def test_indicator_term_unaware_tid_equals_pid_aware_changes_for_cutting():
    # The paper's 0/1 robot term (robot_term = "indicator"): a pedestrian crossing the robot's
    # path from the right, alone, reacts only when aware.
    crowd_unaware = _crowd([[3.0, -3.0]], [[0.0, 1.0]], aware=[False])
    crowd_aware = _crowd([[3.0, -3.0]], [[0.0, 1.0]], aware=[True])
    nid = _nid(crowd_unaware, m=32)
    cfg = IDPConfig(robot_term="indicator")
    model = idp.build_peer_model(nid=nid, config=cfg)
    np.testing.assert_array_equal(model.pid_logw, 0.0)  # no neighbours, no walls: NID
    robot = _fan(15)
    hits = idp.robot_hits(nid, robot, 0.74)
    mean_hit = hits[:, 0, 0]  # the candidate cuts the pedestrian's mean path
    assert mean_hit.any() and (~hits.any(axis=(1, 2))).any()
    tid = idp.solve_tid(model, robot=_costs(nid, robot, crowd_unaware.aware, cfg))
    np.testing.assert_array_equal(tid.logw, np.broadcast_to(model.pid_logw, tid.logw.shape))
    assert (idp.idp_values(idp.wasserstein(model, tid)[0]) == 0).all()
    costs = _costs(nid, robot, crowd_aware.aware, cfg)
    np.testing.assert_array_equal(costs, cfg.c_robot * hits)
    tid = idp.solve_tid(model, robot=costs)
    changed = np.abs(tid.logw - model.pid_logw[None]).max(axis=(1, 2)) > 1e-6
    some_hit = hits.any(axis=(1, 2)) & ~hits.all(axis=(1, 2))
    np.testing.assert_array_equal(changed, some_hit)
    W, _ = idp.wasserstein(model, tid)
    assert (idp.idp_values(W)[mean_hit] > 0.05).all()
    assert (idp.idp_values(W)[~hits.any(axis=(1, 2))] == 0).all()


def _passing_robot(offset, speed=0.6, start=3.9):
    """A robot driving head-on along y = offset toward a pedestrian walking +x from the origin."""
    return np.stack([start - speed * TIMES, np.full(TIMES.size, offset)], -1)[None]


@pytest.mark.parametrize("aware", [False, True])
def test_lone_pedestrian_reacts_at_short_range_not_far(aware):
    crowd = _crowd([[0.0, 0.0]], [[1.3, 0.0]], aware=[aware])
    nid = _nid(crowd, m=32)
    cfg = IDPConfig()
    model = idp.build_peer_model(nid=nid, config=cfg)
    for offset, expect in ((0.3, True), (0.5, True), (3.0, False)):
        tid = idp.solve_tid(model, robot=_costs(nid, _passing_robot(offset), crowd.aware, cfg))
        W, _ = idp.wasserstein(model, tid)
        value = idp.idp_values(W)[0]
        assert (value > 0.05) if expect else (value == 0.0), (aware, offset, value)


def test_unaware_reaction_is_shorter_than_aware():
    crowd = _crowd([[0.0, 0.0]], [[1.3, 0.0]])
    nid = _nid(crowd, m=32)
    cfg = IDPConfig(wasserstein="exact")
    model = idp.build_peer_model(nid=nid, config=cfg)
    for offset in (0.9, 1.2):
        w = {}
        for aware in (False, True):
            tid = idp.solve_tid(model, robot=_costs(nid, _passing_robot(offset), np.array([aware]), cfg))
            w[aware] = idp.idp_values(idp.wasserstein(model, tid, only_max=False)[0])[0]
        assert w[True] > w[False] + 0.02


def test_graded_robot_term_is_monotone_in_distance():
    # One straight sample, a standing robot at lateral distance d: the term decreases with d,
    # equals c_robot at th_robot (undiscounted, t_1), and is exactly 0 beyond the reach.
    samples = np.zeros((1, 1, TIMES.size, 2))
    samples[0, 0, :, 0] = 0.1  # at x = 0.1 from t_1 on
    nid = NIDSamples(times=TIMES, samples=samples, mean=samples[:, 0], spread=np.zeros((1, TIMES.size)),
                     positions=np.zeros((1, 2)), velocities=np.zeros((1, 2)))
    cfg = IDPConfig(gamma=1.0)
    dist = np.linspace(0.0, 3.0, 61)
    robot = np.stack([np.full((dist.size, TIMES.size), 0.1), np.repeat(dist[:, None], TIMES.size, 1)], -1)
    for aware in (True, False):
        u = idp.robot_costs(nid, robot, config=cfg, threshold=0.74, aware=np.array([aware]))[:, 0, 0]
        sigma, reach = idp.robot_reach(cfg, 0.74, np.array([aware]))
        assert (np.diff(u) <= 1e-12).all()
        inside = (dist > 0.74) & (dist <= reach[0])
        assert (np.diff(u[inside]) < 0).all()
        assert (u[dist > reach[0]] == 0).all() and (u[dist <= reach[0]] > 0).all()
        np.testing.assert_allclose(u[inside], cfg.c_robot * np.exp(-(dist[inside] - 0.74) / sigma[0]), rtol=1e-6)
    np.testing.assert_allclose(idp.robot_costs(nid, robot, config=replace(cfg, use_numba=False), threshold=0.74,
                                               aware=np.array([True]))[:, 0, 0],
                               idp.robot_costs(nid, robot, config=cfg, threshold=0.74, aware=np.array([True]))[:, 0, 0],
                               rtol=1e-9)


def test_log_space_weights_survive_huge_costs():
    crowd = _crowd([[2.0, 0.0], [2.5, 0.2]], [[-1, 0], [-1, 0]])
    nid = _nid(crowd, m=16)
    cfg = IDPConfig(c_robot=5000.0, c_ped=200.0)
    model = idp.build_peer_model(nid=nid, config=cfg)
    tid = idp.solve_tid(model, robot=_costs(nid, _fan(4), np.ones(2, bool), cfg))
    assert np.isfinite(tid.logw).all() and np.isfinite(model.pid_logw).all()
    np.testing.assert_allclose(np.exp(tid.logw).mean(axis=2), 1.0, rtol=1e-5)


def test_stop_rule_zero_rounds_when_already_below_epsilon():
    crowd = _crowd([[0.0, 0.0], [30.0, 0.0]], [[1, 0], [1, 0]])
    model = idp.build_peer_model(nid=_nid(crowd), config=IDPConfig())
    assert len(model.groups) == 2 and (model.pid_rounds == 0).all()
    dense = _crowd([[0.0, 0.0], [0.5, 0.0], [0.0, 0.5]], [[1, 0], [-1, 0], [0, -1]])
    model = idp.build_peer_model(nid=_nid(dense), config=IDPConfig())
    assert 1 < model.pid_rounds[0] < 20 and model.pid_converged.all()
    capped = idp.build_peer_model(nid=_nid(dense), config=IDPConfig(max_rounds=1))
    assert capped.pid_rounds.tolist() == [1] and not capped.pid_converged.any()


def test_obstacle_term_moves_weight_off_walls():
    from mipcli.geometry import StaticMap

    wall = StaticMap.from_polygons([np.array([[2.0, -5], [3, -5], [3, 5], [2, 5]])], bounds=(-5, -6, 8, 6))
    crowd = _crowd([[0.0, 0.0]], [[1.0, 0.0]])
    nid = _nid(crowd, m=32)
    model = idp.build_peer_model(nid=nid, config=IDPConfig(), static_map=wall)
    hit = model.obstacle[0]
    assert hit.any() and (~hit).any()
    # the best response to the wall alone: a hitting sample's weight is exp(-c_obs) of a free one's
    np.testing.assert_allclose(model.pid_logw[0, hit] - model.pid_logw[0, ~hit].max(), -IDPConfig().c_obs, atol=1e-9)


# --- Wasserstein -------------------------------------------------------------------------------
def test_exact_w1_pot_matches_lp_and_assignment():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(8, 2))
    cost = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    a, b = rng.random(8), rng.random(8)
    from scipy.optimize import linprog

    m = 8
    res = linprog(cost.ravel(), A_eq=np.vstack([np.kron(np.eye(m), np.ones(m)), np.kron(np.ones(m), np.eye(m))]),
                  b_eq=np.concatenate([a / a.sum(), b / b.sum()]), bounds=(0, None), method="highs")
    assert idp.exact_w1(a, b, cost) == pytest.approx(res.fun, abs=1e-9)
    assert idp.exact_w1(a, a, cost) == pytest.approx(0.0, abs=1e-12)


def test_exact_w1_without_pot(monkeypatch):
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(6, 2))
    cost = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    a, b = rng.random(6), rng.random(6)
    with_pot = idp.exact_w1(a, b, cost)
    monkeypatch.setattr(idp, "_ot", None)
    assert idp.exact_w1(a, b, cost) == pytest.approx(with_pot, abs=1e-9)
    u = np.ones(6)
    assert idp.exact_w1(u, u, cost) == pytest.approx(0.0, abs=1e-12)


def test_argmax_wasserstein_and_ties():
    samples = np.zeros((1, 3, 40, 2))
    samples[0, 1, :, 1] = 1.0
    samples[0, 2, :, 1] = 2.0
    nid = NIDSamples(times=TIMES, samples=samples, mean=samples[:, 0], spread=np.full((1, 40), 2.0),
                     positions=np.zeros((1, 2)), velocities=np.zeros((1, 2)))
    model = idp.build_peer_model(nid=nid, config=IDPConfig())
    assert idp.tied_argmax(np.zeros(3), 1e-9) == 0
    tid = idp.TIDResult(logw=np.log(np.array([[[0.1, 0.2, 2.7]]])), touched=np.ones((1, 1), bool),
                        robot=np.zeros((1, 1, 3)))
    W, a = idp.wasserstein(model, tid, mode="argmax")
    assert a[0, 0] == 2 and W[0, 0] == pytest.approx(2.0)
    W, _ = idp.wasserstein(model, tid, mode="exact", only_max=False)
    # W1 from uniform thirds to (0.1, 0.2, 2.7)/3 on the line 0, 1, 2
    p = np.array([1, 1, 1]) / 3
    q = np.array([0.1, 0.2, 2.7]) / 3
    assert W[0, 0] == pytest.approx(np.abs(np.cumsum(p - q)[:-1]).sum())


def test_exact_mode_pruning_gives_the_same_idp():
    crowd = _random_scene(11, n=10)
    nid = _nid(crowd, m=16)
    cfg = IDPConfig(wasserstein="exact")
    model = idp.build_peer_model(nid=nid, config=cfg)
    tid = idp.solve_tid(model, robot=_costs(nid, _fan(8), crowd.aware, cfg))
    pruned, _ = idp.wasserstein(model, tid, only_max=True)
    full, _ = idp.wasserstein(model, tid, only_max=False)
    np.testing.assert_allclose(idp.idp_values(pruned), idp.idp_values(full), atol=1e-12)


def test_compiled_and_matrix_product_solvers_agree():
    crowd = _random_scene(21, n=12)
    nid = _nid(crowd, m=12)
    cfg = IDPConfig(precision="float64")
    model = idp.build_peer_model(nid=nid, config=cfg)
    big = max(model.groups, key=lambda g: g.members.size)
    unary = _costs(nid, _fan(9), np.ones(nid.n, bool), cfg)[:, big.members]
    for damping in (1.0, 0.6):
        c = replace(cfg, damping=damping)
        compiled = [idp.solve_group(big, unary[k:k + 1], c) for k in range(9)]
        products = idp.solve_group(big, unary, replace(c, use_numba=False))
        for k in range(9):
            np.testing.assert_allclose(compiled[k].logw[0], products.logw[k], atol=1e-9)
            assert compiled[k].rounds[0] == products.rounds[k]
            assert compiled[k].converged[0] == products.converged[k]


# --- IBR fixed point and convergence ------------------------------------------------------------
def corridor_counterflow(n, seed, length=14.0, width=2.6):
    """n walkers in a corridor of ``width`` m, the upper half walking -x and the lower +x at
    0.9-1.5 m/s, at least 0.7 m apart, 70 % aware."""
    rng = np.random.default_rng(seed)
    pts = []
    while len(pts) < n:
        p = rng.uniform([0.0, -width / 2], [length, width / 2])
        if all(np.linalg.norm(p - q) >= 0.7 for q in pts):
            pts.append(p)
    pos = np.array(pts)
    direction = np.where(pos[:, 1] > 0, -1.0, 1.0)
    vel = np.stack([direction * rng.uniform(0.9, 1.5, n), rng.normal(0.0, 0.1, n)], axis=1)
    return _crowd(pos, vel, aware=rng.random(n) < 0.7)


def _max_tv(a, b):
    pa = np.exp(a - a.max(-1, keepdims=True))
    pb = np.exp(b - b.max(-1, keepdims=True))
    return (0.5 * np.abs(pa / pa.sum(-1, keepdims=True) - pb / pb.sum(-1, keepdims=True)).sum(-1)).max()


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("damping", [1.0, 0.5])
def test_ibr_solution_is_a_fixed_point(seed, damping):
    # A second solve started from the solution moves nothing beyond the tolerance, for the PID and
    # for the TID of a few candidates, in small scenes (5 walkers within 2 m, one group).
    rng = np.random.default_rng(seed)
    crowd = _crowd(rng.uniform(-1.0, 1.0, (5, 2)) + [2.0, 0.0], rng.normal(0, 0.8, (5, 2)), aware=[True] * 5)
    nid = _nid(crowd, m=16, seed=seed)
    cfg = IDPConfig(precision="float64", tolerance=1e-6, max_rounds=500, epsilon=0.0, damping=damping)
    model = idp.build_peer_model(nid=nid, config=cfg)
    assert len(model.groups) == 1 and model.pid_converged.all()
    system = model.groups[0]
    unary = np.concatenate([np.zeros((1, 5, 16)), _costs(nid, _fan(4), crowd.aware, cfg)])
    first = idp.solve_group(system, unary, cfg)
    assert first.converged.all() and (first.rounds > 1).all()
    np.testing.assert_allclose(first.logw[0], model.pid_logw[system.members], atol=1e-12)
    again = idp.solve_group(system, unary, cfg, init=first.logw)
    assert (again.rounds == 1).all() and again.converged.all()
    assert _max_tv(again.logw, first.logw) < cfg.tolerance
    # the fixed point is a best response: re-deriving each pedestrian's weights from NID against
    # the others' solution weights reproduces them
    one = idp.solve_group(system, unary, replace(cfg, max_rounds=1, damping=1.0), init=first.logw)
    assert _max_tv(one.logw, first.logw) < 10 * cfg.tolerance


def test_ibr_converges_at_30_pedestrians():
    # Corridor counterflow, 30 walkers, default parameters: at least 95 % of the multi-person
    # groups converge before max_rounds, in the PID and in every candidate's TID.
    converged = total = 0
    ess = []
    for seed in range(4):
        crowd = corridor_counterflow(30, seed)
        nid = _nid(crowd, m=32, seed=seed)
        model = idp.build_peer_model(nid=nid, config=IDPConfig())
        multi = np.array([g.members.size > 1 for g in model.groups])
        assert multi.any()
        tid = idp.solve_tid(model, robot=_costs(nid, _fan(12) + [0.0, 0.0], crowd.aware))
        converged += int(model.pid_converged[multi].sum() + tid.converged[:, multi].sum())
        total += int(multi.sum() * (1 + tid.converged.shape[0]))
        ess.append(idp.effective_sample_size(model.pid_logw))
    assert converged >= 0.95 * total
    assert np.median(np.concatenate(ess)) > 8.0  # the weights do not collapse onto a few samples


# --- active-set TID ------------------------------------------------------------------------------
def _shifted(costs):
    # A constant per pedestrian does not change a best response; taking it out keeps float64's
    # precision where the capped robot term is c_robot e^30 for every sample (the active solver
    # does the same).
    return costs - costs.min(axis=2, keepdims=True)


@pytest.mark.parametrize("seed", range(4))
def test_active_tid_equals_full_tid_within_tolerance(seed):
    # 12 people within 8 m x 6 m (one group), a fan of 8 candidates: the active-set TID (from the
    # PID, only the people the robot moves) and the full TID (every member from the NID) reach
    # the same fixed point: to 1e-6 in total variation at a tight tolerance, to a few times the
    # tolerance at the default one, and the IDP (exact W1) within 1e-3 m.
    # active_fraction 0: every candidate's set passes it at once, and the whole group is solved
    # from the PID by the matrix-product solver instead (the same fixed point).
    crowd = _random_scene(seed, n=12, extent=(4.0, 3.0))
    nid = _nid(crowd, m=16, seed=seed)
    for tol, tv_bound, fraction in ((1e-7, 1e-6, 1.0), (1e-3, 1e-2, 1.0), (1e-7, 1e-6, 0.0)):
        cfg = IDPConfig(precision="float64", tolerance=tol, active_tolerance=tol, max_rounds=2000, epsilon=0.0,
                        wasserstein="exact", active_fraction=fraction)
        model = idp.build_peer_model(nid=nid, config=cfg)
        assert len(model.groups) == 1
        costs = _shifted(_costs(nid, _fan(8), crowd.aware, cfg))
        active = idp.solve_tid(model, robot=costs)
        full = idp.solve_tid(model, robot=costs, restricted=False)
        assert active.converged.all() and full.converged.all()
        assert active.touched.all() or fraction > 0.0  # the whole-group path did run
        assert max(_max_tv(active.logw[k], full.logw[k]) for k in range(8)) < tv_bound
        w_a = idp.idp_values(idp.wasserstein(model, active, only_max=False)[0])
        w_f = idp.idp_values(idp.wasserstein(model, full, only_max=False)[0])
        np.testing.assert_allclose(w_a, w_f, atol=1e-3)
        # everyone outside the active set holds the PID weights exactly
        for k in range(8):
            out = ~active.touched[k]
            np.testing.assert_array_equal(active.logw[k][out], model.pid_logw[out])


@pytest.mark.parametrize("seed", [0, 1])
def test_active_tid_is_a_fixed_point(seed):
    # A full solve of the whole group started from the active-set solution moves nothing: one
    # round, every member's change below the tolerance (the people left at their PID included).
    crowd = _random_scene(seed, n=12, extent=(4.0, 3.0))
    nid = _nid(crowd, m=16, seed=seed)
    cfg = IDPConfig(precision="float64", tolerance=1e-6, active_tolerance=1e-6, max_rounds=2000, epsilon=0.0)
    model = idp.build_peer_model(nid=nid, config=cfg)
    system = model.groups[0]
    costs = _shifted(_costs(nid, _fan(6), crowd.aware, cfg))
    active = idp.solve_tid(model, robot=costs)
    assert active.converged.all() and (active.rounds > 1).all()
    unary = cfg.c_obs * model.obstacle[system.members][None] + costs[:, system.members]
    again = idp.solve_group(system, unary, cfg, init=active.logw[:, system.members])
    assert (again.rounds == 1).all() and again.converged.all()
    assert _max_tv(again.logw, active.logw[:, system.members]) < 10 * cfg.tolerance


def test_active_set_is_local_in_a_crowd():
    # 30 walkers in 14 m x 10 m, one interaction group: a candidate's active set holds the people
    # its robot term reaches and fewer than the whole group, and a looser active_tolerance keeps
    # fewer (never more) people active.
    rng = np.random.default_rng(4)
    crowd = _crowd(rng.uniform([-1, -5], [13, 5], (30, 2)), np.stack([rng.choice([-1.1, 1.1], 30),
                                                                     rng.normal(0, 0.1, 30)], 1), aware=[True] * 30)
    nid = _nid(crowd, m=16, seed=4)
    sizes = []
    for tol in (1e-3, 1e-2):
        cfg = IDPConfig(active_tolerance=tol)
        model = idp.build_peer_model(nid=nid, config=cfg)
        big = max(model.groups, key=lambda g: g.members.size)
        assert big.members.size >= 20
        costs = _costs(nid, _fan(10), crowd.aware, cfg)
        tid = idp.solve_tid(model, robot=costs)
        moved = _shifted(costs).any(axis=2)
        assert (tid.touched | ~moved).all()  # everyone the robot term moves is active
        sizes.append(tid.touched.sum(axis=1))
        assert tid.converged.all()
    assert (sizes[0] < 30).all() and np.median(sizes[0]) < 20
    assert (sizes[1] <= sizes[0]).all()


def test_pair_storage_field_and_row_prefilter():
    # The rows the pairwise kernel skips by the mean/spread bound are zero in the numpy form too,
    # and the PID field (each pair stored once, row and column sums) equals the dense sum.
    crowd = _random_scene(9, n=10, extent=(6.0, 4.0))
    nid = _nid(crowd, m=12)
    cfg = IDPConfig(d_cut=1.0, precision="float64")
    pairs = idp.candidate_pairs(nid, cfg.d_cut)
    fast = idp.pairwise_psi(nid=nid, pairs=pairs, config=cfg)
    slow = idp.pairwise_psi(nid=nid, pairs=pairs, config=cfg, use_numba=False)
    np.testing.assert_allclose(fast, slow, rtol=1e-5, atol=1e-12)
    assert (fast.max(axis=2) == 0).any()  # some rows are cut off entirely
    model = idp.build_peer_model(nid=nid, config=cfg)
    rng = np.random.default_rng(0)
    logw = rng.normal(0, 0.5, (nid.n, nid.m))
    dense = np.zeros((nid.n, nid.n, nid.m, nid.m))
    for p, (i, j) in enumerate(model.pairs):
        dense[i, j], dense[j, i] = model.psi[p], model.psi[p].T
    for g in model.groups:
        mem = g.members
        got = idp.pid_field(g, logw[mem])
        want = np.stack([sum(dense[i, j] @ np.exp(logw[j]) for j in mem if j != i) / nid.m for i in mem]) \
            if mem.size > 1 else np.zeros((1, nid.m))
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_nid_compiled_integration_matches_numpy():
    from mipcli.planning import nid as nid_mod

    rng = np.random.default_rng(2)
    n, m, T = 4, 8, 40
    args = (rng.normal(size=(n, m, 2, T)), rng.normal(0, 1.5, (n, 2)), rng.uniform(-3, 3, n), rng.uniform(0.1, 0.4, n),
            0.3, rng.normal(0, 0.2, (n, m, 2)), 2.0, np.full(T, 0.1), rng.normal(0, 5, (n, 2)))
    fast = nid_mod._integrate_numba(*args)
    slow = nid_mod._integrate_numpy(*args)
    for f, s in zip(fast, slow):
        np.testing.assert_allclose(f, s, atol=1e-12)
    assert (np.linalg.norm(np.diff(fast[0], axis=2), axis=-1) <= 2.0 * 0.1 + 1e-12).all()  # speed cap


@pytest.mark.parametrize("compiled", [True, False])
def test_w1_bounds_bracket_the_exact_value(compiled, monkeypatch):
    # The Jensen lower bound and the upper bound that prune the exact W1 (the proportional plan's
    # cost bounded by the triangle inequality through the NID mean) hold for every touched
    # pedestrian-candidate (compiled kernel and numpy path), and the sample distances agree
    # between the two paths.
    crowd = _random_scene(11, n=8, extent=(3.0, 2.0))
    nid = _nid(crowd, m=12, seed=3)
    cfg = IDPConfig(wasserstein="exact")
    model = idp.build_peer_model(nid=nid, config=cfg)
    tid = idp.solve_tid(model, robot=_costs(nid, _fan(6), crowd.aware, cfg))
    if not compiled:
        monkeypatch.setattr(idp, "_numba", None)
    dist = idp.sample_distances(nid)
    direct = np.linalg.norm(nid.samples[:, :, None] - nid.samples[:, None, :], axis=-1).mean(axis=-1)
    np.testing.assert_allclose(dist, direct, rtol=1e-5, atol=1e-9)
    kk, ii = np.nonzero(tid.touched)
    assert kk.size > 5
    p = np.exp(model.pid_logw) / np.exp(model.pid_logw).sum(1, keepdims=True)
    q = np.exp(tid.logw) / np.exp(tid.logw).sum(2, keepdims=True)
    lower, upper = idp._w1_bounds(nid, q, p, kk, ii)
    exact = np.array([idp.exact_w1(q[k, i], p[i], dist[i]) for k, i in zip(kk, ii)])
    assert (lower <= exact + 1e-7).all() and (exact <= upper + 1e-7).all()
    assert (upper - lower).max() > 1e-4  # the bounds are not trivially equal


def test_monotone_plan_is_exact_on_a_line_and_bounds_w1():
    # On a line with the samples in their order the north-west-corner plan is the optimal (1-D)
    # coupling, so the bound equals W1 = sum |cumsum(a - b)| gaps; compiled and plain agree.
    x = np.array([0.0, 0.5, 1.5, 3.0, 3.2])
    dist = np.abs(x[:, None] - x[None, :])
    a = np.array([0.4, 0.1, 0.1, 0.1, 0.3])
    b = np.array([0.1, 0.3, 0.2, 0.3, 0.1])
    order = np.arange(5)
    truth = float(np.sum(np.abs(np.cumsum(a - b)[:-1]) * np.diff(x)))
    assert idp.monotone_upper(a, b, dist, order) == pytest.approx(truth, abs=1e-12)
    assert idp._monotone_plan_py(a - b, dist, order) == pytest.approx(truth, abs=1e-12)
    assert idp.exact_w1(a, b, dist, metric=True) == pytest.approx(truth, abs=1e-12)
    # Any other order is still a feasible plan: never below W1.
    assert idp.monotone_upper(a, b, dist, np.array([4, 0, 2, 1, 3])) > truth + 0.1


def test_principal_order_sorts_along_the_spread():
    rng = np.random.default_rng(0)
    along = rng.normal(0.0, 2.0, 20)
    centre = np.stack([along, -along], axis=1) / np.sqrt(2.0) + rng.normal(0.0, 0.01, (20, 2))
    samples = centre[:, None, :] + np.zeros((1, 5, 1))  # (m, T, 2), the same point over time
    order = idp.principal_order(samples)
    proj = along[order]
    assert np.all(np.diff(proj) > 0) or np.all(np.diff(proj) < 0)


def test_monotone_bound_brackets_w1_and_prunes_solves(monkeypatch):
    # For every touched pedestrian-candidate the monotone plan's cost lies between W1 and the loose
    # bound's; with it the pruned IDP is the same as the unpruned, the skipped entries hold values
    # at most their exact W1, and fewer exact solves are made than with the loose bound alone.
    crowd = _random_scene(11, n=10, extent=(3.0, 2.0))
    nid = _nid(crowd, m=24, seed=5)
    cfg = IDPConfig(wasserstein="exact")
    model = idp.build_peer_model(nid=nid, config=cfg)
    tid = idp.solve_tid(model, robot=_costs(nid, _fan(12), crowd.aware, cfg))
    dist = idp.sample_distances(nid)
    p = np.exp(model.pid_logw) / np.exp(model.pid_logw).sum(1, keepdims=True)
    q = np.exp(tid.logw) / np.exp(tid.logw).sum(2, keepdims=True)
    kk, ii = np.nonzero(tid.touched)
    _, loose = idp._w1_bounds(nid, q, p, kk, ii)
    mono = np.array([idp.monotone_upper(q[k, i], p[i], dist[i], model.principal_order(int(i))) for k, i in zip(kk, ii)])
    exact = np.array([idp.exact_w1(q[k, i], p[i], dist[i], metric=True) for k, i in zip(kk, ii)])
    assert (exact <= mono + 1e-9).all() and (mono <= loose + 1e-9).all()
    assert (mono - exact).max() > 1e-4  # a bound, not the solution

    solves = []
    real = idp.exact_w1
    monkeypatch.setattr(idp, "exact_w1", lambda *a, **k: solves.append(1) or real(*a, **k))
    pruned, _ = idp.wasserstein(model, tid, only_max=True)
    with_bound = len(solves)
    full, _ = idp.wasserstein(model, tid, only_max=False)
    np.testing.assert_array_equal(idp.idp_values(pruned), idp.idp_values(full))
    assert (pruned <= full + 1e-9).all()
    solves.clear()
    monkeypatch.setattr(idp, "monotone_upper", lambda *a: np.inf)
    loose_only, _ = idp.wasserstein(model, tid, only_max=True)
    np.testing.assert_array_equal(idp.idp_values(loose_only), idp.idp_values(full))
    assert with_bound < len(solves)


def test_candidate_ess_equals_the_direct_computation():
    # The per-pedestrian shortcut (untouched rows are the PID's, computed once) gives the same
    # bits as the effective sample size of every row, and falls back when untouched rows differ.
    crowd = _random_scene(11, n=10, extent=(3.0, 2.0))
    nid = _nid(crowd, m=24, seed=5)
    cfg = IDPConfig()
    model = idp.build_peer_model(nid=nid, config=cfg)
    tid = idp.solve_tid(model, robot=_costs(nid, _fan(12), crowd.aware, cfg))
    assert tid.touched.any() and not tid.touched.all()
    direct = idp.effective_sample_size(tid.logw)
    np.testing.assert_array_equal(tid._ess(), direct)
    stats = tid.candidate_stats()
    np.testing.assert_array_equal(stats["ess_min"], direct.min(axis=1))
    np.testing.assert_array_equal(stats["ess_median"], np.median(direct, axis=1))
    k, i = np.argwhere(~tid.touched)[0]
    tid.logw[k, i, 0] += 1.0  # an untouched row that is not the others': no shortcut
    np.testing.assert_array_equal(tid._ess(), idp.effective_sample_size(tid.logw))


def test_robot_reach_prefilter_matches_the_numpy_gap():
    # The compiled prefilter of robot_costs (first step within reach, hypot skipped where one
    # coordinate already exceeds it) selects exactly the (candidate, pedestrian) pairs of the
    # min-over-steps gap, and the costs are those of the numpy path.
    crowd = _random_scene(4, n=12, extent=(4.0, 3.0))
    nid = _nid(crowd, m=16, seed=2)
    cfg = IDPConfig()
    robot = _fan(10, speed=0.9)
    sigma, reach = idp.robot_reach(cfg, 0.74, crowd.aware)
    want = (idp.distance(robot[:, None], nid.mean[None]) - nid.spread[None]).min(axis=2) <= reach[None]
    got = idp._within_reach_kernel(np.ascontiguousarray(robot[..., 0]), np.ascontiguousarray(robot[..., 1]),
                                   np.ascontiguousarray(nid.mean[..., 0]), np.ascontiguousarray(nid.mean[..., 1]),
                                   np.ascontiguousarray(nid.spread, dtype=float), reach)
    np.testing.assert_array_equal(got, want)
    assert want.any() and not want.all()
    compiled = idp.robot_costs(nid, robot, config=cfg, threshold=0.74, aware=crowd.aware)
    plain = idp.robot_costs(nid, robot, config=replace(cfg, use_numba=False), threshold=0.74, aware=crowd.aware)
    np.testing.assert_allclose(compiled, plain, rtol=1e-9, atol=1e-12)


def test_notice_steps_follow_the_view_along_the_path():
    # A walker at the origin heading +x (45-degree half field of view, 10 m range): a robot ahead
    # is in view at once; one overtaking from behind at 0.6 m lateral offset is noticed only at
    # the first step it is within 45 degrees of the heading; one that stays behind never.
    crowd = _crowd([[0.0, 0.0]], [[1.0, 0.0]], aware=[False])
    nid = _nid(crowd, m=4)
    cfg = IDPConfig(unaware_notice="view")
    ahead = np.stack([np.full(TIMES.size, 5.0), np.zeros(TIMES.size)], -1)
    overtaking = np.stack([-2.0 + 2.0 * TIMES, np.full(TIMES.size, 0.6)], -1)
    behind = np.stack([TIMES - 3.0, np.zeros(TIMES.size)], -1)
    steps = idp.notice_steps(nid, np.stack([ahead, overtaking, behind]), np.array([False]), cfg)[:, 0]
    rel_x = overtaking[:, 0] - TIMES * 1.0  # the robot's lead over the walker's constant-velocity position
    first = int(np.argmax(np.arctan2(0.6, rel_x) <= np.deg2rad(45.0)))
    assert steps.tolist() == [0, first, TIMES.size] and 0 < first < TIMES.size
    assert (idp.notice_steps(nid, np.stack([behind]), np.array([True]), cfg) == 0).all()


def test_unaware_walker_reacts_once_the_candidate_comes_into_view():
    # A walker heading +x, unaware of a robot 50 degrees to its right that then crosses ahead of
    # it (closest 1 m at 2 s): with the view test the walker notices it after 0.3-0.4 s and
    # reacts as an aware walker would; without it only the short unaware range applies. A robot
    # that stays behind gives the same term both ways.
    crowd = _crowd([[0.0, 0.0]], [[1.0, 0.0]], aware=[False])
    nid = _nid(crowd, m=32)
    crossing = np.stack([1.0 + 1.0 * TIMES, -1.2 + 0.6 * TIMES], -1)[None]
    behind = np.stack([TIMES - 2.5, np.full(TIMES.size, 0.3)], -1)[None]
    w = {}
    for notice in ("none", "view"):
        cfg = IDPConfig(unaware_notice=notice)
        model = idp.build_peer_model(nid=nid, config=cfg)
        for name, path, aware in (("crossing", crossing, crowd.aware), ("behind", behind, crowd.aware),
                                  ("crossing, aware", crossing, np.array([True]))):
            costs = _costs(nid, path, aware, cfg)
            w[notice, name] = idp.idp_values(idp.wasserstein(model, idp.solve_tid(model, robot=costs), only_max=False)[0])[0]
            if name == "behind":
                np.testing.assert_array_equal(costs, _costs(nid, path, aware, IDPConfig()))
    assert 2 <= idp.notice_steps(nid, crossing, crowd.aware, IDPConfig(unaware_notice="view"))[0, 0] <= 4
    assert w["view", "crossing"] > w["none", "crossing"] + 0.08, w
    assert abs(w["view", "crossing"] - w["none", "crossing, aware"]) < 0.03, w
    assert w["view", "behind"] == w["none", "behind"]
    # The compiled and the numpy terms agree.
    cfg = IDPConfig(unaware_notice="view")
    np.testing.assert_allclose(_costs(nid, crossing, crowd.aware, cfg),
                               _costs(nid, crossing, crowd.aware, replace(cfg, use_numba=False)), rtol=1e-9)


def test_awareness_memory_keeps_recent_awareness_for_its_span():
    mem = idp.AwarenessMemory()
    ids = np.array([3, 7])
    assert mem.update(ids, [True, False], 0.0, 2.0).tolist() == [True, False]
    assert mem.update(ids, [False, False], 1.0, 2.0).tolist() == [True, False]  # seen 1 s ago
    assert mem.update(ids, [False, False], 2.0, 2.0).tolist() == [True, False]  # 2 s ago: still
    assert mem.update(ids, [False, True], 2.5, 2.0).tolist() == [False, True]  # 2.5 s ago: forgotten
    assert mem.update(np.array([7, 9]), [False, False], 3.0, 2.0).tolist() == [True, False]  # by id, not row
    assert mem.update(np.array([7, 9]), [False, False], 3.0, 0.0).tolist() == [False, False]  # 0: now only


def test_remembered_awareness_reaches_the_robot_term():
    # A walker who saw the robot a moment ago (judged unaware now) reacts to a robot passing 1.1 m
    # away as an aware one does once remembered, and as an unaware one without the memory.
    crowd = _crowd([[0.0, 0.0]], [[1.3, 0.0]], aware=[False])
    nid = _nid(crowd, m=32)
    cfg = IDPConfig(awareness_memory=2.0)
    model = idp.build_peer_model(nid=nid, config=cfg)
    mem = idp.AwarenessMemory()
    mem.update(crowd.ids, [True], 0.0, cfg.awareness_memory)
    flags = mem.update(crowd.ids, [False], 0.5, cfg.awareness_memory)
    w = {}
    for name, aware in (("remembered", flags), ("now", np.array([False])), ("aware", np.array([True]))):
        tid = idp.solve_tid(model, robot=_costs(nid, _passing_robot(1.1), aware, cfg))
        w[name] = idp.idp_values(idp.wasserstein(model, tid, only_max=False)[0])[0]
    assert w["remembered"] == w["aware"] and w["aware"] > w["now"] + 0.05, w


def test_idp_aggregates_of_known_disturbances():
    # Two candidates, three people; NaN (a skipped person) counts as no disturbance.
    W = np.array([[0.4, 0.1, np.nan], [0.3, 0.3, 0.3]])
    np.testing.assert_allclose(idp.idp_values(W, "max"), [0.4, 0.3])
    np.testing.assert_allclose(idp.idp_values(W, "sum"), [0.5, 0.9])
    # The max ranks the first candidate worse, the sum the second; max + 0.5 sum: 0.65 < 0.75.
    np.testing.assert_allclose(idp.idp_values(W, "max_sum", sum_weight=0.5), [0.65, 0.75])
    np.testing.assert_allclose(idp.idp_values(W, "max_sum", sum_weight=0.0), idp.idp_values(W, "max"))
    assert idp.idp_values(np.zeros((2, 0)), "max_sum").tolist() == [0.0, 0.0]
    with pytest.raises(ValueError, match="unknown IDP aggregate"):
        idp.idp_values(W, "mean")
    with pytest.raises(ValueError, match="sum_weight"):
        IDPConfig(sum_weight=-1.0)
