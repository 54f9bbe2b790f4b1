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
def _fluxes(rho, u, vy, fu, fv, open_x, open_y, free, second_order, supply, box, r, rho_eps, do_x, do_y,
            flux_x, flux_y, border):
    """Face fluxes (1/(m s)) of one step into ``flux_x`` (C, H, W - 1) and ``flux_y`` (C, H - 1, W),
    and the border outflow into ``border`` (C, H, W); each face is written by its upwind cell (the
    left or lower one when the face speed is 0), so every face between two cells of a class's box
    (rows i0:i1, columns j0:j1: the only ones that can carry mass) is written once.

    Face value: upwind, or with ``second_order`` the upwind cell's value plus half its
    Koren-limited slope times (1 - c), c = |u_face| dt/dx the face's Courant number (the one-step
    MUSCL-Hancock / limited Lax-Wendroff face value of linear advection: second order in space and
    time); a closed face or the border cuts the reconstruction. Each interior flux is scaled by
    the receiving cell's ``supply`` factor in [0, 1]; the border lets out u rho of the border cell.
    Positivity: a cell whose outgoing fluxes would take more than its mass in the step (a MUSCL face
    value reaches up to twice the upwind cell's, on the steep side of a density bump) has them all
    scaled by theta = rho / (r * sum out) (Hu, Adams & Shu 2013's flux scaling): conservative,
    since a face flux leaves one cell and enters its neighbour unchanged, and first order only in
    those cells. ``do_x`` / ``do_y``: which axis's faces (and border sides) this pass covers; one
    of them for a sweep of the split scheme, both for the unsplit step."""
    n_cls, h, w = rho.shape
    for c in range(n_cls):
        i0, i1, j0, j1 = box[c, 0], box[c, 1], box[c, 2], box[c, 3]
        for i in range(i0, i1):
            for j in range(j0, j1):
                q = rho[c, i, j]
                # the four faces this cell is upwind of (0 where it is not), and the border
                east = west = north = south = edge = 0.0
                right = j + 1 < w
                left = j > 0
                up = i + 1 < h
                down = i > 0
                s_e = fu[c, i, j] if do_x and right else 0.0
                s_w = fu[c, i, j - 1] if do_x and left else 0.0
                s_n = fv[c, i, j] if do_y and up else 0.0
                s_s = fv[c, i - 1, j] if do_y and down else 0.0
                if q > rho_eps:  # see run: a cell below rho_eps sends nothing
                    if s_e > 0.0:
                        east = s_e * supply[i, j + 1] * _face_value(
                            q, rho[c, i, j - 1] if left else 0.0, rho[c, i, j + 1], left and open_x[i, j - 1],
                            second_order, 0.5 * (1.0 - s_e * r))
                    if s_w < 0.0:
                        west = -s_w * supply[i, j - 1] * _face_value(
                            q, rho[c, i, j + 1] if right else 0.0, rho[c, i, j - 1], right and open_x[i, j],
                            second_order, 0.5 * (1.0 + s_w * r))
                    if s_n > 0.0:
                        north = s_n * supply[i + 1, j] * _face_value(
                            q, rho[c, i - 1, j] if down else 0.0, rho[c, i + 1, j], down and open_y[i - 1, j],
                            second_order, 0.5 * (1.0 - s_n * r))
                    if s_s < 0.0:
                        south = -s_s * supply[i - 1, j] * _face_value(
                            q, rho[c, i + 1, j] if up else 0.0, rho[c, i - 1, j], up and open_y[i, j],
                            second_order, 0.5 * (1.0 + s_s * r))
                    if free[i, j]:  # the border: nothing flows in
                        if do_x and not right and u[c, i, j] > 0.0:
                            edge += u[c, i, j] * q
                        if do_x and not left and u[c, i, j] < 0.0:
                            edge -= u[c, i, j] * q
                        if do_y and not up and vy[c, i, j] > 0.0:
                            edge += vy[c, i, j] * q
                        if do_y and not down and vy[c, i, j] < 0.0:
                            edge -= vy[c, i, j] * q
                    sent = r * (east + west + north + south + edge)
                    if sent > q:
                        theta = q / sent
                        east *= theta
                        west *= theta
                        north *= theta
                        south *= theta
                        edge *= theta
                border[c, i, j] = edge
                if do_x and right and s_e >= 0.0:
                    flux_x[c, i, j] = east
                if do_x and left and s_w < 0.0:
                    flux_x[c, i, j - 1] = -west
                if do_y and up and s_n >= 0.0:
                    flux_y[c, i, j] = north
                if do_y and down and s_s < 0.0:
                    flux_y[c, i - 1, j] = -south


