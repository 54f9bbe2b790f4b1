"""Compiled tree growth of Risk-RRT (numba): one call grows a whole cycle's tree.

The numpy version, :meth:`mipcli.baselines.risk_rrt.RiskRRTPolicy._grow_numpy`, is the reference
(tests/test_baselines_risk_rrt.py checks these against it) and runs where numba is missing. Its cost
was Python's: some 900 sampling attempts and 250 risk evaluations per cycle, each a dozen small
numpy calls, 40-60 ms of CPU a cycle on 30 people. Here the same loop runs over preallocated arrays
(no per-node objects) with the same order of operations, so a seed gives the same tree:

- the random numbers are drawn by the caller beforehand (``draws``, the Generator's doubles in the
  order the numpy loop consumes them: ``random()`` for the goal bias, then two for
  ``uniform(lo, hi) = lo + (hi - lo) u``); the kernel returns how many it used, so the caller can
  advance its generator by exactly that many;
- the disc probability is the same 24-point Gauss-Legendre radial integral, with its own
  exponentially scaled Bessel function :func:`i0e` (series / asymptotic expansion, relative error
  below 1e-13 against scipy's) instead of scipy's;
- a pedestrian farther than ``d_c + 9 sigma`` from the node is skipped: its probability is below
  exp(-81 / 2) = 2.6e-18 (the Rayleigh tail of the 2-D Gaussian beyond d - d_c), so 1 - P rounds
  to exactly 1 and the product over pedestrians is unchanged;
- the map's signed distance is interpolated bilinearly with the edge values repeated, as
  :meth:`mipcli.geometry.StaticMap.distance` does (scipy's ``map_coordinates``, order 1, mode
  ``nearest``), plus the distance beyond the grid when the outside is free.

Floats can differ from numpy's in the last bits (numpy's vectorised exp/sin/cos against libm's),
so two trees agree exactly unless two candidates tie to within those bits.
"""

from __future__ import annotations

import math

import numpy as np

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; without it the numpy version runs
    numba = None

HAVE_NUMBA = numba is not None

# Pedestrians beyond d_c + CULL_SIGMAS sigma contribute P < exp(-CULL_SIGMAS^2 / 2) < 2^-54.
CULL_SIGMAS = 9.0
# i0e by its power series below this argument, by the asymptotic expansion above.
_SERIES_LIMIT = 20.0


def _jit(fn):
    return numba.njit(cache=True, nogil=True)(fn) if HAVE_NUMBA else fn


@_jit
def i0e(x):
    """exp(-|x|) I_0(x): the power series sum_k ((x/2)^k / k!)^2 for |x| <= 20 (positive terms, a
    few ulp), the asymptotic series (2 pi x)^-1/2 sum_k ((2k - 1)!!)^2 / (k! (8x)^k) beyond (its
    smallest term at x = 20 is about e^-40)."""
    x = abs(x)
    if x <= _SERIES_LIMIT:
        q = 0.25 * x * x
        term = 1.0
        total = 1.0
        k = 1.0
        while term > 1e-17 * total:
            term *= q / (k * k)
            total += term
            k += 1.0
        return total * math.exp(-x)
    term = 1.0
    total = 1.0
    k = 1.0
    while True:
        nxt = term * (2.0 * k - 1.0) ** 2 / (8.0 * k * x)
        if nxt >= term or nxt < 1e-17 * total:  # the series diverges past its smallest term
            break
        term = nxt
        total += term
        k += 1.0
    return total / math.sqrt(2.0 * math.pi * x)


@_jit
def disc_probability_one(d, sigma, radius, gl_x, gl_w):
    """P(|X - c| < radius), X ~ N(mu, sigma^2 I_2), |mu - c| = d: the Gauss-Legendre radial integral
    of :func:`mipcli.baselines.risk_rrt.disc_probability`, summed in numpy's pairwise order."""
    s2 = sigma * sigma
    half = 0.5 * radius
    n = gl_x.shape[0]
    f = np.empty(n)
    for j in range(n):
        rho = half * (gl_x[j] + 1.0)
        f[j] = rho / s2 * math.exp(-((rho - d) ** 2) / (2.0 * s2)) * i0e(rho * d / s2) * gl_w[j]
    if n < 8:
        total = 0.0
        for j in range(n):
            total += f[j]
    else:  # numpy's pairwise_sum for 8 <= n <= 128: eight running sums, then the remainder
        r = f[:8].copy()
        i = 8
        while i < n - (n % 8):
            for j in range(8):
                r[j] += f[i + j]
            i += 8
        total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        while i < n:
            total += f[i]
            i += 1
    return min(max(half * total, 0.0), 1.0)


@_jit
def node_risk(x, y, t, pos, vel, d_c, sigma0, growth, gl_x, gl_w):
    """r = 1 - prod_i (1 - P_i) at (x, y) and relative time t (s), pedestrians at pos + vel t."""
    sigma = sigma0 + growth * t
    reach = d_c + CULL_SIGMAS * sigma
    keep = 1.0
    for i in range(pos.shape[0]):
        dx = pos[i, 0] + vel[i, 0] * t - x
        dy = pos[i, 1] + vel[i, 1] * t - y
        d = math.sqrt(dx * dx + dy * dy)
        if d > reach:
            continue
        keep *= 1.0 - disc_probability_one(d, sigma, d_c, gl_x, gl_w)
    return 1.0 - keep


