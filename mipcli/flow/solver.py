"""The compiled time loop of the flow prediction (numba, error_model="numpy": every division is
guarded, so no zero-division checks are compiled in; the numerics are described in
:mod:`mipcli.flow.model`). Arrays: per class c, rows i (y), columns j (x); faces between j and
j + 1 are "x faces" (C, H, W - 1), between i and i + 1 "y faces" (C, H - 1, W)."""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, error_model="numpy", inline="always")
def _limited(up: float, down: float) -> float:
    """Koren's limited slope from the upwind difference ``up`` (upwind cell minus the cell behind
    it) and the downwind one ``down`` (next cell minus upwind cell), both along the flow: third
    order (up + 2 down) / 3 where smooth, 0 at extrema, at most twice either difference (so the
    face value stays within [0, 2 rho] of the upwind cell)."""
    if up * down <= 0.0:
        return 0.0
    m = min(2.0 * abs(down), (abs(up) + 2.0 * abs(down)) / 3.0, 2.0 * abs(up))
    return m if up > 0.0 else -m


@nb.njit(cache=True, error_model="numpy", inline="always")
def _face_value(centre, behind, ahead, has_behind, second_order, hancock):
    """Density carried through a face out of the upwind cell ``centre``: the donor value, or with
    ``second_order`` that plus ``hancock`` times its Koren-limited slope (``behind`` the cell
    upstream of it, ``ahead`` the receiving cell); no reconstruction without an open ``behind``."""
    if second_order and has_behind:
        return centre + hancock * _limited(centre - behind, ahead - centre)
    return centre


