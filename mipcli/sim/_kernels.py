"""Compiled inner loops of the crowd model (numba): the Moussaid pair sums over a cell list, the
nearest wall point, and the whole crowd step in one call (:func:`crowd_step`).

The formulas are those of :mod:`mipcli.sim.social_force` (whose numpy versions are the reference,
checked against these in tests/test_sim_social_force.py and tests/test_sim_kernels.py); evaluated
pair by pair without numpy's temporaries they make the 200-agent step several times faster, and
fusing the step's two dozen numpy calls into one compiled call removes the per-step Python cost
that dominated small crowds (tests/benchmarks/sim_step.py, docs/simulation.md "Performance").
Each pair adds f_ab to a and subtracts it from b (f_ba = -f_ab) in a fixed order, so a
pedestrian's sum depends only on where its neighbours are.
"""

from __future__ import annotations

import math

import numpy as np

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; without it the numpy versions run
    numba = None

HAVE_NUMBA = numba is not None


def _jit(fn):
    return numba.njit(cache=True, nogil=True)(fn) if HAVE_NUMBA else fn


@_jit
def cell_pair_sums(pos, vel, cutoff, skip_ratio, lam, gamma, n_ang, n_vel, body, out):
    """Moussaid sums over every pair closer than ``cutoff`` found with a uniform cell list.

    A pair whose force is provably negligible, |p_b - p_a| > ``skip_ratio`` * B (see
    :func:`mipcli.sim.social_force.interaction_forces`), is skipped. ``body`` = (k_b, sigma_b, 2 r)
    adds the body-contact push k_b exp(-(d - 2 r) / sigma_b) along e_ab (k_b = 0: none, PedSim's
    model); it is returned separately in ``out[:, 2:]`` so that the caller can weigh it. Pedestrian a meets its partners
    b > a cell by cell (the 5 x 5 block of half-cutoff cells around its own, in a fixed order) and,
    within a cell, in ascending index; f_ab is added to a and subtracted from b. Returns the number
    of pairs evaluated.
    """
    n = pos.shape[0]
    if n < 2:
        return 0
    h = 0.5 * cutoff
    xmin = pos[0, 0]
    ymin = pos[0, 1]
    xmax = xmin
    ymax = ymin
    for a in range(n):
        xmin = min(xmin, pos[a, 0])
        xmax = max(xmax, pos[a, 0])
        ymin = min(ymin, pos[a, 1])
        ymax = max(ymax, pos[a, 1])
    nx = int((xmax - xmin) / h) + 1
    ny = int((ymax - ymin) / h) + 1
    cells = nx * ny
    cell_of = np.empty(n, dtype=np.int64)
    count = np.zeros(cells + 1, dtype=np.int64)
    for a in range(n):
        c = int((pos[a, 0] - xmin) / h) * ny + int((pos[a, 1] - ymin) / h)
        cell_of[a] = c
        count[c + 1] += 1
    for c in range(cells):
        count[c + 1] += count[c]
    order = np.empty(n, dtype=np.int64)
    fill = count[:-1].copy()
    for a in range(n):  # ascending index within each cell
        c = cell_of[a]
        order[fill[c]] = a
        fill[c] += 1
    cut2 = cutoff * cutoff
    pairs = 0
    for a in range(n):
        ax = pos[a, 0]
        ay = pos[a, 1]
        avx = vel[a, 0]
        avy = vel[a, 1]
        c = cell_of[a]
        cx = c // ny
        cy = c - cx * ny
        for ix in range(max(cx - 2, 0), min(cx + 3, nx)):
            for iy in range(max(cy - 2, 0), min(cy + 3, ny)):
                cc = ix * ny + iy
                for s in range(count[cc], count[cc + 1]):
                    b = order[s]
                    if b <= a:
                        continue
                    dx = pos[b, 0] - ax
                    dy = pos[b, 1] - ay
                    d2 = dx * dx + dy * dy
                    if d2 > cut2:
                        continue
                    dist = math.sqrt(d2)
                    inv = 1.0 / max(dist, 1e-9)
                    ex = dx * inv
                    ey = dy * inv
                    if body[0] > 0.0 and dist < body[2] + 8.0 * body[1]:
                        push = body[0] * math.exp(-(dist - body[2]) / body[1])
                        out[a, 2] -= push * ex
                        out[a, 3] -= push * ey
                        out[b, 2] += push * ex
                        out[b, 3] += push * ey
                    qx = lam * (avx - vel[b, 0]) + ex
                    qy = lam * (avy - vel[b, 1]) + ey
                    q_len = max(math.sqrt(qx * qx + qy * qy), 1e-9)
                    bb = gamma * q_len
                    if dist > skip_ratio * bb:
                        continue
                    tx = qx / q_len
                    ty = qy / q_len
                    theta = math.atan2(tx * ey - ty * ex, tx * ex + ty * ey)
                    base = -dist / bb
                    bt = bb * theta
                    f_vel = -math.exp(base - (n_vel * bt) * (n_vel * bt))
                    sign = 1.0 if theta >= 0.0 else -1.0
                    f_ang = -sign * math.exp(base - (n_ang * bt) * (n_ang * bt))
                    fx = f_vel * tx - f_ang * ty
                    fy = f_vel * ty + f_ang * tx
                    out[a, 0] += fx
                    out[a, 1] += fy
                    out[b, 0] -= fx
                    out[b, 1] -= fy
                    pairs += 1
    return pairs


