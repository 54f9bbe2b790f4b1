"""Exact discrete optimal transport for small problems, without POT.

``transport_cost(a, b, cost)`` solves the transportation problem

    min_G sum_yz G_yz cost_yz   s.t.  G >= 0,  G 1 = a,  G^T 1 = b        (sum a = sum b)

exactly, by successive shortest paths with Johnson potentials (Dijkstra on the reduced costs of
the residual graph, dense O(V^2) per search, V = the supports of a and b plus a source and a
sink). Every augmentation empties a supply, fills a demand or cancels a flow, so for the
planner's m = 32-64 samples it takes O(m) searches: about 0.1 ms at m = 32 compiled (numba),
against about 5 ms for scipy's HiGHS LP on the same problem (docs/method.md, "Individual
Disturbance"). It is the planner's exact W1 where POT is not installed (a plain
``pip install .``); the tests compare it with POT and with scipy's LP.
"""

from __future__ import annotations

import numpy as np

try:
    import numba as _numba
except ImportError:  # pragma: no cover - numba is a core dependency
    _numba = None


def _ssp(supply, demand, cost, eps):  # pragma: no cover - compiled, and run uncompiled in a test
    p = supply.size
    q = demand.size
    V = p + q + 2  # 0: source, 1..p: supplies, p+1..p+q: demands, V-1: sink
    s_rem = supply.copy()
    d_rem = demand.copy()
    flow = np.zeros((p, q))
    pot = np.zeros(V)
    dist = np.empty(V)
    pred = np.empty(V, dtype=np.int64)
    done = np.empty(V, dtype=np.bool_)
    total = s_rem.sum()
    guard = 0
    while total > eps and guard < 4 * (p + q) * (p + q) + 100:
        guard += 1
        dist[:] = np.inf
        pred[:] = -1
        done[:] = False
        dist[0] = 0.0
        t = V - 1
        while True:
            u = -1
            best = np.inf
            for v in range(V):
                if not done[v] and dist[v] < best:
                    best = dist[v]
                    u = v
            if u < 0:
                break
            done[u] = True
            if u == t:
                break
            du = dist[u] + pot[u]
            if u == 0:
                for i in range(p):
                    if s_rem[i] > eps and not done[1 + i]:
                        nd = du - pot[1 + i]
                        if nd < dist[1 + i]:
                            dist[1 + i] = nd
                            pred[1 + i] = 0
            elif u <= p:
                i = u - 1
                for j in range(q):
                    if done[1 + p + j]:
                        continue
                    nd = du + cost[i, j] - pot[1 + p + j]
                    if nd < dist[1 + p + j]:
                        dist[1 + p + j] = nd
                        pred[1 + p + j] = u
            else:
                j = u - 1 - p
                for i in range(p):
                    if flow[i, j] > eps and not done[1 + i]:
                        nd = du - cost[i, j] - pot[1 + i]
                        if nd < dist[1 + i]:
                            dist[1 + i] = nd
                            pred[1 + i] = u
                if d_rem[j] > eps:
                    nd = du - pot[t]
                    if nd < dist[t]:
                        dist[t] = nd
                        pred[t] = u
        if not done[t]:
            break  # no augmenting path left: the remaining mass is below eps
        # (relaxations skip settled nodes: a reduced cost a rounding error below zero must not
        # re-open one, which could close a cycle in ``pred``)
        dt = dist[t]
        for v in range(V):
            pot[v] += dist[v] if dist[v] < dt else dt
        # the bottleneck along sink <- demand <- ... <- supply <- source
        amount = d_rem[pred[t] - 1 - p]
        v = pred[t]
        while pred[v] != 0:
            u = pred[v]
            if u > p:  # a cancelled flow: demand u -> supply v
                f = flow[v - 1, u - 1 - p]
                if f < amount:
                    amount = f
            v = u
        if s_rem[v - 1] < amount:
            amount = s_rem[v - 1]
        d_rem[pred[t] - 1 - p] -= amount
        v = pred[t]
        while pred[v] != 0:
            u = pred[v]
            if u > p:
                flow[v - 1, u - 1 - p] -= amount
            else:
                flow[u - 1, v - 1 - p] += amount
            v = u
        s_rem[v - 1] -= amount
        total -= amount
    out = 0.0
    for i in range(p):
        for j in range(q):
            out += flow[i, j] * cost[i, j]
    return out


_ssp_compiled = _numba.njit(cache=True)(_ssp) if _numba is not None else None


def transport_cost(a: np.ndarray, b: np.ndarray, cost: np.ndarray, *, compiled: bool = True) -> float:
    """Exact optimal-transport cost between masses ``a`` (p,) and ``b`` (q,) (normalised to
    sum 1 each) under ground cost ``cost`` (p, q), >= 0 (see the module docstring). Entries of
    zero mass are dropped first. ``compiled`` False runs the same algorithm in Python (tests)."""
    a = np.asarray(a, dtype=float).reshape(-1)
    b = np.asarray(b, dtype=float).reshape(-1)
    cost = np.asarray(cost, dtype=float)
    if cost.shape != (a.size, b.size):
        raise ValueError(f"cost must be ({a.size}, {b.size}), got {cost.shape}")
    if (cost < 0).any() or (a < 0).any() or (b < 0).any():
        raise ValueError("masses and costs must be non-negative")
    a, b = a / a.sum(), b / b.sum()
    ia, ib = np.flatnonzero(a > 0), np.flatnonzero(b > 0)
    sub = np.ascontiguousarray(cost[np.ix_(ia, ib)])
    fn = _ssp_compiled if (compiled and _ssp_compiled is not None) else _ssp
    return float(fn(a[ia].copy(), b[ib].copy(), sub, 1e-15))


__all__ = ["transport_cost"]