@nb.njit(cache=True, error_model="numpy")
def _fluxes(rho, u, vy, fu, fv, open_x, open_y, free, second_order, supply, box, r, flux_x, flux_y, border, out):
    """Face fluxes (1/(m s)) of one step into ``flux_x`` (C, H, W - 1), ``flux_y`` (C, H - 1, W)
    and the border outflow into ``border`` (C, H, W), then scaled so that no cell sends more than it
    holds; ``out`` (C, H, W) is work space.

    Face value: upwind, or with ``second_order`` the upwind cell's value plus half its
    Koren-limited slope times (1 - c), c = |u_face| dt/dx the face's Courant number (the one-step
    MUSCL-Hancock / limited Lax-Wendroff face value of linear advection: second order in space and
    time); a closed face or the border cuts the reconstruction. Each interior flux is scaled by
    the receiving cell's ``supply`` factor in [0, 1]; the border lets out u rho of the border cell.
    Positivity: a cell whose outgoing fluxes would take more than its mass in the step (a MUSCL face
    value reaches up to twice the upwind cell's, on the steep side of a density bump) has them all
    scaled by theta = rho / (r * sum out) (Hu, Adams & Shu 2013's flux scaling): conservative,
    since a face flux leaves one cell and enters its neighbour unchanged, and first order only in
    those cells. Only the faces within each class's ``box`` (rows i0:i1, columns j0:j1) carry mass."""
    n_cls, h, w = rho.shape
    for c in range(n_cls):
        i0, i1, j0, j1 = box[c, 0], box[c, 1], box[c, 2], box[c, 3]
        for i in range(i0, i1):
            for j in range(j0, j1):
                out[c, i, j] = 0.0
                border[c, i, j] = 0.0
        for i in range(i0, i1):
            for j in range(j0, min(j1, w - 1)):
                s = fu[c, i, j]
                f = 0.0
                if s > 0.0:
                    if rho[c, i, j] > 0.0:  # an empty upwind cell sends nothing (its limited slope is 0)
                        q = _face_value(rho[c, i, j], rho[c, i, j - 1] if j > 0 else 0.0, rho[c, i, j + 1],
                                        j > 0 and open_x[i, j - 1], second_order, 0.5 * (1.0 - s * r))
                        f = s * q * supply[i, j + 1]
                        out[c, i, j] += f
                elif s < 0.0:
                    if rho[c, i, j + 1] > 0.0:
                        q = _face_value(rho[c, i, j + 1], rho[c, i, j + 2] if j + 2 < w else 0.0, rho[c, i, j],
                                        j + 2 < w and open_x[i, j + 1], second_order, 0.5 * (1.0 + s * r))
                        f = s * q * supply[i, j]
                        out[c, i, j + 1] -= f
                flux_x[c, i, j] = f
        for i in range(i0, min(i1, h - 1)):
            for j in range(j0, j1):
                s = fv[c, i, j]
                f = 0.0
                if s > 0.0:
                    if rho[c, i, j] > 0.0:
                        q = _face_value(rho[c, i, j], rho[c, i - 1, j] if i > 0 else 0.0, rho[c, i + 1, j],
                                        i > 0 and open_y[i - 1, j], second_order, 0.5 * (1.0 - s * r))
                        f = s * q * supply[i + 1, j]
                        out[c, i, j] += f
                elif s < 0.0:
                    if rho[c, i + 1, j] > 0.0:
                        q = _face_value(rho[c, i + 1, j], rho[c, i + 2, j] if i + 2 < h else 0.0, rho[c, i, j],
                                        i + 2 < h and open_y[i + 1, j], second_order, 0.5 * (1.0 + s * r))
                        f = s * q * supply[i, j]
                        out[c, i + 1, j] -= f
                flux_y[c, i, j] = f
        # the border: nothing flows in
        for i in range(i0, i1):
            if j0 == 0 and free[i, 0] and u[c, i, 0] < 0.0:
                border[c, i, 0] += -u[c, i, 0] * rho[c, i, 0]
            if j1 == w and free[i, w - 1] and u[c, i, w - 1] > 0.0:
                border[c, i, w - 1] += u[c, i, w - 1] * rho[c, i, w - 1]
        for j in range(j0, j1):
            if i0 == 0 and free[0, j] and vy[c, 0, j] < 0.0:
                border[c, 0, j] += -vy[c, 0, j] * rho[c, 0, j]
            if i1 == h and free[h - 1, j] and vy[c, h - 1, j] > 0.0:
                border[c, h - 1, j] += vy[c, h - 1, j] * rho[c, h - 1, j]
        # theta per cell (kept in ``out``): 1 unless the cell would send more than it holds
        for i in range(i0, i1):
            for j in range(j0, j1):
                sent = r * (out[c, i, j] + border[c, i, j])
                theta = 1.0
                if sent > rho[c, i, j]:
                    theta = rho[c, i, j] / sent
                out[c, i, j] = theta
                border[c, i, j] *= theta
        for i in range(i0, i1):
            for j in range(j0, min(j1, w - 1)):
                f = flux_x[c, i, j]
                if f > 0.0:
                    flux_x[c, i, j] = f * out[c, i, j]
                elif f < 0.0:
                    flux_x[c, i, j] = f * out[c, i, j + 1]
        for i in range(i0, min(i1, h - 1)):
            for j in range(j0, j1):
                f = flux_y[c, i, j]
                if f > 0.0:
                    flux_y[c, i, j] = f * out[c, i, j]
                elif f < 0.0:
                    flux_y[c, i, j] = f * out[c, i + 1, j]


@nb.njit(cache=True, error_model="numpy")
def _supply(rho, static_rho, rho_max, onset, supply):
    """Receiving capacity of each cell: 1 up to ``onset`` * rho_max of total density, falling
    linearly to 0 at rho_max (the congested branch of a cell-transmission supply function)."""
    n_cls, h, w = rho.shape
    start = onset * rho_max
    span = max(rho_max - start, 1e-12)
    for i in range(h):
        for j in range(w):
            dens = static_rho[i, j]
            for c in range(n_cls):
                dens += rho[c, i, j]
            supply[i, j] = min(max((rho_max - dens) / span, 0.0), 1.0)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _weidmann_shape(dens: float, gamma: float, rho_max: float) -> float:
    """1 - exp(-gamma (1/rho - 1/rho_max)) clipped to [0, 1]; exactly 1 where the exponent would
    underflow (libm's exp is slow there, and most cells of a grid are empty)."""
    if dens >= rho_max:
        return 0.0
    x = gamma * (1.0 / max(dens, 1e-300) - 1.0 / rho_max)
    if x > 40.0:
        return 1.0
    return 1.0 - np.exp(-x)


