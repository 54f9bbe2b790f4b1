"""Prediction of the crowd's density and velocity fields without the robot.

The macroscopic model of the paper (after Bellomo & Dogbé 2008), on a grid with walls:

    d_t rho + div(rho v) = 0                                    (continuity)
    d_t v + (v . grad) v = F(rho, v) = (V_des(x, rho) e(x) - v) / tau     (momentum)

with e(x) the desired direction (observed flow direction, turned along walls), V_des the speed of
Weidmann's (1993) fundamental diagram V(rho) = v_f (1 - exp(-gamma (1/rho - 1/rho_max))) and tau
the relaxation time. In ``calibrated`` mode the free speed v_f(x) is fitted per cell so that
V_des at the observed density equals the observed speed (people who queue keep queueing; people
who stroll keep strolling), and density changes then move the speed along Weidmann's curve.

The state the solver carries is the crowd's density estimated with a kernel narrower than the
fields' (``transport_radius`` R_t < R); each stored frame is its kernel estimate with the rest,
sqrt(R^2 - R_t^2) (:func:`~mipcli.flow.fields.grid_kernel_fields`), so that the predicted frames
are the same estimator as the fields of what people actually did (frame 0 is that estimate of the
crowd at t0, within 2-3 % of the fields built from its people on 0.5 m cells). Transporting the
wide estimate itself squeezes it through any passage narrower than the kernel, and it stays
squeezed: below a 0.5 m exit it is one jet where people's kernels fan out again (docs/flow.md).

Numerics (finite volume on the cells of the grid):

- continuity: upwind fluxes F = q_face u_face through each face (u_face the mean of the two cells'
  velocities, 0 through a face touching a wall); q_face the upwind cell's density (``upwind``,
  donor cell) or that plus half its Koren-limited slope times (1 - Courant number of the face)
  (``muscl``, ``split``: MUSCL-Hancock, second order in space and time). ``split`` (default)
  takes each step as an x sweep and a y sweep, alternating their order (Strang); the others go
  through all four faces at once. Sub-steps dt <= cfl * dx / s, s the largest sum of outward face
  speeds of a cell with mass (per axis when split); a cell whose outgoing MUSCL fluxes would still
  exceed its mass (face values reach 2 rho on the steep side of a bump) has them scaled down to
  exactly its mass. Every cell then loses at most all its mass in a step, so rho stays >= 0;
  every face flux leaves one cell and enters its neighbour, so the total mass changes only by the
  flux through the grid's border (recorded as ``outflow``). Nothing enters from outside the grid.
- congestion: each face flux is multiplied by the receiving cell's supply factor, 1 up to
  ``congestion_onset`` * rho_max of total density and falling linearly to 0 at rho_max (a cell
  transmission model's supply, Daganzo 1994). The relaxation lets velocities lag behind the
  diagram, and without a supply limit colliding streams pile up far beyond any real density.
- momentum (``semi-lagrangian``, default): v* = v_old(x - v dt), bilinear between the four
  cells around the departure point (a wall cell counts as this cell: zero gradient into walls),
  stable at any step; (``upwind``) first-order upwind differences for (v . grad) v, zero gradient
  at the border and against walls, which also bound the step by every cell's |u| + |v| dt/dx <=
  cfl. Then the relaxation, implicitly: v <- (v* + (dt/tau) V_des e) / (1 + dt/tau), and walls as
  slip boundaries.
- the calibrated free speed v_f is a property of the walkers, not of the place: it is carried with
  the flow, d_t v_f + v . grad v_f = 0 (same transport as v), so that a group keeps its pace as it
  moves instead of taking on the pace calibrated for the cells it enters.
"""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
from scipy import ndimage

from mipcli.errors import DataError
from mipcli.flow import solver
from mipcli.flow.config import FlowConfig, FundamentalDiagram
from mipcli.flow.fields import RHO_EPS, density_velocity_fields, grid_kernel_fields, lattice_kernel, wall_share
from mipcli.flow.grid import FlowGrid
from mipcli.flow.prediction import FlowPrediction
from mipcli.geometry import StaticMap
from mipcli.types import Crowd