@nb.njit(cache=True, error_model="numpy")
def _diagram(rho, static_rho, shape_table, rho_max, onset, taps, share, density, scratch, shape, supply, box):
    """Per cell, from the total density (static + all classes): the fundamental diagram's shape
    (it depends on the total only: once per cell, not per class; ``shape_table`` holds it at
    equally spaced densities over [0, rho_max], :func:`mipcli.flow.model.diagram_table`) and the receiving capacity,
    1 up to ``onset`` * rho_max, falling linearly to 0 at rho_max (the congested branch of a
    cell-transmission supply function).

    The density the diagram reads is the transported total spread with the 1-D kernel ``taps``
    along x and then y (zero beyond the border; each cell's mass first scaled by ``share``, the
    wall rule of :func:`~mipcli.flow.fields.grid_kernel_fields`), i.e. the crowd's density at the
    fields' kernel radius: the diagram describes the crowd around a walker, and the narrower
    transported estimate of a lone walker would read as a crowd of one. One tap: no spreading.

    Only within the classes' boxes (``box``), widened by the kernel's reach and the one cell
    beyond a box that a flux reads the supply of: no class has mass outside them, so the cells
    there are used by nothing this frame (the static density is 0 there, or inside a box)."""
    n_cls, h, w = rho.shape
    half = taps.size // 2
    i0, i1, j0, j1 = h, 0, w, 0
    for c in range(n_cls):
        if box[c, 1] > box[c, 0] and box[c, 3] > box[c, 2]:
            i0, i1 = min(i0, box[c, 0]), max(i1, box[c, 1])
            j0, j1 = min(j0, box[c, 2]), max(j1, box[c, 3])
    reach = half + 1
    i0, i1 = max(i0 - reach, 0), min(i1 + reach, h)
    j0, j1 = max(j0 - reach, 0), min(j1 + reach, w)
    for i in range(i0, i1):
        for j in range(j0, j1):
            dens = static_rho[i, j]
            for c in range(n_cls):
                dens += rho[c, i, j]
            density[i, j] = dens
    if half > 0:
        # tap by tap over whole rows, so that the innermost loops run along contiguous memory
        for i in range(i0, i1):
            for j in range(j0, j1):
                density[i, j] *= share[i, j]
                scratch[i, j] = 0.0
        for i in range(i0, i1):
            for d in range(-half, half + 1):
                t = taps[d + half]
                for j in range(max(j0, j0 - d), min(j1, j1 - d)):
                    scratch[i, j] += density[i, j + d] * t
        for i in range(i0, i1):
            for j in range(j0, j1):
                density[i, j] = 0.0
            for d in range(max(-half, i0 - i), min(half, i1 - 1 - i) + 1):
                t = taps[d + half]
                for j in range(j0, j1):
                    density[i, j] += scratch[i + d, j] * t
    start = onset * rho_max
    inv_span = 1.0 / max(rho_max - start, 1e-12)
    # the shape from a table, linearly between its entries (an exp per cell and step was a third
    # of this function's time)
    n_table = shape_table.size - 1
    per_entry = n_table / rho_max
    for i in range(i0, i1):
        for j in range(j0, j1):
            dens = density[i, j]
            if dens >= rho_max:
                shape[i, j] = 0.0
            else:
                at = dens * per_entry
                k = min(int(at), n_table - 1)
                shape[i, j] = shape_table[k] + (at - k) * (shape_table[k + 1] - shape_table[k])
            supply[i, j] = min(max((rho_max - dens) * inv_span, 0.0), 1.0)


# Bits of a cell's ``faces`` code: which neighbours are reachable through an open face, and which
# faces are walls (a face on the grid's border is neither: nothing is beyond it, but it is open).
_EAST, _WEST, _NORTH, _SOUTH = 1, 2, 4, 8
_EAST_WALL, _WEST_WALL, _NORTH_WALL, _SOUTH_WALL = 16, 32, 64, 128
_ALL_OPEN = _EAST | _WEST | _NORTH | _SOUTH


