"""Individual Disturbance (paper, section "Individual Disturbance Modeling", Algorithms 1 and 2;
notes, IDP).

Pairwise cost (symmetric; zero when the two trajectories never come within ``d_cut``):

    psi_ped(a, b) = c_ped * max_k gamma^(k-1) exp(-b (|a(t_k) - b(t_k)| - th_peer))

computed as c_ped exp(max_k [(k-1) ln gamma - b |a - b|] + b th_peer), so one exp per pair of
samples. Per-sample cost of pedestrian i against the others' current weights, and the update
(a best response from the NID prior, damping alpha, log space; docs/method.md says why this reads
the paper's variational update):

    gamma_i(y) = sum_{j != i} (1/m) sum_z psi_ped(tau_iy, tau_jz) w_jz + u_i(y)
    u_i(y)     = c_obs 1[tau_iy hits a wall] + u_r,i(y)                       (u_r in TID only)
    u_r,i(y)   = c_robot max_k gamma^(k-1) exp(-(|tau_iy(t_k) - r(t_k)| - th_robot) / sigma_i)
    log w_iy  <- (1 - alpha) log w_iy - alpha gamma_i(y);  log w_i <- log w_i - log mean_y exp(log w_iy)

in Gauss-Seidel order (pedestrians in index order, each using the newest weights); sigma_i is the
aware or the shorter unaware range (:func:`robot_costs`; ``robot_term = "indicator"`` is the
paper's c_robot 1[min_k |tau_iy - r| < th_robot] aware_i). Pedestrians linked by non-zero psi form
interaction groups; psi is zero across groups, so every group is an independent game, solved to its
fixed point:

    stop (converged) when max_{i in G} 0.5 sum_y |w_iy^(l+1) - w_iy^(l)| / m < tolerance, or
    before the first round when J_c(G) <= epsilon * max(1, ordered linked pairs of G) (kept as is),
    J_c(G) = sum_{i in G} [ sum_{j in G, j != i} (1/m^2) w_i^T Psi_ij w_j + (1/m) w_i . u_i ];
    otherwise after max_rounds rounds (not converged).

(A single stop over all pedestrians would run far-away groups a different number of rounds in PID
and TID and report a disturbance of people the robot never comes near.) PID is solved once per
cycle; a candidate's TID solves only the groups where its robot term is non-zero: every other
group's TID is its PID, exactly. Candidates with the same robot term over a group's samples share
one solve. Inside a touched group the TID starts from the PID and re-solves only an active set,
grown from the people the robot term moves by everyone whose best response the change moves by
``active_tolerance`` or more (:func:`solve_group_active`; ``tid_solver = "full"`` re-solves the
whole group from the NID).

Wasserstein distance per pedestrian, with the empirical masses w / sum(w) on the shared samples
and d(tau, tau') = mean_k |tau(t_k) - tau'(t_k)|:
- ``argmax`` (the paper's deterministic form): W_i = d(tau_i[argmax TID], tau_i[argmax PID]),
  ties (within ``tie_tolerance`` in log weight) going to the lowest index, sample 0 the NID mean;
- ``exact`` (default): the discrete W1 optimal-transport cost of the difference of the masses
  (d is a metric), by POT's network simplex (:func:`exact_w1`).
IDP_k = max_i W_i.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mipcli.geometry import StaticMap

from mipcli.planning.config import IDPConfig
from mipcli.planning.nid import NIDSamples

try:  # numba speeds up the pairwise kernel (docs/performance.md); numpy is the fallback.
    import numba as _numba
except ImportError:  # pragma: no cover - numba is installed in the project's venv
    _numba = None

# POT is a core dependency (docs/dependencies.md); scipy's LP stands in only where it will not import.
try:
    import ot as _ot
except ImportError:  # pragma: no cover - a broken POT install
    _ot = None
try:  # POT's network simplex without ot.emd2's argument checks: 2.6x less per 64-sample problem
    from ot.lp.emd_wrap import emd_c as _emd_c
except ImportError:  # pragma: no cover - another POT layout: ot.emd2 then
    _emd_c = None

HAVE_POT = _ot is not None
COMPILED_BATCH = 256  # batches with B * m up to this use the compiled Gauss-Seidel loop
# The graded robot term is capped at c_robot e^30 inside th_robot: a short unaware range would
# otherwise overflow (float32 products), and any such sample's weight is already e^-30 or less.
MAX_EXPONENT = 30.0


# ---------------------------------------------------------------------------------------------
# pairwise cost
# ---------------------------------------------------------------------------------------------
def distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| over the last axis (length 2), broadcasting; np.hypot is several times faster than
    np.linalg.norm on these shapes."""
    return np.hypot(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1])