# Below this fraction of the free speed the diagram's shape is too flat to invert for a free speed.
_MIN_SHAPE = 0.05
# Routing around walls: the grid sides whose outward normal n has n . heading at least this are
# ahead of the walkers (within 60 degrees); at least _SIDE_ALIGNMENT, the sides they may turn to.
_AHEAD_ALIGNMENT = 0.5
_SIDE_ALIGNMENT = -0.2


def weidmann_speed(rho: np.ndarray, diagram: FundamentalDiagram, free_speed=None) -> np.ndarray:
    """Weidmann's speed V(rho) = v_f (1 - exp(-gamma (1/rho - 1/rho_max))) m/s, 0 at and beyond
    rho_max, v_f at rho = 0; ``free_speed`` (scalar or array) replaces the diagram's v_f."""
    return (diagram.free_speed if free_speed is None else free_speed) * _weidmann_shape(rho, diagram)


def _weidmann_shape(rho: np.ndarray, diagram: FundamentalDiagram) -> np.ndarray:
    rho = np.maximum(np.asarray(rho, dtype=float), 1e-9)
    return np.clip(1.0 - np.exp(-diagram.gamma * (1.0 / rho - 1.0 / diagram.rho_max)), 0.0, 1.0)


# Entries of the solver's table of the diagram's shape: linear interpolation between them is within
# 1e-5 of the curve for jam densities up to 15 1/m^2 (tests/test_flow_model.py).
_SHAPE_TABLE = 4096


def diagram_table(diagram: FundamentalDiagram) -> np.ndarray:
    """Weidmann's shape 1 - exp(-gamma (1/rho - 1/rho_max)) at _SHAPE_TABLE + 1 equally spaced
    densities over [0, rho_max]: the solver reads it linearly between entries."""
    return _weidmann_shape(np.linspace(0.0, diagram.rho_max, _SHAPE_TABLE + 1), diagram)


# The densest cell where people are seen moving keeps at least this fraction of its free speed.
_MOVING_SHAPE = 0.1


def stretched_diagram(diagram: FundamentalDiagram, moving_density: float) -> FundamentalDiagram:
    """``diagram`` with its density axis stretched by k >= 1, V'(rho) = V(rho / k) (rho_max and
    gamma times k), so that at ``moving_density`` (1/m^2: the densest cell where the crowd is seen
    moving) the speed is still ``_MOVING_SHAPE`` of the free speed: k = moving_density / rho_q with
    1/rho_q = 1/rho_max - ln(1 - 0.1)/gamma (4.16 1/m^2 for Weidmann's fit). Kernel densities of a
    packed queue exceed Weidmann's 5.4 1/m^2 jam density while the queue still moves, and a
    diagram that stops it there freezes the queue in front of its exit."""
    rho_q = 1.0 / (1.0 / diagram.rho_max - np.log1p(-_MOVING_SHAPE) / diagram.gamma)
    k = max(1.0, moving_density / rho_q)
    if k == 1.0:
        return diagram
    return replace(diagram, rho_max=diagram.rho_max * k, gamma=diagram.gamma * k)