@nb.njit(cache=True, error_model="numpy")
def _face_codes(open_x, open_y, h, w):
    """Per cell, the ``faces`` bits (above) from the open faces."""
    faces = np.zeros((h, w), np.uint8)
    for i in range(h):
        for j in range(w):
            code = 0
            if j + 1 < w:
                code |= _EAST if open_x[i, j] else _EAST_WALL
            if j > 0:
                code |= _WEST if open_x[i, j - 1] else _WEST_WALL
            if i + 1 < h:
                code |= _NORTH if open_y[i, j] else _NORTH_WALL
            if i > 0:
                code |= _SOUTH if open_y[i - 1, j] else _SOUTH_WALL
            faces[i, j] = code
    return faces


@nb.njit(cache=True, error_model="numpy", inline="always")
def _relax_and_slip(nu, nv, target, e_x, e_y, keep, code):
    """The implicit relaxation of the transported velocity (nu, nv) toward ``target`` * e, then
    walls as slip boundaries: no velocity into a closed face (``code``: the cell's face bits)."""
    nu = (nu + target * e_x) * keep
    nv = (nv + target * e_y) * keep
    if code > _ALL_OPEN:
        if (nu > 0.0 and code & _EAST_WALL) or (nu < 0.0 and code & _WEST_WALL):
            nu = 0.0
        if (nv > 0.0 and code & _NORTH_WALL) or (nv < 0.0 and code & _SOUTH_WALL):
            nv = 0.0
    return nu, nv


@nb.njit(cache=True, error_model="numpy")
def _momentum_sl(u_old, v_old, vf_old, u, vy, v_free, ex, ey, shape, free, open_around, faces, dx, step,
                 relaxation_time, carry_free_speed, box):
    """One step of the momentum equation (and of the free speeds' transport), semi-Lagrangian:
    each cell takes the old velocity (and free speed) found, by bilinear interpolation, where the
    flow comes from, x - v dt, then the implicit relaxation toward V_des e = v_f shape e. Stable at
    any step (1-D and at a Courant number up to 1 it is exactly the donor-cell update), so the
    velocities of empty cells do not bound the step; within each class's ``box``. It repeats
    :func:`_momentum`'s loop on purpose: one loop with the two transports as helper functions ran
    1.8x slower under numba 0.68 (same results; inlined or not, with the choice as a literal)."""
    n_cls, h, w = u.shape
    a = step / relaxation_time
    keep = 1.0 / (1.0 + a)
    r = step / dx
    for c in range(n_cls):
        for i in range(box[c, 0], box[c, 1]):
            for j in range(box[c, 2], box[c, 3]):
                if not free[i, j]:
                    u[c, i, j] = 0.0
                    vy[c, i, j] = 0.0
                    continue
                code = faces[i, j]
                uu = u_old[c, i, j]
                vv = v_old[c, i, j]
                # the departure point x - v dt in cell units, clamped to the grid; its four corners,
                # a corner in a wall taking this cell's value (zero gradient into walls)
                y = min(max(i - vv * r, 0.0), h - 1.0)
                x = min(max(j - uu * r, 0.0), w - 1.0)
                i0 = min(int(y), h - 2)
                j0 = min(int(x), w - 2)
                fy = y - i0
                fx = x - j0
                w00 = (1.0 - fy) * (1.0 - fx)
                w01 = (1.0 - fy) * fx
                w10 = fy * (1.0 - fx)
                w11 = fy * fx
                own = 0.0
                if not (open_around[i, j] and abs(uu * r) < 1.0 and abs(vv * r) < 1.0):  # a wall may be a corner
                    if not free[i0, j0]:
                        own += w00
                        w00 = 0.0
                    if not free[i0, j0 + 1]:
                        own += w01
                        w01 = 0.0
                    if not free[i0 + 1, j0]:
                        own += w10
                        w10 = 0.0
                    if not free[i0 + 1, j0 + 1]:
                        own += w11
                        w11 = 0.0
                nu = (w00 * u_old[c, i0, j0] + w01 * u_old[c, i0, j0 + 1] + w10 * u_old[c, i0 + 1, j0]
                      + w11 * u_old[c, i0 + 1, j0 + 1] + own * uu)
                nv = (w00 * v_old[c, i0, j0] + w01 * v_old[c, i0, j0 + 1] + w10 * v_old[c, i0 + 1, j0]
                      + w11 * v_old[c, i0 + 1, j0 + 1] + own * vv)
                if carry_free_speed:
                    v_free[c, i, j] = (w00 * vf_old[c, i0, j0] + w01 * vf_old[c, i0, j0 + 1]
                                       + w10 * vf_old[c, i0 + 1, j0] + w11 * vf_old[c, i0 + 1, j0 + 1]
                                       + own * vf_old[c, i, j])
                nu, nv = _relax_and_slip(nu, nv, a * v_free[c, i, j] * shape[i, j], ex[c, i, j], ey[c, i, j], keep,
                                         code)
                u[c, i, j] = nu
                vy[c, i, j] = nv


