"""3-D lidar pedestrian detection, following the paper's "PointCloud clustering" and "Radar-based
Pedestrian Detection" (Section VI): ground removal, removal of walls and other static structure,
DP-means clustering in two settings (fine clusters for camera fusion, strict clusters for
lidar-only detection), then an SVM on slice and reflectance-intensity features.

Everything works in the sensor frame on a :class:`~mipcli.perception.types.PointCloud`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from mipcli.perception.classifier import PersonClassifier
from mipcli.perception.types import SOURCE_LIDAR, Detections3D, PointCloud


# --------------------------------------------------------------------------------------- ground
@dataclass(kw_only=True)
class GroundConfig:
    """Robust ground-plane fit.

    The lowest point of each ``cell`` x ``cell`` m column is a ground candidate; RANSAC
    (``iterations`` random triples, Generator seeded by ``seed``) finds the plane n . p + d = 0 with
    the most candidates within ``tolerance`` m, among planes tilted at most ``max_tilt_deg`` from
    horizontal; a least-squares fit z = a x + b y + c on those inliers refines it. Points less than
    ``tolerance`` m above the plane (or below it) are ground.
    """

    cell: float = 1.0
    tolerance: float = 0.15
    max_tilt_deg: float = 15.0
    iterations: int = 80
    seed: int = 0


@dataclass(kw_only=True)
class GroundFit:
    """``plane`` (a, b, c) of z = a x + b y + c in the sensor frame; ``height`` (n,) each point's
    height above it, (z - a x - b y - c) / sqrt(1 + a^2 + b^2) in m; ``ground`` (n,) bool."""

    plane: np.ndarray
    height: np.ndarray
    ground: np.ndarray
    inlier_fraction: float

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        a, b, c = self.plane
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return a * xy[:, 0] + b * xy[:, 1] + c


def fit_ground(xyz: np.ndarray, *, config: GroundConfig | None = None) -> GroundFit:
    """Fit the ground plane (see :class:`GroundConfig`) and each point's height above it."""
    config = config or GroundConfig()
    xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
    if len(xyz) < 3:
        return GroundFit(plane=np.zeros(3), height=xyz[:, 2].copy(), ground=np.zeros(len(xyz), bool), inlier_fraction=0.0)
    cand = _lowest_per_cell(xyz, config.cell)
    plane = _ransac_plane(cand, config)
    a, b, c = plane
    height = (xyz[:, 2] - a * xyz[:, 0] - b * xyz[:, 1] - c) / np.sqrt(1.0 + a * a + b * b)
    ground = height < config.tolerance
    cand_h = cand[:, 2] - a * cand[:, 0] - b * cand[:, 1] - c
    frac = float(np.mean(np.abs(cand_h) < config.tolerance))
    return GroundFit(plane=plane, height=height, ground=ground, inlier_fraction=frac)


def _lowest_per_cell(xyz: np.ndarray, cell: float) -> np.ndarray:
    ij = np.floor(xyz[:, :2] / cell).astype(np.int64)
    key = (ij[:, 0] << 32) ^ (ij[:, 1] & 0xFFFFFFFF)
    order = np.lexsort((xyz[:, 2], key))
    k = key[order]
    first = np.ones(len(k), dtype=bool)
    first[1:] = k[1:] != k[:-1]
    return xyz[order[first]]


def _ransac_plane(cand: np.ndarray, config: GroundConfig) -> np.ndarray:
    rng = np.random.default_rng(config.seed)
    n = len(cand)
    if n < 3:
        return np.array([0.0, 0.0, float(np.min(cand[:, 2]))])
    cos_tilt = np.cos(np.radians(config.max_tilt_deg))
    triples = rng.integers(0, n, size=(config.iterations, 3))
    p0, p1, p2 = cand[triples[:, 0]], cand[triples[:, 1]], cand[triples[:, 2]]
    normal = np.cross(p1 - p0, p2 - p0)
    norm = np.linalg.norm(normal, axis=1)
    ok = norm > 1e-9
    normal[ok] /= norm[ok, None]
    normal *= np.sign(normal[:, 2:3] + 1e-12)
    ok &= normal[:, 2] >= cos_tilt
    best = None
    if ok.any():
        nrm = normal[ok]
        d = -np.einsum("ij,ij->i", nrm, p0[ok])
        dist = np.abs(cand @ nrm.T + d)  # (n, k)
        counts = (dist < config.tolerance).sum(axis=0)
        best = int(np.argmax(counts))
        inl = dist[:, best] < config.tolerance
    if best is None or inl.sum() < 3:
        # No tilt-admissible plane: a horizontal plane through the lowest tenth of the candidates.
        z0 = float(np.percentile(cand[:, 2], 10))
        return np.array([0.0, 0.0, z0])
    pts = cand[inl]
    design = np.column_stack([pts[:, 0], pts[:, 1], np.ones(len(pts))])
    coef, *_ = np.linalg.lstsq(design, pts[:, 2], rcond=None)
    return coef


