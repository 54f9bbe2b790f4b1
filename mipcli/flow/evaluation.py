"""Checks of the flow fields against what people actually did (docs/flow.md, "Accuracy").

Given a recorded trajectory table, :func:`prediction_errors` predicts from the crowd at t0 (with
causal, tracker-like velocities) and compares, h seconds later, with the fields of the same people
at their recorded positions at t0 + h. People who enter after t0 cannot be predicted by any method
and are left out of the truth; people who leave the recorded area leave it in the truth too (the
grid covers the recorded area, so the predictions must carry them out of it).

Methods: ``pde`` (:func:`~mipcli.flow.predict_flow`), ``frozen`` (the fields of the crowd at t0
held), and
``constant_velocity`` (each person's position x_i + v_i h, velocity v_i, through the same kernel).

Errors per person at t0 (N0), so that recordings of different sizes compare:
density_error = sum |rho_pred - rho_true| dA / N0 (0 perfect, 2 all mass misplaced) and
flux_error = sum |q_pred - q_true| dA / N0 in m/s, with q = rho v the flux (1/(m s)).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mipcli.flow.config import FlowConfig
from mipcli.flow.fields import density_velocity_fields
from mipcli.flow.grid import FlowGrid
from mipcli.flow.model import predict_flow
from mipcli.geometry import StaticMap
from mipcli.trajectories import _TrackIndex, crowd_at

METHODS = ("pde", "frozen", "constant_velocity")

# The barriers of the Juelich bottleneck run 040_c_56_h- (a 0.5 m wide, 1 m long exit at
# x = -0.25..0.25, y = -1.1..0, in a 5.6 m wide waiting area), as JuPedSim's getting-started guide
# describes that experiment's geometry; the data set ships none. Obstacle polygons in m, the hall
# around them (BOTTLENECK_040_C_56_HALL) walkable.
BOTTLENECK_040_C_56_BARRIERS = (
    ((-0.7, -1.1), (-0.25, -1.1), (-0.25, -0.15), (-0.4, 0.0), (-2.8, 0.0), (-2.8, 6.7), (-3.05, 6.7),
     (-3.05, -0.3), (-0.7, -0.3), (-0.7, -1.0)),
    ((0.25, -1.1), (0.7, -1.1), (0.7, -0.3), (3.05, -0.3), (3.05, 6.7), (2.8, 6.7), (2.8, 0.0), (0.4, 0.0),
     (0.25, -0.15), (0.25, -1.1)),
)
BOTTLENECK_040_C_56_HALL = (-3.5, -2.0, 3.5, 8.0)


def bottleneck_040_c_56_map(resolution: float = 0.05) -> StaticMap:
    """The static map of the bottleneck run's barriers (see BOTTLENECK_040_C_56_BARRIERS)."""
    return StaticMap.from_polygons([np.array(b) for b in BOTTLENECK_040_C_56_BARRIERS],
                                   bounds=BOTTLENECK_040_C_56_HALL, resolution=resolution)


def recording_grid(df: pd.DataFrame, *, resolution: float, margin: float = 0.0) -> FlowGrid:
    """The grid covering every recorded position of a trajectory table plus ``margin`` m (0: the
    recorded area itself, so that people leave the grid where they leave the recording; with a
    margin the truth loses them while every prediction still has to carry them across it)."""
    lo = df[["x_m", "y_m"]].min().to_numpy() - margin
    hi = df[["x_m", "y_m"]].max().to_numpy() + margin
    return FlowGrid.covering((lo[0], lo[1], hi[0], hi[1]), resolution=resolution)


def prediction_errors(
    df: pd.DataFrame,
    *,
    config: FlowConfig,
    t0s: np.ndarray,
    horizons: tuple[float, ...] = (1.0, 2.0, 4.0, 8.0),
    grid: FlowGrid | None = None,
    static_map: StaticMap | None = None,
    window_s: float = 0.4,
    min_people: int = 3,
) -> pd.DataFrame:
    """One row per (t0, horizon, method): ``density_error``, ``flux_error``, ``n0`` (people at
    t0), ``n_true`` (of them, still recorded at t0 + h). See the module docstring."""
    # Every field is compared on the prediction's grid.
    grid = (grid or recording_grid(df, resolution=config.resolution)).coarsened(config.prediction_resolution)
    index = _TrackIndex(df)
    free = None if static_map is None else ~static_map.is_occupied(grid.centres())
    if free is not None and free.all():
        free = None
    kernel = dict(grid=grid, radius=config.radius, cutoff=config.cutoff, free=free)
    rows = []
    for t0 in np.asarray(t0s, dtype=float):
        crowd = crowd_at(df, t0, window_s=window_s)
        if len(crowd) < min_people:
            continue
        pred = predict_flow(crowd=crowd, t0=t0, config=config, static_map=static_map, grid=grid)
        rho0, v0 = density_velocity_fields(positions=crowd.positions, velocities=crowd.velocities, **kernel)
        rank = np.searchsorted(index.track_ids, crowd.ids)
        for h in horizons:
            t1 = t0 + h
            alive = index.t_last[rank] >= t1 - 1e-9
            truth_rank = rank[alive]
            pos1 = index.position(truth_rank, np.full(truth_rank.size, t1))
            # True velocity: central difference over the same window, clipped to the track.
            lo = np.maximum(t1 - 0.5 * window_s, index.t_first[truth_rank])
            hi = np.minimum(t1 + 0.5 * window_s, index.t_last[truth_rank])
            span = np.maximum(hi - lo, 1e-9)[:, None]
            vel1 = (index.position(truth_rank, hi) - index.position(truth_rank, lo)) / span
            rho_t, v_t = density_velocity_fields(positions=pos1, velocities=vel1, **kernel)
            q_t = rho_t[..., None] * v_t
            cv_rho, cv_v = density_velocity_fields(
                positions=crowd.positions + h * crowd.velocities, velocities=crowd.velocities, **kernel
            )
            candidates = {"pde": pred.frame_at(t1), "frozen": (rho0, v0), "constant_velocity": (cv_rho, cv_v)}
            for method in METHODS:
                rho_p, v_p = candidates[method]
                dens = np.abs(rho_p - rho_t).sum() * grid.cell_area / len(crowd)
                flux = np.abs(rho_p[..., None] * v_p - q_t).sum() * grid.cell_area / len(crowd)
                rows.append(
                    dict(t0=t0, horizon=h, method=method, density_error=dens, flux_error=flux,
                         n0=len(crowd), n_true=int(alive.sum()))
                )
    return pd.DataFrame(rows, columns=["t0", "horizon", "method", "density_error", "flux_error", "n0", "n_true"])