@nb.njit(cache=True, error_model="numpy")
def _momentum(u_old, v_old, vf_old, u, vy, v_free, ex, ey, shape, free, faces, dx, step, relaxation_time,
              carry_free_speed, box):
    """One step of the momentum equation (and of the free speeds' transport) from the old fields:
    first-order upwind (v . grad) q with zero gradient across closed faces and the border, then
    the implicit relaxation toward V_des e = v_f shape(total density) e; within each class's ``box``
    (elsewhere the class has no mass this frame and its velocity is not needed)."""
    n_cls, h, w = u.shape
    a = step / relaxation_time
    keep = 1.0 / (1.0 + a)
    r = step / dx
    for c in range(n_cls):
        for i in range(box[c, 0], box[c, 1]):
            for j in range(box[c, 2], box[c, 3]):
                if not free[i, j]:
                    u[c, i, j] = 0.0
                    vy[c, i, j] = 0.0
                    continue
                code = faces[i, j]
                uu = u_old[c, i, j]
                vv = v_old[c, i, j]
                # upwind neighbours along x and y (the cell itself where the face is closed)
                jx = j
                if uu > 0.0:
                    if code & _WEST:
                        jx = j - 1
                elif uu < 0.0 and code & _EAST:
                    jx = j + 1
                iy = i
                if vv > 0.0:
                    if code & _SOUTH:
                        iy = i - 1
                elif vv < 0.0 and code & _NORTH:
                    iy = i + 1
                # |u| (q - q_upwind) along each axis: the upwind difference times the speed
                cx = r * abs(uu)
                cy = r * abs(vv)
                du = cx * (uu - u_old[c, i, jx]) + cy * (uu - u_old[c, iy, j])
                dv = cx * (vv - v_old[c, i, jx]) + cy * (vv - v_old[c, iy, j])
                if carry_free_speed:
                    f = vf_old[c, i, j]
                    v_free[c, i, j] = f - cx * (f - vf_old[c, i, jx]) - cy * (f - vf_old[c, iy, j])
                nu, nv = _relax_and_slip(uu - du, vv - dv, a * v_free[c, i, j] * shape[i, j], ex[c, i, j], ey[c, i, j],
                                         keep, code)
                u[c, i, j] = nu
                vy[c, i, j] = nv


@nb.njit(cache=True, error_model="numpy")
def _face_speeds(rho, u, vy, open_x, open_y, box, rho_eps, split, fu, fv):
    """Face speeds into ``fu``, ``fv`` (the mean of the two cells' velocities, 0 through a face
    touching a wall) around each class's box (the stencil reaches one cell beyond it), and the
    speeds that bound the step: the largest sum of outward face speeds of a cell holding mass (the
    donor cell's positivity limit; the border counts the cell's own velocity) and the largest
    |u| + |v| of any cell in a box (the upwind momentum update's stability limit)."""
    n_cls, h, w = rho.shape
    s_mass = 1e-9
    s_cell = 1e-9
    for c in range(n_cls):
        i0, i1, j0, j1 = box[c, 0], box[c, 1], box[c, 2], box[c, 3]
        ia, ib = max(i0 - 1, 0), min(i1 + 1, h)
        ja, jb = max(j0 - 1, 0), min(j1 + 1, w)
        for i in range(ia, ib):
            for j in range(ja, jb):
                if j + 1 < w:
                    fu[c, i, j] = 0.5 * (u[c, i, j] + u[c, i, j + 1]) if open_x[i, j] else 0.0
                if i + 1 < h:
                    fv[c, i, j] = 0.5 * (vy[c, i, j] + vy[c, i + 1, j]) if open_y[i, j] else 0.0
        for i in range(i0, i1):
            for j in range(j0, j1):
                cell = abs(u[c, i, j]) + abs(vy[c, i, j])
                if cell > s_cell:
                    s_cell = cell
                if rho[c, i, j] <= rho_eps:
                    continue
                out_x = max(fu[c, i, j], 0.0) if j + 1 < w else max(u[c, i, j], 0.0)
                out_x += max(-fu[c, i, j - 1], 0.0) if j > 0 else max(-u[c, i, j], 0.0)
                out_y = max(fv[c, i, j], 0.0) if i + 1 < h else max(vy[c, i, j], 0.0)
                out_y += max(-fv[c, i - 1, j], 0.0) if i > 0 else max(-vy[c, i, j], 0.0)
                out = max(out_x, out_y) if split else out_x + out_y
                if out > s_mass:
                    s_mass = out
    return s_mass, s_cell