# ----------------------------------------------------------------------------- static structure
@dataclass(kw_only=True)
class StaticConfig:
    """Removal of walls and other static structure before clustering.

    Non-ground points are binned in ``cell`` m columns. A column holding any point higher than
    ``max_person_height`` m above the ground is structure (building walls, poles, trees), as are
    its 8 neighbours. 8-connected groups of the remaining columns that are long and thin -- major
    extent over ``wall_length`` m and mean thickness (area / major extent) under ``wall_thickness``
    m -- are walls, fences or parked rows -- and so are groups longer than ``max_group_extent`` m
    whatever their thickness. For these two tests (not for the clustering) columns less than
    ``bridge_gap`` m apart are one group: hedges, fences and car sides come back in pieces with
    gaps of a few tens of cm (foliage, glancing angles), each piece shorter than the limits (0 =
    only touching columns). Points beyond ``max_range`` m or higher than
    ``max_person_height`` are dropped. With a static map of the world (the log's ``/map``), points
    inside the map and at most ``map_margin`` m from an occupied cell (signed distance) are
    structure too.
    """

    cell: float = 0.15
    max_person_height: float = 2.3
    wall_length: float = 3.0
    wall_thickness: float = 0.25
    max_group_extent: float = 5.0
    bridge_gap: float = 0.2
    max_range: float = 30.0
    min_range: float = 0.0
    map_margin: float = 0.15