@nb.njit(cache=True, error_model="numpy")
def _momentum(u_old, v_old, vf_old, u, vy, v_free, ex, ey, shape, free, open_x, open_y, dx, step, relaxation_time,
              carry_free_speed, box):
    """One step of the momentum equation (and of the free speeds' transport) from the old fields:
    first-order upwind (v . grad) q with zero gradient across closed faces and the border, then
    the implicit relaxation toward V_des e = v_f shape(total density) e; within each class's ``box``
    (elsewhere the class has no mass this frame and its velocity is not needed)."""
    n_cls, h, w = u.shape
    a = step / relaxation_time
    r = step / dx
    for c in range(n_cls):
        for i in range(box[c, 0], box[c, 1]):
            for j in range(box[c, 2], box[c, 3]):
                if not free[i, j]:
                    u[c, i, j] = 0.0
                    vy[c, i, j] = 0.0
                    continue
                uu = u_old[c, i, j]
                vv = v_old[c, i, j]
                # upwind neighbours along x and y (the cell itself where the face is closed)
                jx = j
                if uu > 0.0 and j > 0 and open_x[i, j - 1]:
                    jx = j - 1
                elif uu < 0.0 and j + 1 < w and open_x[i, j]:
                    jx = j + 1
                iy = i
                if vv > 0.0 and i > 0 and open_y[i - 1, j]:
                    iy = i - 1
                elif vv < 0.0 and i + 1 < h and open_y[i, j]:
                    iy = i + 1
                # |u| (q - q_upwind) along each axis: the upwind difference times the speed
                cx = r * abs(uu)
                cy = r * abs(vv)
                du = cx * (uu - u_old[c, i, jx]) + cy * (uu - u_old[c, iy, j])
                dv = cx * (vv - v_old[c, i, jx]) + cy * (vv - v_old[c, iy, j])
                if carry_free_speed:
                    f = vf_old[c, i, j]
                    v_free[c, i, j] = f - cx * (f - vf_old[c, i, jx]) - cy * (f - vf_old[c, iy, j])
                target = v_free[c, i, j] * shape[i, j]
                nu = (uu - du + a * target * ex[c, i, j]) / (1.0 + a)
                nv = (vv - dv + a * target * ey[c, i, j]) / (1.0 + a)
                # walls are slip boundaries: no velocity into a closed face
                if (nu > 0.0 and j + 1 < w and not open_x[i, j]) or (nu < 0.0 and j > 0 and not open_x[i, j - 1]):
                    nu = 0.0
                if (nv > 0.0 and i + 1 < h and not open_y[i, j]) or (nv < 0.0 and i > 0 and not open_y[i - 1, j]):
                    nv = 0.0
                u[c, i, j] = nu
                vy[c, i, j] = nv


