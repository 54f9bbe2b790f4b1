"""Prediction by continuity + momentum: transport, walls, conservation, positivity, grids."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mipcli.errors import DataError
from mipcli.flow import (
    FlowConfig,
    density_velocity_fields,
    FlowGrid,
    FundamentalDiagram,
    flow_grid,
    heading_classes,
    predict_flow,
    weidmann_speed,
)
from mipcli.geometry import StaticMap
from mipcli.types import Crowd


def crowd(positions, velocities) -> Crowd:
    positions = np.asarray(positions, float).reshape(-1, 2)
    return Crowd(ids=np.arange(len(positions)), positions=positions, velocities=np.asarray(velocities, float))


def block(centre, n_side=4, spacing=0.7, velocity=(1.0, 0.0)) -> Crowd:
    g = (np.arange(n_side) - (n_side - 1) / 2) * spacing
    xx, yy = np.meshgrid(g, g)
    pos = np.column_stack([xx.ravel(), yy.ravel()]) + centre
    return crowd(pos, np.tile(velocity, (len(pos), 1)))


def centroid(pred, k):
    c = pred.grid.centres()
    m = pred.rho[k].astype(float)
    return (c * m[..., None]).sum((0, 1)) / m.sum()


def test_weidmann_diagram_values():
    d = FundamentalDiagram()
    rho = np.array([0.0, 1.0, 2.0, 5.4, 7.0])
    expected = 1.34 * (1 - np.exp(-1.913 * (1 / np.array([1e-9, 1.0, 2.0]) - 1 / 5.4)))
    assert weidmann_speed(rho, d)[:3] == pytest.approx(expected)
    assert weidmann_speed(rho, d)[3:] == pytest.approx([0.0, 0.0])


def test_a_moving_group_is_carried_at_its_speed_and_mass_is_conserved():
    cfg = FlowConfig(horizon=4.0, dt=0.5)
    c = block((-6.0, 0.0), velocity=(1.0, 0.0))
    pred = predict_flow(crowd=c, t0=100.0, config=cfg, region=(-10.0, -5.0, 10.0, 5.0))
    assert pred.times[0] == 100.0 and pred.times[-1] == pytest.approx(104.0)
    assert pred.rho.shape == (9,) + pred.grid.shape
    start = centroid(pred, 0)
    for k, t in ((2, 1.0), (4, 2.0), (8, 4.0)):
        # Calibrated free speed: the group keeps walking at about 1 m/s.
        assert centroid(pred, k) - start == pytest.approx([t, 0.0], abs=0.15 * t + 0.05)
    assert pred.on_grid == pytest.approx(np.full(9, pred.on_grid[0]), rel=1e-6)  # float32 frames
    # far from the border the frames, kernel estimates of the transported density, hold the same mass
    assert pred.mass() == pytest.approx(np.full(9, 16.0), rel=1e-4)
    assert (pred.rho >= 0).all()
    # The velocity field where the group is points along +x at about 1 m/s.
    rho, v = pred.query(centroid(pred, 8)[None], 104.0)
    assert v[0] == pytest.approx([1.0, 0.0], abs=0.15)
    assert rho[0] > 0.5


def test_standing_people_stay_put():
    c = block((0.0, 0.0), velocity=(0.0, 0.0))
    pred = predict_flow(crowd=c, t0=0.0, config=FlowConfig(horizon=4.0), region=(-5.0, -5.0, 5.0, 5.0))
    assert np.abs(pred.rho[-1] - pred.rho[0]).max() < 1e-6
    # nothing bounds the step when nothing moves: one step per frame, not an infinite one
    assert np.isfinite(pred.rho).all() and np.isfinite(pred.v).all()


def test_outflow_accounts_for_people_leaving_the_grid():
    c = block((3.0, 0.0), velocity=(1.3, 0.0))
    pred = predict_flow(crowd=c, t0=0.0, config=FlowConfig(horizon=6.0), region=(-5.0, -5.0, 5.0, 5.0))
    mass = pred.on_grid
    assert mass[-1] < 0.5 * mass[0]
    assert mass + pred.outflow == pytest.approx(np.full(mass.size, mass[0]), rel=1e-6)
    # the frames' kernels reach beyond the open border, where the estimate drops their share
    assert np.all(pred.mass()[1:] <= mass[1:] + 1e-9)
    assert np.all(np.diff(pred.outflow) >= -1e-12)


def test_walls_stop_the_flow_and_hold_no_density():
    # A closed box 8 x 4 m with walls 0.5 m thick: people walking into the right wall pile up there.
    walls = [
        np.array([[-5, -3], [5, -3], [5, -2.5], [-5, -2.5]]),
        np.array([[-5, 2.5], [5, 2.5], [5, 3], [-5, 3]]),
        np.array([[-5, -3], [-4.5, -3], [-4.5, 3], [-5, 3]]),
        np.array([[4.5, -3], [5, -3], [5, 3], [4.5, 3]]),
    ]
    smap = StaticMap.from_polygons(walls, bounds=(-5, -3, 5, 3), resolution=0.05)
    c = block((1.5, 0.0), n_side=4, velocity=(1.2, 0.3))
    pred = predict_flow(crowd=c, t0=0.0, config=FlowConfig(horizon=8.0), static_map=smap)
    free = ~smap.is_occupied(pred.grid.centres())
    assert (pred.rho[:, ~free] == 0).all()
    mass = pred.mass()
    assert pred.outflow[-1] == 0.0
    assert mass == pytest.approx(np.full(mass.size, len(c)), rel=1e-3)  # all 16 stay inside
    assert centroid(pred, -1)[0] < 4.5
    # They have moved toward the wall and slowed down there.
    assert centroid(pred, -1)[0] > centroid(pred, 0)[0] + 1.0
    assert weidmann_speed(np.array([pred.rho[-1].max()]), FundamentalDiagram())[0] < 1.0


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(1, 40),
    seed=st.integers(0, 2**31 - 1),
    speed=st.floats(0.0, 2.5),
    walls=st.booleans(),
    mode=st.sampled_from(["calibrated", "weidmann"]),
    scheme=st.sampled_from(["muscl", "split", "upwind"]),
    momentum=st.sampled_from(["semi-lagrangian", "upwind"]),
)
def test_property_mass_is_conserved_up_to_outflow_and_density_stays_non_negative(
    n, seed, speed, walls, mode, scheme, momentum
):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-4, 4, (n, 2))
    angle = rng.uniform(0, 2 * math.pi, n)
    vel = speed * rng.uniform(0, 1, (n, 1)) * np.column_stack([np.cos(angle), np.sin(angle)])
    smap = None
    if walls:
        polys = [rng.uniform(-4, 4, 2) + np.array([[0, 0], [1.5, 0], [1.5, 0.6], [0, 0.6]]) for _ in range(3)]
        smap = StaticMap.from_polygons(polys, bounds=(-5, -5, 5, 5), resolution=0.1)
    cfg = FlowConfig(horizon=3.0, dt=0.5, resolution=0.25, desired_speed=mode, scheme=scheme, momentum=momentum)
    pred = predict_flow(crowd=crowd(pos, vel), t0=0.0, config=cfg, static_map=smap, region=(-5, -5, 5, 5))
    assert (pred.rho >= 0).all()
    mass = pred.on_grid
    assert mass + pred.outflow == pytest.approx(np.full(mass.size, mass[0]), rel=1e-5, abs=1e-6)
    # the frames estimate that density: walls keep its mass, the open border may only take some
    assert np.all(pred.mass() <= mass * (1 + 1e-4) + 1e-6)
    assert np.isfinite(pred.v).all()


def test_grid_choice():
    cfg = FlowConfig(resolution=0.5, margin=1.0)
    smap = StaticMap.empty((0.0, 0.0, 30.0, 20.0))
    c = block((5.0, 5.0))
    assert flow_grid(config=cfg, static_map=smap, crowd=c).bounds == pytest.approx((0.0, 0.0, 30.0, 20.0))
    g = flow_grid(config=cfg, crowd=c, robot=np.array([0.0, 0.0]), goal=np.array([12.0, -3.0]))
    assert g.bounds[0] <= -1.0 and g.bounds[2] >= 13.0 and g.bounds[1] <= -4.0 and g.bounds[3] >= 1.0
    g = flow_grid(config=FlowConfig(grid="robot", window=10.0, resolution=0.5), robot=np.array([3.2, 4.1]))
    assert g.shape == (20, 20) or g.shape == (21, 21)
    g = flow_grid(config=cfg, crowd=c)
    assert g.contains(c.positions).all()
    with pytest.raises(DataError, match="static map"):
        flow_grid(config=FlowConfig(grid="map"), crowd=c)
    with pytest.raises(DataError, match="nothing to place"):
        flow_grid(config=cfg, crowd=Crowd.empty())


def test_empty_crowd_predicts_empty_fields():
    pred = predict_flow(crowd=Crowd.empty(), t0=1.0, grid=FlowGrid(origin=(0, 0), resolution=0.5, shape=(4, 4)))
    assert pred.times.size == 17 and not pred.rho.any()


def test_heading_classes_split_by_sector_and_standing():
    vel = np.array([[1.0, 0.1], [0.0, 1.0], [-1.0, 0.0], [0.1, -1.0], [0.01, 0.0], [0.7, 0.7]])
    labels = heading_classes(vel, classes=4, min_speed=0.1)
    assert labels.tolist() == [0, 1, 2, 3, 4, 1]  # sector 0 is [-45, 45) degrees


def test_opposing_streams_pass_through_each_other_with_heading_classes():
    # Two sparse groups (0.7 1/m^2 each): crossing slows them but does not jam them.
    right = block((-4.0, 0.0), n_side=3, spacing=1.2, velocity=(1.2, 0.0))
    left = block((4.0, 0.0), n_side=3, spacing=1.2, velocity=(-1.2, 0.0))
    both = crowd(np.vstack([right.positions, left.positions]), np.vstack([right.velocities, left.velocities]))
    region = (-10.0, -5.0, 10.0, 5.0)
    split = predict_flow(crowd=both, t0=0.0, config=FlowConfig(horizon=6.0, classes=4), region=region)
    single = predict_flow(crowd=both, t0=0.0, config=FlowConfig(horizon=6.0, classes=1), region=region)
    x = split.grid.x_centres

    def spread(pred):  # mass-weighted |x| at the end: the streams have crossed when it is large again
        m = pred.rho[-1].sum(axis=0)
        return float((np.abs(x) * m).sum() / m.sum())

    assert spread(split) > 2.0  # crossed: each stream is 2-3 m past the centre
    assert spread(single) < spread(split) - 1.0  # one velocity per cell: the streams cancel and stall


def test_walls_turn_the_desired_direction_along_them():
    from mipcli.flow import desired_velocity, density_velocity_fields

    wall = [np.array([[3.0, -5.0], [5.0, -5.0], [5.0, 5.0], [3.0, 5.0]])]  # a wall beyond x = 3
    smap = StaticMap.from_polygons(wall, bounds=(-5, -5, 5, 5), resolution=0.05)
    grid = FlowGrid.covering((-5, -5, 5, 5), resolution=0.25)
    c = crowd([[1.5, 0.0], [2.0, 1.0]], [[0.8, 0.8], [0.8, 0.8]])  # walking diagonally at the wall
    cfg = FlowConfig(wall_distance=0.75, wall_lookahead=0.0)
    centres = grid.centres()
    free = ~smap.is_occupied(centres)
    rho0, v0 = density_velocity_fields(positions=c.positions, velocities=c.velocities, grid=grid, radius=0.7, free=free)
    walls = dict(free=free, sdf=smap.distance(centres), sdf_gradient=smap.gradient(centres))
    e, v_free = desired_velocity(crowd=c, grid=grid, config=cfg, rho0=rho0, v0=v0, **walls)
    near = free & (smap.distance(centres) < 0.5)
    far = free & (smap.distance(centres) > 1.5)
    assert near.any() and far.any()
    assert e[near] == pytest.approx(np.tile([0.0, 1.0], (near.sum(), 1)), abs=1e-6)  # along the wall
    assert e[far] == pytest.approx(np.tile([np.sqrt(0.5), np.sqrt(0.5)], (far.sum(), 1)), abs=1e-6)
    assert not e[~free].any()
    assert v_free[rho0 > 0.05] == pytest.approx(np.hypot(0.8, 0.8) / 1.0, rel=0.15)
    # Looking 4 m ahead, directions that would meet the wall take the shortest way to the open
    # border the walkers head for (the top one: they walk up and right, the right one is walled).
    routed, _ = desired_velocity(crowd=c, grid=grid, config=FlowConfig(wall_lookahead=4.0), rho0=rho0, v0=v0,
                                 **walls)
    ahead = free & (centres[..., 0] > 0.3) & (centres[..., 0] < 1.0) & (centres[..., 1] < -2.0)
    assert (routed[ahead, 1] > 0.95).all()
    clear = free & (centres[..., 0] < -3.0) & (centres[..., 1] > 2.0)  # the wall is > 4 m ahead along the diagonal
    assert routed[clear] == pytest.approx(e[clear])


def test_prediction_rejects_bad_queries_and_arrays():
    pred = predict_flow(crowd=block((0.0, 0.0)), t0=0.0, config=FlowConfig(horizon=1.0), region=(-4, -4, 4, 4))
    with pytest.raises(DataError, match="shape"):
        pred.query(np.zeros((3, 3)), 0.5)
    from mipcli.flow import FlowPrediction

    with pytest.raises(DataError, match="do not match"):
        FlowPrediction(t0=0.0, times=np.array([0.0, 1.0]), grid=pred.grid, rho=pred.rho[:1], v=pred.v[:1])
    with pytest.raises(DataError, match="increase"):
        FlowPrediction(t0=0.0, times=np.array([1.0, 0.0]), grid=pred.grid, rho=pred.rho[:2], v=pred.v[:2])


# -- the diagram against a packed, moving queue; exits where people are seen leaving ---------------
def test_stretched_diagram_keeps_the_densest_moving_cell_at_a_tenth_of_free_speed():
    from mipcli.flow.model import stretched_diagram

    weidmann = FundamentalDiagram()
    assert stretched_diagram(weidmann, 3.0) is weidmann  # V(3) is 0.34 v_f already: nothing to stretch
    stretched = stretched_diagram(weidmann, 6.34)
    k = stretched.rho_max / weidmann.rho_max
    assert k == pytest.approx(stretched.gamma / weidmann.gamma)
    assert k == pytest.approx(6.34 / 4.16, rel=2e-3)
    assert weidmann_speed(np.array(6.34), stretched) == pytest.approx(0.1 * weidmann.free_speed, rel=1e-9)
    # V'(rho) = V(rho / k): the same curve on a stretched density axis
    assert weidmann_speed(np.array(2.0 * k), stretched) == pytest.approx(weidmann_speed(np.array(2.0), weidmann))


def test_a_queue_packed_beyond_weidmanns_jam_density_keeps_creeping_forward():
    # 8 x 8 people 0.4 m apart (kernel density ~6 1/m^2 inside, above rho_max = 5.4) at 0.15 m/s
    queue = block((10.0, 10.0), n_side=8, spacing=0.4, velocity=(0.15, 0.0))
    cfg = FlowConfig(horizon=4.0, classes=1)
    pred = predict_flow(crowd=queue, t0=0.0, config=cfg, region=(0.0, 0.0, 20.0, 20.0))
    assert pred.rho[0].max() > 5.4
    moved = centroid(pred, -1)[0] - centroid(pred, 0)[0]
    # the kernel's queue moves on at about its observed pace instead of stopping at the jam density
    assert 0.42 < moved < 0.8  # 0.6 m at 0.15 m/s; without the stretch 0.34 m


def test_walkers_blocked_by_a_wall_are_routed_to_where_the_crowd_is_seen_leaving():
    from mipcli.flow.model import _route_around_walls

    # 10 x 10 m, a wall across y = 5 with a 1 m gap at x = 5; the left border is open above it too
    grid = FlowGrid(origin=(0.0, 0.0), resolution=0.5, shape=(20, 20))
    free = np.ones(grid.shape, bool)
    free[10, :] = False
    free[10, 9:11] = True
    e = np.zeros(grid.shape + (2,))
    e[..., 1] = -1.0  # everyone wants to go down (-y)
    down = dict(grid=grid, heading=np.array([0.0, -1.0]), lookahead=4.0)
    at = grid.cell_of(np.array([1.25, 6.25]))
    # without evidence: through the gap in the wall across the way (the side ahead), not out
    # through the left border, which is nearer (1.25 m against 4.25 m to the gap)
    ahead = _route_around_walls(e, free=free, **down)
    assert ahead[at[0], at[1], 0] > 0.5
    # people seen leaving through the left border above the wall: that is where the others go too
    leaving = np.zeros(grid.shape, bool)
    leaving[12:16, 0] = True
    seen = _route_around_walls(e, free=free, **down, outflow=leaving)
    assert seen[at[0], at[1], 0] < -0.5
    # seen leaving below the gap: toward the gap
    leaving = np.zeros(grid.shape, bool)
    leaving[0, 8:12] = True
    assert _route_around_walls(e, free=free, **down, outflow=leaving)[at[0], at[1], 0] > 0.5
    # the wall closed: the side ahead cannot be reached, so the way out is a side they can turn to
    closed = free.copy()
    closed[10, :] = False
    turned = _route_around_walls(e, free=closed, **down)
    assert turned[at[0], at[1], 0] < -0.5


def test_a_file_of_walkers_through_a_gap_one_cell_wide_fans_out_below_it():
    # A wall across y = 0.25 with a 0.5 m gap (one 0.5 m cell); five people in single file walk
    # down through it at 1 m/s. Their own kernels fan out again below the gap; a kernel-wide
    # field transported through the gap stays a jet one cell wide.
    walls = [np.array([[-3, 0], [0, 0], [0, 0.5], [-3, 0.5]]), np.array([[0.5, 0], [3, 0], [3, 0.5], [0.5, 0.5]])]
    smap = StaticMap.from_polygons(walls, bounds=(-3, -3, 3, 3), resolution=0.05)
    ys = np.array([1.0, 1.7, 2.4, 3.1, 3.8])
    file = crowd(np.column_stack([np.full(ys.size, 0.25), ys]), np.tile([0.0, -1.0], (ys.size, 1)))

    def errors(transport_radius):
        cfg = FlowConfig(horizon=3.0, transport_radius=transport_radius)
        pred = predict_flow(crowd=file, t0=0.0, config=cfg, static_map=smap, region=(-3, -3, 3, 3))
        free = ~smap.is_occupied(pred.grid.centres())
        out = []
        for h in (1.0, 2.0, 3.0):
            truth, _ = density_velocity_fields(positions=file.positions + h * file.velocities,
                                               velocities=file.velocities, grid=pred.grid, radius=0.7, free=free)
            out.append(np.abs(pred.frame_at(h)[0] - truth).sum() * pred.grid.cell_area / len(file))
        return np.array(out)

    narrow, wide = errors(0.5), errors(0.7)  # measured: 0.35 0.45 0.42 against 0.47 0.73 0.71
    assert np.all(narrow < 0.8 * wide)
    assert narrow.max() < 0.5


@pytest.mark.parametrize("resolution", [0.25, 0.5])
def test_split_sweeps_smear_a_diagonal_walker_less(resolution):
    walker = crowd([[5.0, 5.0]], [[0.92, 0.92]])  # 1.3 m/s at 45 degrees

    def error_after_1s(scheme):
        # the transported density as wide as the fields' kernel: the schemes' smearing alone
        cfg = FlowConfig(prediction_resolution=resolution, scheme=scheme, momentum="upwind", horizon=2.0,
                         transport_radius=0.7)
        pred = predict_flow(crowd=walker, t0=0.0, config=cfg, region=(0.0, 0.0, 20.0, 20.0))
        truth, _ = density_velocity_fields(positions=walker.positions + 0.92, velocities=walker.velocities,
                                           grid=pred.grid, radius=cfg.radius)
        return np.abs(pred.frame_at(1.0)[0] - truth).sum() * pred.grid.cell_area

    unsplit, split = error_after_1s("muscl"), error_after_1s("split")
    assert split < 0.8 * unsplit  # measured: 0.27 vs 0.36 on 0.5 m cells, 0.07 vs 0.22 on 0.25 m


def test_a_step_with_nothing_left_to_move_stays_finite():
    # no mass (the last walkers have left, or never came): nothing bounds the step, and a frame
    # interval much shorter than the unbounded step must still be taken as one step, not 0 steps
    from mipcli.flow.model import integrate

    h, w = 6, 8
    rho, v, outflow = integrate(
        rho0=np.zeros((1, h, w)), v0=np.zeros((1, h, w, 2)), times=np.array([0.0, 0.3, 0.6]), resolution=0.5,
        desired_direction=np.zeros((1, h, w, 2)), free_speed=np.zeros((1, h, w)), diagram=FundamentalDiagram(),
        relaxation_time=1.0,
    )
    assert np.isfinite(rho).all() and np.isfinite(v).all() and (rho == 0).all() and (outflow == 0).all()


def test_the_solvers_diagram_table_follows_weidmanns_curve():
    from mipcli.flow.model import diagram_table

    for rho_max in (5.4, 9.0, 15.0):
        d = FundamentalDiagram(rho_max=rho_max)
        table = diagram_table(d)
        knots = np.linspace(0.0, rho_max, table.size)
        assert table == pytest.approx(weidmann_speed(knots, d) / d.free_speed, abs=1e-12)
        middles = 0.5 * (knots[1:] + knots[:-1])  # the worst place for the linear reading
        exact = weidmann_speed(middles, d) / d.free_speed
        assert np.abs(0.5 * (table[1:] + table[:-1]) - exact).max() < 1e-5