@_jit
def _nearest_one(px, py, segments):
    """Nearest point on any segment to (px, py) and its distance, as :func:`nearest_segments`."""
    best = np.inf
    bx = 0.0
    by = 0.0
    for k in range(segments.shape[0]):
        x0 = segments[k, 0, 0]
        y0 = segments[k, 0, 1]
        ux = segments[k, 1, 0] - x0
        uy = segments[k, 1, 1] - y0
        l2 = max(ux * ux + uy * uy, 1e-9)
        s = ((px - x0) * ux + (py - y0) * uy) / l2
        s = min(max(s, 0.0), 1.0)
        qx = x0 + s * ux
        qy = y0 + s * uy
        d2 = (px - qx) * (px - qx) + (py - qy) * (py - qy)
        if d2 < best:
            best = d2
            bx = qx
            by = qy
    return bx, by, math.sqrt(best)


@_jit
def nearest_segments(points, segments, closest, dist):
    """Nearest point on any segment (s, 2, 2) and its distance, for each point, in place."""
    for a in range(points.shape[0]):
        closest[a, 0], closest[a, 1], dist[a] = _nearest_one(points[a, 0], points[a, 1], segments)


# Layout of the parameter vector of :func:`crowd_step` (built once per simulation by
# :func:`mipcli.sim.crowd.step_parameters`; one float array instead of thirty arguments keeps the
# per-call dispatch short, which is most of what a 50-agent step costs).
P_DT = 0
P_CUTOFF = 1
P_SKIP = 2
P_LAMBDA = 3
P_GAMMA = 4
P_N = 5
P_N_PRIME = 6
P_TAU = 7
P_K_DESIRED = 8
P_K_SOCIAL = 9
P_K_OBSTACLE = 10
P_SIGMA_OBSTACLE = 11
P_R_OBSTACLE = 12
P_K_BODY = 13
P_SIGMA_BODY = 14
P_BODY_DIAMETER = 15
P_K_ROBOT = 16
P_SIGMA_ROBOT = 17
P_K_CONTACT = 18
P_SIGMA_CONTACT = 19
P_K_PARKED = 20
P_SIGMA_PARKED = 21
P_CLEARANCE_PARKED = 22
P_PATH_PARKED = 23
P_K_GROUP = 24
P_D_GROUP = 25
P_WALL_CLEARANCE = 26
P_PED_RADIUS = 27
P_MIN_HEADING_SPEED = 28
P_YAW_ALPHA = 29
P_GAIT_STRIDE = 30
P_STUCK_TIME = 31
P_XMIN = 32
P_YMIN = 33
P_XMAX = 34
P_YMAX = 35
P_AWARENESS_RANGE = 36
P_DISTRACTED_RANGE = 37
P_DISTRACTED_DELAY = 38
P_COS_HALF_FOV = 39
P_AWARENESS_MEMORY = 40
P_MAX_HEAD_TURN = 41
P_SIZE = 42