def summarise(errors: pd.DataFrame) -> pd.DataFrame:
    """Mean errors per horizon and method (a wide table: one column per method and error)."""
    mean = errors.groupby(["horizon", "method"])[["density_error", "flux_error"]].mean()
    return mean.unstack("method")



# -- the fields against PedPy's measurement methods -----------------------------------------------
def area_density(
    df: pd.DataFrame, *, area: tuple[float, float, float, float], radius: float
) -> pd.DataFrame:
    """Kernel density averaged over the rectangle ``area`` = (xmin, ymin, xmax, ymax), per frame:
    (1/|A|) integral_A rho dx = (1/|A|) sum_i P_x,i P_y,i, with each person's kernel mass in the
    rectangle P_x,i = (erf((xmax - x_i)/R) - erf((xmin - x_i)/R)) / 2 (the kernel is a product of
    two 1-D Gaussians of standard deviation R / sqrt(2)); exact, no grid. Columns ``frame``,
    ``t_s``, ``density`` (1/m^2)."""
    from scipy.special import erf

    xmin, ymin, xmax, ymax = map(float, area)
    x, y = df["x_m"].to_numpy(float), df["y_m"].to_numpy(float)
    px = 0.5 * (erf((xmax - x) / radius) - erf((xmin - x) / radius))
    py = 0.5 * (erf((ymax - y) / radius) - erf((ymin - y) / radius))
    mass = pd.DataFrame({"frame": df["frame"].to_numpy(), "t_s": df["t_s"].to_numpy(), "m": px * py})
    out = mass.groupby("frame", sort=True).agg(t_s=("t_s", "first"), m=("m", "sum")).reset_index()
    out["density"] = out.pop("m") / ((xmax - xmin) * (ymax - ymin))
    return out


def line_flow(
    df: pd.DataFrame, *, line: tuple[tuple[float, float], tuple[float, float]], radius: float, window_s: float = 0.4
) -> pd.DataFrame:
    """Flow through the segment ``line`` from the fields, per frame: Q = integral_line rho v . n ds
    (persons/s, n the segment's left normal, (dy, -dx)/|d| rotated so that n = (-d_y, d_x)/|d|).
    Since rho v = sum_i v_i f(r_i - x), Q = sum_i (v_i . n) exp(-d_i^2/R^2)/(sqrt(pi) R) *
    (erf((L - s_i)/R) - erf(-s_i/R)) / 2, with d_i the person's distance from the line and s_i its
    position along it; exact, no grid. Velocities: central differences over ``window_s``.
    Columns ``frame``, ``t_s``, ``flow``."""
    from scipy.special import erf

    from mipcli.trajectories import velocities

    a, b = np.asarray(line[0], float), np.asarray(line[1], float)
    d = b - a
    length = float(np.hypot(*d))
    if length <= 0:
        raise ValueError("the measurement line has zero length")
    tangent = d / length
    normal = np.array([-tangent[1], tangent[0]])
    vel = velocities(df, window_s=window_s)
    rel = df[["x_m", "y_m"]].to_numpy(float) - a
    s = rel @ tangent
    dist = rel @ normal
    along = 0.5 * (erf((length - s) / radius) - erf(-s / radius))
    across = np.exp(-(dist / radius) ** 2) / (np.sqrt(np.pi) * radius)
    vn = vel[["vx_mps", "vy_mps"]].to_numpy(float) @ normal
    q = pd.DataFrame({"frame": df["frame"].to_numpy(), "t_s": df["t_s"].to_numpy(), "q": vn * along * across})
    out = q.groupby("frame", sort=True).agg(t_s=("t_s", "first"), q=("q", "sum")).reset_index()
    return out.rename(columns={"q": "flow"})