def flow_grid(
    *,
    config: FlowConfig,
    static_map: StaticMap | None = None,
    crowd: Crowd | None = None,
    robot: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    region: tuple[float, float, float, float] | None = None,
) -> FlowGrid:
    """The grid a prediction runs on (``config.grid``, docs/flow.md):

    ``region`` given: that box. ``"map"``: the static map's extent. ``"route"``: the box spanning
    robot and goal plus ``margin`` (the planner's FDP runs all the way to the goal). ``"robot"``: a
    ``window`` m square centred on the robot. ``"crowd"``: the crowd's extent (plus the robot's
    position, when known) plus ``margin``. ``"auto"``: map, else route, else crowd.
    """
    res, cap = config.resolution, config.max_cells
    if region is not None:
        return FlowGrid.covering(region, resolution=res, max_cells=cap)
    mode = config.grid
    if mode == "auto":
        if static_map is not None:
            mode = "map"
        elif robot is not None and goal is not None:
            mode = "route"
        else:
            mode = "crowd"
    if mode == "map":
        if static_map is None:
            raise DataError("flow.grid = 'map' needs a static map (/map topic or --map)")
        return FlowGrid.covering(static_map.bounds, resolution=res, max_cells=cap)
    if mode == "route":
        if robot is None or goal is None:
            raise DataError("flow.grid = 'route' needs the robot's position and a goal")
        pts = np.vstack([np.asarray(robot, float).reshape(1, 2), np.asarray(goal, float).reshape(1, 2)])
        return _box(pts, config)
    if mode == "robot":
        if robot is None:
            raise DataError("flow.grid = 'robot' needs the robot's position (/odom)")
        return FlowGrid.around(np.asarray(robot, float).reshape(2), size=config.window, resolution=res)
    pts = [] if crowd is None else [crowd.positions]
    if robot is not None:
        pts.append(np.asarray(robot, float).reshape(1, 2))
    pts = np.vstack(pts) if pts else np.empty((0, 2))
    if pts.shape[0] == 0:
        raise DataError("no pedestrians and no robot position: nothing to place the flow grid on")
    return _box(pts, config)


def _box(points: np.ndarray, config: FlowConfig) -> FlowGrid:
    lo = points.min(axis=0) - config.margin
    hi = points.max(axis=0) + config.margin
    return FlowGrid.covering((lo[0], lo[1], hi[0], hi[1]), resolution=config.resolution, max_cells=config.max_cells)


def _walls(grid: FlowGrid, static_map: StaticMap | None) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """Free mask (H, W), distance to the nearest wall cell of the grid (H, W, m) and its gradient
    (H, W, 2) at the cell centres. Only walls on the grid count: a map's walls beyond the grid (a
    room's closing edge past where the flow leaves it) must not turn the flow at an open border."""
    if static_map is None:
        return None, None, None
    free = ~static_map.is_occupied(grid.centres())
    if free.all():
        return None, None, None
    res = grid.resolution
    distance = ndimage.distance_transform_edt(free) * res
    gy, gx = np.gradient(distance, res)
    return free, distance, np.stack([gx, gy], axis=-1)


def _nearest_fill(values: np.ndarray, known: np.ndarray) -> np.ndarray:
    """``values`` (H, W, ...) with every unknown cell given the value of the nearest known cell
    (nearest by OpenCV's 5 x 5 chamfer distance, within 3 % of the Euclidean one: 10x faster than
    an exact transform, and this runs twice per heading class and prediction)."""
    if known.all() or not known.any():
        return values
    _, labels = cv2.distanceTransformWithLabels(
        (~known).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
    )
    # labels number the known cells 1..N in raster order
    nearest = np.flatnonzero(known)[labels.ravel() - 1]
    return values.reshape(known.size, *values.shape[2:])[nearest].reshape(values.shape)


# A border cell counts as an exit the crowd is seen using above this outward flux (1/(m s)).
_EXIT_FLUX = 0.05