# Layout of the robot vector of :func:`crowd_step`.
R_MODE = 0  # 0: no robot, 1: driving (contact for everyone, the avoidance term for the reacting), 2: parked
R_X = 1
R_Y = 2
R_VX = 3
R_VY = 4
R_RADIUS = 5
R_COLLISION = 6  # the parked robot's collision distance, m
R_HAS_HEADING = 7
R_HEADING_COS = 8
R_HEADING_SIN = 9
R_SIZE = 10

_TWO_PI = 2.0 * math.pi


@_jit
def _wrap_angle(a):
    """(a + pi) mod 2 pi - pi with Python's (and numpy's) floor modulo."""
    return (a + math.pi) % _TWO_PI - math.pi


@_jit
def _crossed(x0, y0, x1, y1, segments):
    """Whether the step (x0, y0) -> (x1, y1) crosses any segment (the test of
    :func:`mipcli.sim.social_force.segments_crossed`, term by term)."""
    rx = x1 - x0
    ry = y1 - y0
    for k in range(segments.shape[0]):
        qx = segments[k, 0, 0]
        qy = segments[k, 0, 1]
        sx = segments[k, 1, 0] - qx
        sy = segments[k, 1, 1] - qy
        rxs = rx * sy - ry * sx
        if not abs(rxs) > 1e-9:
            continue
        qpx = qx - x0
        qpy = qy - y0
        t = (qpx * sy - qpy * sx) / rxs
        u = (qpx * ry - qpy * rx) / rxs
        if t >= 0.0 and t <= 1.0 and u >= 0.0 and u <= 1.0:
            return True
    return False


