"""Exact W1 (mipcli.planning.idp.exact_w1): POT's network simplex against scipy's LP, the metric
reduction to the excess and deficit supports, and the LP stand-in where POT will not import."""

import numpy as np
import pytest

from mipcli.planning import idp


def _lp(a, b, cost):
    from scipy.optimize import linprog

    p, q = a.size, b.size
    A = np.vstack([np.kron(np.eye(p), np.ones(q)), np.kron(np.ones(p), np.eye(q))])
    res = linprog(cost.ravel(), A_eq=A, b_eq=np.concatenate([a / a.sum(), b / b.sum()]), bounds=(0, None),
                  method="highs")
    return res.fun


def test_pot_is_a_core_dependency():
    # The planner's default (exact W1) is measured with POT; a plain install must have it.
    assert idp.HAVE_POT


def test_known_answers():
    cost = np.array([[0.0, 1.0], [1.0, 0.0]])
    for backend in ("pot", "lp"):
        assert idp.exact_w1(np.array([0.5, 0.5]), np.array([0.3, 0.7]), cost, backend=backend) == pytest.approx(0.2)
        assert idp.exact_w1(np.array([1.0, 0.0]), np.array([0.0, 1.0]), cost, backend=backend) == pytest.approx(1.0)
        assert idp.exact_w1(np.array([0.2, 0.8]), np.array([0.2, 0.8]), cost, backend=backend,
                            metric=True) == 0.0
    with pytest.raises(ValueError, match="unknown optimal-transport backend"):
        idp.exact_w1(np.ones(2), np.ones(2), cost, backend="ssp")


def test_pot_matches_the_lp_on_random_problems():
    rng = np.random.default_rng(3)
    for trial in range(40):
        p, q = rng.integers(1, 14, size=2)
        pa, pb = rng.normal(size=(p, 2)), rng.normal(size=(q, 2))
        # metric costs and arbitrary non-negative ones; sparse and skewed masses
        cost = np.linalg.norm(pa[:, None] - pb[None], axis=-1) if trial % 2 else rng.random((p, q))
        a, b = rng.random(p) ** 3, rng.random(q) ** 3
        a[rng.random(p) < 0.3] = 0.0
        a[0] += 0.05
        assert idp.exact_w1(a, b, cost, backend="pot") == pytest.approx(_lp(a, b, cost), abs=1e-9)


def test_the_metric_reduction_keeps_w1_on_planner_like_masses():
    # sample paths (a metric ground cost, as the planner's d) and TID-like reweightings of them
    rng = np.random.default_rng(7)
    for m in (8, 32, 64):
        paths = rng.normal(size=(m, 40, 2)).cumsum(axis=1) * 0.1
        cost = np.linalg.norm(paths[:, None] - paths[None], axis=-1).mean(axis=-1)
        p = np.exp(rng.normal(size=m))
        q = p * np.exp(-5 * rng.random(m) ** 4)
        ref = idp.exact_w1(q, p, cost, backend="lp")
        for backend in ("pot", "lp"):
            for metric in (False, True):
                assert idp.exact_w1(q, p, cost, backend=backend, metric=metric) == pytest.approx(ref, abs=1e-9)


def test_without_pot_the_lp_stands_in(monkeypatch):
    rng = np.random.default_rng(2)
    pts = rng.normal(size=(12, 2))
    cost = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    a, b = rng.random(12), rng.random(12)
    want = _lp(a, b, cost)
    monkeypatch.setattr(idp, "_ot", None)
    assert idp.exact_w1(a, b, cost) == pytest.approx(want, abs=1e-9)
    assert idp.exact_w1(a, b, cost, metric=True) == pytest.approx(want, abs=1e-9)
    with pytest.raises(ValueError, match="POT"):
        idp.exact_w1(a, b, cost, backend="pot")