@nb.njit(cache=True, error_model="numpy")
def run(
    rho, u, vy, v_free, ex, ey, static_rho, free, times, dx, relaxation_time, cfl, second_order,
    carry_free_speed, fd_gamma, fd_rho_max, congestion_onset, rho_eps, rho_out, v_out, outflow,
):
    """Integrate in place from times[0] = 0 to times[-1]; write frame k's total density and mean
    velocity to rho_out[k], v_out[k] and the cumulative border outflow (people) to outflow[k]."""
    n_cls, h, w = rho.shape
    open_x = np.empty((h, w - 1), np.bool_)
    for i in range(h):
        for j in range(w - 1):
            open_x[i, j] = free[i, j] and free[i, j + 1]
    open_y = np.empty((h - 1, w), np.bool_)
    for i in range(h - 1):
        for j in range(w):
            open_y[i, j] = free[i, j] and free[i + 1, j]
    fu = np.zeros((n_cls, h, w - 1))
    fv = np.zeros((n_cls, h - 1, w))
    flux_x = np.zeros((n_cls, h, w - 1))
    flux_y = np.zeros((n_cls, h - 1, w))
    border = np.zeros((n_cls, h, w))
    theta = np.zeros((n_cls, h, w))
    u_old = np.empty_like(u)
    v_old = np.empty_like(vy)
    vf_old = np.empty_like(v_free)
    shape = np.empty((h, w))
    supply = np.ones((h, w))
    _frame(rho, u, vy, static_rho, rho_eps, rho_out, v_out, 0)
    left = 0.0
    t = 0.0
    box = np.zeros((n_cls, 4), np.int64)
    for k in range(1, times.size):
        _class_boxes(rho, u, vy, v_free, times[k] - t, dx, box)
        while t < times[k] - 1e-12:
            # face speeds (around each class's box: the stencil reaches one cell beyond it), and
            # the first-order positivity step: no cell's donor outflow exceeds its mass
            for c in range(n_cls):
                ia, ib = max(box[c, 0] - 1, 0), min(box[c, 1] + 1, h)
                ja, jb = max(box[c, 2] - 1, 0), min(box[c, 3] + 1, w)
                for i in range(ia, ib):
                    for j in range(ja, min(jb, w - 1)):
                        fu[c, i, j] = 0.5 * (u[c, i, j] + u[c, i, j + 1]) if open_x[i, j] else 0.0
                for i in range(ia, min(ib, h - 1)):
                    for j in range(ja, jb):
                        fv[c, i, j] = 0.5 * (vy[c, i, j] + vy[c, i + 1, j]) if open_y[i, j] else 0.0
            s_mass = 1e-9
            s_cell = 1e-9
            for c in range(n_cls):
                for i in range(box[c, 0], box[c, 1]):
                    for j in range(box[c, 2], box[c, 3]):
                        cell = abs(u[c, i, j]) + abs(vy[c, i, j])
                        if cell > s_cell:
                            s_cell = cell
                        if rho[c, i, j] <= 0.0:
                            continue
                        out = 0.0
                        if j + 1 < w:
                            out += max(fu[c, i, j], 0.0)
                        else:
                            out += max(u[c, i, j], 0.0)
                        if j > 0:
                            out += max(-fu[c, i, j - 1], 0.0)
                        else:
                            out += max(-u[c, i, j], 0.0)
                        if i + 1 < h:
                            out += max(fv[c, i, j], 0.0)
                        else:
                            out += max(vy[c, i, j], 0.0)
                        if i > 0:
                            out += max(-fv[c, i - 1, j], 0.0)
                        else:
                            out += max(-vy[c, i, j], 0.0)
                        if out > s_mass:
                            s_mass = out
            # The MUSCL face values that would overdraw a cell are scaled in _fluxes, so the
            # second-order scheme takes the donor cell's step rather than half of it.
            step = min(cfl * dx / s_mass, cfl * dx / s_cell)
            # equal sub-steps to the next frame, not a full step and a sliver
            remaining = times[k] - t
            step = remaining / np.ceil(remaining / step - 1e-9)
            r = step / dx
            # continuity: one forward step of the face fluxes; max(., 0) only clips rounding residue
            _supply(rho, static_rho, fd_rho_max, congestion_onset, supply)
            _fluxes(rho, u, vy, fu, fv, open_x, open_y, free, second_order, supply, box, r, flux_x, flux_y, border,
                    theta)
            for c in range(n_cls):
                i0, i1, j0, j1 = box[c, 0], box[c, 1], box[c, 2], box[c, 3]
                for i in range(i0, i1):
                    for j in range(j0, j1):
                        # only the faces _fluxes wrote this step (those outside the box are stale)
                        net = border[c, i, j]
                        left += step * dx * net
                        if j + 1 < min(j1, w):
                            net += flux_x[c, i, j]
                        if j > j0:
                            net -= flux_x[c, i, j - 1]
                        if i + 1 < min(i1, h):
                            net += flux_y[c, i, j]
                        if i > i0:
                            net -= flux_y[c, i - 1, j]
                        rho[c, i, j] = max(rho[c, i, j] - r * net, 0.0)
            # momentum: upwind transport of v (and of the walkers' free speed), then relaxation
            u_old[:] = u
            v_old[:] = vy
            if carry_free_speed:
                vf_old[:] = v_free
            for i in range(h):
                for j in range(w):
                    acc = static_rho[i, j]
                    for c in range(n_cls):
                        acc += rho[c, i, j]
                    # the diagram's shape depends on the total density only: once per cell, not per class
                    shape[i, j] = _weidmann_shape(acc, fd_gamma, fd_rho_max)
            _momentum(u_old, v_old, vf_old, u, vy, v_free, ex, ey, shape, free, open_x, open_y, dx, step,
                      relaxation_time, carry_free_speed, box)
            t += step
        _frame(rho, u, vy, static_rho, rho_eps, rho_out, v_out, k)
        outflow[k] = left