@_jit
def crowd_step(pos, vel, yaw, gait, slow_time, wp, ids, reacting, everyone_reacts, targets, leg_dir, route_len,
               desired_speed, group, n_groups, segments, robot, prm, keep):
    """One step of :meth:`mipcli.sim.crowd.CrowdSim.step` for the ``n`` present pedestrians, in place.

    The same terms, in the same order per pedestrian, as the numpy path (``CrowdSim._step_numpy``
    and the functions of :mod:`mipcli.sim.social_force` it calls): desired force, Moussaid pair
    sums and body contact (:func:`cell_pair_sums`), nearest-wall force, group cohesion, the
    robot's contact push and the avoidance term for the reacting, explicit integration capped at
    the desired speed, the wall guard (slide along, or stay), gait phase, body yaw, slow time and
    waypoints. ``pos``, ``vel``, ``yaw``, ``gait``, ``slow_time`` and ``wp`` (rows of the present
    pedestrians, schedule indices ``ids``) are updated; the schedule's ``targets``, ``leg_dir``,
    ``route_len``, ``desired_speed`` and ``group`` are indexed by ``ids``. ``keep`` (n,) is set
    False for those who leave (route done, outside the bounds, stuck); returns how many stay.
    """
    n = pos.shape[0]
    dt = prm[P_DT]
    eps = 1e-9
    acc = np.empty((n, 2))
    # Desired force k_d (v0 e0 - v) / tau.
    kd = prm[P_K_DESIRED]
    tau = prm[P_TAU]
    for a in range(n):
        i = ids[a]
        tx = targets[i, wp[a], 0] - pos[a, 0]
        ty = targets[i, wp[a], 1] - pos[a, 1]
        d = max(math.sqrt(tx * tx + ty * ty), eps)
        v0 = desired_speed[i]
        acc[a, 0] = kd * (v0 * (tx / d) - vel[a, 0]) / tau
        acc[a, 1] = kd * (v0 * (ty / d) - vel[a, 1]) / tau
    # Pedestrian pairs.
    if n >= 2:
        sums = np.zeros((n, 4))
        body = np.empty(3)
        body[0] = prm[P_K_BODY]
        body[1] = prm[P_SIGMA_BODY]
        body[2] = prm[P_BODY_DIAMETER]
        cell_pair_sums(pos, vel, prm[P_CUTOFF], prm[P_SKIP], prm[P_LAMBDA], prm[P_GAMMA], prm[P_N], prm[P_N_PRIME],
                       body, sums)
        ks = prm[P_K_SOCIAL]
        for a in range(n):
            acc[a, 0] += ks * sums[a, 0] + sums[a, 2]
            acc[a, 1] += ks * sums[a, 1] + sums[a, 3]
    # Nearest wall (kept for the wall guard below).
    walls = segments.shape[0] > 0
    near_x = np.empty(n)
    near_y = np.empty(n)
    near_d = np.empty(n)
    if walls:
        ko = prm[P_K_OBSTACLE]
        ro = prm[P_R_OBSTACLE]
        so = prm[P_SIGMA_OBSTACLE]
        for a in range(n):
            bx, by, d = _nearest_one(pos[a, 0], pos[a, 1], segments)
            near_x[a] = bx
            near_y[a] = by
            near_d[a] = d
            amount = math.exp(-(d - ro) / so)
            dd = max(d, eps)
            acc[a, 0] += ko * amount * ((pos[a, 0] - bx) / dd)
            acc[a, 1] += ko * amount * ((pos[a, 1] - by) / dd)
    # Group cohesion towards the centre of the group's present members.
    kg = prm[P_K_GROUP]
    if kg != 0.0 and n_groups > 0:
        members = 0
        for a in range(n):
            if group[ids[a]] >= 0:
                members += 1
        if members >= 2:
            gx = np.empty(n_groups)
            gy = np.empty(n_groups)
            gc = np.empty(n_groups)
            for a in range(n):
                g = group[ids[a]]
                if g >= 0:
                    gx[g] = 0.0
                    gy[g] = 0.0
                    gc[g] = 0.0
            for a in range(n):
                g = group[ids[a]]
                if g >= 0:
                    gx[g] += pos[a, 0]
                    gy[g] += pos[a, 1]
                    gc[g] += 1.0
            dg = prm[P_D_GROUP]
            for a in range(n):
                g = group[ids[a]]
                if g >= 0 and gc[g] > 1.0:
                    cx = gx[g] / gc[g] - pos[a, 0]
                    cy = gy[g] / gc[g] - pos[a, 1]
                    if math.sqrt(cx * cx + cy * cy) > dg:
                        acc[a, 0] += kg * cx
                        acc[a, 1] += kg * cy
    # The robot.
    mode = robot[R_MODE]
    if mode != 0.0:
        rx = robot[R_X]
        ry = robot[R_Y]
        rr = robot[R_RADIUS]
        pr = prm[P_PED_RADIUS]
        if mode == 1.0:
            kc = prm[P_K_CONTACT]
            sc = prm[P_SIGMA_CONTACT]
            reach = 2.0 * (rr + pr + 6.0 * sc)
            if kc != 0.0:
                for a in range(n):
                    ax = pos[a, 0] - rx
                    ay = pos[a, 1] - ry
                    if abs(ax) + abs(ay) < reach:
                        dist = math.sqrt(ax * ax + ay * ay)
                        gap = dist - pr - rr
                        amount = kc * math.exp(-max(gap, -1.0) / sc)
                        scale = amount / max(dist, eps)
                        acc[a, 0] += scale * ax
                        acc[a, 1] += scale * ay
        lam = prm[P_LAMBDA]
        gamma = prm[P_GAMMA]
        n_ang = prm[P_N]
        n_vel = prm[P_N_PRIME]
        ks = prm[P_K_SOCIAL]
        for a in range(n):
            if not (everyone_reacts or reacting[a]):
                continue
            dx = rx - pos[a, 0]
            dy = ry - pos[a, 1]
            dist = math.sqrt(dx * dx + dy * dy)
            if mode == 2.0:
                if robot[R_HAS_HEADING] != 0.0 and prm[P_PATH_PARKED] > 0.0:
                    hx = robot[R_HEADING_COS]
                    hy = robot[R_HEADING_SIN]
                    along = min(max(-(dx * hx + dy * hy), 0.0), prm[P_PATH_PARKED])
                    dx = rx + along * hx - pos[a, 0]
                    dy = ry + along * hy - pos[a, 1]
                    dist = math.sqrt(dx * dx + dy * dy)
                dd = max(dist, eps)
                gap = dist - robot[R_COLLISION] - prm[P_CLEARANCE_PARKED]
                amount = prm[P_K_PARKED] * math.exp(-gap / prm[P_SIGMA_PARKED])
                acc[a, 0] += amount * (-dx / dd)
                acc[a, 1] += amount * (-dy / dd)
                continue
            dd = max(dist, eps)
            awx = -dx / dd
            awy = -dy / dd
            # The Moussaid term with the centre distance reduced by the robot's extra width
            # (e is diff / that distance, as in the numpy path).
            eff = max(dist - max(rr - pr, 0.0), 0.05)
            ie = max(eff, eps)
            ex = dx / ie
            ey = dy / ie
            qx = lam * (vel[a, 0] - robot[R_VX]) + ex
            qy = lam * (vel[a, 1] - robot[R_VY]) + ey
            q_len = max(math.sqrt(qx * qx + qy * qy), eps)
            tx = qx / q_len
            ty = qy / q_len
            theta = math.atan2(tx * ey - ty * ex, tx * ex + ty * ey)
            bb = gamma * q_len
            base = -eff / bb
            bt = bb * theta
            f_vel = -math.exp(base - (n_vel * bt) ** 2)
            sign = 1.0 if theta >= 0.0 else -1.0
            f_ang = -sign * math.exp(base - (n_ang * bt) ** 2)
            fx = f_vel * tx - f_ang * ty
            fy = f_vel * ty + f_ang * tx
            gap = dist - pr - rr
            rep = prm[P_K_ROBOT] * math.exp(-gap / prm[P_SIGMA_ROBOT])
            acc[a, 0] += ks * fx + rep * awx
            acc[a, 1] += ks * fy + rep * awy
    # Integration, the wall guard, gait, body yaw, slow time.
    wc = prm[P_WALL_CLEARANCE]
    two_pi = _TWO_PI
    stride = prm[P_GAIT_STRIDE]
    min_heading = prm[P_MIN_HEADING_SPEED]
    alpha = prm[P_YAW_ALPHA]
    for a in range(n):
        v0 = desired_speed[ids[a]]
        vx = vel[a, 0] + dt * acc[a, 0]
        vy = vel[a, 1] + dt * acc[a, 1]
        speed = math.sqrt(vx * vx + vy * vy)
        if speed > v0:
            f = v0 / speed
            vx *= f
            vy *= f
        px = pos[a, 0]
        py = pos[a, 1]
        nx = px + dt * vx
        ny = py + dt * vy
        if walls:
            # A step through a wall, or into its surface, slides along the wall instead; only
            # those whose step is longer than their distance to the walls can be affected.
            mx = nx - px
            my = ny - py
            if near_d[a] <= math.sqrt(mx * mx + my * my) + wc:
                _, _, d_new = _nearest_one(nx, ny, segments)
                if _crossed(px, py, nx, ny, segments) or d_new < wc:
                    awx = px - near_x[a]
                    awy = py - near_y[a]
                    norm = max(math.hypot(awx, awy), eps)
                    nrx = awx / norm
                    nry = awy / norm
                    into = min(mx * nrx + my * nry, 0.0)
                    sx = px + mx - into * nrx
                    sy = py + my - into * nry
                    v_into = min(vx * nrx + vy * nry, 0.0)
                    vx = vx - v_into * nrx
                    vy = vy - v_into * nry
                    _, _, d_slid = _nearest_one(sx, sy, segments)
                    if _crossed(px, py, sx, sy, segments) or d_slid < wc:
                        sx = px
                        sy = py
                        vx = 0.0
                        vy = 0.0
                    nx = sx
                    ny = sy
        mx = nx - px
        my = ny - py
        step_len = math.sqrt(mx * mx + my * my)
        gait[a] = (gait[a] + two_pi * step_len / stride) % two_pi
        pos[a, 0] = nx
        pos[a, 1] = ny
        vel[a, 0] = vx
        vel[a, 1] = vy
        speed = math.sqrt(vx * vx + vy * vy)
        if speed >= min_heading:
            heading = math.atan2(vy, vx)
            yaw[a] = _wrap_angle(yaw[a] + alpha * _wrap_angle(heading - yaw[a]))
        if speed < 0.05:
            slow_time[a] += dt
        else:
            slow_time[a] = 0.0
    # Waypoints (passed: beyond the plane through the waypoint across the leg arriving at it, or
    # within 0.5 m; a fast rider may pass two close ones in one step) and who leaves.
    stay = 0
    xmin, ymin, xmax, ymax, stuck = prm[P_XMIN], prm[P_YMIN], prm[P_XMAX], prm[P_YMAX], prm[P_STUCK_TIME]
    for a in range(n):
        i = ids[a]
        last = route_len[i]
        for _ in range(2):
            w = wp[a]
            if w >= last:
                break
            dx = pos[a, 0] - targets[i, w, 0]
            dy = pos[a, 1] - targets[i, w, 1]
            if dx * leg_dir[i, w, 0] + dy * leg_dir[i, w, 1] > 0.0 or dx * dx + dy * dy < 0.25:
                wp[a] = w + 1
            else:
                break
        x = pos[a, 0]
        y = pos[a, 1]
        out = x < xmin or x > xmax or y < ymin or y > ymax
        ok = not (wp[a] >= last or out or slow_time[a] > stuck)
        keep[a] = ok
        if ok:
            stay += 1
    return stay


