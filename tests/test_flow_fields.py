"""Kernel density and velocity fields, the grid, and the prediction's interpolated queries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mipcli.errors import ConfigError, DataError
from mipcli.flow import FlowConfig, FlowGrid, FlowPrediction, density_velocity_fields
from mipcli.flow.fields import grid_kernel_fields


def grid_10m(res: float = 0.1) -> FlowGrid:
    return FlowGrid.covering((-5.0, -5.0, 5.0, 5.0), resolution=res)


def test_grid_layout_matches_static_map_convention():
    g = FlowGrid.covering((0.05, 1.0, 2.0, 1.9), resolution=0.5)
    assert g.origin == (0.0, 1.0)
    assert g.shape == (2, 4)  # rows along y
    assert g.x_centres == pytest.approx([0.25, 0.75, 1.25, 1.75])
    assert g.y_centres == pytest.approx([1.25, 1.75])
    row, col = g.cell_of(np.array([[1.3, 1.6]]))
    assert (row[0], col[0]) == (1, 2)
    assert g.contains(np.array([[1.99, 1.99], [2.0, 1.5], [-0.01, 1.5]])).tolist() == [True, False, False]
    with pytest.raises(DataError, match="max_cells"):
        FlowGrid.covering((0, 0, 100, 100), resolution=0.01, max_cells=1000)
    with pytest.raises(DataError, match="resolution"):
        FlowGrid(origin=(0, 0), resolution=0.0, shape=(2, 2))


def test_one_person_integrates_to_one_and_peaks_at_1_over_pi_r2():
    g = grid_10m()
    r = 0.7
    rho, v = density_velocity_fields(
        positions=np.array([[0.05, 0.05]]), velocities=np.array([[1.0, -0.5]]), grid=g, radius=r, cutoff=3.0
    )
    # A person counts as one: the cut-off square drops about e^-9 of the mass.
    assert rho.sum() * g.cell_area == pytest.approx(1.0, abs=2e-4)
    wide, _ = density_velocity_fields(
        positions=np.array([[0.05, 0.05]]), velocities=np.zeros((1, 2)), grid=g, radius=r, cutoff=7.0
    )
    assert wide.sum() * g.cell_area == pytest.approx(1.0, rel=1e-9)
    assert rho.max() == pytest.approx(1.0 / (math.pi * r * r), rel=1e-9)  # the person sits on a centre
    # Kernel value at 1 m: exp(-1/R^2)/(pi R^2).
    row, col = g.cell_of(np.array([1.05, 0.05]))
    assert rho[row, col] == pytest.approx(math.exp(-1.0 / r**2) / (math.pi * r * r), rel=1e-9)
    # Beyond the cut-off square nothing is evaluated.
    row, col = g.cell_of(np.array([2.25, 0.05]))
    assert rho[row, col] == 0.0
    inside = rho >= 1e-6  # below, v is set to 0 (the ratio of vanishing sums)
    assert v[inside] == pytest.approx(np.tile([1.0, -0.5], (inside.sum(), 1)))
    assert (v[~inside] == 0).all()


def test_velocity_is_the_kernel_weighted_mean():
    g = grid_10m(0.25)
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [-2.0, 1.0]])
    vel = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]])
    rho, v = density_velocity_fields(positions=pos, velocities=vel, grid=g, radius=0.8, cutoff=4.0)
    x = np.array([0.375, 0.125])
    row, col = g.cell_of(x)
    centre = np.array([g.x_centres[col], g.y_centres[row]])
    f = np.exp(-np.sum((pos - centre) ** 2, axis=1) / 0.64) / (math.pi * 0.64)
    assert rho[row, col] == pytest.approx(f.sum(), rel=1e-9)
    assert v[row, col] == pytest.approx((f[:, None] * vel).sum(0) / f.sum(), rel=1e-9)


def test_free_mask_keeps_a_person_against_a_wall_whole():
    g = grid_10m(0.25)
    free = np.ones(g.shape, bool)
    free[:, g.x_centres > 1.0] = False  # wall beyond x = 1
    person = dict(positions=np.array([[0.8, 0.0]]), velocities=np.zeros((1, 2)), grid=g, radius=0.7)
    rho, _ = density_velocity_fields(**person, free=free)
    open_rho, _ = density_velocity_fields(**person)
    assert (rho[~free] == 0).all()
    assert rho.sum() == pytest.approx(open_rho.sum(), rel=1e-9)
    # The mass the wall would have taken is added in proportion on the free side.
    assert rho[free] == pytest.approx(open_rho[free] * open_rho.sum() / open_rho[free].sum(), rel=1e-9)


def test_a_walled_border_reflects_the_kernel_and_an_open_one_drops_it():
    g = grid_10m(0.25)
    person = dict(positions=np.array([[4.3, 0.0]]), velocities=np.zeros((1, 2)), grid=g, radius=0.7)
    open_rho, _ = density_velocity_fields(**person)
    beyond = open_rho.sum() * g.cell_area
    assert beyond == pytest.approx(1.0 - 0.5 * math.erfc(0.7 / 0.7), abs=0.01)  # 0.7 m from the edge
    walled = np.ones(g.shape, bool)
    walled[:, -1] = False  # a wall along the grid's east edge: it goes on beyond the grid
    rho, _ = density_velocity_fields(**person, free=walled)
    assert rho.sum() * g.cell_area == pytest.approx(1.0, abs=2e-4)  # the person is still one person
    elsewhere = np.ones(g.shape, bool)
    elsewhere[:3, :3] = False  # a wall far away: the open east edge still drops its share
    rho, _ = density_velocity_fields(**person, free=elsewhere)
    assert rho.sum() * g.cell_area == pytest.approx(beyond, rel=1e-9)


def test_grid_kernel_fields_is_the_estimator_of_people_on_cell_centres():
    g = grid_10m(0.25)
    rng = np.random.default_rng(3)
    cells = rng.integers(4, 36, (12, 2))
    pos = np.column_stack([g.x_centres[cells[:, 1]], g.y_centres[cells[:, 0]]])
    vel = rng.normal(0.0, 1.0, (12, 2))
    free = np.ones(g.shape, bool)
    free[:, g.x_centres > 3.0] = False
    free[:8, :] = False  # walls through the crowd's reach and along the south border
    for mask in (None, free):
        keep = slice(None) if mask is None else mask[cells[:, 0], cells[:, 1]]
        # the people as point masses on their cells
        points = np.zeros(g.shape)
        momentum = np.zeros(g.shape + (2,))
        np.add.at(points, (cells[keep, 0], cells[keep, 1]), 1.0 / g.cell_area)
        np.add.at(momentum, (cells[keep, 0], cells[keep, 1]), vel[keep] / g.cell_area)
        pv = momentum / np.maximum(points, 1e-12)[..., None]
        rho, v = grid_kernel_fields(points, pv, resolution=g.resolution, radius=0.7, free=mask)
        direct, direct_v = density_velocity_fields(positions=pos[keep], velocities=vel[keep], grid=g, radius=0.7,
                                                   free=mask)
        assert rho.dtype == np.float32 and rho.shape == g.shape and v.shape == g.shape + (2,)
        # within what the two normalisations differ by (the taps sum to 1, the kernel has its e^-9 tails cut)
        assert rho == pytest.approx(direct, abs=1e-4 * direct.max())
        some = direct > 1e-3
        assert v[some] == pytest.approx(direct_v[some], abs=1e-3)
        if mask is not None:
            assert (rho[~mask] == 0).all()


def test_grid_kernel_fields_composes_gaussians_and_handles_many_frames():
    g = grid_10m(0.25)
    person = dict(positions=np.array([[0.1, -0.3]]), velocities=np.array([[0.5, 0.0]]), grid=g)
    narrow, nv = density_velocity_fields(**person, radius=0.5)
    wide, _ = density_velocity_fields(**person, radius=0.7)
    rho, v = grid_kernel_fields(narrow, nv, resolution=g.resolution, radius=math.sqrt(0.7**2 - 0.5**2))
    # exp(-d^2/R1^2) * exp(-d^2/R2^2) = exp(-d^2/(R1^2 + R2^2)), up to sampling on 0.25 m cells
    assert np.abs(rho - wide).sum() * g.cell_area < 1e-3
    assert v[rho > 1e-3] == pytest.approx(np.tile([0.5, 0.0], ((rho > 1e-3).sum(), 1)), abs=1e-4)  # float32
    # many frames at once: each is spread on its own
    frames = np.repeat(narrow[None], 200, axis=0) * np.linspace(0.5, 1.5, 200)[:, None, None]
    many, _ = grid_kernel_fields(frames, np.repeat(nv[None], 200, axis=0), resolution=g.resolution, radius=0.49)
    one, _ = grid_kernel_fields(frames[-1], nv, resolution=g.resolution, radius=0.49)
    assert many.shape == (200,) + g.shape and np.array_equal(many[-1], one)


def test_empty_crowd_and_bad_inputs():
    g = grid_10m(0.5)
    rho, v = density_velocity_fields(positions=np.empty((0, 2)), velocities=np.empty((0, 2)), grid=g, radius=0.7)
    assert rho.shape == g.shape and v.shape == g.shape + (2,) and not rho.any()
    with pytest.raises(ConfigError, match="cut-off"):
        density_velocity_fields(positions=np.zeros((1, 2)), velocities=np.zeros((1, 2)), grid=g, radius=0.7, cutoff=2)
    with pytest.raises(DataError, match="match"):
        density_velocity_fields(positions=np.zeros((2, 2)), velocities=np.zeros((1, 2)), grid=g, radius=0.7)
    with pytest.raises(DataError, match="finite"):
        density_velocity_fields(positions=np.full((1, 2), np.nan), velocities=np.zeros((1, 2)), grid=g, radius=0.7)
    with pytest.raises(ConfigError, match="cutoff"):
        FlowConfig(cutoff=2.0)
    with pytest.raises(ConfigError, match="horizon"):
        FlowConfig(horizon=0.0)
    with pytest.raises(ConfigError, match="transport_radius"):
        FlowConfig(radius=0.5, transport_radius=0.6)
    with pytest.raises(ConfigError, match="transport_radius"):
        FlowConfig(transport_radius=0.0)


def _linear_prediction() -> FlowPrediction:
    """rho = 1 + x + 2y + t and v = (x, -y) + t (1, 1) on a 0.5 m grid: bilinear reproduces it."""
    g = FlowGrid(origin=(0.0, 0.0), resolution=0.5, shape=(4, 6))
    c = g.centres()
    times = np.array([10.0, 11.0, 12.0])
    rho = np.stack([1 + c[..., 0] + 2 * c[..., 1] + (t - 10) for t in times])
    v = np.stack([np.stack([c[..., 0] + (t - 10), -c[..., 1] + (t - 10)], axis=-1) for t in times])
    return FlowPrediction(t0=10.0, times=times, grid=g, rho=rho, v=v)


def test_query_is_bilinear_linear_in_time_clipped_and_zero_outside():
    p = _linear_prediction()
    xy = np.array([[1.1, 0.8], [0.3, 1.7], [2.5, 1.0]])
    rho, v = p.query(xy, 10.5)
    assert rho == pytest.approx(1 + xy[:, 0] + 2 * xy[:, 1] + 0.5)
    assert v == pytest.approx(np.column_stack([xy[:, 0] + 0.5, -xy[:, 1] + 0.5]))
    # Before t0 and after the horizon the end fields hold.
    assert p.query(xy[:1], 3.0)[0] == pytest.approx(p.query(xy[:1], 10.0)[0])
    assert p.query(xy[:1], 99.0)[0] == pytest.approx(1 + 1.1 + 1.6 + 2.0)
    # Per-point times broadcast; outside the grid both fields vanish.
    rho, v = p.query(np.array([[[1.1, 0.8], [-0.1, 1.0]], [[3.0, 1.0], [1.1, 0.8]]]), np.array([[10.0, 10.0], [11.0, 12.0]]))
    assert rho.shape == (2, 2) and v.shape == (2, 2, 2)
    assert rho[0, 1] == 0 and rho[1, 0] == 0 and (v[0, 1] == 0).all()
    assert rho[1, 1] == pytest.approx(1 + 1.1 + 1.6 + 2.0)
    # Within the outer half cell the edge value is held.
    assert p.query(np.array([[0.1, 0.8]]), 10.0)[0] == pytest.approx(1 + 0.25 + 1.6)


def test_query_with_gradient_matches_finite_differences():
    rng = np.random.default_rng(3)
    g = FlowGrid(origin=(-1.0, 2.0), resolution=0.25, shape=(12, 16))
    rho = rng.uniform(0, 2, (3,) + g.shape)
    v = rng.normal(0, 1, (3,) + g.shape + (2,))
    p = FlowPrediction(t0=0.0, times=np.array([0.0, 0.5, 1.0]), grid=g, rho=rho, v=v)
    xy = rng.uniform([-0.8, 2.2], [2.8, 4.8], (50, 2))
    t = rng.uniform(0, 1, 50)
    r, vv, grad, jac = p.query_with_gradient(xy, t)
    r2, v2 = p.query(xy, t)
    assert r == pytest.approx(r2) and vv == pytest.approx(v2)
    h = 1e-6
    for j, e in enumerate(np.eye(2)):
        rp, vp = p.query(xy + h * e, t)
        rm, vm = p.query(xy - h * e, t)
        assert grad[:, j] == pytest.approx((rp - rm) / (2 * h), rel=1e-4, abs=1e-4)
        assert jac[:, :, j] == pytest.approx((vp - vm) / (2 * h), rel=1e-4, abs=1e-4)
    _, _, grad_out, jac_out = p.query_with_gradient(np.array([[-5.0, 0.0]]), 0.2)
    assert not grad_out.any() and not jac_out.any()


def test_flow_config_from_toml_tables():
    from mipcli.config import build, load_config, section

    data = load_config(None, ["flow.horizon=4.0", "flow.diagram.free_speed=1.2", "flow.scheme=\"upwind\""])
    cfg = build(FlowConfig, section(data, "flow"), where="flow")
    assert cfg.horizon == 4.0 and cfg.diagram.free_speed == 1.2 and cfg.scheme == "upwind"
    assert cfg.radius == 0.7 and cfg.cutoff == 3.0 and cfg.dt == 0.5 and cfg.output_rate == 1.0
    with pytest.raises(ConfigError, match="unknown key"):
        build(FlowConfig, {"radios": 0.5}, where="flow")
    with pytest.raises(ConfigError, match="scheme"):
        build(FlowConfig, {"scheme": "weno"}, where="flow")
    with pytest.raises(ConfigError, match="free_speed"):
        build(FlowConfig, {"diagram": {"free_speed": -1.0}}, where="flow")
