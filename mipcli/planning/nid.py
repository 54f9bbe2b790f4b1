"""No-Interference Distribution (paper, section "No-Interference Distribution"; notes, IDP).

Each pedestrian i gets m trajectory samples on the planner's time grid t_k = k dt, k = 1..T:

    v_iy(t) = v_i + R(heading_i) [s_par,i u_par(t), s_perp u_perp(t)] + e_iy        (m/s)
    tau_iy(t_k) = p_i + sum_{l <= k} v_iy(t_l) dt                                   (m)

with u_par, u_perp independent zero-mean Gaussian processes of squared-exponential kernel
exp(-(t - t')^2 / (2 l^2)) (``length_scale`` l), s_par,i = ``speed_std`` + ``speed_std_per_speed``
|v_i|, s_perp = ``lateral_std``, e_iy ~ N(0, Cov_v,i) a constant offset from the track's velocity
covariance (when given), and every sample's speed capped at ``max_speed``. Integrating velocities
makes the spread grow with time, as the notes ask. Sample 0 is the constant-velocity mean
(the argmax tie-break of the deterministic Wasserstein form goes to it). All weights start at 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mipcli.types import Crowd

from mipcli.planning.config import NIDConfig

try:  # numba fuses the per-sample arithmetic below (docs/performance.md); numpy is the fallback.
    import numba as _numba
except ImportError:  # pragma: no cover - numba is installed in the project's venv
    _numba = None


def _integrate_numpy(u, vel, heading, s_par, lateral, offsets, max_speed, dts, pos):
    """Samples (n, m, T, 2) from the GP draws u (n, m, 2, T) in the walking frame: scaled, rotated,
    offset, added to the velocity, capped at max_speed and integrated (the module docstring), and
    the spread (n, T), each step's largest distance of a sample from sample 0."""
    u = np.ascontiguousarray(u.transpose(0, 1, 3, 2))
    u[..., 0] *= s_par[:, None, None]
    u[..., 1] *= lateral
    c, s = np.cos(heading), np.sin(heading)
    dv = np.empty_like(u)
    dv[..., 0] = c[:, None, None] * u[..., 0] - s[:, None, None] * u[..., 1]
    dv[..., 1] = s[:, None, None] * u[..., 0] + c[:, None, None] * u[..., 1]
    dv += offsets[:, :, None, :]
    v = vel[:, None, None, :] + dv
    sp = np.linalg.norm(v, axis=-1, keepdims=True)
    v = np.where(sp > max_speed, v * (max_speed / np.maximum(sp, 1e-12)), v)
    samples = pos[:, None, None, :] + np.cumsum(v * dts[None, None, :, None], axis=2)
    dev = samples - samples[:, :1]
    return samples, np.hypot(dev[..., 0], dev[..., 1]).max(axis=1)


if _numba is not None:

    @_numba.njit(cache=True)
    def _integrate_numba(u, vel, heading, s_par, lateral, offsets, max_speed, dts, pos):  # pragma: no cover
        n, m, _, T = u.shape
        out = np.empty((n, m, T, 2))
        spread = np.zeros((n, T))
        for i in range(n):
            c = np.cos(heading[i])
            s = np.sin(heading[i])
            for y in range(m):
                x0 = pos[i, 0]
                x1 = pos[i, 1]
                for k in range(T):
                    a = u[i, y, 0, k] * s_par[i]
                    b = u[i, y, 1, k] * lateral
                    v0 = vel[i, 0] + (c * a - s * b) + offsets[i, y, 0]
                    v1 = vel[i, 1] + (s * a + c * b) + offsets[i, y, 1]
                    sp = np.sqrt(v0 * v0 + v1 * v1)
                    if sp > max_speed:
                        f = max_speed / max(sp, 1e-12)
                        v0 *= f
                        v1 *= f
                    x0 += v0 * dts[k]
                    x1 += v1 * dts[k]
                    out[i, y, k, 0] = x0
                    out[i, y, k, 1] = x1
                    d0 = x0 - out[i, 0, k, 0]
                    d1 = x1 - out[i, 0, k, 1]
                    spread[i, k] = max(spread[i, k], np.sqrt(d0 * d0 + d1 * d1))
        return out, spread