@_jit
def crowd_perceive(pos, yaw, ids, distracted, scan_amp, scan_freq, scan_phase, robot, everyone_sees, t, prm, aware,
                   since, seen, gaze):
    """:meth:`mipcli.sim.crowd.CrowdSim.update_perception` for the present pedestrians, in place.

    With a robot (``robot[R_MODE]`` != 0) pedestrian a has it in view when it is within reach
    (``awareness_range``, ``distracted_range`` for the distracted) and, unless ``everyone_sees``,
    within the half field of view of its body yaw (the test of
    :func:`mipcli.awareness.body_heading_aware` with the true yaw: cos of the angle >= cos half_fov,
    or at distance 0); ``since`` is when the current stretch in view began (inf: not in view),
    ``seen`` the last time it noticed the robot (in view for ``distracted_delay`` s when
    distracted, at once otherwise or when ``everyone_sees``), and it is ``aware`` while ``t - seen``
    <= ``awareness_memory``. Without a robot nobody is aware and nobody has it in view (``seen``
    kept). Gaze: the body yaw plus, when aware of a robot, the turn towards it (capped at
    ``max_head_turn``), else the scan A sin(2 pi f t + phi).
    """
    n = pos.shape[0]
    present = robot[R_MODE] != 0.0
    rx = robot[R_X]
    ry = robot[R_Y]
    ar = prm[P_AWARENESS_RANGE]
    dr = min(prm[P_DISTRACTED_RANGE], ar)
    cos_fov = prm[P_COS_HALF_FOV]
    memory = prm[P_AWARENESS_MEMORY]
    turn_max = prm[P_MAX_HEAD_TURN]
    two_pi_t = 2.0 * math.pi
    for a in range(n):
        i = ids[a]
        if present:
            tx = rx - pos[a, 0]
            ty = ry - pos[a, 1]
            reach = dr if distracted[i] else ar
            in_view = math.hypot(-tx, -ty) <= reach
            if in_view and not everyone_sees:
                dist = math.sqrt(tx * tx + ty * ty)
                cos_angle = (math.cos(yaw[a]) * tx + math.sin(yaw[a]) * ty) / (dist if dist > 0.0 else 1.0)
                in_view = dist <= ar and (cos_angle >= cos_fov or dist == 0.0)
            if in_view:
                since[a] = min(since[a], t)
            else:
                since[a] = np.inf
            delay = prm[P_DISTRACTED_DELAY] if (distracted[i] and not everyone_sees) else 0.0
            if in_view and t - since[a] >= delay - 1e-9:
                seen[a] = t
            aware[a] = t - seen[a] <= memory + 1e-9
        else:
            aware[a] = False
            since[a] = np.inf
        scan = scan_amp[i] * math.sin(two_pi_t * scan_freq[i] * t + scan_phase[i])
        turn = scan
        if present and aware[a]:
            look = _wrap_angle(math.atan2(ry - pos[a, 1], rx - pos[a, 0]) - yaw[a])
            turn = min(max(look, -turn_max), turn_max)
        gaze[a] = _wrap_angle(yaw[a] + turn)