def _outflow_cells(flux: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Free border cells (H, W) through which the crowd's flux (H, W, 2) leaves the grid faster
    than _EXIT_FLUX."""
    out = np.zeros(free.shape, bool)
    out[:, 0] |= -flux[:, 0, 0] > _EXIT_FLUX
    out[:, -1] |= flux[:, -1, 0] > _EXIT_FLUX
    out[0, :] |= -flux[0, :, 1] > _EXIT_FLUX
    out[-1, :] |= flux[-1, :, 1] > _EXIT_FLUX
    return out & free


def _route_around_walls(
    e: np.ndarray, *, free: np.ndarray, grid: FlowGrid, heading: np.ndarray, lookahead: float,
    outflow: np.ndarray | None = None,
) -> np.ndarray:
    """``e`` with the cells whose direction meets a wall within ``lookahead`` m turned along the
    geodesic toward the exits: D = shortest distance through free cells (8-neighbour Dijkstra) to
    free border cells, direction -grad D. The exits, each set used for the cells that cannot reach
    the sets before it: the border cells where the crowd is seen leaving the grid (``outflow``) on
    the sides ahead (outward normal n with n . heading >= 0.5), those on the sides the walkers can
    turn to (n . heading >= -0.2), all cells of the sides ahead, all of the sides they can turn to.
    Unchanged when there is no such exit."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    h, w = free.shape
    res = grid.resolution
    unit = np.asarray(heading, float) / np.linalg.norm(heading)

    def exits_within(min_alignment: float) -> np.ndarray:
        exits = np.zeros((h, w), bool)
        for normal, cells in (((-1.0, 0.0), (slice(None), 0)), ((1.0, 0.0), (slice(None), w - 1)),
                              ((0.0, -1.0), (0, slice(None))), ((0.0, 1.0), (h - 1, slice(None)))):
            if np.dot(normal, unit) >= min_alignment:
                exits[cells] = True
        return exits & free

    ahead, sides = exits_within(_AHEAD_ALIGNMENT), exits_within(_SIDE_ALIGNMENT)
    if not sides.any():
        return e
    # In order of preference, each used where the ones before cannot be reached: where the crowd
    # is seen leaving (ahead, then on the sides it may turn to), then the sides ahead (through a gap
    # in a wall across the way rather than along it), then the sides it may turn to (a corner).
    leaving = np.zeros((h, w), bool) if outflow is None else outflow
    exit_sets = [cells for cells in (ahead & leaving, sides & leaving, ahead, sides) if cells.any()]
    # Directions blocked by a wall ahead.
    centres = grid.centres()
    blocked = np.zeros((h, w), bool)
    for k in range(1, int(np.ceil(lookahead / res)) + 1):
        ahead = centres + (k * res) * e
        row, col = grid.cell_of(ahead)
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        hit = np.zeros((h, w), bool)
        hit[inside] = ~free[row[inside], col[inside]]
        blocked |= hit
    blocked &= free & (np.abs(e).sum(axis=-1) > 0)
    if not blocked.any():
        return e
    index = np.arange(h * w).reshape(h, w)
    rr, cc = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    rows, cols, weights = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r2, c2 = rr + dr, cc + dc
        ok = (r2 < h) & (c2 >= 0) & (c2 < w)
        r2c, c2c = np.clip(r2, 0, h - 1), np.clip(c2, 0, w - 1)
        ok &= free & free[r2c, c2c]
        if dr and dc:  # no diagonal step through a wall's corner
            ok &= free[rr, c2c] & free[r2c, cc]
        ia, ib = index[ok], index[r2c[ok], c2c[ok]]
        rows += [ia, ib]
        cols += [ib, ia]
        weights += [np.full(ia.size, res * np.hypot(dr, dc))] * 2
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(h * w, h * w))
    graph = graph.tocsr()
    dist = np.full((h, w), np.inf)
    for cells in exit_sets:
        if np.isfinite(dist[blocked]).all():
            break
        # cells that reach no exit of the sets before lie in other connected parts of the free
        # space: their distances never meet those already set
        dist = np.where(np.isfinite(dist), dist, dijkstra(graph, indices=index[cells], min_only=True).reshape(h, w))
    finite = np.isfinite(dist)
    padded = np.pad(np.where(finite, dist, np.nan), 1, constant_values=np.nan)
    centre = padded[1:-1, 1:-1]

    def slope(after: np.ndarray, before: np.ndarray) -> np.ndarray:
        both = (after - before) / (2 * res)
        forward = (after - centre) / res
        backward = (centre - before) / res
        return np.where(np.isfinite(both), both, np.where(np.isfinite(forward), forward,
                                                          np.where(np.isfinite(backward), backward, 0.0)))

    gx = slope(padded[1:-1, 2:], padded[1:-1, :-2])
    gy = slope(padded[2:, 1:-1], padded[:-2, 1:-1])
    g = -np.stack([gx, gy], axis=-1)
    norm = np.linalg.norm(g, axis=-1, keepdims=True)
    use = blocked & finite & (norm[..., 0] > 1e-9)
    out = e.copy()
    out[use] = (g / np.maximum(norm, 1e-12))[use]
    return out