@nb.njit(cache=True, error_model="numpy")
def _apply_fluxes(rho, flux_x, flux_y, border, box, r, do_x, do_y):
    """One forward step rho -= r * net outflow over the faces _fluxes wrote this step (those at or
    beyond a box's edge are stale); max(., 0) only clips rounding residue. Returns the border
    outflow rate (1/(m s) summed over border cells)."""
    n_cls, h, w = rho.shape
    left = 0.0
    for c in range(n_cls):
        i0, i1, j0, j1 = box[c, 0], box[c, 1], box[c, 2], box[c, 3]
        for i in range(i0, i1):
            for j in range(j0, j1):
                net = border[c, i, j]
                left += net
                if do_x:
                    if j + 1 < j1:
                        net += flux_x[c, i, j]
                    if j > j0:
                        net -= flux_x[c, i, j - 1]
                if do_y:
                    if i + 1 < i1:
                        net += flux_y[c, i, j]
                    if i > i0:
                        net -= flux_y[c, i - 1, j]
                rho[c, i, j] = max(rho[c, i, j] - r * net, 0.0)
    return left


@nb.njit(cache=True, error_model="numpy")
def run(
    rho, u, vy, v_free, ex, ey, static_rho, free, times, dx, relaxation_time, cfl, second_order,
    carry_free_speed, shape_table, fd_rho_max, congestion_onset, rho_eps, split, semi_lagrangian, taps, share,
    rho_out, v_out, outflow,
):
    """Integrate in place from times[0] = 0 to times[-1]; write frame k's total density and mean
    velocity to rho_out[k], v_out[k] and the cumulative border outflow (people) to outflow[k].

    With ``split`` the continuity step is two 1-D sweeps, x then y and y then x on alternate steps
    (Strang), each through the faces of one axis with its own positivity scaling: the unsplit
    step through all four faces at once has no corner coupling and smears a diagonal flow (a lone
    walker at 45 degrees: density error after 1 s 0.36 per person unsplit, 0.27 split on 0.5 m
    cells; 0.22 and 0.07 on 0.25 m cells), at the cost of a second pass.

    With ``semi_lagrangian`` the momentum update interpolates the old fields at the departure
    points (:func:`_momentum_sl`) and only the mass bounds the step; otherwise the upwind update
    (:func:`_momentum`) also needs |u| + |v| <= cfl dx / dt in every cell of a box, empty ones
    included, which on the speed benchmark forced 3 sub-steps per 0.5 s frame instead of 2.

    A cell holding less than ``rho_eps`` (1/m^2) of a class sends nothing: it keeps that mass (so
    mass is still conserved exactly) but needs no work. Numerical diffusion would otherwise spread
    vanishing densities over the whole grid within a few frames, and the work with them."""
    n_cls, h, w = rho.shape
    open_x = np.empty((h, w - 1), np.bool_)
    for i in range(h):
        for j in range(w - 1):
            open_x[i, j] = free[i, j] and free[i, j + 1]
    open_y = np.empty((h - 1, w), np.bool_)
    for i in range(h - 1):
        for j in range(w):
            open_y[i, j] = free[i, j] and free[i + 1, j]
    faces = _face_codes(open_x, open_y, h, w)
    # cells whose 3 x 3 neighbourhood is free: a departure point less than a cell away from them
    # has no wall among its interpolation corners
    open_around = np.zeros((h, w), np.bool_)
    for i in range(1, h - 1):
        for j in range(1, w - 1):
            ok = True
            for di in range(-1, 2):
                for dj in range(-1, 2):
                    if not free[i + di, j + dj]:
                        ok = False
            open_around[i, j] = ok
    fu = np.zeros((n_cls, h, w - 1))
    fv = np.zeros((n_cls, h - 1, w))
    flux_x = np.zeros((n_cls, h, w - 1))
    flux_y = np.zeros((n_cls, h - 1, w))
    border = np.zeros((n_cls, h, w))
    # The momentum step reads one buffer and writes the other (swapped every step), and only
    # within the boxes: outside them both buffers hold the same values for the whole frame.
    u_next = np.empty_like(u)
    v_next = np.empty_like(vy)
    vf_next = np.empty_like(v_free) if carry_free_speed else v_free
    shape = np.empty((h, w))
    supply = np.empty((h, w))
    density = np.empty((h, w))
    scratch = np.empty((h, w))
    box = np.zeros((n_cls, 4), np.int64)
    for c in range(n_cls):
        box[c, 1] = h
        box[c, 3] = w
    _diagram(rho, static_rho, shape_table, fd_rho_max, congestion_onset, taps, share, density, scratch, shape, supply,
             box)
    _frame(rho, u, vy, static_rho, rho_eps, rho_out, v_out, 0)
    left = 0.0
    t = 0.0
    n_steps = 0
    for k in range(1, times.size):
        _class_boxes(rho, u, vy, v_free, times[k] - t, dx, rho_eps, box)
        u_next[:] = u
        v_next[:] = vy
        if carry_free_speed:
            vf_next[:] = v_free
        while t < times[k] - 1e-12:
            s_mass, s_cell = _face_speeds(rho, u, vy, open_x, open_y, box, rho_eps, split, fu, fv)
            # The MUSCL face values that would overdraw a cell are scaled in _fluxes, so the
            # second-order scheme takes the donor cell's step rather than half of it.
            step = cfl * dx / s_mass if semi_lagrangian else min(cfl * dx / s_mass, cfl * dx / s_cell)
            # equal sub-steps to the next frame, not a full step and a sliver
            remaining = times[k] - t
            step = remaining / max(1.0, np.ceil(remaining / step - 1e-9))
            r = step / dx
            if split:
                first_x = n_steps % 2 == 0  # Strang: x then y, then y then x
                for sweep in range(2):
                    do_x = (sweep == 0) == first_x
                    _fluxes(rho, u, vy, fu, fv, open_x, open_y, free, second_order, supply, box, r, rho_eps, do_x,
                            not do_x, flux_x, flux_y, border)
                    left += step * dx * _apply_fluxes(rho, flux_x, flux_y, border, box, r, do_x, not do_x)
            else:
                _fluxes(rho, u, vy, fu, fv, open_x, open_y, free, second_order, supply, box, r, rho_eps, True, True,
                        flux_x, flux_y, border)
                left += step * dx * _apply_fluxes(rho, flux_x, flux_y, border, box, r, True, True)
            n_steps += 1
            # the diagram's shape and the supply of the new densities (the next step's supply)
            _diagram(rho, static_rho, shape_table, fd_rho_max, congestion_onset, taps, share, density, scratch, shape,
                     supply, box)
            # momentum: upwind transport of v (and of the walkers' free speed), then relaxation
            if semi_lagrangian:
                _momentum_sl(u, vy, v_free, u_next, v_next, vf_next, ex, ey, shape, free, open_around, faces, dx,
                             step, relaxation_time, carry_free_speed, box)
            else:
                _momentum(u, vy, v_free, u_next, v_next, vf_next, ex, ey, shape, free, faces, dx, step,
                          relaxation_time, carry_free_speed, box)
            u, u_next = u_next, u
            vy, v_next = v_next, vy
            if carry_free_speed:
                v_free, vf_next = vf_next, v_free
            t += step
        _frame(rho, u, vy, static_rho, rho_eps, rho_out, v_out, k)
        outflow[k] = left


@nb.njit(cache=True, error_model="numpy")
def _class_boxes(rho, u, vy, v_free, span, dx, rho_eps, box):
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
                if rho[c, i, j] > rho_eps:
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
