"""The temporal flow-influence field: predicted rho_0(x, t), v_0(x, t) and their interpolation.

The planner's flow disturbance evaluates rho_0 |xi_v - v_0| along its paths; it queries this object
at arbitrary (x, t), so every query is a constant-time gather on the stored frames: bilinear in
space between cell centres, linear in time between frames. Time is clipped to [t0, t_end] (beyond
the horizon the last predicted field holds, docs/method.md, "Reading the paper"); outside the grid rho = 0 and v = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mipcli.errors import DataError
from mipcli.flow.grid import FlowGrid


@dataclass(kw_only=True)
class _Stencil:
    """Interpolation weights of a batch of queries (flattened)."""

    k0: np.ndarray
    k1: np.ndarray
    at: np.ndarray  # weight of frame k1
    r0: np.ndarray
    r1: np.ndarray
    c0: np.ndarray
    c1: np.ndarray
    by: np.ndarray  # weight of row r1
    bx: np.ndarray  # weight of column c1
    inside: np.ndarray
    # d(by)/dy and d(bx)/dx: 1/res between centres, 0 in the outer half cells where values are held
    dby: np.ndarray
    dbx: np.ndarray


@dataclass(kw_only=True)
class FlowPrediction:
    """Density ``rho`` (K, H, W) [1/m^2] and velocity ``v`` (K, H, W, 2) [m/s] on ``grid`` at
    ``times`` (K,) s, ``times[0] == t0`` (the fields built from the crowd at t0).

    ``outflow`` (K,) is the number of people that left the grid by ``times[k]`` and ``on_grid``
    (K,) the number still on it in the density the solver transported, so that
    on_grid[k] + outflow[k] = on_grid[0] (the solver is conservative). The frames are kernel
    estimates of that density (:class:`~mipcli.flow.FlowConfig`, ``transport_radius``): their
    :meth:`mass` drops what the kernel spreads beyond the grid's open border, as the fields of
    people near it do. Without ``on_grid`` (a prediction read from a log), it is :meth:`mass`.
    """

    t0: float
    times: np.ndarray
    grid: FlowGrid
    rho: np.ndarray
    v: np.ndarray
    outflow: np.ndarray = field(default=None)  # type: ignore[assignment]
    on_grid: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float).reshape(-1)
        k = self.times.size
        h, w = self.grid.shape
        self.rho = np.asarray(self.rho)
        self.v = np.asarray(self.v)
        if k < 1 or self.rho.shape != (k, h, w) or self.v.shape != (k, h, w, 2):
            raise DataError(
                f"flow prediction arrays rho {self.rho.shape}, v {self.v.shape} do not match "
                f"{k} times on a {h} x {w} grid"
            )
        if np.any(np.diff(self.times) <= 0):
            raise DataError("flow prediction times must increase")
        self.outflow = np.zeros(k) if self.outflow is None else np.asarray(self.outflow, dtype=float).reshape(k)
        self.on_grid = self.mass() if self.on_grid is None else np.asarray(self.on_grid, dtype=float).reshape(k)

    @property
    def t_end(self) -> float:
        return float(self.times[-1])

    @property
    def horizon(self) -> float:
        return float(self.times[-1] - self.times[0])

    def mass(self) -> np.ndarray:
        """People on the grid at each frame, (K,): sum of rho times the cell area."""
        return self.rho.sum(axis=(1, 2), dtype=float) * self.grid.cell_area

    def frame_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The fields (rho (H, W), v (H, W, 2)) at time ``t``, linear between frames, clipped."""
        k0, k1, a = (x[0] for x in _time_weights(self.times, np.array([float(t)])))
        rho = (1 - a) * self.rho[k0].astype(float) + a * self.rho[k1].astype(float)
        v = (1 - a) * self.v[k0].astype(float) + a * self.v[k1].astype(float)
        return rho, v

    # -- queries --------------------------------------------------------------------------------
    def _stencil(self, xy: np.ndarray, t) -> tuple[_Stencil, tuple[int, ...]]:
        xy = np.asarray(xy, dtype=float)
        if xy.shape[-1:] != (2,):
            raise DataError(f"query points must have shape (..., 2), not {xy.shape}")
        shape = xy.shape[:-1]
        pts = xy.reshape(-1, 2)
        tt = np.broadcast_to(np.asarray(t, dtype=float), shape).reshape(-1)
        k0, k1, at = _time_weights(self.times, tt)
        g = self.grid
        h, w = g.shape
        inside = g.contains(pts)
        fx = (pts[:, 0] - g.origin[0]) / g.resolution - 0.5
        fy = (pts[:, 1] - g.origin[1]) / g.resolution - 0.5
        c0, bx, dbx = _axis(fx, w, g.resolution)
        r0, by, dby = _axis(fy, h, g.resolution)
        st = _Stencil(
            k0=k0, k1=k1, at=at,
            r0=r0, r1=np.minimum(r0 + 1, h - 1), c0=c0, c1=np.minimum(c0 + 1, w - 1),
            by=by, bx=bx, inside=inside, dby=dby, dbx=dbx,
        )
        return st, shape

    def _corners(self, arr: np.ndarray, st: _Stencil) -> tuple[np.ndarray, ...]:
        """The four corner values of ``arr`` (K, H, W, ...) interpolated in time."""
        out = []
        for r, c in ((st.r0, st.c0), (st.r0, st.c1), (st.r1, st.c0), (st.r1, st.c1)):
            a0 = arr[st.k0, r, c].astype(float)
            a1 = arr[st.k1, r, c].astype(float)
            at = st.at.reshape((-1,) + (1,) * (a0.ndim - 1))
            out.append(a0 + at * (a1 - a0))
        return tuple(out)

    def query(self, xy: np.ndarray, t) -> tuple[np.ndarray, np.ndarray]:
        """rho (...) [1/m^2] and v (..., 2) [m/s] at points ``xy`` (..., 2) and times ``t``
        (a float or an array broadcastable to ``xy[..., 0]``).

        Bilinear between cell centres (values held constant over the outer half cells), linear in
        time, ``t`` clipped to [t0, t_end]; rho = 0 and v = 0 outside the grid.
        """
        st, shape = self._stencil(xy, t)
        rho, v = self._interpolate(st)
        return rho.reshape(shape), v.reshape(shape + (2,))

    def _interpolate(self, st: _Stencil, corners: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
        """rho and v at the stencil's points; ``corners`` = the (rho, v) corner values when the
        caller has gathered them already (query_with_gradient: the gathers are most of a query)."""
        rho_c, v_c = corners if corners is not None else (self._corners(self.rho, st), self._corners(self.v, st))
        r00, r01, r10, r11 = rho_c
        v00, v01, v10, v11 = v_c
        bx, by = st.bx, st.by
        rho = (1 - by) * ((1 - bx) * r00 + bx * r01) + by * ((1 - bx) * r10 + bx * r11)
        bxv, byv = bx[:, None], by[:, None]
        v = (1 - byv) * ((1 - bxv) * v00 + bxv * v01) + byv * ((1 - bxv) * v10 + bxv * v11)
        rho = np.where(st.inside, rho, 0.0)
        v = np.where(st.inside[:, None], v, 0.0)
        return rho, v

    def query_with_gradient(
        self, xy: np.ndarray, t
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`query`, plus the spatial derivatives of the same interpolant:
        ``grad_rho`` (..., 2) = (d rho/dx, d rho/dy) [1/m^3] and ``jac_v`` (..., 2, 2) with
        jac_v[..., i, j] = d v_i / d x_j [1/s]; 0 outside the grid and across the held outer half
        cells (the interpolant is flat there)."""
        st, shape = self._stencil(xy, t)
        rho_c, v_c = self._corners(self.rho, st), self._corners(self.v, st)
        rho, v = self._interpolate(st, (rho_c, v_c))
        r00, r01, r10, r11 = rho_c
        v00, v01, v10, v11 = v_c
        bx, by = st.bx, st.by
        drho_dx = ((1 - by) * (r01 - r00) + by * (r11 - r10)) * st.dbx
        drho_dy = ((1 - bx) * (r10 - r00) + bx * (r11 - r01)) * st.dby
        bxv, byv = bx[:, None], by[:, None]
        dv_dx = ((1 - byv) * (v01 - v00) + byv * (v11 - v10)) * st.dbx[:, None]
        dv_dy = ((1 - bxv) * (v10 - v00) + bxv * (v11 - v01)) * st.dby[:, None]
        grad = np.stack([drho_dx, drho_dy], axis=-1)
        jac = np.stack([dv_dx, dv_dy], axis=-1)  # [..., i, j] = d v_i / d x_j
        grad = np.where(st.inside[:, None], grad, 0.0)
        jac = np.where(st.inside[:, None, None], jac, 0.0)
        return rho.reshape(shape), v.reshape(shape + (2,)), grad.reshape(shape + (2,)), jac.reshape(shape + (2, 2))

    def flux(self, xy: np.ndarray, t) -> np.ndarray:
        """Pedestrian flux rho v (..., 2) [1/(m s)] at points and times, as :meth:`query`."""
        rho, v = self.query(xy, t)
        return rho[..., None] * v


def _time_weights(times: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames k0, k1 and the weight of k1 for times ``t``, clipped to [times[0], times[-1]]."""
    tc = np.clip(t, times[0], times[-1])
    if times.size == 1:
        zero = np.zeros(tc.shape, dtype=np.int64)
        return zero, zero, np.zeros(tc.shape)
    k1 = np.clip(np.searchsorted(times, tc, side="right"), 1, times.size - 1)
    k0 = k1 - 1
    return k0, k1, (tc - times[k0]) / (times[k1] - times[k0])


def _axis(f: np.ndarray, n: int, res: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower index, weight of the upper one and d(weight)/d(coordinate) along one grid axis, for
    fractional cell-centre coordinates ``f``; values are held beyond the first and last centres."""
    if n == 1:
        zeros = np.zeros(f.shape)
        return np.zeros(f.shape, dtype=np.int64), zeros, zeros
    fc = np.clip(f, 0.0, n - 1.0)
    i0 = np.minimum(np.floor(fc).astype(np.int64), n - 2)
    b = fc - i0
    slope = np.where((f > 0.0) & (f < n - 1.0), 1.0 / res, 0.0)
    return i0, b, slope
