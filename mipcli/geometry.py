"""Static maps: occupancy, signed distance to obstacles, obstacle polygons, and the shortest free
path to a goal on the grid (:class:`GeodesicDistance`).

A :class:`StaticMap` is built from obstacle polygons (scenario files, the simulator) or from an
occupancy grid (a nav_msgs/OccupancyGrid topic or a map_server YAML + PGM, read by mipcli.log).
Cell (row r, col c) covers x in [origin_x + c*res, origin_x + (c+1)*res), y likewise with rows;
row 0 is the lowest y, as in nav_msgs/OccupancyGrid. Outside the grid counts as free space
(the map says nothing there) unless ``outside_occupied`` is set.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph


def nearest_points_on_segments(points: np.ndarray, segments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each of ``points`` (n, 2), the nearest point on any of ``segments`` (s, 2, 2) and its
    distance: ((n, 2), (n,)) m. The clamped projection onto each segment, the nearest kept."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    n = points.shape[0]
    if segments.shape[0] == 0 or n == 0:
        return np.zeros((n, 2)), np.full(n, np.inf)
    a = segments[:, 0, :]
    ab = segments[:, 1, :] - a
    ab2 = np.maximum((ab * ab).sum(axis=1), 1e-9)
    ap = points[:, None, :] - a[None, :, :]
    s = np.clip((ap * ab[None]).sum(axis=2) / ab2[None], 0.0, 1.0)
    closest = a[None] + s[..., None] * ab[None]
    delta = points[:, None, :] - closest
    d2 = (delta * delta).sum(axis=2)
    k = np.argmin(d2, axis=1)
    rows = np.arange(n)
    return closest[rows, k], np.sqrt(d2[rows, k])


@dataclass(kw_only=True)
class StaticMap:
    """Occupancy grid with a signed distance field (m, positive in free space)."""

    occupied: np.ndarray  # (H, W) bool
    resolution: float  # m per cell
    origin: tuple[float, float]  # world (x, y) of the lower-left corner of cell (0, 0)
    polygons: list[np.ndarray] = field(default_factory=list)  # obstacle polygons, (k, 2) each
    outside_occupied: bool = False
    _sdf: np.ndarray | None = field(default=None, repr=False)

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_polygons(
        cls,
        polygons: list[np.ndarray],
        *,
        bounds: tuple[float, float, float, float] | None = None,
        resolution: float = 0.05,
        margin: float = 2.0,
    ) -> "StaticMap":
        """Rasterise obstacle polygons; ``bounds`` = (xmin, ymin, xmax, ymax), else their hull + margin."""
        polys = [np.asarray(p, dtype=float).reshape(-1, 2) for p in polygons]
        if bounds is None:
            if polys:
                allp = np.vstack(polys)
                lo, hi = allp.min(axis=0) - margin, allp.max(axis=0) + margin
            else:
                lo, hi = np.array([-margin, -margin]), np.array([margin, margin])
            bounds = (lo[0], lo[1], hi[0], hi[1])
        xmin, ymin, xmax, ymax = map(float, bounds)
        w = max(1, int(np.ceil((xmax - xmin) / resolution)))
        h = max(1, int(np.ceil((ymax - ymin) / resolution)))
        img = np.zeros((h, w), dtype=np.uint8)
        for p in polys:
            # cv2 wants pixel centres: cell c spans [c, c+1), so subtract half a cell.
            px = np.round((p - [xmin, ymin]) / resolution - 0.5).astype(np.int32)
            cv2.fillPoly(img, [px.reshape(-1, 1, 2)], 1)
        return cls(occupied=img.astype(bool), resolution=resolution, origin=(xmin, ymin), polygons=polys)

    @classmethod
    def from_occupancy(
        cls, data: np.ndarray, *, resolution: float, origin: tuple[float, float], occupied_threshold: int = 65
    ) -> "StaticMap":
        """From OccupancyGrid values (0..100, -1 unknown); unknown counts as free."""
        grid = np.asarray(data)
        return cls(occupied=grid >= occupied_threshold, resolution=float(resolution), origin=tuple(map(float, origin)))

    @classmethod
    def empty(cls, bounds: tuple[float, float, float, float], resolution: float = 0.1) -> "StaticMap":
        return cls.from_polygons([], bounds=bounds, resolution=resolution)

    # -- queries --------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        h, w = self.shape
        x0, y0 = self.origin
        return (x0, y0, x0 + w * self.resolution, y0 + h * self.resolution)

    @property
    def sdf(self) -> np.ndarray:
        """Signed distance (m) at cell centres: distance to the nearest occupied cell centre in free
        space, minus the distance to the nearest free cell inside obstacles."""
        if self._sdf is None:
            occ = self.occupied
            if not occ.any():
                self._sdf = np.full(occ.shape, 1e6)
            else:
                outside = ndimage.distance_transform_edt(~occ)
                inside = ndimage.distance_transform_edt(occ)
                self._sdf = (outside - inside) * self.resolution
        return self._sdf

    def _cell_coords(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        col = (pts[:, 0] - self.origin[0]) / self.resolution - 0.5
        row = (pts[:, 1] - self.origin[1]) / self.resolution - 0.5
        return row, col

    def inside(self, points: np.ndarray) -> np.ndarray:
        row, col = self._cell_coords(points)
        h, w = self.shape
        return (row >= -0.5) & (row < h - 0.5) & (col >= -0.5) & (col < w - 0.5)

    def is_occupied(self, points: np.ndarray) -> np.ndarray:
        pts = np.asarray(points, dtype=float)
        flat = pts.reshape(-1, 2)
        row, col = self._cell_coords(flat)
        h, w = self.shape
        r = np.clip(np.round(row).astype(int), 0, h - 1)
        c = np.clip(np.round(col).astype(int), 0, w - 1)
        occ = self.occupied[r, c]
        out = ~self.inside(flat)
        occ = np.where(out, self.outside_occupied, occ)
        return occ.reshape(pts.shape[:-1])

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance to obstacles at arbitrary points (bilinear), m; shape of ``points[..., 0]``."""
        pts = np.asarray(points, dtype=float)
        flat = pts.reshape(-1, 2)
        row, col = self._cell_coords(flat)
        vals = ndimage.map_coordinates(self.sdf, [row, col], order=1, mode="nearest")
        if not self.outside_occupied:
            # Beyond the grid the map knows nothing: distance grows with the distance to the edge.
            h, w = self.shape
            dr = np.maximum(np.maximum(-row, row - (h - 1)), 0.0)
            dc = np.maximum(np.maximum(-col, col - (w - 1)), 0.0)
            vals = vals + np.hypot(dr, dc) * self.resolution
        return vals.reshape(pts.shape[:-1])

    def gradient(self, points: np.ndarray) -> np.ndarray:
        """Gradient of the signed distance at points, (..., 2), by central differences."""
        pts = np.asarray(points, dtype=float)
        e = self.resolution
        gx = (self.distance(pts + [e, 0.0]) - self.distance(pts - [e, 0.0])) / (2 * e)
        gy = (self.distance(pts + [0.0, e]) - self.distance(pts - [0.0, e])) / (2 * e)
        return np.stack([gx, gy], axis=-1)

    def segment_free(self, a: np.ndarray, b: np.ndarray, clearance: float = 0.0) -> np.ndarray:
        """Whether straight segments a[i] -> b[i] stay at least ``clearance`` from obstacles."""
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        b = np.asarray(b, dtype=float).reshape(-1, 2)
        length = np.linalg.norm(b - a, axis=1)
        n = max(2, int(np.ceil(length.max(initial=0.0) / (0.5 * self.resolution))) + 1)
        s = np.linspace(0.0, 1.0, n)
        pts = a[:, None, :] + (b - a)[:, None, :] * s[None, :, None]
        return (self.distance(pts) > clearance).all(axis=1)

    def boundary_points(self, spacing: float = 0.5) -> np.ndarray:
        """Points along obstacle boundaries about ``spacing`` apart (triangulation vertices)."""
        occ = self.occupied.astype(np.uint8)
        if not occ.any():
            return np.empty((0, 2))
        contours, _ = cv2.findContours(occ, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
        step = max(1, int(round(spacing / self.resolution)))
        pts = [c.reshape(-1, 2)[::step] for c in contours]
        px = np.vstack(pts).astype(float)
        xy = (px + 0.5) * self.resolution + np.asarray(self.origin)
        return xy

    def segments(self) -> np.ndarray:
        """Obstacle polygon edges as an (s, 2, 2) array (empty when built from a grid)."""
        segs = []
        for p in self.polygons:
            q = np.roll(p, -1, axis=0)
            segs.append(np.stack([p, q], axis=1))
        return np.vstack(segs) if segs else np.empty((0, 2, 2))


@dataclass(kw_only=True)
class GeodesicDistance:
    """Shortest free-space path length (m) to ``goal`` over an 8-connected occupancy grid.

    The grid is coarsened to ``resolution`` (m, at least the map's) with a cell occupied when any
    map cell in it is; a point's distance is that of its cell plus the straight step from the cell
    centre. ``reachable(points)`` says whether a free path exists at all.
    """

    static_map: StaticMap
    goal: np.ndarray
    resolution: float = 0.1

    def __post_init__(self) -> None:
        self.goal = np.asarray(self.goal, dtype=float).reshape(2)
        occ = self.static_map.occupied
        factor = max(1, int(round(self.resolution / self.static_map.resolution)))
        h, w = occ.shape
        hc, wc = -(-h // factor), -(-w // factor)
        padded = np.zeros((hc * factor, wc * factor), dtype=bool)
        padded[:h, :w] = occ
        self._occupied = padded.reshape(hc, factor, wc, factor).any(axis=(1, 3))
        self._res = self.static_map.resolution * factor
        self._origin = np.asarray(self.static_map.origin, dtype=float)
        self._field = self._solve()
        reached = np.isfinite(self._field)
        if reached.any():
            # Points in coarse cells that touch a wall take the nearest reachable cell.
            _, (self._near_r, self._near_c) = ndimage.distance_transform_edt(~reached, return_indices=True)
        else:
            self._near_r = self._near_c = None

    def _cell(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        col = np.floor((pts[:, 0] - self._origin[0]) / self._res).astype(int)
        row = np.floor((pts[:, 1] - self._origin[1]) / self._res).astype(int)
        return row, col

    def _solve(self) -> np.ndarray:
        free = ~self._occupied
        hc, wc = free.shape
        index = np.full(free.shape, -1, dtype=np.int64)
        index[free] = np.arange(int(free.sum()))
        # Neighbour of every cell at offset (dr, dc), read from a copy padded with -1 (no cell).
        padded = np.pad(index, 1, constant_values=-1)
        rows, cols, weights = [], [], []
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            neighbour = padded[1 + dr: 1 + dr + hc, 1 + dc: 1 + dc + wc]
            ok = (index >= 0) & (neighbour >= 0)
            rows.append(index[ok])
            cols.append(neighbour[ok])
            weights.append(np.full(int(ok.sum()), np.hypot(dr, dc) * self._res))
        n = int(free.sum())
        graph = sparse.coo_matrix(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
        ).tocsr()
        field = np.full(free.shape, np.inf)
        gr, gc = self._cell(self.goal)
        if not (0 <= gr[0] < hc and 0 <= gc[0] < wc) or not free[gr[0], gc[0]]:
            return field
        dist = csgraph.dijkstra(graph, directed=False, indices=int(index[gr[0], gc[0]]))
        field[free] = dist
        return field

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(k,) path length to the goal, m; inf off the grid or when no free path leads there."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        row, col = self._cell(pts)
        hc, wc = self._field.shape
        inside = (row >= 0) & (row < hc) & (col >= 0) & (col < wc)
        out = np.full(pts.shape[0], np.inf)
        if self._near_r is None:
            return out
        r, c = self._near_r[row[inside], col[inside]], self._near_c[row[inside], col[inside]]
        centre = self._origin + (np.stack([c, r], axis=1) + 0.5) * self._res
        out[inside] = self._field[r, c] + np.linalg.norm(pts[inside] - centre, axis=1)
        goal_cell = self._cell(self.goal)
        same = inside & (row == goal_cell[0][0]) & (col == goal_cell[1][0])
        out[same] = np.linalg.norm(pts[same] - self.goal, axis=1)
        return out