@dataclass(kw_only=True)
class NIDSamples:
    """NID samples of n pedestrians: ``samples`` (n, m, T, 2) m at ``times`` (T,) s after now,
    ``mean`` (n, T, 2) the constant-velocity prediction, ``spread`` (n, T) the largest distance of
    any sample from the mean at each step (used to skip pairs that cannot interact)."""

    times: np.ndarray
    samples: np.ndarray
    mean: np.ndarray
    spread: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray

    _xy: tuple[np.ndarray, np.ndarray] | None = None
    _tm: tuple | None = None

    def split_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """Contiguous (n, m, T) x and y coordinates (what the compiled kernels read)."""
        if self._xy is None:
            self._xy = (np.ascontiguousarray(self.samples[..., 0]), np.ascontiguousarray(self.samples[..., 1]))
        return self._xy

    def time_major_xy(self, dtype=np.float32) -> tuple[np.ndarray, np.ndarray]:
        """Contiguous (n, T, m) x and y coordinates in ``dtype`` (the pairwise kernel's layout)."""
        key = np.dtype(dtype).str
        if self._tm is None or self._tm[0] != key:
            s = self.samples.astype(dtype)
            self._tm = (key, np.ascontiguousarray(s[..., 0].transpose(0, 2, 1)),
                        np.ascontiguousarray(s[..., 1].transpose(0, 2, 1)))
        return self._tm[1], self._tm[2]

    @property
    def n(self) -> int:
        return int(self.samples.shape[0])

    @property
    def m(self) -> int:
        return int(self.samples.shape[1])


def estimate_velocities(crowd: Crowd, *, window: float) -> np.ndarray:
    """(n, 2) m/s: the track's velocity, or where it is not finite the mean velocity over the last
    ``window`` s of the history, else zero."""
    vel = np.array(crowd.velocities, dtype=float, copy=True)
    for i in np.flatnonzero(~np.isfinite(vel).all(axis=1)):
        hist = crowd.histories[i] if i < len(crowd.histories) else np.empty((0, 3))
        vel[i] = 0.0
        if hist.shape[0] >= 2:
            recent = hist[hist[:, 0] >= hist[-1, 0] - window]
            if recent.shape[0] >= 2 and recent[-1, 0] > recent[0, 0]:
                vel[i] = (recent[-1, 1:3] - recent[0, 1:3]) / (recent[-1, 0] - recent[0, 0])
    return vel


def se_kernel_factor(times: np.ndarray, length_scale: float) -> np.ndarray:
    """Lower Cholesky factor (T, T) of exp(-(t - t')^2 / (2 l^2)) + 1e-8 I."""
    dt = times[:, None] - times[None, :]
    k = np.exp(-0.5 * (dt / max(length_scale, 1e-6)) ** 2)
    return np.linalg.cholesky(k + 1e-8 * np.eye(times.size))


def sample_nid(*, crowd: Crowd, times: np.ndarray, config: NIDConfig, rng: np.random.Generator) -> NIDSamples:
    """Draw the NID samples of every pedestrian of ``crowd``; see the module docstring.

    ``times`` (T,) s are the future sample times (dt..horizon). The same ``rng`` state gives the
    same samples. Raises ValueError when ``config.m`` < 1.
    """
    if config.m < 1:
        raise ValueError("nid.m must be at least 1")
    times = np.asarray(times, dtype=float)
    n, m, T = len(crowd), config.m, times.size
    pos = np.asarray(crowd.positions, dtype=float)
    vel = estimate_velocities(crowd, window=config.history_window)
    if n == 0:
        empty = np.empty((0, m, T, 2))
        return NIDSamples(times=times, samples=empty, mean=np.empty((0, T, 2)), spread=np.empty((0, T)),
                          positions=pos, velocities=vel)
    dts = np.diff(np.concatenate([[0.0], times]))
    speed = np.linalg.norm(vel, axis=1)
    heading = np.where(speed > 1e-3, np.arctan2(vel[:, 1], vel[:, 0]), 0.0)
    chol = se_kernel_factor(times, config.length_scale)
    # (n, m, T, 2) GP draws in the walking frame; sample 0 stays the mean.
    z = rng.standard_normal((n, m, 2, T))
    u = z @ chol.T  # (n, m, 2, T); matmul: 10x faster than einsum here
    u[:, 0] = 0.0
    s_par = config.speed_std + config.speed_std_per_speed * speed
    offsets = np.zeros((n, m, 2))
    if config.use_track_covariance and crowd.covariances is not None:
        cov_v = np.asarray(crowd.covariances, dtype=float)[:, 2:4, 2:4]
        for i in range(n):
            if np.all(np.isfinite(cov_v[i])):
                sym = 0.5 * (cov_v[i] + cov_v[i].T)
                w, q = np.linalg.eigh(sym)
                root = q * np.sqrt(np.clip(w, 0.0, None))
                offsets[i] = rng.standard_normal((m, 2)) @ root.T
        offsets[:, 0] = 0.0
    integrate = _integrate_numba if _numba is not None else _integrate_numpy
    samples, spread = integrate(u, vel, heading, s_par, float(config.lateral_std), offsets, float(config.max_speed),
                                dts, pos)
    mean = samples[:, 0]
    return NIDSamples(times=times, samples=samples, mean=mean, spread=spread, positions=pos, velocities=vel)


__all__ = ["NIDSamples", "sample_nid", "estimate_velocities", "se_kernel_factor"]