@nb.njit(cache=True, error_model="numpy")
def _class_boxes(rho, u, vy, v_free, span, dx, box):
    """Per class, the rows i0:i1 and columns j0:j1 its mass can reach within ``span`` s: the cells
    holding mass now, dilated by the farthest a flow at the class's largest possible speed
    (|u| + |v| now, or sqrt(2) v_f once relaxed) travels, plus 3 cells for the MUSCL stencil.
    Outside it the class has no mass, so its fluxes and momentum need no work this frame."""
    n_cls, h, w = rho.shape
    for c in range(n_cls):
        i0, i1, j0, j1 = h, -1, w, -1
        fastest = 0.0
        for i in range(h):
            for j in range(w):
                if rho[c, i, j] > 0.0:
                    i0 = min(i0, i)
                    i1 = max(i1, i)
                    j0 = min(j0, j)
                    j1 = max(j1, j)
                fastest = max(fastest, abs(u[c, i, j]) + abs(vy[c, i, j]), 1.5 * v_free[c, i, j])
        if i1 < 0:
            box[c, 0], box[c, 1], box[c, 2], box[c, 3] = 0, 0, 0, 0
            continue
        margin = int(np.ceil(fastest * span / dx)) + 3
        box[c, 0] = max(i0 - margin, 0)
        box[c, 1] = min(i1 + margin + 1, h)
        box[c, 2] = max(j0 - margin, 0)
        box[c, 3] = min(j1 + margin + 1, w)


@nb.njit(cache=True, error_model="numpy")
def _frame(rho, u, vy, static_rho, rho_eps, rho_out, v_out, k):
    """Frame k of the totals: rho = static + sum_c rho_c, v = sum_c rho_c v_c / rho (0 where rho ~ 0)."""
    n_cls, h, w = rho.shape
    for i in range(h):
        for j in range(w):
            dens = static_rho[i, j]
            qx = 0.0
            qy = 0.0
            for c in range(n_cls):
                dens += rho[c, i, j]
                qx += rho[c, i, j] * u[c, i, j]
                qy += rho[c, i, j] * vy[c, i, j]
            rho_out[k, i, j] = dens
            if dens >= rho_eps:
                v_out[k, i, j, 0] = qx / dens
                v_out[k, i, j, 1] = qy / dens
            else:
                v_out[k, i, j, 0] = 0.0
                v_out[k, i, j, 1] = 0.0