def desired_velocity(
    *,
    crowd: Crowd,
    grid: FlowGrid,
    config: FlowConfig,
    rho0: np.ndarray,
    v0: np.ndarray,
    rho_total: np.ndarray | None = None,
    free: np.ndarray | None = None,
    sdf: np.ndarray | None = None,
    sdf_gradient: np.ndarray | None = None,
    outflow: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Desired direction e (H, W, 2) (unit or 0) and free speed v_f (H, W) m/s per cell.

    e: the observed velocity field with kernel radius ``desired_radius``, normalised where its
    speed is at least ``min_speed``, elsewhere the direction of the nearest such cell (0 when no one
    moves). Where that direction runs into a wall within ``wall_lookahead`` m, it is replaced by the
    shortest way (through free cells) to the grid's open border on the side the walkers head for,
    restricted to the border cells where the crowd is seen leaving (``outflow``, (H, W) bool) when
    any of them is on that side (:func:`_route_around_walls`): people walking at a corner's outer
    wall turn with the corridor, and a queue held by a wall heads for the exit in use.
    Within ``wall_distance`` of a wall the component into the wall (along -grad sdf) is removed and
    the rest renormalised, so the desired flow runs along walls.
    v_f: ``weidmann`` the diagram's free speed; ``calibrated`` |v0| / shape(rho_total) where the
    walkers' own density rho0 >= 0.01 1/m^2 and the shape exceeds 0.05 (clipped to [0, 2 v_f]), the
    nearest such cell elsewhere (``rho0``, ``v0``: these walkers' fields; ``rho_total``: everyone's,
    which sets the speed; default ``rho0``).
    """
    rho_d, v_d = density_velocity_fields(
        positions=crowd.positions, velocities=crowd.velocities, grid=grid,
        radius=config.desired_radius, cutoff=config.cutoff, free=free,
    )
    speed = np.hypot(v_d[..., 0], v_d[..., 1])  # np.linalg.norm over the last axis is 3x slower
    moving = (rho_d >= RHO_EPS) & (speed >= max(config.min_speed, 1e-9))
    if free is not None:
        moving &= free
    e = np.zeros(v_d.shape)
    e[moving] = v_d[moving] / speed[moving, None]
    e = _nearest_fill(e, moving) if moving.any() else e
    if free is not None and not free.all() and config.wall_lookahead > 0 and moving.any():
        heading = crowd.velocities.mean(axis=0)
        if np.linalg.norm(heading) > 1e-9:
            e = _route_around_walls(e, free=free, grid=grid, heading=heading, lookahead=config.wall_lookahead,
                                    outflow=outflow)
    if sdf is not None and sdf_gradient is not None and config.wall_distance > 0:
        n = sdf_gradient / np.maximum(np.linalg.norm(sdf_gradient, axis=-1, keepdims=True), 1e-12)
        into = np.minimum((e * n).sum(axis=-1), 0.0)
        near = sdf < config.wall_distance
        e = np.where(near[..., None], e - into[..., None] * n, e)
        norm = np.hypot(e[..., 0], e[..., 1])[..., None]
        e = np.where(norm > 1e-6, e / np.maximum(norm, 1e-12), 0.0)
    if free is not None:
        e[~free] = 0.0
    diagram = config.diagram
    if config.desired_speed == "weidmann":
        v_free = np.full(grid.shape, diagram.free_speed)
    else:
        shape = _weidmann_shape(rho0 if rho_total is None else rho_total, diagram)
        ok = (rho0 >= 0.01) & (shape > _MIN_SHAPE)
        v_free = np.full(grid.shape, diagram.free_speed)
        if ok.any():
            observed = np.hypot(v0[..., 0], v0[..., 1])
            v_free[ok] = np.clip(observed[ok] / shape[ok], 0.0, 2.0 * diagram.free_speed)
            v_free = _nearest_fill(v_free, ok)
    return e, v_free


def heading_classes(velocities: np.ndarray, *, classes: int, min_speed: float) -> np.ndarray:
    """Class of each walker (n,): heading sector k in 0..classes-1, sector k centred on the angle
    2 pi k / classes; walkers slower than ``min_speed`` form class ``classes`` (standing)."""
    vel = np.asarray(velocities, dtype=float).reshape(-1, 2)
    angle = np.arctan2(vel[:, 1], vel[:, 0])
    sector = np.floor(np.mod(angle / (2 * np.pi) * classes + 0.5, classes)).astype(np.int64) % classes
    return np.where(np.linalg.norm(vel, axis=1) < min_speed, classes, sector)


def predict_flow(
    *,
    crowd: Crowd,
    t0: float,
    config: FlowConfig | None = None,
    static_map: StaticMap | None = None,
    grid: FlowGrid | None = None,
    region: tuple[float, float, float, float] | None = None,
    robot: np.ndarray | None = None,
    goal: np.ndarray | None = None,
) -> FlowPrediction:
    """Fields of ``crowd`` at ``t0`` and their prediction over ``config.horizon`` s (module doc).

    ``grid`` as given, else :func:`flow_grid` from ``region`` / the map / robot and goal / the
    crowd; the prediction runs on its extent at ``config.prediction_resolution`` when that is
    coarser (the returned prediction's ``grid``; frame 0 is the kernel estimate of the crowd on it). Walls of
    ``static_map`` are boundaries (no flux through them, no density in them).
    With ``config.classes`` > 1 the walkers are split by heading (plus a standing class) and each
    class has its own continuity and momentum equations, coupled through the total density in the
    fundamental diagram; the returned fields are the totals: rho = sum_c rho_c and
    v = sum_c rho_c v_c / rho. Returns frames every ``config.dt`` s from t0 to t0 + horizon.
    """
    config = config or FlowConfig()
    if grid is None:
        grid = flow_grid(config=config, static_map=static_map, crowd=crowd, robot=robot, goal=goal, region=region)
    grid = grid.coarsened(config.prediction_resolution)
    free, sdf, sdf_gradient = _walls(grid, static_map)
    kernel = dict(grid=grid, radius=config.transport_radius, cutoff=config.cutoff, free=free)
    n_frames = int(round(config.horizon / config.dt)) + 1
    times = float(t0) + config.dt * np.arange(n_frames)
    h, w = grid.shape
    if len(crowd) == 0:
        return FlowPrediction(
            t0=float(t0), times=times, grid=grid,
            rho=np.zeros((n_frames, h, w), np.float32), v=np.zeros((n_frames, h, w, 2), np.float32),
        )
    labels = (
        heading_classes(crowd.velocities, classes=config.classes, min_speed=config.min_speed)
        if config.classes > 1 else np.zeros(len(crowd), np.int64)
    )
    classes = {}
    for label in np.unique(labels):
        members = crowd.subset(labels == label)
        classes[label] = (members, *density_velocity_fields(
            positions=members.positions, velocities=members.velocities, **kernel))
    # the kernel is linear in the people: everyone's density is the sum of the classes'
    rho_all = np.sum([rho_c for _, rho_c, _ in classes.values()], axis=0)
    flux = np.sum([rho_c[..., None] * v_c for _, rho_c, v_c in classes.values()], axis=0)
    # the rest of the fields' kernel: it makes the stored frames and the crowd density the
    # fundamental diagram reads (the solver spreads its total the same way every step)
    rest = math.sqrt(max(config.radius**2 - config.transport_radius**2, 0.0))
    crowd_rho = rho_all
    crowd_v = np.where(rho_all[..., None] >= RHO_EPS, flux / np.maximum(rho_all, RHO_EPS)[..., None], 0.0)
    if rest > 0.0:
        crowd_rho, crowd_v = grid_kernel_fields(rho_all, crowd_v, resolution=grid.resolution, radius=rest,
                                                cutoff=config.cutoff, free=free)
    if config.desired_speed == "calibrated":
        moving = np.hypot(crowd_v[..., 0], crowd_v[..., 1]) >= config.min_speed
        densest = float(crowd_rho[moving & (crowd_rho >= RHO_EPS)].max(initial=0.0))
        config = replace(config, diagram=stretched_diagram(config.diagram, densest))
    leaving = None if free is None else _outflow_cells(flux, free)  # where the crowd is seen leaving the grid
    rho0, v0, e, v_free = [], [], [], []
    static_rho = np.zeros((h, w))
    for label, (members, rho_c, v_c) in classes.items():
        if config.classes > 1 and label == config.classes:  # standing: no desire to move
            static_rho = rho_c
            continue
        e_c, vf_c = desired_velocity(
            crowd=members, grid=grid, config=config, rho0=rho_c, v0=v_c, rho_total=crowd_rho, free=free, sdf=sdf,
            sdf_gradient=sdf_gradient, outflow=leaving,
        )
        rho0.append(rho_c), v0.append(v_c), e.append(e_c), v_free.append(vf_c)
    if not rho0:  # everyone stands
        rho0, v0, e, v_free = [np.zeros((h, w))], [np.zeros((h, w, 2))], [np.zeros((h, w, 2))], [np.zeros((h, w))]
    rho, v, outflow = integrate(
        rho0=np.stack(rho0), v0=np.stack(v0), times=times - float(t0), resolution=grid.resolution,
        desired_direction=np.stack(e), free_speed=np.stack(v_free), diagram=config.diagram,
        relaxation_time=config.relaxation_time, cfl=config.cfl, scheme=config.scheme, momentum=config.momentum,
        congestion_onset=config.congestion_onset, free=free, static_rho=static_rho, diagram_radius=rest,
        cutoff=config.cutoff,
    )
    on_grid = rho.sum(axis=(1, 2), dtype=float) * grid.cell_area
    if rest > 0.0:
        # Frame 0 too: it then differs from the fields built from the people (by 2-3 % of a lone
        # walker's peak on 0.5 m cells, from spreading cell centres rather than positions), but a
        # crowd that stands still stays exactly still instead of jumping between frames 0 and 1.
        rho, v = grid_kernel_fields(rho, v, resolution=grid.resolution, radius=rest, cutoff=config.cutoff,
                                    free=free)
    return FlowPrediction(t0=float(t0), times=times, grid=grid, rho=rho, v=v, outflow=outflow, on_grid=on_grid)


def integrate(
    *,
    rho0: np.ndarray,
    v0: np.ndarray,
    times: np.ndarray,
    resolution: float,
    desired_direction: np.ndarray,
    free_speed: np.ndarray,
    diagram: FundamentalDiagram,
    relaxation_time: float,
    cfl: float = 0.9,
    scheme: str = "split",
    momentum: str = "semi-lagrangian",
    congestion_onset: float = 0.5,
    free: np.ndarray | None = None,
    static_rho: np.ndarray | None = None,
    diagram_radius: float = 0.0,
    cutoff: float = 3.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the model for C moving classes from rho0 (C, H, W), v0 (C, H, W, 2) with desired
    directions (C, H, W, 2) and free speeds (C, H, W), plus a standing density ``static_rho``
    (H, W) that only slows the others down; return the total rho (K, H, W) and mean v (K, H, W, 2)
    (float32) at ``times`` (K,) s after the start (times[0] = 0), and the cumulative outflow (K,) in
    people. ``scheme`` ``"muscl"`` (Koren-limited MUSCL-Hancock face values), ``"split"`` (the same
    in x and y sweeps, Strang-alternated) or ``"upwind"``; ``momentum`` ``"semi-lagrangian"`` or
    ``"upwind"``. The fundamental diagram and the supply read the total density spread by the
    kernel of ``diagram_radius`` m (within ``cutoff`` of it; 0: the transported density itself)."""
    rho = np.array(rho0, dtype=float, ndmin=3)
    c, h, w = rho.shape
    v0 = np.asarray(v0, dtype=float).reshape(c, h, w, 2)
    e = np.asarray(desired_direction, dtype=float).reshape(c, h, w, 2)
    free = np.ones((h, w), bool) if free is None else np.asarray(free, bool)
    static_rho = np.zeros((h, w)) if static_rho is None else np.asarray(static_rho, float)
    v_free = np.broadcast_to(np.asarray(free_speed, dtype=float), (c, h, w)).copy()
    # A free speed is a walker's attribute: it travels with the flow (a uniform one needs no transport).
    carry_free_speed = bool(np.ptp(v_free) > 0)
    u = v0[..., 0].copy()
    vy = v0[..., 1].copy()
    # Where there is no one, the velocity is what people arriving there would want: the desired one.
    empty = rho < RHO_EPS
    v_empty = weidmann_speed(np.zeros_like(rho), diagram, v_free)
    u[empty] = (v_empty * e[..., 0])[empty]
    vy[empty] = (v_empty * e[..., 1])[empty]
    u[:, ~free] = 0.0
    vy[:, ~free] = 0.0
    n_frames = times.size
    rho_out = np.empty((n_frames, h, w), np.float32)
    v_out = np.empty((n_frames, h, w, 2), np.float32)
    outflow = np.zeros(n_frames)
    taps = lattice_kernel(resolution, diagram_radius, cutoff)
    share = wall_share(free, taps) if taps.size > 1 and not free.all() else np.ones((h, w))
    solver.run(
        rho, u, vy, v_free, np.ascontiguousarray(e[..., 0]), np.ascontiguousarray(e[..., 1]), static_rho, free,
        np.asarray(times, float), float(resolution), float(relaxation_time), float(cfl), scheme != "upwind",
        carry_free_speed, diagram_table(diagram), float(diagram.rho_max), float(congestion_onset), RHO_EPS,
        scheme == "split", momentum == "semi-lagrangian", taps, share, rho_out, v_out, outflow,
    )
    return rho_out, v_out, outflow


def model_description(config: FlowConfig) -> str:
    """One line naming how the predicted frames are made (written with them)."""
    return (
        f"continuity+momentum finite volume ({config.scheme}, {config.momentum} momentum, "
        f"{config.prediction_resolution:g} m cells, transported at R {config.transport_radius:g} m, "
        f"frames estimated at R {config.radius:g} m), "
        f"Weidmann 1993 diagram ({config.desired_speed} free speed), {config.classes} heading classes, "
        f"tau {config.relaxation_time:g} s, supply from {config.congestion_onset:g} rho_max"
    )


def flow_snapshot(
    *,
    crowd: Crowd,
    t: float,
    config: FlowConfig,
    static_map: StaticMap | None = None,
    robot: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    region: tuple[float, float, float, float] | None = None,
) -> tuple[FlowPrediction, FlowPrediction]:
    """The current fields (one frame at ``config.resolution``) and the prediction of ``crowd`` at
    time ``t``, on the grid :func:`flow_grid` chooses (what ``mip flowmap`` writes each output)."""
    grid = flow_grid(
        config=config, static_map=static_map, crowd=crowd if len(crowd) else None, robot=robot, goal=goal,
        region=region,
    )
    free, _, _ = _walls(grid, static_map)
    rho, v = density_velocity_fields(
        positions=crowd.positions, velocities=crowd.velocities, grid=grid, radius=config.radius,
        cutoff=config.cutoff, free=free,
    )
    current = FlowPrediction(
        t0=float(t), times=np.array([float(t)]), grid=grid, rho=rho[None].astype(np.float32),
        v=v[None].astype(np.float32),
    )
    prediction = predict_flow(crowd=crowd, t0=t, config=config, static_map=static_map, grid=grid)
    return current, prediction