@_jit
def map_distance(x, y, sdf, origin_x, origin_y, resolution, outside_occupied):
    """:meth:`StaticMap.distance` at one point: bilinear signed distance (m), edge values repeated,
    plus the distance beyond the grid when the outside is free."""
    h, w = sdf.shape
    row = (y - origin_y) / resolution - 0.5
    col = (x - origin_x) / resolution - 0.5
    rc = min(max(row, 0.0), h - 1.0)
    cc = min(max(col, 0.0), w - 1.0)
    r0 = min(int(math.floor(rc)), h - 1)
    c0 = min(int(math.floor(cc)), w - 1)
    r1 = min(r0 + 1, h - 1)
    c1 = min(c0 + 1, w - 1)
    tr = rc - r0
    tc = cc - c0
    val = (1.0 - tr) * ((1.0 - tc) * sdf[r0, c0] + tc * sdf[r0, c1]) + tr * ((1.0 - tc) * sdf[r1, c0] + tc * sdf[r1, c1])
    if not outside_occupied:
        dr = max(max(-row, row - (h - 1)), 0.0)
        dc = max(max(-col, col - (w - 1)), 0.0)
        val += math.hypot(dr, dc) * resolution
    return val


@_jit
def _extend(parent, v, w, n, states, times, parents, logp, length, ctrl, edge_t, edge_time, pos, vel, d_c, sigma0,
            growth, gl_x, gl_w, has_map, sdf, map_origin, resolution, outside_occupied, robot_radius):
    """Add node n: the constant (v, w) arc of ``edge_time`` s from ``parent``, unless it touches the
    map or its risk is 1. Returns whether it was added."""
    x = states[parent, 0]
    y = states[parent, 1]
    th = states[parent, 2]
    ax = x
    ay = y
    ath = th
    for j in range(edge_t.shape[0]):
        t = edge_t[j]
        if abs(w) < 1e-6:
            ax = x + v * math.cos(th) * t
            ay = y + v * math.sin(th) * t
            ath = th
        else:
            ath = th + w * t
            ax = x + v / w * (math.sin(ath) - math.sin(th))
            ay = y - v / w * (math.cos(ath) - math.cos(th))
        if has_map and map_distance(ax, ay, sdf, map_origin[0], map_origin[1], resolution, outside_occupied) <= robot_radius:
            return False
    t_new = times[parent] + edge_time
    risk = node_risk(ax, ay, t_new, pos, vel, d_c, sigma0, growth, gl_x, gl_w)
    if risk >= 1.0 - 1e-12:
        return False
    states[n, 0] = ax
    states[n, 1] = ay
    states[n, 2] = ath
    times[n] = t_new
    parents[n] = parent
    logp[n] = logp[parent] + math.log1p(-risk)
    length[n] = length[parent] + v * edge_time
    ctrl[n, 0] = v
    ctrl[n, 1] = w
    return True


@_jit
def grow_tree(root, goal, controls, local_ends, previous, edge_t, edge_time, max_depth, nodes, goal_bias, lo, hi, draws,
              pos, vel, d_c, sigma0, growth, gl_x, gl_w, has_map, sdf, map_origin, resolution, outside_occupied,
              robot_radius, states, times, parents, logp, length, ctrl):
    """Grow one cycle's tree into the preallocated arrays (node 0 is the root, already filled).

    Seeds the branch ``previous`` (k, 2) controls from the root, then samples: a target (the goal
    with probability ``goal_bias``, else uniform in [lo, hi]), the nearest node that may still be
    extended (t + edge_time <= max_depth), and of its arcs (``local_ends`` (C, 3): each control's
    end pose from the origin) the untried one ending closest to the target that is feasible; at
    most 4 ``nodes`` attempts. Returns (number of nodes, number of ``draws`` used)."""
    n = 1
    node = 0
    for k in range(previous.shape[0]):
        if times[node] + edge_time > max_depth:
            break
        if not _extend(node, previous[k, 0], previous[k, 1], n, states, times, parents, logp, length, ctrl, edge_t,
                       edge_time, pos, vel, d_c, sigma0, growth, gl_x, gl_w, has_map, sdf, map_origin, resolution,
                       outside_occupied, robot_radius):
            break
        node = n
        n += 1
    n_controls = controls.shape[0]
    used = np.zeros((states.shape[0], n_controls), dtype=np.bool_)
    dist = np.empty(n_controls)
    u = 0
    attempts = 0
    while n < nodes and attempts < 4 * nodes:
        attempts += 1
        if draws[u] < goal_bias:
            tx = goal[0]
            ty = goal[1]
            u += 1
        else:
            tx = lo[0] + (hi[0] - lo[0]) * draws[u + 1]
            ty = lo[1] + (hi[1] - lo[1]) * draws[u + 2]
            u += 3
        parent = -1
        best = np.inf
        for i in range(n):
            if times[i] + edge_time <= max_depth + 1e-9:
                dx = states[i, 0] - tx
                dy = states[i, 1] - ty
                d = math.sqrt(dx * dx + dy * dy)
                if parent < 0 or d < best:
                    best = d
                    parent = i
        if parent < 0:
            break
        c = math.cos(states[parent, 2])
        s = math.sin(states[parent, 2])
        for k in range(n_controls):
            ex = states[parent, 0] + c * local_ends[k, 0] - s * local_ends[k, 1]
            ey = states[parent, 1] + s * local_ends[k, 0] + c * local_ends[k, 1]
            dx = ex - tx
            dy = ey - ty
            dist[k] = math.sqrt(dx * dx + dy * dy)
        order = np.argsort(dist, kind="mergesort")
        for k in order:
            if used[parent, k]:
                continue
            used[parent, k] = True
            if _extend(parent, controls[k, 0], controls[k, 1], n, states, times, parents, logp, length, ctrl, edge_t,
                       edge_time, pos, vel, d_c, sigma0, growth, gl_x, gl_w, has_map, sdf, map_origin, resolution,
                       outside_occupied, robot_radius):
                n += 1
                break
    return n, u