def static_structure_mask(
    xy: np.ndarray, height: np.ndarray, *, config: StaticConfig | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Classify non-ground points: returns ``(static, component)``, a bool mask of points on static
    structure and the 8-connected column group of every point (-1 where static or out of range)."""
    config = config or StaticConfig()
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    h = np.asarray(height, dtype=float).reshape(-1)
    n = len(xy)
    static = np.zeros(n, dtype=bool)
    component = np.full(n, -1, dtype=np.int64)
    r = np.hypot(xy[:, 0], xy[:, 1])
    live = (r <= config.max_range) & (r >= config.min_range) & np.isfinite(h)
    static[~live] = True
    if not live.any():
        return static, component
    ij = np.floor(xy[live] / config.cell).astype(np.int64)
    lo = ij.min(axis=0) - 1
    ij -= lo
    shape = tuple(ij.max(axis=0) + 2)
    tall = np.zeros(shape, dtype=bool)
    too_high = h[live] > config.max_person_height
    tall[ij[too_high, 0], ij[too_high, 1]] = True
    tall = ndimage.binary_dilation(tall, structure=np.ones((3, 3), bool)) if too_high.any() else tall
    occ = np.zeros(shape, dtype=bool)
    occ[ij[:, 0], ij[:, 1]] = True
    occ &= ~tall
    labels, count = ndimage.label(occ, structure=np.ones((3, 3), bool))
    point_label = labels[ij[:, 0], ij[:, 1]] - 1  # -1 on tall columns
    if count:
        cells = np.argwhere(occ)
        cl = labels[cells[:, 0], cells[:, 1]] - 1
        if config.bridge_gap > 0:
            # Groups for the structure tests: columns within bridge_gap of one another, whatever
            # lies between; a touching group is never split by this, only joined to others.
            pairs = cKDTree(cells * config.cell).query_pairs(config.bridge_gap + 1.01 * config.cell, output_type="ndarray")
            graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(cells), len(cells)))
            n_bridged, bridged = connected_components(graph, directed=False)
            walls_bridged = _thin_long_components(cells * config.cell, bridged, n_bridged, config)
            # Back to the touching groups (each inside one bridged group).
            walls = np.zeros(count, dtype=bool)
            walls[cl] = walls_bridged[bridged]
        else:
            walls = _thin_long_components(cells * config.cell, cl, count, config)
        point_label = np.where((point_label >= 0) & walls[np.maximum(point_label, 0)], -1, point_label)
    live_idx = np.flatnonzero(live)
    static[live_idx[point_label < 0]] = True
    component[live_idx] = point_label
    return static, component


def _thin_long_components(cells_xy: np.ndarray, label: np.ndarray, count: int, config: StaticConfig) -> np.ndarray:
    """Per component: structure when thin and long (extent > wall_length, thickness = area / extent
    < wall_thickness) or longer than max_group_extent; extent along its principal axis."""
    w = np.bincount(label, minlength=count).astype(float)
    _, _, u, _ = _principal_axes(cells_xy, label, count)
    extent = _extent(u, label, count) + config.cell
    thickness = w * config.cell**2 / extent
    return ((extent > config.wall_length) & (thickness < config.wall_thickness)) | (extent > config.max_group_extent)


def _principal_axes(xy: np.ndarray, label: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per group of 2-D points: centre (k, 2), angle of the major axis of the scatter matrix
    (k,), and each point's coordinates (u, v) along the major and minor axes from its centre."""
    cnt = np.maximum(np.bincount(label, minlength=k).astype(float), 1)
    mx = np.bincount(label, xy[:, 0], k) / cnt
    my = np.bincount(label, xy[:, 1], k) / cnt
    dx, dy = xy[:, 0] - mx[label], xy[:, 1] - my[label]
    sxx = np.bincount(label, dx * dx, k) / cnt
    syy = np.bincount(label, dy * dy, k) / cnt
    sxy = np.bincount(label, dx * dy, k) / cnt
    axis = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    c, s = np.cos(axis[label]), np.sin(axis[label])
    return np.column_stack([mx, my]), axis, dx * c + dy * s, -dx * s + dy * c


# ------------------------------------------------------------------------------------ DP-means
@dataclass(kw_only=True)
class ClusterConfig:
    """DP-means clustering of the non-ground, non-static points in the horizontal plane.

    Points are first pooled in ``cell`` m columns (weights = point counts). Within each connected
    group, DP-means starts from one cluster at the weighted mean and, while some column lies
    farther than ``radius`` m from its nearest centroid (the cluster is too large), opens a new
    cluster at the farthest column, alternating with weighted k-means updates (at most
    ``max_iterations``). Clusters of fewer than ``min_points`` points are then merged into the
    nearest cluster whose centroid lies within ``merge_distance`` m.

    The strict setting also keeps only clusters that look like one standing person: at least
    ``min_points`` points, top between ``min_height`` and ``max_height`` m above the ground, width
    (major horizontal extent) between ``min_width`` and ``max_width`` m, within ``max_range`` m,
    lowest point at most ``max_bottom`` m above the ground (a person stands on it: a cluster
    floating higher is foliage, an awning, a vehicle's roof or a person hidden below the waist,
    left to the fine clusters and the camera).
    """

    radius: float = 0.35
    merge_distance: float = 0.3
    min_points: int = 3
    cell: float = 0.1
    max_iterations: int = 100
    strict: bool = False
    min_height: float = 0.9
    max_height: float = 2.2
    min_width: float = 0.1
    max_width: float = 1.2
    max_range: float = 30.0
    max_bottom: float = float("inf")


@dataclass(kw_only=True)
class FineClusterConfig(ClusterConfig):
    """The paper's fine setting (``[detect.lidar.fine]``): small clusters, no shape test, for
    association with image boxes. Its defaults are :class:`ClusterConfig`'s (radius 0.35 m,
    merge 0.3 m, 3 points, not strict)."""


@dataclass(kw_only=True)
class StrictClusterConfig(ClusterConfig):
    """The paper's strict setting (``[detect.lidar.strict]``): person-sized clusters by size and
    distance, for lidar-only detection."""

    radius: float = 0.4
    merge_distance: float = 0.4
    min_points: int = 8
    strict: bool = True
    # Lidar-only detection favours precision: lower clusters (children, seated or occluded people)
    # are left to the fine clusters and the camera. 1.2 m halves nuScenes' low false detections.
    min_height: float = 1.2
    # Hips are at ~0.85-1 m; on the simulator's 8-beam lidar (4.3 deg steps) people's lowest
    # returns reach 1.0-1.2 m where the beams miss the legs: 1.0 lost 15 % of the fixture's lidar
    # detections, 1.2 none. nuScenes' own roof (1.41-1.48 m) floats higher.
    max_bottom: float = 1.2


@dataclass(kw_only=True)
class Clusters:
    """Clusters of one cloud: ``labels`` (n,) cluster index per input point or -1; per cluster
    (k,): ``centroids`` (k, 3) m (x, y the mean of the points, z the ground height below),
    ``num_points``, ``top`` and ``bottom`` (highest and lowest point above ground, m), ``width`` and ``depth`` (major and
    minor horizontal extents, m), ``range`` (horizontal distance from the sensor, m)."""

    labels: np.ndarray
    centroids: np.ndarray
    num_points: np.ndarray
    top: np.ndarray
    width: np.ndarray
    depth: np.ndarray
    range: np.ndarray
    axis: np.ndarray  # (k,) angle of the major horizontal axis, rad
    bottom: np.ndarray

    def __len__(self) -> int:
        return len(self.centroids)


def dp_means(
    xy: np.ndarray,
    weights: np.ndarray,
    *,
    radius: float,
    groups: np.ndarray | None = None,
    max_iterations: int = 100,
) -> np.ndarray:
    """DP-means (Kulis & Jordan 2012) with penalty lambda = radius^2 on weighted 2-D points.

    Minimises sum_i w_i ||x_i - mu_{z_i}||^2 + lambda K, starting from one cluster at the weighted
    mean: while a point's squared distance to every centroid exceeds lambda, the farthest such point
    opens a new cluster (farthest first, so the result does not depend on point order); then
    weighted k-means updates; repeat until no point is left over and assignments are stable (at
    most ``max_iterations`` updates). With ``groups`` (n,) int, each group is clustered on its own
    (a point only joins centroids of its group), all groups at once.
    Returns the cluster index of every point, 0..K-1, numbered by group then opening order.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    w = np.asarray(weights, dtype=float).reshape(-1)
    n = len(xy)
    if n == 0:
        return np.empty(0, dtype=np.int64)
    g = _dense(np.zeros(n, dtype=np.int64) if groups is None else np.asarray(groups, dtype=np.int64))
    n_groups = int(g.max()) + 1
    lam = radius * radius
    wg = np.bincount(g, w, n_groups)
    cen = np.column_stack([np.bincount(g, w * xy[:, 0], n_groups), np.bincount(g, w * xy[:, 1], n_groups)]) / wg[:, None]
    cen_group = np.arange(n_groups)
    assign = g.copy()
    dmin = ((xy - cen[assign]) ** 2).sum(axis=1)
    previous = None
    for _ in range(max_iterations):
        # Open clusters farthest-first, one per group per round; a new centroid only needs the
        # distances of its own group's points.
        while True:
            over = np.flatnonzero(dmin > lam)
            if over.size == 0:
                break
            far = over[_argmax_per_group(dmin[over], g[over])]
            first = len(cen)
            cen = np.vstack([cen, xy[far]])
            cen_group = np.concatenate([cen_group, g[far]])
            slot = np.full(n_groups, -1, dtype=np.int64)
            slot[g[far]] = first + np.arange(far.size)
            mine = slot[g] >= 0
            d_new = ((xy[mine] - cen[slot[g[mine]]]) ** 2).sum(axis=1)
            closer = d_new < dmin[mine]
            rows = np.flatnonzero(mine)[closer]
            dmin[rows] = d_new[closer]
            assign[rows] = slot[g[rows]]
        if previous is not None and np.array_equal(assign, previous):
            break
        previous = assign.copy()
        k = len(cen)
        wsum = np.bincount(assign, w, k)
        keep = wsum > 0
        cen = np.column_stack([np.bincount(assign, w * xy[:, 0], k), np.bincount(assign, w * xy[:, 1], k)])
        cen = cen[keep] / wsum[keep, None]
        cen_group = cen_group[keep]
        assign, dmin = _nearest_in_group(xy, g, cen, cen_group, n_groups)
        if not keep.all():
            previous = None
    # Number clusters by group (stable within a group), so labels are contiguous per group.
    order = np.lexsort((np.arange(len(cen)), cen_group))
    rank = np.empty(len(cen), dtype=np.int64)
    rank[order] = np.arange(len(cen))
    return _dense(rank[assign])


def _nearest_in_group(
    xy: np.ndarray, g: np.ndarray, cen: np.ndarray, cen_group: np.ndarray, n_groups: int
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest centroid of each point's own group and the squared distance. Each group is moved
    ``_GROUP_OFFSET`` m further along x than the previous one, so a k-d tree's nearest neighbour
    is always in the point's own group."""
    span = float(np.ptp(xy[:, 0])) + float(np.ptp(cen[:, 0])) + 1.0
    shift = max(_GROUP_OFFSET, 4.0 * span)
    pts = xy + np.column_stack([g * shift, np.zeros(len(g))])
    cs = cen + np.column_stack([cen_group * shift, np.zeros(len(cen_group))])
    dist, idx = cKDTree(cs).query(pts, k=1)
    return idx.astype(np.int64), dist**2


_GROUP_OFFSET = 1.0e3


def _argmax_per_group(values: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Index of the largest value in each group (first one on ties)."""
    order = np.lexsort((-np.arange(len(values)), values, groups))
    last = np.ones(len(order), dtype=bool)
    last[:-1] = groups[order][1:] != groups[order][:-1]
    return order[last]


def cluster_points(
    xyz: np.ndarray,
    height: np.ndarray,
    component: np.ndarray,
    ground: GroundFit | None = None,
    *,
    config: ClusterConfig | None = None,
) -> Clusters:
    """Cluster the points with ``component >= 0`` (see :class:`ClusterConfig`)."""
    config = config or ClusterConfig()
    xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
    n = len(xyz)
    labels = np.full(n, -1, dtype=np.int64)
    idx = np.flatnonzero(component >= 0)
    if idx.size == 0:
        return _cluster_stats(xyz, height, labels, 0, ground, config)
    # Pool points in fine columns so DP-means iterates over columns, not points.
    ij = np.floor(xyz[idx, :2] / config.cell).astype(np.int64)
    ij -= ij.min(axis=0)
    span = ij.max(axis=0) + 1
    comp = component[idx]
    key = (comp * span[0] + ij[:, 0]) * span[1] + ij[:, 1]
    cell_keys, cell_of_point = np.unique(key, return_inverse=True)
    cell_of_point = cell_of_point.reshape(-1)
    cell_comp = cell_keys // (span[0] * span[1])
    wcell = np.bincount(cell_of_point).astype(float)
    cxy = np.column_stack(
        [np.bincount(cell_of_point, xyz[idx, 0]), np.bincount(cell_of_point, xyz[idx, 1])]
    ) / wcell[:, None]
    comp_of_cell = _dense(cell_comp)  # sorted, since the keys are
    n_comp = int(comp_of_cell.max()) + 1
    # Groups that already fit in one radius need no DP-means: the common case, done vectorised.
    wc = np.bincount(comp_of_cell, wcell, n_comp)
    mx = np.bincount(comp_of_cell, wcell * cxy[:, 0], n_comp) / wc
    my = np.bincount(comp_of_cell, wcell * cxy[:, 1], n_comp) / wc
    d2 = (cxy[:, 0] - mx[comp_of_cell]) ** 2 + (cxy[:, 1] - my[comp_of_cell]) ** 2
    spread = np.zeros(n_comp)
    np.maximum.at(spread, comp_of_cell, d2)
    big = spread > config.radius**2
    cell_label = comp_of_cell * 0
    in_big = big[comp_of_cell]
    # One cluster per small group; DP-means (then merging of small clusters) on the big groups.
    small_rank = np.cumsum(~big) - 1
    n_small = int((~big).sum())
    cell_label[~in_big] = small_rank[comp_of_cell[~in_big]]
    if in_big.any():
        sub = dp_means(cxy[in_big], wcell[in_big], radius=config.radius, groups=comp_of_cell[in_big],
                       max_iterations=config.max_iterations)
        sub = _merge_small(cxy[in_big], wcell[in_big], sub, comp_of_cell[in_big], config)
        cell_label[in_big] = n_small + sub
    labels[idx] = cell_label[cell_of_point]
    # Merging can leave gaps in the numbering; make it dense.
    labels[idx] = _dense(labels[idx])
    clusters = _cluster_stats(xyz, height, labels, int(labels[idx].max()) + 1, ground, config)
    if config.strict:
        clusters = _strict_filter(xyz, height, clusters, ground, config)
    elif len(clusters):
        small = clusters.num_points < config.min_points
        if small.any():
            clusters = _relabel(xyz, height, clusters, ~small, ground, config)
    return clusters


def _merge_small(pts: np.ndarray, w: np.ndarray, assign: np.ndarray, groups: np.ndarray, config: ClusterConfig) -> np.ndarray:
    """Merge each cluster of fewer than min_points points into the nearest cluster of the same
    group whose centroid lies within merge_distance, smallest first, until none can merge."""
    assign = assign.copy()
    k = int(assign.max()) + 1
    group_of = np.zeros(k, dtype=np.int64)
    group_of[assign] = groups
    while True:
        wsum = np.bincount(assign, w, k)
        alive = wsum > 0
        cen = np.column_stack([np.bincount(assign, w * pts[:, 0], k), np.bincount(assign, w * pts[:, 1], k)])
        cen[alive] /= wsum[alive, None]
        small = np.flatnonzero(alive & (wsum < config.min_points))
        if small.size == 0:
            break
        d = np.hypot(cen[small, None, 0] - cen[None, :, 0], cen[small, None, 1] - cen[None, :, 1])
        d[:, ~alive] = np.inf
        d[np.arange(small.size), small] = np.inf
        d[group_of[small][:, None] != group_of[None, :]] = np.inf
        target = np.argmin(d, axis=1)
        ok = d[np.arange(small.size), target] <= config.merge_distance
        if not ok.any():
            break
        # Smallest first; a cluster touched in this round waits for the next one, where the
        # centroids have been recomputed.
        cand = np.flatnonzero(ok)
        touched = np.zeros(k, dtype=bool)
        relabel = np.arange(k)
        for c in cand[np.lexsort((small[cand], wsum[small[cand]]))]:
            src, dst = small[c], target[c]
            if touched[src] or touched[dst]:
                continue
            relabel[src] = dst
            touched[src] = touched[dst] = True
        assign = relabel[assign]
    return _dense(assign)


def _dense(labels: np.ndarray) -> np.ndarray:
    """Renumber non-negative labels 0..K-1 keeping their order."""
    present = np.zeros(int(labels.max()) + 1, dtype=bool)
    present[labels] = True
    return (np.cumsum(present) - 1)[labels]


def _cluster_stats(xyz, height, labels, k, ground, config) -> Clusters:
    m = labels >= 0
    lab = labels[m]
    p = xyz[m]
    h = np.asarray(height)[m]
    cnt = np.bincount(lab, minlength=k).astype(float)
    centre, axis, u, v = _principal_axes(p[:, :2], lab, k)
    mx, my = centre[:, 0], centre[:, 1]
    width = _extent(u, lab, k)
    depth = _extent(v, lab, k)
    top = np.full(k, -np.inf)
    np.maximum.at(top, lab, h)
    bottom = np.full(k, np.inf)
    np.minimum.at(bottom, lab, h)
    xy = np.column_stack([mx, my])
    z = ground.height_at(xy) if ground is not None else np.zeros(k)
    return Clusters(
        labels=labels, centroids=np.column_stack([mx, my, z]), num_points=cnt.astype(np.int64),
        top=top, width=width, depth=depth, range=np.hypot(mx, my), axis=axis, bottom=bottom,
    )


def _extent(u: np.ndarray, lab: np.ndarray, k: int) -> np.ndarray:
    hi = np.full(k, -np.inf)
    lo = np.full(k, np.inf)
    np.maximum.at(hi, lab, u)
    np.minimum.at(lo, lab, u)
    out = hi - lo
    out[~np.isfinite(out)] = 0.0
    return out


def _relabel(xyz, height, clusters: Clusters, keep: np.ndarray, ground, config) -> Clusters:
    remap = np.full(len(clusters), -1, dtype=np.int64)
    remap[keep] = np.arange(int(keep.sum()))
    labels = np.where(clusters.labels >= 0, remap[np.maximum(clusters.labels, 0)], -1)
    return _cluster_stats(xyz, height, labels, int(keep.sum()), ground, config)


def _strict_filter(xyz, height, clusters: Clusters, ground, config: ClusterConfig) -> Clusters:
    keep = (
        (clusters.num_points >= config.min_points)
        & (clusters.top >= config.min_height)
        & (clusters.top <= config.max_height)
        & (clusters.width >= config.min_width)
        & (clusters.width <= config.max_width)
        & (clusters.range <= config.max_range)
        & (clusters.bottom <= config.max_bottom)
    )
    return _relabel(xyz, height, clusters, keep, ground, config)


# ------------------------------------------------------------------------------------ features
@dataclass(kw_only=True)
class FeatureConfig:
    """Cluster features for the SVM.

    Slice features: the cluster's points between 0 and ``slice_top`` m above the ground are cut
    into ``n_slices`` horizontal slices; in each, the contour width and depth (extent along the
    cluster's major and minor horizontal axes, m) and the fraction of the cluster's points.
    Intensity features: a ``n_intensity_bins``-bin histogram of intensity / ``intensity_scale``
    over [0, 1] (fractions), its mean and standard deviation (all zero when the cloud has no
    intensity). Global: log(1 + points), range / 10 m, top height, width, depth.
    """

    n_slices: int = 8
    slice_top: float = 2.0
    n_intensity_bins: int = 6
    intensity_scale: float = 255.0


def feature_names(config: FeatureConfig | None = None) -> tuple[str, ...]:
    config = config or FeatureConfig()
    names = ["log_points", "range_10m", "top", "width", "depth"]
    for s in range(config.n_slices):
        names += [f"slice{s}_width", f"slice{s}_depth", f"slice{s}_fraction"]
    names += [f"intensity_bin{b}" for b in range(config.n_intensity_bins)]
    names += ["intensity_mean", "intensity_std"]
    return tuple(names)


def cluster_features(
    cloud: PointCloud, height: np.ndarray, clusters: Clusters, *, config: FeatureConfig | None = None
) -> np.ndarray:
    """Feature rows (k, len(feature_names())) for the clusters (see :class:`FeatureConfig`)."""
    config = config or FeatureConfig()
    k = len(clusters)
    s_n = config.n_slices
    out = np.zeros((k, 5 + 3 * s_n + config.n_intensity_bins + 2))
    if k == 0:
        return out
    m = clusters.labels >= 0
    lab = clusters.labels[m]
    p = cloud.xyz[m]
    h = np.asarray(height)[m]
    cnt = np.maximum(clusters.num_points.astype(float), 1)
    out[:, 0] = np.log1p(clusters.num_points)
    out[:, 1] = clusters.range / 10.0
    out[:, 2] = clusters.top
    out[:, 3] = clusters.width
    out[:, 4] = clusters.depth
    dx = p[:, 0] - clusters.centroids[lab, 0]
    dy = p[:, 1] - clusters.centroids[lab, 1]
    ca, sa = np.cos(clusters.axis[lab]), np.sin(clusters.axis[lab])
    u = dx * ca + dy * sa
    v = -dx * sa + dy * ca
    sl = np.floor(h / (config.slice_top / s_n)).astype(np.int64)
    inside = (sl >= 0) & (sl < s_n)
    key = lab[inside] * s_n + sl[inside]
    width = _extent(u[inside], key, k * s_n).reshape(k, s_n)
    depth = _extent(v[inside], key, k * s_n).reshape(k, s_n)
    frac = np.bincount(key, minlength=k * s_n).reshape(k, s_n) / cnt[:, None]
    out[:, 5 : 5 + 3 * s_n : 3] = width
    out[:, 6 : 6 + 3 * s_n : 3] = depth
    out[:, 7 : 7 + 3 * s_n : 3] = frac
    if cloud.intensity is not None:
        it = np.clip(cloud.intensity[m] / config.intensity_scale, 0.0, 1.0)
        b = np.minimum((it * config.n_intensity_bins).astype(np.int64), config.n_intensity_bins - 1)
        hist = np.bincount(lab * config.n_intensity_bins + b, minlength=k * config.n_intensity_bins)
        base = 5 + 3 * s_n
        out[:, base : base + config.n_intensity_bins] = hist.reshape(k, -1) / cnt[:, None]
        mean = np.bincount(lab, it, k) / cnt
        var = np.bincount(lab, (it - mean[lab]) ** 2, k) / cnt
        out[:, -2] = mean
        out[:, -1] = np.sqrt(var)
    return out


# ------------------------------------------------------------------------------------ detector
@dataclass(kw_only=True)
class LidarConfig:
    """The lidar detector's parameters (TOML table ``[detect.lidar]``); ``threshold`` is the SVM
    confidence above which a strict cluster is a person."""

    ground: GroundConfig = field(default_factory=GroundConfig)
    static: StaticConfig = field(default_factory=StaticConfig)
    fine: FineClusterConfig = field(default_factory=FineClusterConfig)
    strict: StrictClusterConfig = field(default_factory=StrictClusterConfig)
    features: FeatureConfig = field(default_factory=FeatureConfig)
    threshold: float = 0.5


@dataclass(kw_only=True)
class LidarFrame:
    """Intermediate results of one cloud, kept for fusion and training: the ground fit, the fine
    and strict clusters, the strict clusters' features and their SVM confidence."""

    cloud: PointCloud
    ground: GroundFit
    fine: Clusters
    strict: Clusters
    features: np.ndarray
    confidence: np.ndarray


def segment_cloud(cloud: PointCloud, *, config: LidarConfig | None = None) -> tuple[GroundFit, Clusters, Clusters]:
    """Ground removal, static-structure removal, then fine and strict DP-means clusters."""
    config = config or LidarConfig()
    finite = np.isfinite(cloud.xyz).all(axis=1)
    ground = fit_ground(cloud.xyz[finite], config=config.ground)
    height = np.full(len(cloud), np.nan)
    height[finite] = ground.height
    is_ground = np.ones(len(cloud), dtype=bool)
    is_ground[finite] = ground.ground
    ground = GroundFit(plane=ground.plane, height=height, ground=is_ground, inlier_fraction=ground.inlier_fraction)
    rest = ~is_ground
    static_rest, comp_rest = static_structure_mask(cloud.xyz[rest, :2], height[rest], config=config.static)
    component = np.full(len(cloud), -1, dtype=np.int64)
    component[np.flatnonzero(rest)] = comp_rest
    fine = cluster_points(cloud.xyz, height, component, ground, config=config.fine)
    strict = cluster_points(cloud.xyz, height, component, ground, config=config.strict)
    return ground, fine, strict


def detect_lidar(
    cloud: PointCloud, classifier: PersonClassifier, *, config: LidarConfig | None = None
) -> tuple[Detections3D, LidarFrame]:
    """Lidar-only pedestrian detections in the cloud's frame: strict clusters whose SVM confidence
    is at least ``config.threshold``. Position = cluster centroid on the ground plane; covariance
    = diag((width/2)^2 + 0.05^2, (depth/2)^2 + 0.05^2) rotated onto the cluster axes (m^2)."""
    config = config or LidarConfig()
    ground, fine, strict = segment_cloud(cloud, config=config)
    feats = cluster_features(cloud, ground.height, strict, config=config.features)
    conf = classifier.predict(feats) if len(strict) else np.empty(0)
    frame = LidarFrame(cloud=cloud, ground=ground, fine=fine, strict=strict, features=feats, confidence=conf)
    keep = conf >= config.threshold
    cov = _cluster_covariance(strict)
    dets = Detections3D(
        positions=strict.centroids[keep],
        confidence=conf[keep],
        sources=np.full(int(keep.sum()), SOURCE_LIDAR),
        covariances=cov[keep],
        heights=strict.top[keep],
        num_points=strict.num_points[keep],
        frame=cloud.frame,
        t=cloud.t,
    )
    return dets, frame


def _cluster_covariance(clusters: Clusters) -> np.ndarray:
    k = len(clusters)
    if k == 0:
        return np.empty((0, 2, 2))
    c, s = np.cos(clusters.axis), np.sin(clusters.axis)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    diag = np.zeros((k, 2, 2))
    diag[:, 0, 0] = (clusters.width / 2) ** 2 + 0.05**2
    diag[:, 1, 1] = (clusters.depth / 2) ** 2 + 0.05**2
    return rot @ diag @ np.transpose(rot, (0, 2, 1))