def _pair_kernel_numpy(a: np.ndarray, b: np.ndarray, log_discount: np.ndarray, bcoef: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """For (C, m, T, 2) sample sets a, b: (C, m, m) max_k [log_discount_k - b d_k] and min_k d_k,
    with d_k^2 = |a_k|^2 + |b_k|^2 - 2 a_k . b_k from batched matrix products."""
    at = a.transpose(0, 2, 1, 3)  # (C, T, m, 2)
    bt = b.transpose(0, 2, 3, 1)  # (C, T, 2, m)
    d2 = (at * at).sum(-1)[..., :, None] + (bt * bt).sum(-2)[..., None, :] - 2.0 * (at @ bt)
    d = np.sqrt(np.maximum(d2, 0.0))
    expo = (log_discount[None, :, None, None] - bcoef * d).max(axis=1)
    return expo, d.min(axis=1)


if _numba is not None:

    @_numba.njit(cache=True, fastmath=True)
    def _pair_kernel_numba(tx, ty, mx, my, spread, pi, pj, log_discount, bcoef, scale, d_cut, out, row_max
                           ):  # pragma: no cover - compiled
        # tx, ty (n, T, m): the innermost loop runs over the other pedestrian's samples, contiguous.
        # Writes psi = scale * exp(max_k [log_discount_k - b d_k]) into out (P, m, m), 0 where
        # min_k d_k > d_cut, and each row's largest value into row_max (P, m). With j's mean and
        # spread (mx, my, spread (n, T)), lb_k = |tau_iy(t_k) - mu_j(t_k)| - spread_j(t_k) bounds
        # every d_k from below: a row with lb_k > d_cut at every step is zero, and a step with
        # lb_k > d_cut + (log_discount_0 - log_discount_T-1) / b can neither pass the cut-off nor
        # give the maximum of a non-zero entry (a step within d_cut beats it), so it is skipped.
        npair = pi.size
        T = tx.shape[1]
        m = tx.shape[2]
        best = np.empty(m, dtype=tx.dtype)
        low = np.empty(m, dtype=tx.dtype)
        steps = np.empty(T, dtype=np.int64)
        cut2 = d_cut * d_cut
        reach = d_cut + (log_discount[0] - log_discount[T - 1]) / bcoef
        for p in range(npair):
            i = pi[p]
            j = pj[p]
            for y in range(m):
                near = False
                ns = 0
                for k in range(T):
                    dx = tx[i, k, y] - mx[j, k]
                    dy = ty[i, k, y] - my[j, k]
                    lb = np.sqrt(dx * dx + dy * dy) - spread[j, k]
                    if lb <= d_cut:
                        near = True
                    if lb <= reach:
                        steps[ns] = k
                        ns += 1
                row_max[p, y] = 0.0
                if not near:
                    for z in range(m):
                        out[p, y, z] = 0.0
                    continue
                for z in range(m):
                    best[z] = -1e30
                    low[z] = 1e30
                for q in range(ns):
                    k = steps[q]
                    ax = tx[i, k, y]
                    ay = ty[i, k, y]
                    lk = log_discount[k]
                    bx = tx[j, k]
                    by = ty[j, k]
                    for z in range(m):
                        dx = ax - bx[z]
                        dy = ay - by[z]
                        d2 = dx * dx + dy * dy
                        best[z] = max(best[z], lk - bcoef * np.sqrt(d2))
                        low[z] = min(low[z], d2)
                top = 0.0
                for z in range(m):
                    # float32 exp (best is float32; relative error ~1e-7, below the coordinates')
                    v = scale * np.exp(best[z]) if low[z] <= cut2 else 0.0
                    out[p, y, z] = v
                    top = max(top, v)
                row_max[p, y] = top

    @_numba.njit(cache=True, fastmath=True, inline="always")
    def _closest2(sx, sy, rx, ry, i, k, y):  # pragma: no cover - compiled
        # min_t |tau_iy(t) - r_k(t)|^2
        low = 1e300
        for t in range(sx.shape[2]):
            dx = sx[i, y, t] - rx[k, t]
            dy = sy[i, y, t] - ry[k, t]
            low = min(low, dx * dx + dy * dy)
        return low

    @_numba.njit(cache=True, fastmath=True)
    def _hits_kernel_numba(sx, sy, rx, ry, kk, ii, threshold):  # pragma: no cover - compiled
        m = sx.shape[1]
        T = sx.shape[2]
        out = np.zeros((kk.size, m), dtype=np.bool_)
        th2 = threshold * threshold
        for p in range(kk.size):
            k = kk[p]
            i = ii[p]
            for y in range(m):
                low = _closest2(sx, sy, rx, ry, i, k, y)
                out[p, y] = low < th2
        return out

    @_numba.njit(cache=True, fastmath=True)
    def _robot_cost_kernel(sx, sy, rx, ry, kk, ii, log_discount, inv_before, inv_after, notice, threshold, reach,
                           scale):  # pragma: no cover - compiled
        # scale * exp(max_t [log_discount_t - (d_t - threshold) b_t]), b_t = inv_before[i] before the
        # pair's notice step and inv_after[i] from it on (notice 0: inv_after throughout); 0 beyond
        # the pair's reach. Written as max_t [... - b_t d_t + (b_t - b_after) threshold] + b_after
        # threshold, so a constant b adds its threshold once, outside the maximum.
        m = sx.shape[1]
        T = sx.shape[2]
        out = np.zeros((kk.size, m))
        for p in range(kk.size):
            k = kk[p]
            i = ii[p]
            s = notice[p]
            b1 = inv_after[i]
            r2 = reach[p] * reach[p]
            for y in range(m):
                # The square roots only for the samples that come within reach (most do not).
                low = _closest2(sx, sy, rx, ry, i, k, y)
                if low > r2:
                    continue
                best = -1e300
                for t in range(T):
                    dx = sx[i, y, t] - rx[k, t]
                    dy = sy[i, y, t] - ry[k, t]
                    if t < s:
                        b = inv_before[i]
                        best = max(best, log_discount[t] - b * np.sqrt(dx * dx + dy * dy) + (b - b1) * threshold)
                    else:
                        best = max(best, log_discount[t] - b1 * np.sqrt(dx * dx + dy * dy))
                out[p, y] = scale * np.exp(min(best + b1 * threshold, MAX_EXPONENT))
        return out

    # Reassociation (vectorised dot products) without the no-NaN / no-inf assumptions: the
    # solvers start their maxima at -inf.
    _GS_MATH = {"reassoc", "contract", "arcp", "nsz"}

    @_numba.njit(cache=True, fastmath=_GS_MATH)
    def _pair_terms(a, adj_ptr, adj_pair, adj_other, adj_first, psi, rows_nz, w, use, part, low):  # pragma: no cover
        # part[y] = sum over a's pairs where a is first of sum_z psi[y, z] w_other[z] (J_c counts
        # these), low[y] the same over the pairs where a is second (psi's rows are the other's
        # samples); only neighbours with use[other] are summed. Returns whether any was.
        m = part.size
        for y in range(m):
            part[y] = 0.0
            low[y] = 0.0
        found = False
        for e in range(adj_ptr[a], adj_ptr[a + 1]):
            o = adj_other[e]
            if not use[o]:
                continue
            found = True
            P = psi[adj_pair[e]]
            nz = rows_nz[adj_pair[e]]
            wo = w[o]
            if adj_first[e]:
                for y in range(m):
                    if nz[y]:
                        acc = 0.0
                        for z in range(m):
                            acc += P[y, z] * wo[z]
                        part[y] += acc
            else:
                for y in range(m):
                    c = wo[y]
                    if nz[y] and c != 0.0:
                        for z in range(m):
                            low[z] += c * P[y, z]
        return found

    @_numba.njit(cache=True, fastmath=_GS_MATH)
    def _best_response(new, logw_a, gam, damping, floor, out_w):  # pragma: no cover - compiled
        # new = (1 - alpha) log w - alpha gamma, normalised to mean weight 1 (out_w, and new in
        # log space); returns 0.5 sum |out_w - previous w| / m is left to the caller.
        m = gam.size
        top = -np.inf
        for y in range(m):
            new[y] = (1.0 - damping) * logw_a[y] - damping * gam[y]
            top = max(top, new[y])
        total = 0.0
        for y in range(m):
            out_w[y] = np.exp(max(new[y] - top, floor))
            total += out_w[y]
        mean = total / m
        shift = top + np.log(mean)
        for y in range(m):
            out_w[y] /= mean
            new[y] -= shift

    @_numba.njit(cache=True, fastmath=_GS_MATH)
    def _gs_kernel(adj_ptr, adj_pair, adj_other, adj_first, psi, rows_nz, unary, init, max_rounds, threshold, tolerance,
                   damping, floor):  # pragma: no cover - compiled
        # The best-response rounds of solve_group (its docstring), one batch entry at a time, on
        # the group's pair costs psi (each pair stored once; a member's row and column sums).
        B, s, m = unary.shape
        inv_m = 1.0 / m
        logw = init.copy()
        rounds = np.zeros(B, dtype=np.int64)
        converged = np.zeros(B, dtype=np.bool_)
        w = np.empty((s, m))
        use = np.ones(s, dtype=np.bool_)
        gam = np.empty(m)
        part = np.empty(m)
        low = np.empty(m)
        new = np.empty(m)
        e = np.empty(m)
        for b in range(B):
            for a in range(s):
                for y in range(m):
                    w[a, y] = np.exp(max(logw[b, a, y], floor))
            for rnd in range(max_rounds):
                jc = 0.0
                change = 0.0
                for a in range(s):
                    _pair_terms(a, adj_ptr, adj_pair, adj_other, adj_first, psi, rows_nz, w, use, part, low)
                    for y in range(m):
                        u = unary[b, a, y]
                        jc += w[a, y] * (u + 2.0 * inv_m * part[y])
                        gam[y] = u + inv_m * (part[y] + low[y])
                    _best_response(new, logw[b, a], gam, damping, floor, e)
                    tv = 0.0
                    for y in range(m):
                        tv += abs(e[y] - w[a, y])
                        w[a, y] = e[y]
                        logw[b, a, y] = new[y]
                    change = max(change, 0.5 * tv / m)
                if rnd == 0 and jc / m <= threshold:
                    # J_c of the starting state is already below Algorithm 1's threshold: keep it.
                    logw[b] = init[b]
                    converged[b] = True
                    break
                rounds[b] = rnd + 1
                if change < tolerance:
                    converged[b] = True
                    break
        return logw, rounds, converged

    @_numba.njit(cache=True, fastmath=_GS_MATH)
    def _field_kernel(adj_ptr, adj_pair, adj_other, adj_first, psi, rows_nz, w):  # pragma: no cover - compiled
        # (s, m) (1/m) sum_j Psi_ij w_j of every member against the weights w (s, m).
        s, m = w.shape
        out = np.empty((s, m))
        use = np.ones(s, dtype=np.bool_)
        part = np.empty(m)
        low = np.empty(m)
        for a in range(s):
            _pair_terms(a, adj_ptr, adj_pair, adj_other, adj_first, psi, rows_nz, w, use, part, low)
            for y in range(m):
                out[a, y] = (part[y] + low[y]) / m
        return out

    @_numba.njit(cache=True, fastmath=_GS_MATH)
    def _select(a, active, live, act, adj_ptr, adj_pair, adj_other, pair_max, dnorm, delta_max, sel
                ):  # pragma: no cover - compiled
        # The live batch entries where member a is active (active=True), or inactive and possibly
        # moved: the bound sum_o max(Psi_ao) dnorm_o over its active neighbours reaches delta_max.
        nsel = 0
        for b in range(live.size):
            if not live[b] or act[b, a] != active:
                continue
            if not active:
                bound = 0.0
                for e in range(adj_ptr[a], adj_ptr[a + 1]):
                    if act[b, adj_other[e]]:
                        bound += pair_max[adj_pair[e]] * dnorm[b, adj_other[e]]
                if bound < delta_max:
                    continue
            sel[nsel] = b
            nsel += 1
        return nsel

    @_numba.njit(cache=True, fastmath=_GS_MATH)
    def _delta_terms(a, active, live, adj_ptr, adj_pair, adj_other, adj_first, psi, rows_nz, pair_max, dnorm,
                     delta_max, dw, act, sel, part, low, has, zero):  # pragma: no cover - compiled
        # For the batch entries _select picks (sel[:nsel], nsel returned): part[b], low[b] as in
        # _pair_terms over the neighbours o with act[b, o], weighted by the changes dw[b, o] (in
        # psi's precision: ``zero`` is its 0). Each pair's psi is read once for the whole batch.
        nsel = _select(a, active, live, act, adj_ptr, adj_pair, adj_other, pair_max, dnorm, delta_max, sel)
        if nsel == 0:
            return 0
        m = part.shape[1]
        for q in range(nsel):
            b = sel[q]
            has[b] = False
            for y in range(m):
                part[b, y] = zero
                low[b, y] = zero
        for e in range(adj_ptr[a], adj_ptr[a + 1]):
            o = adj_other[e]
            P = psi[adj_pair[e]]
            nz = rows_nz[adj_pair[e]]
            first = adj_first[e]
            for q in range(nsel):
                b = sel[q]
                if not act[b, o]:
                    continue
                has[b] = True
                wo = dw[b, o]
                if first:
                    for y in range(m):
                        if nz[y]:
                            acc = zero
                            for z in range(m):
                                acc += P[y, z] * wo[z]
                            part[b, y] += acc
                else:
                    for y in range(m):
                        c = wo[y]
                        if nz[y] and c != zero:
                            for z in range(m):
                                low[b, z] += c * P[y, z]
        return nsel

    @_numba.njit(cache=True, fastmath=_GS_MATH)
    def _grow(which, tol, adj_ptr, adj_pair, adj_other, adj_first, psi, rows_nz, pair_max, field, base, br0,
              logw, dw, dnorm, act, sel, part, low, has, grew, gam, new, e, floor, zero):  # pragma: no cover
        # For the batch entries in which: every inactive member k whose best response to the
        # active members' weights differs from its best response to the PID weights by TV >= tol
        # joins the active set (grew[b]).
        s = act.shape[1]
        m = part.shape[1]
        # A member's cost moves by at most delta = sum_o max(Psi_ko) dnorm_o, and its best
        # response by at most TV (e^(2 delta) - 1) / 2: below tol it cannot join.
        delta_max = 0.5 * np.log1p(2.0 * tol)
        for b in range(which.size):
            grew[b] = False
        for k in range(s):
            nsel = _delta_terms(k, False, which, adj_ptr, adj_pair, adj_other, adj_first, psi, rows_nz, pair_max,
                                dnorm, delta_max, dw, act, sel, part, low, has, zero)
            for q in range(nsel):
                b = sel[q]
                if not has[b]:
                    continue
                for y in range(m):
                    gam[y] = field[k, y] + base[k, y] + (part[b, y] + low[b, y]) / m
                _best_response(new, logw[b, k], gam, 1.0, floor, e)
                tv = 0.0
                for y in range(m):
                    tv += abs(e[y] - br0[k, y])
                if 0.5 * tv / m < tol:
                    continue
                act[b, k] = True
                grew[b] = True

    @_numba.njit(cache=True, fastmath=_GS_MATH)
    def _active_kernel(adj_ptr, adj_pair, adj_other, adj_first, psi, rows_nz, pair_max, field, base, robot, logw0,
                       br0, max_rounds, tolerance, grow_tolerance, max_active, damping, floor, dw, part, low
                       ):  # pragma: no cover - compiled
        # The active-set TID of solve_group_active (its docstring) for B candidates in lockstep
        # (each one's rounds are its own; the batch shares the reads of psi). Members outside a
        # candidate's active set hold their PID weights w0; the PID field is precomputed, so a
        # member's cost is field + (1/m) sum over its active neighbours of Psi (w - w0).
        B, s, m = robot.shape
        inv_m = 1.0 / m
        w0 = np.empty((s, m))
        for a in range(s):
            for y in range(m):
                w0[a, y] = np.exp(max(logw0[a, y], floor))
        # dw (B, s, m), part, low (B, m): zeroed buffers in psi's precision.
        zero = dw[0, 0, 0]
        logw = np.empty((B, s, m))
        act = np.zeros((B, s), dtype=np.bool_)
        live = np.zeros(B, dtype=np.bool_)
        rounds = np.zeros(B, dtype=np.int64)
        converged = np.zeros(B, dtype=np.bool_)
        change = np.zeros(B)
        grew = np.zeros(B, dtype=np.bool_)
        has = np.zeros(B, dtype=np.bool_)
        sel = np.empty(B, dtype=np.int64)
        dnorm = np.zeros((B, s))  # mean_z |w_oz - w0_oz| of each active member
        gam, new, e = np.empty(m), np.empty(m), np.empty(m)
        for b in range(B):
            for a in range(s):
                for y in range(m):
                    logw[b, a, y] = logw0[a, y]
                    if robot[b, a, y] != 0.0:
                        act[b, a] = True
                live[b] = live[b] or act[b, a]
            converged[b] = not live[b]
        for rnd in range(max_rounds):
            nlive = 0
            for b in range(B):
                change[b] = 0.0
                grew[b] = False
                if live[b]:
                    nlive += 1
            if nlive == 0:
                break
            for a in range(s):
                nsel = _delta_terms(a, True, live, adj_ptr, adj_pair, adj_other, adj_first, psi, rows_nz, pair_max,
                                    dnorm, 0.0, dw, act, sel, part, low, has, zero)
                for q in range(nsel):
                    b = sel[q]
                    for y in range(m):
                        gam[y] = field[a, y] + base[a, y] + robot[b, a, y] + inv_m * (part[b, y] + low[b, y])
                    _best_response(new, logw[b, a], gam, damping, floor, e)
                    tv = 0.0
                    l1 = 0.0
                    for y in range(m):
                        # w0 + dw is the current weight (to dw's precision): no exp per sample.
                        tv += abs(e[y] - (w0[a, y] + dw[b, a, y]))
                        dw[b, a, y] = e[y] - w0[a, y]
                        l1 += abs(e[y] - w0[a, y])
                        logw[b, a, y] = new[y]
                    dnorm[b, a] = l1 / m
                    change[b] = max(change[b], 0.5 * tv / m)
            # Grow each set by every other member whose best response the change moves by
            # grow_tolerance or more (each round: the set grows a ring while it converges).
            _grow(live, grow_tolerance, adj_ptr, adj_pair, adj_other, adj_first, psi, rows_nz, pair_max, field, base,
                  br0, logw, dw, dnorm, act, sel, part, low, has, grew, gam, new, e, floor, zero)
            for b in range(B):
                if live[b]:
                    rounds[b] = rnd + 1
                    if change[b] < tolerance and not grew[b]:
                        converged[b] = True
                        live[b] = False
                    elif grew[b]:
                        size = 0
                        for a in range(s):
                            size += act[b, a]
                        if size > max_active:
                            # Left to the caller's whole-group solve (rounds < 0 says so).
                            live[b] = False
                            rounds[b] = -1
        return logw, act, rounds, converged

    @_numba.njit(cache=True)
    def _within_reach_kernel(rx, ry, mx, my, spread, reach):  # pragma: no cover - compiled
        # (K, n): some step k with |r_k - mean_ik| - spread_ik <= reach_i (robot_costs' prefilter).
        # math.hypot is numpy's hypot bit for bit; hypot >= max(|dx|, |dy|) skips most far steps
        # without it, and the first step within reach ends the scan (the min is not needed).
        K, T = rx.shape
        n = mx.shape[0]
        out = np.zeros((K, n), dtype=np.bool_)
        for k in range(K):
            for i in range(n):
                for t in range(T):
                    dx = rx[k, t] - mx[i, t]
                    dy = ry[k, t] - my[i, t]
                    if max(abs(dx), abs(dy)) - spread[i, t] > reach[i]:
                        continue
                    if math.hypot(dx, dy) - spread[i, t] <= reach[i]:
                        out[k, i] = True
                        break
        return out

    @_numba.njit(cache=True, fastmath=True)
    def _sample_distances_kernel(sx, sy, rows, out):  # pragma: no cover - compiled
        # out[i] = mean_k |tau_iy(t_k) - tau_iz(t_k)| for the pedestrians i in rows.
        m = sx.shape[1]
        T = sx.shape[2]
        for r in range(rows.size):
            i = rows[r]
            for y in range(m):
                out[i, y, y] = 0.0
                for z in range(y + 1, m):
                    acc = 0.0
                    for t in range(T):
                        dx = sx[i, y, t] - sx[i, z, t]
                        dy = sy[i, y, t] - sy[i, z, t]
                        acc += np.sqrt(dx * dx + dy * dy)
                    out[i, y, z] = acc / T
                    out[i, z, y] = acc / T

    @_numba.njit(cache=True, fastmath=True)
    def _w1_bounds_kernel(q, p, sx, sy, radius, kk, ii):  # pragma: no cover - compiled
        # For the entries (kk, ii): the lower bound mean_k |sum_y (q - p)_y tau_iy(t_k)| and the
        # upper bound sum_y |q - p|_y radius[i, y], radius = mean_k |tau_iy(t_k) - tau_i0(t_k)|
        # (wasserstein's comment).
        m = sx.shape[1]
        T = sx.shape[2]
        lower = np.zeros(kk.size)
        upper = np.zeros(kk.size)
        diff = np.empty(m)
        ax = np.empty(T)
        ay = np.empty(T)
        for e in range(kk.size):
            k = kk[e]
            i = ii[e]
            for y in range(m):
                diff[y] = q[k, i, y] - p[i, y]
            # Samples outer, steps inner: the (n, m, T) coordinates are read contiguously.
            ax[:] = 0.0
            ay[:] = 0.0
            for y in range(m):
                d = diff[y]
                for t in range(T):
                    ax[t] += d * sx[i, y, t]
                    ay[t] += d * sy[i, y, t]
            acc = 0.0
            for t in range(T):
                acc += np.sqrt(ax[t] * ax[t] + ay[t] * ay[t])
            lower[e] = acc / T
            up = 0.0
            for y in range(m):
                up += abs(diff[y]) * radius[i, y]
            upper[e] = up
        return lower, upper


def _monotone_plan_py(diff, dist, order):  # compiled below where numba is installed
    # Cost of the north-west-corner plan of the excess (diff > 0) onto the deficit (diff < 0)
    # with both taken in ``order`` (wasserstein's comment); stops when either side runs out.
    m = diff.size
    a = 0
    b = 0
    s = 0.0
    t = 0.0
    y = 0
    z = 0
    total = 0.0
    while True:
        if s <= 0.0:
            while a < m and diff[order[a]] <= 0.0:
                a += 1
            if a == m:
                break
            y = order[a]
            s = diff[y]
            a += 1
        if t <= 0.0:
            while b < m and diff[order[b]] >= 0.0:
                b += 1
            if b == m:
                break
            z = order[b]
            t = -diff[z]
            b += 1
        f = min(s, t)
        total += f * dist[y, z]
        s -= f
        t -= f
    return total


_monotone_plan_kernel = _numba.njit(cache=True)(_monotone_plan_py) if _numba is not None else _monotone_plan_py


def principal_order(samples: np.ndarray) -> np.ndarray:
    """Order of one pedestrian's samples (m, T, 2) along the principal axis of their time-mean
    positions (the direction of largest spread, angle 0.5 atan2(2 c_xy, c_xx - c_yy) of their
    covariance); the monotone plan of :func:`monotone_upper` pairs excess and deficit along it.
    (The first principal axis of the whole paths in R^{2T} pruned as many solves at 30 people
    and an SVD per pedestrian cost 0.5 ms.)"""
    centre = samples.mean(axis=1)
    centre = centre - centre.mean(axis=0)
    cxx, cyy = float(centre[:, 0] @ centre[:, 0]), float(centre[:, 1] @ centre[:, 1])
    cxy = float(centre[:, 0] @ centre[:, 1])
    angle = 0.5 * np.arctan2(2.0 * cxy, cxx - cyy)
    return np.argsort(centre @ np.array([np.cos(angle), np.sin(angle)]), kind="stable")


def monotone_upper(a: np.ndarray, b: np.ndarray, dist: np.ndarray, order: np.ndarray) -> float:
    """Upper bound of W1(a, b) (masses on a shared support, each summing to 1, ground cost
    ``dist`` (m, m) a metric): the cost of the feasible plan that moves the excess (a - b)+ onto
    the deficit (b - a)+ in the north-west-corner order of ``order`` (:func:`principal_order`),
    the mass both hold staying put. O(m) with the distances given."""
    diff = np.ascontiguousarray(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
    return float(_monotone_plan_kernel(diff, np.ascontiguousarray(dist, dtype=float),
                                       np.ascontiguousarray(order, dtype=np.int64)))


def pairwise_psi(*, nid: NIDSamples, pairs: np.ndarray, config: IDPConfig, use_numba: bool | None = None,
                 dtype=np.float64, with_row_max: bool = False):
    """(P, m, m) psi_ped(tau_{i,y}, tau_{j,z}) for the pedestrian pairs ``pairs`` (P, 2), cut off
    to 0 where min_k |tau_iy(t_k) - tau_jz(t_k)| > d_cut, as ``dtype``; see the module docstring.
    ``with_row_max``: also each row's largest value (P, m), returned second."""
    psi, row_max = _pairwise_psi(nid, pairs, config, use_numba, dtype)
    return (psi, row_max) if with_row_max else psi


def _pairwise_psi(nid: NIDSamples, pairs: np.ndarray, config: IDPConfig, use_numba: bool | None, dtype):
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    m, T = nid.m, nid.times.size
    if pairs.shape[0] == 0:
        return np.empty((0, m, m), dtype=dtype), np.zeros((0, m))
    log_discount = np.arange(T) * np.log(config.gamma)
    use_numba = config.use_numba if use_numba is None else use_numba
    if use_numba and _numba is not None:
        # float32 coordinates: twice the SIMD width; psi's relative error stays below 1e-6.
        tx, ty = nid.time_major_xy(np.float32)
        mean = nid.mean.astype(np.float32)
        # The spread widened by 1 mm against float32's rounding (the row test must stay a bound).
        spread = (nid.spread + 1e-3).astype(np.float32)
        out = np.empty((pairs.shape[0], m, m), dtype=dtype)
        row_max = np.empty((pairs.shape[0], m))
        _pair_kernel_numba(tx, ty, np.ascontiguousarray(mean[..., 0]), np.ascontiguousarray(mean[..., 1]), spread,
                           pairs[:, 0].copy(), pairs[:, 1].copy(), log_discount.astype(np.float32),
                           np.float32(config.b), config.c_ped * np.exp(config.b * config.th_peer),
                           np.float32(min(config.d_cut, 1e30)), out, row_max)
        return out, row_max
    else:
        chunk = max(1, int(4e6 // (m * m * T)))
        expo = np.empty((pairs.shape[0], m, m))
        dmin = np.empty((pairs.shape[0], m, m))
        for s in range(0, pairs.shape[0], chunk):
            sl = slice(s, s + chunk)
            expo[sl], dmin[sl] = _pair_kernel_numpy(nid.samples[pairs[sl, 0]], nid.samples[pairs[sl, 1]],
                                                    log_discount, config.b)
    psi = config.c_ped * np.exp(expo + config.b * config.th_peer)
    psi[dmin > config.d_cut] = 0.0
    return psi.astype(dtype, copy=False), psi.max(axis=2)


def candidate_pairs(nid: NIDSamples, d_cut: float) -> np.ndarray:
    """(P, 2) pairs i < j whose sample clouds can come within ``d_cut``: min_k |mu_i - mu_j| -
    spread_i - spread_j <= d_cut (a bound, so no pair with non-zero psi is missed)."""
    n = nid.n
    if n < 2:
        return np.empty((0, 2), dtype=np.int64)
    iu, ju = np.triu_indices(n, k=1)
    gap = distance(nid.mean[iu], nid.mean[ju]) - nid.spread[iu] - nid.spread[ju]
    keep = gap.min(axis=1) <= d_cut
    return np.stack([iu[keep], ju[keep]], axis=1).astype(np.int64)


def obstacle_hits(nid: NIDSamples, static_map: StaticMap | None, radius: float) -> np.ndarray:
    """(n, m) bool: sample comes closer than ``radius`` m to a wall at some step."""
    if static_map is None or nid.n == 0 or not static_map.occupied.any():
        return np.zeros((nid.n, nid.m), dtype=bool)
    return (static_map.distance(nid.samples) < radius).any(axis=2)


def robot_hits(nid: NIDSamples, robot_xy: np.ndarray, threshold: float, *, use_numba: bool = True,
               chunk: int = 256) -> np.ndarray:
    """(K, n, m) bool: min_k |tau_iy(t_k) - r_c(t_k)| < ``threshold`` for robot trajectories
    ``robot_xy`` (K, T, 2) on the samples' time grid. Pairs whose mean and spread exclude contact
    are skipped."""
    robot_xy = np.asarray(robot_xy, dtype=float)
    K = robot_xy.shape[0]
    out = np.zeros((K, nid.n, nid.m), dtype=bool)
    if K == 0 or nid.n == 0:
        return out
    gap = distance(robot_xy[:, None], nid.mean[None]) - nid.spread[None]
    kk, ii = np.nonzero(gap.min(axis=2) < threshold)
    if use_numba and _numba is not None:
        sx, sy = nid.split_xy()
        rx, ry = np.ascontiguousarray(robot_xy[..., 0]), np.ascontiguousarray(robot_xy[..., 1])
        out[kk, ii] = _hits_kernel_numba(sx, sy, rx, ry, kk, ii, float(threshold))
        return out
    for s in range(0, kk.size, chunk):
        k, i = kk[s:s + chunk], ii[s:s + chunk]
        d = distance(nid.samples[i], robot_xy[k][:, None])
        out[k, i] = d.min(axis=2) < threshold
    return out


def robot_reach(config: IDPConfig, threshold: float, aware: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pedestrian (n,): the range sigma_i of the graded robot term (``robot_sigma`` if aware,
    ``unaware_range`` times it if not) and the distance beyond which the term is dropped,
    th_robot + sigma_i ln(c_robot / robot_floor) (where even its undiscounted value is below
    ``robot_floor``), m."""
    aware = np.asarray(aware, dtype=bool)
    sigma = np.where(aware, config.robot_sigma, config.unaware_range * config.robot_sigma)
    reach = threshold + sigma * np.log(max(config.c_robot / config.robot_floor, 1.0))
    return sigma, reach


def notice_steps(nid: NIDSamples, robot_xy: np.ndarray, aware: np.ndarray, config: IDPConfig,
                 min_speed: float = 0.2) -> np.ndarray:
    """(K, n) int: the first step k at which pedestrian i, on its constant-velocity path
    ``nid.mean``, would notice the robot of trajectory ``robot_xy`` (K, T, 2): the robot within
    ``awareness_range`` m and within ``awareness_half_fov_deg`` of i's walking direction (the
    body-heading test of :func:`mipcli.awareness.body_heading_aware`, applied to the predicted
    future; someone slower than ``min_speed`` m/s notices it within range). 0 for the pedestrians
    already ``aware``, T (never) when it stays out of view over the horizon."""
    robot_xy = np.asarray(robot_xy, dtype=float)
    K, T = robot_xy.shape[0], nid.times.size
    aware = np.asarray(aware, dtype=bool).reshape(nid.n)
    out = np.where(aware[None, :], 0, T).astype(np.int64) * np.ones((K, 1), dtype=np.int64)
    todo = np.flatnonzero(~aware)
    if K == 0 or todo.size == 0:
        return out
    v = np.asarray(nid.velocities, dtype=float).reshape(nid.n, 2)[todo]
    speed = np.linalg.norm(v, axis=1)
    fwd = v / np.where(speed > 0, speed, 1.0)[:, None]
    rel = robot_xy[:, None, :, :] - nid.mean[todo][None]  # (K, u, T, 2)
    dist = np.linalg.norm(rel, axis=3)
    cos = np.einsum("kutj,uj->kut", rel, fwd) / np.where(dist > 0, dist, 1.0)
    in_view = (cos >= np.cos(np.deg2rad(config.awareness_half_fov_deg))) | (speed < min_speed)[None, :, None]
    seen = (dist <= config.awareness_range) & in_view
    out[:, todo] = np.where(seen.any(axis=2), np.argmax(seen, axis=2), T)
    return out


class AwarenessMemory:
    """Who was judged aware of the robot recently: ``update`` records, per pedestrian id, the last
    time it was judged aware, and returns the flags of now OR-ed with "judged aware within the last
    ``memory`` s" (``IDPConfig.awareness_memory``; 0 returns the flags of now). People who have
    just seen the robot keep the course they adapted while passing it, after it has left their
    view (the regulation phase of Olivier et al. 2012, docs/method.md)."""

    def __init__(self) -> None:
        self.last: dict[int, float] = {}

    def update(self, ids: np.ndarray, aware: np.ndarray, t: float, memory: float) -> np.ndarray:
        ids = np.asarray(ids).reshape(-1)
        aware = np.asarray(aware, dtype=bool).reshape(ids.size)
        for i in ids[aware]:
            self.last[int(i)] = float(t)
        if memory <= 0.0:
            return aware.copy()
        seen = np.array([self.last.get(int(i), -np.inf) for i in ids], dtype=float)
        return aware | (t - seen <= memory + 1e-9)


def robot_costs(nid: NIDSamples, robot_xy: np.ndarray, *, config: IDPConfig, threshold: float,
                aware: np.ndarray) -> np.ndarray:
    """(K, n, m) robot term u_r of every sample for robot trajectories ``robot_xy`` (K, T, 2) on
    the samples' time grid, by ``config.robot_term``:

    - ``"graded"`` (default), the pedestrian-pedestrian cost's form with the robot's range:
      c_robot max_k gamma^(k-1) exp(-(|tau_iy(t_k) - r(t_k)| - th_robot) / sigma_i), sigma_i the
      aware or the (shorter) unaware range, 0 where min_k |tau_iy - r| exceeds the reach of
      :func:`robot_reach`;
    - ``"indicator"`` (the paper's): c_robot 1[min_k |tau_iy - r| < th_robot], aware pedestrians only.

    With ``config.unaware_notice = "view"`` the graded term's range is per candidate and step: an
    unaware pedestrian takes the aware range from the step it would notice the robot on that
    candidate (:func:`notice_steps`) on, the unaware range before it.
    """
    robot_xy = np.asarray(robot_xy, dtype=float)
    K, n, m = robot_xy.shape[0], nid.n, nid.m
    aware = np.asarray(aware, dtype=bool).reshape(n)
    if config.robot_term == "indicator":
        hits = robot_hits(nid, robot_xy, threshold, use_numba=config.use_numba)
        return config.c_robot * (hits & aware[None, :, None])
    if config.robot_term != "graded":
        raise ValueError(f"unknown robot term {config.robot_term!r}")
    out = np.zeros((K, n, m))
    if K == 0 or n == 0:
        return out
    log_discount = np.arange(nid.times.size) * np.log(config.gamma)
    if config.unaware_notice == "view" and not np.all(aware):
        return _robot_costs_notice(nid, robot_xy, config, threshold, aware, log_discount, out)
    sigma, reach = robot_reach(config, threshold, aware)
    if config.use_numba and _numba is not None:
        sx, sy = nid.split_xy()
        rx, ry = np.ascontiguousarray(robot_xy[..., 0]), np.ascontiguousarray(robot_xy[..., 1])
        kk, ii = np.nonzero(_within_reach_kernel(rx, ry, np.ascontiguousarray(nid.mean[..., 0]),
                                                 np.ascontiguousarray(nid.mean[..., 1]),
                                                 np.ascontiguousarray(nid.spread, dtype=float), reach))
        inv = 1.0 / sigma
        out[kk, ii] = _robot_cost_kernel(sx, sy, rx, ry, kk, ii, log_discount, inv, inv, np.zeros(kk.size, np.int64),
                                         float(threshold), np.ascontiguousarray(reach[ii]), float(config.c_robot))
        return out
    gap = distance(robot_xy[:, None], nid.mean[None]) - nid.spread[None]
    kk, ii = np.nonzero(gap.min(axis=2) <= reach[None])
    inv = 1.0 / sigma
    return _robot_costs_numpy(nid, robot_xy, kk, ii, inv_before=inv, inv_after=inv,
                              notice=np.zeros(kk.size, np.int64), reach=reach[ii], log_discount=log_discount,
                              c_robot=config.c_robot, threshold=threshold, out=out)


def _robot_costs_numpy(nid: NIDSamples, robot_xy: np.ndarray, kk: np.ndarray, ii: np.ndarray, *,
                       inv_before: np.ndarray, inv_after: np.ndarray, notice: np.ndarray, reach: np.ndarray,
                       log_discount: np.ndarray, c_robot: float, threshold: float, out: np.ndarray) -> np.ndarray:
    """The numpy form of ``_robot_cost_kernel`` for the pairs (kk, ii): 1/sigma is ``inv_before[i]``
    before the pair's ``notice`` step and ``inv_after[i]`` from it on; ``reach`` per pair."""
    steps = np.arange(nid.times.size)
    for s in range(0, kk.size, 256):
        k, i = kk[s:s + 256], ii[s:s + 256]
        d = distance(nid.samples[i], robot_xy[k][:, None])  # (P, m, T)
        inv = np.where(steps[None, :] < notice[s:s + 256][:, None], inv_before[i][:, None],
                       inv_after[i][:, None])[:, None, :]  # (P, 1, T)
        val = c_robot * np.exp(np.minimum((log_discount[None, None] - inv * (d - threshold)).max(axis=2),
                                          MAX_EXPONENT))
        out[k, i] = np.where(d.min(axis=2) <= reach[s:s + 256][:, None], val, 0.0)
    return out


def _robot_costs_notice(nid: NIDSamples, robot_xy: np.ndarray, config: IDPConfig, threshold: float,
                        aware: np.ndarray, log_discount: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The graded robot term with the range switched from the unaware to the aware one at each
    (candidate, pedestrian)'s notice step (:func:`robot_costs`, ``unaware_notice = "view"``)."""
    T = nid.times.size
    notice = notice_steps(nid, robot_xy, aware, config)  # (K, n)
    sig_after, reach_after = robot_reach(config, threshold, np.ones(nid.n, dtype=bool))
    sig_before, reach_before = robot_reach(config, threshold, aware)
    reach_kn = np.where(notice < T, reach_after[None, :], reach_before[None, :])  # (K, n)
    gap = distance(robot_xy[:, None], nid.mean[None]) - nid.spread[None]
    kk, ii = np.nonzero(gap.min(axis=2) <= reach_kn)
    if kk.size == 0:
        return out
    if config.use_numba and _numba is not None:
        sx, sy = nid.split_xy()
        rx, ry = np.ascontiguousarray(robot_xy[..., 0]), np.ascontiguousarray(robot_xy[..., 1])
        out[kk, ii] = _robot_cost_kernel(sx, sy, rx, ry, kk, ii, log_discount, 1.0 / sig_before,
                                         1.0 / sig_after, np.ascontiguousarray(notice[kk, ii]), float(threshold),
                                         np.ascontiguousarray(reach_kn[kk, ii]), float(config.c_robot))
        return out
    return _robot_costs_numpy(nid, robot_xy, kk, ii, inv_before=1.0 / sig_before, inv_after=1.0 / sig_after,
                              notice=notice[kk, ii], reach=reach_kn[kk, ii], log_discount=log_discount,
                              c_robot=config.c_robot, threshold=threshold, out=out)


def sample_distances(nid: NIDSamples, rows: np.ndarray | None = None, out: np.ndarray | None = None) -> np.ndarray:
    """(n, m, m) d(tau_iy, tau_iz) = mean_k |tau_iy(t_k) - tau_iz(t_k)|, m, for the pedestrians
    ``rows`` (default all) written into ``out`` (default a new zero array)."""
    rows = np.arange(nid.n) if rows is None else np.asarray(rows, dtype=np.int64).reshape(-1)
    out = np.zeros((nid.n, nid.m, nid.m)) if out is None else out
    if _numba is not None:
        sx, sy = nid.split_xy()
        _sample_distances_kernel(sx, sy, rows, out)
        return out
    s = nid.samples[rows]
    out[rows] = distance(s[:, :, None], s[:, None, :]).mean(axis=-1)
    return out


# ---------------------------------------------------------------------------------------------
# interaction groups and the batched Gauss-Seidel solver
# ---------------------------------------------------------------------------------------------
@dataclass(kw_only=True)
class GroupSystem:
    """One interaction group: ``members`` (s,) pedestrian indices in order, the model's pair costs
    ``psi`` (P, m, m) (shared, each pair stored once, rows the first pedestrian's samples), which of
    its rows are not all zero ``rows_nz`` (P, m), each pair's largest cost ``pair_max`` (P,), and
    each member's neighbours as CSR lists: ``adj_ptr`` (s+1,), and per entry ``adj_pair`` (the row of
    psi), ``adj_other`` (the neighbour's local index) and ``adj_first`` (whether the member is the
    pair's first, i.e. psi's rows are its samples). ``ordered_links`` counts each linked pair twice.
    The row lists of the matrix-product solver (:meth:`row_lists`: for each member the flat
    columns of its later / earlier neighbours' samples and the matching rows of Psi^T / m, all-zero
    rows dropped) are built on first use."""

    members: np.ndarray
    psi: np.ndarray
    rows_nz: np.ndarray
    pair_max: np.ndarray
    adj_ptr: np.ndarray
    adj_pair: np.ndarray
    adj_other: np.ndarray
    adj_first: np.ndarray
    ordered_links: int

    _rows: tuple | None = None

    @property
    def m(self) -> int:
        return int(self.psi.shape[-1])

    def kernel_args(self) -> tuple:
        return self.adj_ptr, self.adj_pair, self.adj_other, self.adj_first, self.psi, self.rows_nz

    def row_lists(self) -> tuple:
        """(upper_cols, lower_cols, upper_psi, lower_psi) of the class docstring."""
        if self._rows is None:
            m = self.m
            out = {"upper": ([], []), "lower": ([], [])}
            for a in range(self.members.size):
                sl = slice(self.adj_ptr[a], self.adj_ptr[a + 1])
                for side, first in (("upper", True), ("lower", False)):
                    sel = np.flatnonzero(self.adj_first[sl] == first) + self.adj_ptr[a]
                    if sel.size == 0:
                        out[side][0].append(np.empty(0, dtype=np.int64))
                        out[side][1].append(np.zeros((0, m)))
                        continue
                    # gamma_i(y) = sum_z Psi_ij[y, z] w_jz / m: for i the rows of Psi_ij^T are j's samples.
                    mats = [self.psi[p].T if first else self.psi[p] for p in self.adj_pair[sel]]
                    cols = np.concatenate([o * m + np.arange(m) for o in self.adj_other[sel]])
                    mat = np.vstack(mats).astype(float) / m
                    keep = mat.max(axis=1) > 0.0
                    out[side][0].append(cols[keep])
                    out[side][1].append(np.ascontiguousarray(mat[keep]))
            self._rows = (out["upper"][0], out["lower"][0], out["upper"][1], out["lower"][1])
        return self._rows


def _connected_groups(n: int, links: np.ndarray) -> np.ndarray:
    """Group label of each pedestrian: connected components of the link graph, numbered in order
    of their lowest member."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if n == 0:
        return np.zeros(0, dtype=np.int64)
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n)) if len(links) else \
        coo_matrix((n, n))
    _, raw = connected_components(graph, directed=False)
    _, first = np.unique(raw, return_index=True)
    order = np.argsort(np.argsort(first))  # relabel so that labels grow with the lowest member
    return order[raw].astype(np.int64)


def build_groups(n: int, pairs: np.ndarray, psi: np.ndarray, m: int, row_max: np.ndarray | None = None
                 ) -> tuple[np.ndarray, list[GroupSystem]]:
    """Group labels (n,) and the per-group systems from the linked pairs (psi not all zero);
    the systems share ``psi``. ``row_max`` (P, m): each row's largest psi, when known."""
    P = psi.shape[0]
    if row_max is None:
        row_max = psi.max(axis=2).astype(float) if P else np.zeros((0, m))
    rows_nz = row_max > 0.0
    pair_max = row_max.max(axis=1) if P else np.zeros(0)
    linked = np.flatnonzero(pair_max > 0.0)
    links = pairs[linked].reshape(-1, 2)
    labels = _connected_groups(n, links)
    if n == 0:
        return labels, []
    G = int(labels.max()) + 1
    counts = np.bincount(labels, minlength=G)
    order = np.lexsort((np.arange(n), labels))  # by group, then index
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    local = np.empty(n, dtype=np.int64)
    local[order] = np.arange(n) - np.repeat(starts, counts)
    owner = np.concatenate([links[:, 0], links[:, 1]])
    other = np.concatenate([links[:, 1], links[:, 0]])
    rows = np.concatenate([linked, linked]).astype(np.int64)
    first = np.concatenate([np.ones(links.shape[0], bool), np.zeros(links.shape[0], bool)])
    eo = np.lexsort((other, owner, labels[owner])) if owner.size else np.zeros(0, dtype=np.int64)
    owner, other, rows, first = owner[eo], other[eo], rows[eo], first[eo]
    per_group = np.bincount(labels[owner], minlength=G) if owner.size else np.zeros(G, dtype=np.int64)
    e_start = np.concatenate([[0], np.cumsum(per_group)])
    systems = []
    for g in range(G):
        members = order[starts[g]:starts[g] + counts[g]]
        sl = slice(e_start[g], e_start[g + 1])
        ptr = np.zeros(members.size + 1, dtype=np.int64)
        ptr[1:] = np.cumsum(np.bincount(local[owner[sl]], minlength=members.size))
        systems.append(GroupSystem(
            members=members, psi=psi, rows_nz=rows_nz, pair_max=pair_max, adj_ptr=ptr, adj_pair=rows[sl].copy(), adj_other=local[other[sl]],
            adj_first=first[sl].copy(), ordered_links=int(per_group[g]),
        ))
    return labels, systems


@dataclass(kw_only=True)
class GroupSolution:
    """IBR of one group for a batch of B robot trajectories: ``logw`` (B, s, m) log weights
    normalised to mean weight 1, ``rounds`` (B,) best-response rounds run, ``converged`` (B,)
    whether the solve stopped on its convergence test (or on J_c at the start) before the cap."""

    logw: np.ndarray
    rounds: np.ndarray
    converged: np.ndarray


def solve_group(system: GroupSystem, unary: np.ndarray, config: IDPConfig, dtype=np.float64,
                init: np.ndarray | None = None) -> GroupSolution:
    """Iterative best response of one group for a batch of B robot trajectories.

    ``unary`` (B, s, m) is each sample's once-counted cost u_i (walls, robot). Each round, in
    Gauss-Seidel order, pedestrian i's weights are re-derived from its NID prior (weight 1) as the
    best response to the others' current weights, with damping alpha (``config.damping``):

        log w_iy <- (1 - alpha) log w_iy - alpha gamma_i(y),   normalised to mean weight 1

    (alpha = 1: w_iy = exp(-gamma_i(y)) / mean_y exp(-gamma_i), the minimiser of
    KL(p || p_NID) + E_p[gamma_i]). Stop when the largest total-variation change of a member's
    weights in a round, max_i 0.5 sum_y |w_iy - w'_iy| / m, falls below ``config.tolerance``
    (converged), when the group's J_c of the starting state is <= epsilon * max(1, ordered linked
    pairs) (Algorithm 1's loop is not entered: converged, 0 rounds), or after ``max_rounds``.
    ``init`` (B, s, m) starting log weights (default 0, the NID). ``dtype`` float32 halves the
    matrix products' cost (docs/performance.md gives the error).
    """
    B, s, m = unary.shape
    threshold = config.epsilon * max(1, system.ordered_links)
    alpha = float(config.damping)
    start = np.zeros((B, s, m)) if init is None else np.asarray(init, dtype=float).reshape(B, s, m)
    if _numba is not None and config.use_numba and B * m <= COMPILED_BATCH:
        # Small batches (the PID, a few candidates): the compiled loop beats the per-call overhead
        # of the matrix products (docs/performance.md).
        logw, rounds, conv = _gs_kernel(*system.kernel_args(), np.ascontiguousarray(unary, dtype=np.float64),
                                        np.ascontiguousarray(start), int(config.max_rounds), float(threshold),
                                        float(config.tolerance), alpha, -700.0)
        return GroupSolution(logw=logw, rounds=rounds.astype(np.int64), converged=conv)
    # Candidates along the last axis: gathering a neighbour's samples then takes whole contiguous
    # rows, and the products are (m, rows) @ (rows, B) (about 1.6x faster than the other layout).
    upc, loc, up_psi, lo_psi = system.row_lists()
    upm = [np.ascontiguousarray(p.T, dtype=dtype) for p in up_psi]
    lom = [np.ascontiguousarray(p.T, dtype=dtype) for p in lo_psi]
    final = start.copy()
    rounds_done = np.zeros(B, dtype=np.int64)
    converged = np.zeros(B, dtype=bool)
    active = np.arange(B)
    floor = -80.0 if dtype == np.float32 else -700.0
    logw = np.ascontiguousarray(np.transpose(start, (1, 2, 0)), dtype=dtype)
    w = np.exp(np.maximum(logw, floor)).reshape(s * m, B)
    un = np.ascontiguousarray(np.transpose(unary, (1, 2, 0)), dtype=dtype)
    for rnd in range(config.max_rounds):
        jc = np.zeros(active.size)
        change = np.zeros(active.size)
        for a in range(s):
            wa = w[a * m:(a + 1) * m]
            ua = un[a]
            gam = ua.copy()
            jc += (wa * ua).sum(axis=0)
            if upc[a].size:
                g_up = upm[a] @ w[upc[a]]
                jc += 2.0 * (wa * g_up).sum(axis=0)
                gam += g_up
            if loc[a].size:
                gam += lom[a] @ w[loc[a]]
            new = -gam if alpha == 1.0 else (1.0 - alpha) * logw[a] - alpha * gam
            top = new.max(axis=0)
            # Weights below the smallest normal float would make the products crawl (denormals).
            e = np.exp(np.maximum(new - top, floor))
            mean = e.mean(axis=0)
            logw[a] = new - (top + np.log(mean))
            e /= mean
            change = np.maximum(change, 0.5 * np.abs(e - wa).mean(axis=0))
            w[a * m:(a + 1) * m] = e
        jc /= m
        if rnd == 0:
            # J_c of the starting state already below Algorithm 1's threshold: keep the start.
            skip = jc <= threshold
            converged[active[skip]] = True
        else:
            skip = np.zeros(active.size, dtype=bool)
        done = (~skip) & (change < config.tolerance)
        rounds_done[active[~skip]] = rnd + 1
        if done.any():
            final[active[done]] = np.transpose(logw[..., done], (2, 0, 1))
            converged[active[done]] = True
        stop = skip | done
        if stop.any():
            keep = ~stop
            active = active[keep]
            logw = np.ascontiguousarray(logw[..., keep])
            w = np.ascontiguousarray(w[:, keep])
            un = np.ascontiguousarray(un[..., keep])
            if active.size == 0:
                return GroupSolution(logw=final, rounds=rounds_done, converged=converged)
    final[active] = np.transpose(logw, (2, 0, 1))
    return GroupSolution(logw=final, rounds=rounds_done, converged=converged)


@dataclass(kw_only=True)
class ActiveSolution(GroupSolution):
    """:class:`GroupSolution` of :func:`solve_group_active`, with ``active`` (B, s) the members
    whose weights were re-solved (every other member holds its PID weights exactly)."""

    active: np.ndarray


def solve_group_active(system: GroupSystem, robot: np.ndarray, config: IDPConfig, *, pid_logw: np.ndarray,
                       base: np.ndarray, field: np.ndarray | None = None) -> ActiveSolution:
    """TID of one group for B robot terms ``robot`` (B, s, m), warm-started from the group's PID
    (``pid_logw`` (s, m), ``base`` (s, m) the robot-independent unary, walls), re-solving only the
    members whose weights the robot actually moves.

    The active set A starts as the members whose robot term is not the same for all their samples
    (a constant does not change a best response, and is taken out). Rounds of the update of
    :func:`solve_group` run over A in index order, the others held at their PID weights w0; since
    the cost is linear in the others' weights, a member's cost is its PID field
    f_i = (1/m) sum_j Psi_ij w0_j (``field``, computed when None) plus (1/m) sum_{j in A} Psi_ij (w_j - w0_j).
    After each round every member k outside A linked to A is tested: its best response to the new
    weights is compared with its best response to the PID weights, and k joins A when the two
    differ by TV >= tolerance. Stop (converged) when the largest TV change over A in a round is
    below ``tolerance`` and no member joined; after ``max_rounds`` rounds (not converged). The result is a fixed point up
    to the tolerance: A at its rounds' stop, everyone else's best response moved by less than the
    tolerance from the PID's, which was itself one. A candidate whose set grows past
    ``config.active_fraction`` of the group is solved for the whole group from the PID by
    :func:`solve_group` instead (its matrix products are cheaper there; every member then counts as
    active).
    """
    B, s, m = robot.shape
    pid_logw = np.asarray(pid_logw, dtype=float).reshape(s, m)
    base = np.asarray(base, dtype=float).reshape(s, m)
    if field is None:
        field = pid_field(system, pid_logw)
    gam0 = -(field + base)
    br0 = np.exp(gam0 - gam0.max(axis=1, keepdims=True))
    br0 /= br0.mean(axis=1, keepdims=True)
    if _numba is None or not config.use_numba:
        raise RuntimeError("the active-set TID needs numba (idp.tid_solver = 'full' works without)")
    # A best response is unchanged by a constant added to a member's costs: take out each
    # member's smallest robot term, which can be c_robot e^30 for every sample of someone the
    # robot runs into, where float64 would keep the O(1) differences only to 1/16.
    robot = np.asarray(robot, dtype=float)
    robot = robot - robot.min(axis=2, keepdims=True)
    dtype = system.psi.dtype  # the products in psi's precision (config.precision)
    max_active = int(np.floor(config.active_fraction * s))
    logw, active, rounds, conv = _active_kernel(*system.kernel_args(), system.pair_max, np.ascontiguousarray(field),
                                                np.ascontiguousarray(base), np.ascontiguousarray(robot, dtype=float),
                                                np.ascontiguousarray(pid_logw), br0, int(config.max_rounds),
                                                float(config.tolerance), float(config.active_tolerance),
                                                max_active, float(config.damping), -700.0, np.zeros((B, s, m), dtype=dtype),
                                                np.zeros((B, m), dtype=dtype), np.zeros((B, m), dtype=dtype))
    big = np.flatnonzero(rounds < 0)
    if big.size:
        # Sets past active_fraction of the group: the whole group from the PID, by the solver of
        # solve_group (its matrix products beat the active-set loop there), to the same fixed point.
        whole = solve_group(system, base[None] + robot[big], config, dtype=dtype,
                            init=np.broadcast_to(pid_logw, (big.size, s, m)))
        logw[big], rounds[big], conv[big], active[big] = whole.logw, whole.rounds, whole.converged, True
    return ActiveSolution(logw=logw, rounds=rounds, converged=conv, active=active)


def pid_field(system: GroupSystem, logw: np.ndarray) -> np.ndarray:
    """(s, m) f_i(y) = (1/m) sum_j sum_z Psi_ij[y, z] w_jz of each member against the weights
    exp(``logw``) (s, m)."""
    w = np.exp(np.maximum(np.asarray(logw, dtype=float), -700.0))
    if _numba is not None:
        return _field_kernel(*system.kernel_args(), np.ascontiguousarray(w))
    s, m = w.shape
    out = np.zeros((s, m))
    for a in range(s):
        for e in range(system.adj_ptr[a], system.adj_ptr[a + 1]):
            P = system.psi[system.adj_pair[e]].astype(float)
            o = system.adj_other[e]
            out[a] += P @ w[o] if system.adj_first[e] else w[o] @ P
    return out / m


def effective_sample_size(logw: np.ndarray) -> np.ndarray:
    """Kish's effective sample size (sum w)^2 / sum w^2 along the last axis (m for equal weights,
    1 when one sample holds all the mass)."""
    w = np.exp(logw - logw.max(axis=-1, keepdims=True))
    return w.sum(axis=-1) ** 2 / (w * w).sum(axis=-1)


# ---------------------------------------------------------------------------------------------
# PID once per cycle, TID per candidate, Wasserstein, IDP
# ---------------------------------------------------------------------------------------------
@dataclass(kw_only=True)
class PeerModel:
    """Everything robot-independent of one planning cycle: the samples, the pairwise costs, the
    groups, the wall indicators and the PID (log weights ``pid_logw`` (n, m), with each group's
    ``pid_rounds`` and ``pid_converged``)."""

    nid: NIDSamples
    config: IDPConfig
    pairs: np.ndarray
    psi: np.ndarray
    obstacle: np.ndarray
    labels: np.ndarray
    groups: list[GroupSystem]
    pid_logw: np.ndarray
    pid_rounds: np.ndarray
    pid_converged: np.ndarray
    distances: np.ndarray | None = None
    _have_distances: np.ndarray | None = None
    fields: dict[int, np.ndarray] = field(default_factory=dict)
    orders: dict[int, np.ndarray] = field(default_factory=dict)

    def group_field(self, g: int) -> np.ndarray:
        """(s, m) the PID field of group ``g``'s members (:func:`pid_field`), computed once."""
        if g not in self.fields:
            self.fields[g] = pid_field(self.groups[g], self.pid_logw[self.groups[g].members])
        return self.fields[g]

    def sample_distances(self, rows: np.ndarray | None = None) -> np.ndarray:
        """(n, m, m) :func:`sample_distances`, filled for ``rows`` (default all) on first use."""
        if self.distances is None:
            self.distances = np.zeros((self.nid.n, self.nid.m, self.nid.m))
            self._have_distances = np.zeros(self.nid.n, dtype=bool)
        need = np.arange(self.nid.n) if rows is None else np.asarray(rows, dtype=np.int64).reshape(-1)
        need = need[~self._have_distances[need]]
        if need.size:
            sample_distances(self.nid, need, self.distances)
            self._have_distances[need] = True
        return self.distances

    def principal_order(self, i: int) -> np.ndarray:
        """(m,) :func:`principal_order` of pedestrian ``i``'s samples, computed once."""
        if i not in self.orders:
            self.orders[i] = principal_order(self.nid.samples[i])
        return self.orders[i]

    def pid_group_stats(self) -> dict[str, np.ndarray]:
        """Per group: ``size``, ``rounds``, ``converged`` and the min and median effective sample
        size of its members' PID weights (:func:`effective_sample_size`)."""
        ess = effective_sample_size(self.pid_logw)
        return {
            "size": np.array([g.members.size for g in self.groups], dtype=np.int64),
            "rounds": self.pid_rounds.copy(),
            "converged": self.pid_converged.copy(),
            "ess_min": np.array([ess[g.members].min() for g in self.groups]),
            "ess_median": np.array([np.median(ess[g.members]) for g in self.groups]),
        }


def build_peer_model(*, nid: NIDSamples, config: IDPConfig, static_map: StaticMap | None = None,
                     pedestrian_radius: float = 0.25) -> PeerModel:
    """Pairwise costs, interaction groups and the PID (robot absent) of one cycle."""
    pairs = candidate_pairs(nid, config.d_cut)
    psi, row_max = pairwise_psi(nid=nid, pairs=pairs, config=config, dtype=np.dtype(config.precision),
                                with_row_max=True)
    obstacle = obstacle_hits(nid, static_map, pedestrian_radius)
    labels, groups = build_groups(nid.n, pairs, psi, nid.m, row_max)
    pid = np.zeros((nid.n, nid.m))
    rounds = np.zeros(len(groups), dtype=np.int64)
    converged = np.zeros(len(groups), dtype=bool)
    for g, system in enumerate(groups):
        unary = (config.c_obs * obstacle[system.members])[None]
        sol = solve_group(system, unary, config, dtype=np.dtype(config.precision))
        pid[system.members] = sol.logw[0]
        rounds[g] = sol.rounds[0]
        converged[g] = sol.converged[0]
    return PeerModel(nid=nid, config=config, pairs=pairs, psi=psi, obstacle=obstacle, labels=labels,
                     groups=groups, pid_logw=pid, pid_rounds=rounds, pid_converged=converged)


@dataclass(kw_only=True)
class TIDResult:
    """TID of K robot candidates: ``logw`` (K, n, m) log weights (PID where untouched),
    ``touched`` (K, n) whose group was re-solved, ``robot`` (K, n, m) the robot term u_r,
    ``rounds`` and ``converged`` (K, groups) of each group's solve (the PID's where untouched)."""

    logw: np.ndarray
    touched: np.ndarray
    robot: np.ndarray
    rounds: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=np.int64))
    converged: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))

    def candidate_stats(self) -> dict[str, np.ndarray]:
        """Per candidate (K,): ``rounds`` (the most any group needed), ``converged`` (every
        group), and the min and median effective sample size of the TID weights over pedestrians
        (NaN without pedestrians)."""
        K, n = self.touched.shape
        ess = self._ess() if n else np.full((K, 1), np.nan)
        has = self.rounds.shape[1] > 0
        return {
            "rounds": self.rounds.max(axis=1) if has else np.zeros(K, dtype=np.int64),
            "converged": self.converged.all(axis=1) if has else np.ones(K, dtype=bool),
            "ess_min": ess.min(axis=1),
            "ess_median": np.median(ess, axis=1),
        }

    def _ess(self) -> np.ndarray:
        """(K, n) :func:`effective_sample_size` of the TID weights. A pedestrian's rows outside
        ``touched`` are normally all its PID row: when they are equal the size is computed once per
        pedestrian (the same row gives the same bits) and only the touched rows cost an exp each."""
        K, n = self.touched.shape
        free = ~self.touched
        ref = self.logw[np.argmax(free, axis=0), np.arange(n)]  # (n, m): an untouched row, if any
        if not np.array_equal(self.logw[free], np.broadcast_to(ref, self.logw.shape)[free]):
            return effective_sample_size(self.logw)
        ess = np.broadcast_to(effective_sample_size(ref), (K, n)).copy()  # touched everywhere: overwritten
        ess[self.touched] = effective_sample_size(self.logw[self.touched])
        return ess


def _distinct_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Candidates with the same robot term over a group get the same TID, so each is solved once:
    the first row of each distinct value and, per row, which one it is (a dict of the rows'
    bytes; np.unique(axis=0) sorts and took a third of the TID's time)."""
    seen: dict[bytes, int] = {}
    first: list[int] = []
    back = np.empty(rows.shape[0], dtype=np.int64)
    for r in range(rows.shape[0]):
        key = rows[r].tobytes()
        if key not in seen:
            seen[key] = len(first)
            first.append(r)
        back[r] = seen[key]
    return np.asarray(first, dtype=np.int64), back


def solve_tid(model: PeerModel, *, robot: np.ndarray, restricted: bool = True) -> TIDResult:
    """TID of each candidate from its robot term ``robot`` (K, n, m) (:func:`robot_costs`).

    Only the groups with a non-zero robot term are solved; every other group's TID is its PID.
    With ``config.tid_solver = "active"`` (default) a touched group is warm-started from its PID and
    only the members the robot moves are re-solved (:func:`solve_group_active`; ``touched`` marks
    them); with ``"full"`` every member of a touched group is re-solved from the NID
    (:func:`solve_group`). ``restricted=False`` re-solves every group for every candidate from the
    NID (the reference the other two are tested against)."""
    cfg = model.config
    K = robot.shape[0]
    n, m = model.nid.n, model.nid.m
    robot = np.asarray(robot, dtype=float).reshape(K, n, m)
    logw = np.broadcast_to(model.pid_logw, (K, n, m)).copy()
    touched = np.zeros((K, n), dtype=bool)
    G = len(model.groups)
    rounds = np.broadcast_to(model.pid_rounds, (K, G)).copy()
    converged = np.broadcast_to(model.pid_converged, (K, G)).copy()
    active = restricted and cfg.tid_solver == "active"
    if cfg.tid_solver not in ("active", "full"):
        raise ValueError(f"unknown TID solver {cfg.tid_solver!r}")
    for g, system in enumerate(model.groups):
        mem = system.members
        part = robot[:, mem]
        ks = np.flatnonzero(part.any(axis=(1, 2))) if restricted else np.arange(K)
        if ks.size == 0:
            continue
        first, back = _distinct_rows(part[ks].reshape(ks.size, -1))
        base = cfg.c_obs * model.obstacle[mem]
        if active:
            sol = solve_group_active(system, part[ks[first]], cfg, pid_logw=model.pid_logw[mem], base=base,
                                     field=model.group_field(g))
            sub = np.ix_(ks, mem)
            logw[sub] = sol.logw[back]
            touched[sub] = sol.active[back]
        else:
            sol = solve_group(system, base[None] + part[ks[first]], cfg, dtype=np.dtype(cfg.precision))
            logw[np.ix_(ks, mem)] = sol.logw[back]
            touched[np.ix_(ks, mem)] = True
        rounds[ks, g] = sol.rounds[back]
        converged[ks, g] = sol.converged[back]
    return TIDResult(logw=logw, touched=touched, robot=robot, rounds=rounds, converged=converged)


def tied_argmax(logw: np.ndarray, tolerance: float) -> np.ndarray:
    """Index of the largest weight along the last axis; weights within ``tolerance`` (log) of it
    count as tied and the lowest index wins (sample 0 is the NID mean)."""
    if logw.shape[-1] == 0:
        return np.zeros(logw.shape[:-1], dtype=np.int64)
    top = logw.max(axis=-1, keepdims=True)
    return np.argmax(logw >= top - tolerance, axis=-1)


def exact_w1(a: np.ndarray, b: np.ndarray, cost: np.ndarray, *, metric: bool = False,
             backend: str | None = None) -> float:
    """Discrete W1 between masses ``a`` and ``b`` (each normalised to 1) on a shared support with
    ground cost ``cost`` (m, m): min_G sum G_yz cost_yz, G >= 0, G 1 = a, G^T 1 = b.

    ``backend``: ``"pot"`` (POT's network simplex, the default) or ``"lp"`` (scipy's HiGHS LP, the
    cross-check of the tests and the stand-in where POT will not import). With ``metric`` (``cost`` a metric: zero on
    the diagonal and the triangle inequality, as the planner's d is) only the difference is
    transported, W1(a, b) = W1((a - b)+, (b - a)+) (Kantorovich-Rubinstein): the mass both hold
    stays put, and the problem shrinks to the excess and deficit supports."""
    a = np.asarray(a, dtype=float).reshape(-1)
    b = np.asarray(b, dtype=float).reshape(-1)
    cost = np.asarray(cost, dtype=float)
    a, b = a / a.sum(), b / b.sum()
    if backend is None:
        backend = "pot" if _ot is not None else "lp"
    scale = 1.0
    if metric:
        diff = a - b
        rows, cols = diff > 0, diff < 0
        scale = float(diff[rows].sum())
        if scale <= 1e-15:
            return 0.0
        deficit = -diff[cols]
        # Boolean rows then columns: the same entries as np.ix_, without its index arrays.
        a, b, cost = diff[rows] / scale, deficit / deficit.sum(), cost[rows][:, cols]
    if backend == "pot":
        if _ot is None:
            raise ValueError("backend 'pot' needs POT, which did not import (pip install pot)")
        cost = np.ascontiguousarray(cost, dtype=np.float64)
        if _emd_c is not None:
            out = _emd_c(np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64), cost,
                         100000, 1)
            if out[4] == 1:  # solved to optimality (else ot.emd2 below, with its warning)
                return scale * float(out[1])
        return scale * float(_ot.emd2(a, b, cost))
    if backend != "lp":
        raise ValueError(f"unknown optimal-transport backend {backend!r}")
    from scipy.optimize import linprog
    from scipy.sparse import csr_matrix, eye, kron, vstack

    p, q = a.size, b.size
    A = vstack([kron(eye(p), csr_matrix(np.ones((1, q)))), kron(csr_matrix(np.ones((1, p))), eye(q))]).tocsr()
    res = linprog(cost.ravel(), A_eq=A, b_eq=np.concatenate([a, b]), bounds=(0, None), method="highs")
    return scale * float(res.fun)


def wasserstein(model: PeerModel, tid: TIDResult, *, mode: str | None = None,
                only_max: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Per-pedestrian W_i (K, n) and the TID argmax sample index (K, n).

    Untouched pedestrians have W = 0 exactly. With ``mode = "exact"`` and ``only_max``, a
    pedestrian's exact W1 is computed only while its upper bounds (the code's comment) can still
    exceed the largest W or lower bound
    (mean_k |E_q tau(t_k) - E_p tau(t_k)|) found so far; the skipped entries hold their lower
    bound, so max_i W_i, the IDP, is exact.
    """
    cfg = model.config
    mode = mode or cfg.wasserstein
    K = tid.logw.shape[0]
    n = model.nid.n
    a_pid = tied_argmax(model.pid_logw, cfg.tie_tolerance)
    a_tid = tied_argmax(tid.logw, cfg.tie_tolerance)
    W = np.zeros((K, n))
    if n == 0 or K == 0:
        return W, a_tid
    if mode == "argmax":
        # d(tau_i[a_tid], tau_i[a_pid]) only where the two differ.
        W = np.zeros((K, n))
        kk, ii = np.nonzero(tid.touched & (a_tid != a_pid[None]))
        if kk.size:
            s = model.nid.samples
            diff = s[ii, a_tid[kk, ii]] - s[ii, a_pid[ii]]
            W[kk, ii] = np.hypot(diff[..., 0], diff[..., 1]).mean(axis=-1)
        return W, a_tid
    if mode not in ("exact", "mean"):
        raise ValueError(f"unknown Wasserstein mode {mode!r}")
    kk, ii = np.nonzero(tid.touched)
    p = np.exp(model.pid_logw - model.pid_logw.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    q = np.exp(tid.logw - tid.logw.max(axis=2, keepdims=True))
    q /= q.sum(axis=2, keepdims=True)
    # Lower bound (Jensen): W1 >= mean_k |E_q[tau(t_k)] - E_p[tau(t_k)]|. Upper bounds: the plan that
    # sends each excess unit (q > p) to the deficits (p > q) in proportion to their size is
    # feasible, and by the triangle inequality through the NID mean (sample 0) each of its costs
    # d_yz <= r_y + r_z, r_y = d(tau_y, tau_0): so W1 <= sum_y |q_y - p_y| r_y, which needs no
    # sample distances. (The plan's own cost, tighter, pruned 12 of 106 exact solves at 30
    # people and cost more than it saved.) All only where the TID was solved. A pedestrian whose
    # loose bound survives gets, before its solve, the cost of the monotone plan along its samples'
    # principal axis (:func:`monotone_upper`, O(m) with the distances its solve needs anyway): at
    # 30 people it leaves 66 of 98 solves a cycle (the floor is one per candidate).
    lower, loose = np.zeros((K, n)), np.zeros((K, n))
    if kk.size:
        lo, up = _w1_bounds(model.nid, q, p, kk, ii)
        lower[kk, ii], loose[kk, ii] = lo, up
    if mode == "mean":
        return lower, a_tid
    for k in range(K):
        best = float(lower[k].max(initial=0.0))
        order = np.argsort(-loose[k], kind="stable")
        for pos, i in enumerate(order):
            if loose[k, i] <= 1e-12:
                break
            if only_max and loose[k, i] <= best:
                rest = order[pos:]
                W[k, rest] = lower[k, rest]
                break
            dist = model.sample_distances([i])[i]
            if only_max and monotone_upper(q[k, i], p[i], dist, model.principal_order(int(i))) <= best:
                W[k, i] = lower[k, i]
                continue
            W[k, i] = exact_w1(q[k, i], p[i], dist, metric=True)
            best = max(best, W[k, i])
    return W, a_tid


def _w1_bounds(nid: NIDSamples, q: np.ndarray, p: np.ndarray, kk: np.ndarray, ii: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Lower (Jensen) and upper (sum_y |q_y - p_y| d(tau_iy, tau_i0)) bounds of W1(q[kk, ii], p[ii])
    (:func:`wasserstein`)."""
    if _numba is not None:
        sx, sy = nid.split_xy()
        # From the contiguous coordinates (what distance() of the strided samples gives, 3x faster).
        radius = np.hypot(sx - sx[:, :1], sy - sy[:, :1]).mean(axis=-1)  # (n, m)
        return _w1_bounds_kernel(q, p, sx, sy, radius, kk.astype(np.int64), ii.astype(np.int64))
    radius = distance(nid.samples, nid.samples[:, :1]).mean(axis=-1)  # (n, m)
    diff = q[kk, ii] - p[ii]  # (P, m)
    shift = np.einsum("pm,pmtc->ptc", diff, nid.samples[ii])
    lower = np.hypot(shift[..., 0], shift[..., 1]).mean(axis=1)
    return lower, (np.abs(diff) * radius[ii]).sum(axis=1)


def idp_values(W: np.ndarray, aggregate: str = "max", *, sum_weight: float = IDPConfig.sum_weight) -> np.ndarray:
    """IDP_k (m) of each candidate k from its pedestrians' W_ki (m): ``"max"``, max_i W_ki (the
    paper's); ``"sum"``, sum_i W_ki (the total disturbance); ``"max_sum"``, max_i W_ki +
    ``sum_weight`` * sum_i W_ki. 0 with no pedestrians; NaN (skipped) entries count as 0."""
    if W.shape[1] == 0:
        return np.zeros(W.shape[0])
    clean = np.where(np.isnan(W), 0.0, W)
    if aggregate == "sum":
        return clean.sum(axis=1)
    if aggregate == "max_sum":
        return clean.max(axis=1) + sum_weight * clean.sum(axis=1)
    if aggregate != "max":
        raise ValueError(f"unknown IDP aggregate {aggregate!r}")
    return clean.max(axis=1)


def skips_below_max(config: IDPConfig) -> bool:
    """Whether the exact W1 may skip the people whose upper bound is below the running max
    (:func:`wasserstein` with ``only_max``): for the max, and for ``max_sum`` unless ``exact_sum``."""
    return config.aggregate == "max" or (config.aggregate == "max_sum" and not config.exact_sum)


def robot_threshold(config: IDPConfig, collision_distance: float) -> float:
    """th_robot = robot radius + pedestrian radius + safety margin (the collision distance) +
    ``robot_margin``, m."""
    return collision_distance + config.robot_margin


__all__ = [
    "PeerModel",
    "TIDResult",
    "GroupSystem",
    "HAVE_POT",
    "build_peer_model",
    "solve_tid",
    "solve_group",
    "solve_group_active",
    "pid_field",
    "GroupSolution",
    "ActiveSolution",
    "effective_sample_size",
    "robot_costs",
    "notice_steps",
    "AwarenessMemory",
    "robot_reach",
    "wasserstein",
    "idp_values",
    "pairwise_psi",
    "candidate_pairs",
    "robot_hits",
    "obstacle_hits",
    "sample_distances",
    "tied_argmax",
    "exact_w1",
    "robot_threshold",
]
