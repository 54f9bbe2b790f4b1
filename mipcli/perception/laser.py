"""2-D laser leg detection (after Arras et al. 2007 and Leigh et al. 2015's leg_tracker): split the
scan into segments, describe each by geometric features, classify legs, pair legs into people.

All in the laser frame on a :class:`~mipcli.perception.types.LaserScan`; vectorised over segments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from mipcli.perception.classifier import PersonClassifier
from mipcli.perception.types import SOURCE_LASER, Detections3D, LaserScan

LEG_FEATURES = (
    "num_points", "std", "mean_abs_deviation", "width", "linearity", "circularity", "radius",
    "boundary_length", "boundary_regularity", "mean_curvature", "mean_angle_difference", "distance",
)


@dataclass(kw_only=True)
class LegConfig:
    """Leg detection and pairing (TOML table ``[detect.laser]``).

    Segments are leg_tracker's clusters: with ``euclidean`` (default), valid readings closer than
    ``jump_distance`` m to one another are one segment (single linkage in the plane: a leg half
    hidden behind another stays one piece, and legs that touch are one segment, as leg_tracker's
    annotations mark them); without, a new segment starts where consecutive readings (in bearing
    order) are more than ``jump_distance`` m apart or an invalid reading lies between them (the
    sequential split of Arras et al.). Segments of fewer than
    ``min_points`` or more than ``max_points`` readings, or wider than ``max_width`` m, are not legs.
    A segment is a leg when the classifier's confidence is at least ``threshold``. Legs whose
    centres are at most ``max_pair_distance`` m apart are paired greedily, closest pair first, into
    a person at the midpoint (confidence = mean of the two); with ``keep_single_legs`` an unpaired
    leg is a person by itself (an occluded partner) with confidence scaled by
    ``single_leg_factor``. ``max_range`` m bounds the readings used.

    Static background (:class:`StaticBackground`, a fixed laser): the last ``history`` scans are
    kept; each saw a segment's place occupied (most of its beams, or a neighbouring beam, read
    within ``static_tolerance`` m of their present range), free (they read farther) or neither
    (no reading, or something closer in front). The segment is static, and no leg, when at least
    ``static_fraction`` of the scans that saw its place saw it occupied, and at least
    ``min_history`` did and enough to span ``min_static_time`` s (``history`` = 0: off):
    furniture and walls stay, walking legs do not -- the time spans more than a stance phase (a
    walking foot rests ~0.6 s). With ``wait_for_background`` a laser gives no legs before it has
    that many scans (1 s): until then furniture cannot be told from legs.
    Someone standing still for most of ``history`` scans (8 s at 7.5 Hz) is static too and left
    to the other sensors; on a moving laser little is static and the classifier decides alone.
    """

    jump_distance: float = 0.13
    min_points: int = 3
    # A leg 0.4 m from the laser spans ~60 readings at 0.35 deg steps: no smaller cap.
    max_points: int = 200
    max_width: float = 0.6
    max_range: float = 15.0
    # Chosen on the pooled leave-one-bag-out folds (best F1; docs/perception.md).
    threshold: float = 0.4
    max_pair_distance: float = 0.8
    keep_single_legs: bool = True
    single_leg_factor: float = 0.8
    euclidean: bool = True
    history: int = 60
    min_history: int = 3
    # 1 s = 8 scans at the leg_tracker lasers' 7.5 Hz, chosen on the pooled held-out folds (F1
    # 0.862 at 3 scans, 0.882 at 5, 0.885 at 8, 0.884 at 10; docs/perception.md); in seconds so
    # that a faster laser also waits out a stance phase.
    min_static_time: float = 1.0
    wait_for_background: bool = True
    static_tolerance: float = 0.1
    static_fraction: float = 0.8


@dataclass(kw_only=True)
class ScanSegments:
    """Segments of one scan: ``points`` (m, 2) the valid readings in bearing order (m),
    ``segment`` (m,) segment index of each reading, -1 where dropped; per segment (k,):
    ``centres`` (k, 2) mean position (m) and ``features`` (k, len(LEG_FEATURES))."""

    points: np.ndarray
    segment: np.ndarray
    centres: np.ndarray
    features: np.ndarray

    def __len__(self) -> int:
        return len(self.centres)


def segment_scan(scan: LaserScan, *, config: LegConfig | None = None) -> ScanSegments:
    """Split a scan into candidate leg segments and compute their features.

    Features per segment of n points p_i (in bearing order), centre c = mean p_i:
    number of points n; std = sqrt(mean |p_i - c|^2); mean absolute deviation = mean |p_i - c|;
    width = |p_n - p_1|; linearity = sum of squared distances to the least-squares line (smallest
    eigenvalue of the scatter matrix); circularity = sum (|p_i - q| - R)^2 for the algebraic
    (Kasa) circle fit with centre q, radius R (R, clipped to 1 m, is also a feature); boundary
    length = sum |p_{i+1} - p_i| and regularity = their standard deviation; mean curvature = mean
    over consecutive triples of 2 |cross(p_i+1 - p_i, p_i+2 - p_i)| / (a b c), the inverse radius
    of the circle through the three (a, b, c its side lengths; 1/m, each clipped to 100); mean
    angle difference = mean of the turning angle between consecutive steps (rad); distance = |c|
    from the laser. These are leg_tracker's (Leigh et al. 2015): shape and size, not the range
    jumps to the surroundings, which describe the room (a leg in front of a far wall or beside
    a closer one) more than the leg.
    """
    config = config or LegConfig()
    r = scan.ranges
    valid = scan.valid & (np.nan_to_num(r, nan=np.inf) <= config.max_range)
    a = scan.angles
    idx = np.flatnonzero(valid)
    pts = np.column_stack([r[idx] * np.cos(a[idx]), r[idx] * np.sin(a[idx])])
    m = len(pts)
    empty = ScanSegments(points=pts, segment=np.full(m, -1), centres=np.empty((0, 2)),
                         features=np.empty((0, len(LEG_FEATURES))))
    if m == 0:
        return empty
    if config.euclidean:
        label = _euclidean_clusters(pts, config.jump_distance)
    else:
        step = np.hypot(*np.diff(pts, axis=0).T) if m > 1 else np.empty(0)
        label = np.cumsum(np.concatenate([[True], (step > config.jump_distance) | (np.diff(idx) > 1)])) - 1
    # Work on the readings sorted by segment, then bearing: each segment one contiguous run.
    order = np.lexsort((np.arange(m), label))
    pts_bearing, pts = pts, pts[order]
    new_seg = np.concatenate([[True], label[order][1:] != label[order][:-1]])
    seg = np.cumsum(new_seg) - 1
    k = int(seg[-1]) + 1
    n = np.bincount(seg, minlength=k)
    first = np.flatnonzero(new_seg)
    last = np.concatenate([first[1:] - 1, [m - 1]])
    width = np.hypot(*(pts[last] - pts[first]).T)
    keep = (n >= config.min_points) & (n <= config.max_points) & (width <= config.max_width)
    remap = np.full(k, -1)
    remap[keep] = np.arange(int(keep.sum()))
    seg = remap[seg]
    used = seg >= 0
    if not used.any():
        empty.segment = np.full(m, -1)
        return empty
    s, p = seg[used], pts[used]
    k = int(keep.sum())
    n = n[keep].astype(float)
    width = width[keep]
    c = np.column_stack([np.bincount(s, p[:, 0], k), np.bincount(s, p[:, 1], k)]) / n[:, None]
    d = p - c[s]
    dist = np.hypot(d[:, 0], d[:, 1])
    std = np.sqrt(np.bincount(s, dist**2, k) / n)
    mad = np.bincount(s, dist, k) / n
    sxx = np.bincount(s, d[:, 0] ** 2, k)
    syy = np.bincount(s, d[:, 1] ** 2, k)
    sxy = np.bincount(s, d[:, 0] * d[:, 1], k)
    linearity = 0.5 * (sxx + syy) - np.sqrt(0.25 * (sxx - syy) ** 2 + sxy**2)
    # Kasa circle fit in centred coordinates: u^2 + v^2 = 2 a u + 2 b v + e.
    u, v = d[:, 0], d[:, 1]
    z = u * u + v * v
    suu, svv, suv = sxx, syy, sxy
    szu, szv, sz = np.bincount(s, z * u, k), np.bincount(s, z * v, k), np.bincount(s, z, k)
    mat = np.zeros((k, 3, 3))
    mat[:, 0, 0], mat[:, 0, 1], mat[:, 1, 0], mat[:, 1, 1] = 2 * suu, 2 * suv, 2 * suv, 2 * svv
    mat[:, 2, 2] = n
    # Centred: sum u = sum v = 0, so the cross terms with e vanish.
    rhs = np.column_stack([szu, szv, sz])
    mat[:, [0, 1, 2], [0, 1, 2]] += 1e-12
    sol = np.linalg.solve(mat, rhs[:, :, None])[:, :, 0]
    qa, qb, e = sol[:, 0], sol[:, 1], sol[:, 2]
    radius = np.sqrt(np.maximum(e + qa**2 + qb**2, 0.0))
    rd = np.hypot(u - qa[s], v - qb[s]) - radius[s]
    circularity = np.bincount(s, rd**2, k)
    radius = np.minimum(radius, 1.0)
    # Steps and turning angles inside segments.
    same = s[1:] == s[:-1]
    st = np.diff(p, axis=0)
    step_len = np.hypot(st[:, 0], st[:, 1])
    seg_step = s[1:][same]
    n_steps = np.maximum(np.bincount(seg_step, minlength=k), 1)
    blen = np.bincount(seg_step, step_len[same], k)
    bmean = blen / n_steps
    breg = np.sqrt(np.maximum(np.bincount(seg_step, step_len[same] ** 2, k) / n_steps - bmean**2, 0.0))
    heading = np.arctan2(st[:, 1], st[:, 0])
    turn_ok = same[1:] & same[:-1]
    turn = np.abs(np.angle(np.exp(1j * (heading[1:] - heading[:-1]))))[turn_ok]
    seg_turn = s[2:][turn_ok]
    mean_turn = np.bincount(seg_turn, turn, k) / np.maximum(np.bincount(seg_turn, minlength=k), 1)
    # Curvature of consecutive triples (p_i, p_i+1, p_i+2) inside one segment.
    a_len, b_len = step_len[:-1], step_len[1:]
    chord = p[2:] - p[:-2]
    c_len = np.hypot(chord[:, 0], chord[:, 1])
    cross = np.abs(st[:-1, 0] * chord[:, 1] - st[:-1, 1] * chord[:, 0])
    kappa = np.minimum(2 * cross / np.maximum(a_len * b_len * c_len, 1e-12), 100.0)[turn_ok]
    mean_curv = np.bincount(seg_turn, kappa, k) / np.maximum(np.bincount(seg_turn, minlength=k), 1)
    distance = np.hypot(c[:, 0], c[:, 1])
    feats = np.column_stack([n, std, mad, width, linearity, circularity, radius, blen, breg, mean_curv, mean_turn, distance])
    full_seg = np.full(m, -1)
    full_seg[order[used]] = s
    return ScanSegments(points=pts_bearing, segment=full_seg, centres=c, features=feats)


def _euclidean_clusters(pts: np.ndarray, distance: float) -> np.ndarray:
    """Single-linkage clusters of 2-D points (label per point): points closer than ``distance``
    m are in one cluster. Labels in the order of each cluster's first point."""
    pairs = cKDTree(pts).query_pairs(distance, output_type="ndarray")
    m = len(pts)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
    _, label = connected_components(graph, directed=False)
    return label


@dataclass(kw_only=True)
class Legs:
    """Classified legs of one scan: ``centres`` (k, 2) m and ``confidence`` (k,)."""

    centres: np.ndarray
    confidence: np.ndarray


class StaticBackground:
    """What a fixed laser keeps seeing (see :class:`LegConfig`): feed every scan of one laser, in
    time order, to :meth:`static`."""

    def __init__(self, config: LegConfig | None = None):
        self.config = config or LegConfig()
        self._ranges: list[np.ndarray] = []
        self._stamps: list[float] = []

    def required_scans(self, scan: LaserScan) -> int:
        """Scans that must have seen a place before it can be static: ``min_history``, or more
        to span ``min_static_time`` s at the laser's period (its ``scan_time``, else the median
        step of the remembered stamps; unknown: ``min_history``)."""
        cfg = self.config
        period = scan.scan_time if scan.scan_time > 0 else 0.0
        if period <= 0 and len(self._stamps) >= 2:
            steps = np.diff(self._stamps)
            steps = steps[steps > 0]
            period = float(np.median(steps)) if len(steps) else 0.0
        if cfg.min_static_time <= 0 or period <= 0:
            return cfg.min_history
        return max(cfg.min_history, int(np.ceil(cfg.min_static_time / period - 1e-6)))

    def static(self, scan: LaserScan, segs: ScanSegments) -> np.ndarray:
        """Per segment of ``segs`` (from ``scan``): True when static; then remembers the scan."""
        cfg = self.config
        r = np.where(scan.valid, scan.ranges, np.nan).astype(float)
        out = np.zeros(len(segs), dtype=bool)
        past = [h for h in self._ranges if len(h) == len(r)]
        need = self.required_scans(scan)
        if cfg.history > 0 and len(past) < need and cfg.wait_for_background:
            out[:] = True
        elif cfg.history > 0 and past and len(segs):
            beams = np.flatnonzero(scan.valid & (np.nan_to_num(scan.ranges, nan=np.inf) <= cfg.max_range))
            used = segs.segment >= 0
            b, sid = beams[used], segs.segment[used]
            k = len(segs)
            n = np.bincount(sid, minlength=k)
            hist = np.array(past)
            # Per earlier scan and reading: "occupied" when the same beam or a neighbour read
            # within the tolerance (range noise and mixed readings at an object's edge move it by
            # a beam), "free" when the beam saw past the spot, unknown when it read nothing or
            # something closer (dark surfaces drop readings; passers-by occlude).
            occ = np.zeros((len(hist), len(b)), dtype=bool)
            with np.errstate(invalid="ignore"):
                for shift in (-1, 0, 1):
                    nb = np.clip(b + shift, 0, len(r) - 1)
                    occ |= np.abs(hist[:, nb] - r[b][None, :]) < cfg.static_tolerance
                free = ~occ & (hist[:, b] > r[b][None, :] + cfg.static_tolerance)
            n_occ = np.stack([np.bincount(sid, row, k) for row in occ])
            n_free = np.stack([np.bincount(sid, row, k) for row in free])
            # A scan saw the segment's place occupied or free by the majority of its readings.
            seen_occ = (n_occ >= n_free) & (n_occ > 0)
            seen = seen_occ | (n_free > n_occ)
            n_seen = seen.sum(axis=0)
            out = (n_seen >= need) & (seen_occ.sum(axis=0) >= cfg.static_fraction * np.maximum(n_seen, 1))
        if cfg.history > 0:
            self._ranges = (self._ranges + [r])[-cfg.history:]
            self._stamps = (self._stamps + [float(scan.t)])[-cfg.history:]
        return out


def detect_legs(
    scan: LaserScan, classifier: PersonClassifier, *, config: LegConfig | None = None,
    background: StaticBackground | None = None,
) -> Legs:
    """Segments whose leg confidence reaches ``config.threshold`` and, with a ``background`` (the
    same laser's earlier scans), that are not static."""
    config = config or LegConfig()
    segs = segment_scan(scan, config=config)
    conf = classifier.predict(segs.features) if len(segs) else np.empty(0)
    keep = conf >= config.threshold
    if background is not None:
        keep &= ~background.static(scan, segs)
    return Legs(centres=segs.centres[keep], confidence=conf[keep])


def pair_legs(legs: Legs, *, config: LegConfig | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """People from legs: returns ``(positions (p, 2), confidence (p,), n_legs (p,))``.

    Greedy matching, closest pair first, of legs at most ``max_pair_distance`` apart; each pair is a
    person at the midpoint with the mean confidence; unpaired legs follow ``keep_single_legs``.
    """
    config = config or LegConfig()
    c, q = legs.centres, legs.confidence
    k = len(c)
    if k == 0:
        return np.empty((0, 2)), np.empty(0), np.empty(0, dtype=np.int64)
    d = np.hypot(c[:, None, 0] - c[None, :, 0], c[:, None, 1] - c[None, :, 1])
    i, j = np.triu_indices(k, 1)
    ok = d[i, j] <= config.max_pair_distance
    i, j = i[ok], j[ok]
    order = np.lexsort((j, i, d[i, j]))
    used = np.zeros(k, dtype=bool)
    pos, conf, nl = [], [], []
    for a, b in zip(i[order], j[order]):
        if used[a] or used[b]:
            continue
        used[a] = used[b] = True
        pos.append(0.5 * (c[a] + c[b]))
        conf.append(0.5 * (q[a] + q[b]))
        nl.append(2)
    if config.keep_single_legs:
        for a in np.flatnonzero(~used):
            pos.append(c[a])
            conf.append(q[a] * config.single_leg_factor)
            nl.append(1)
    if not pos:
        return np.empty((0, 2)), np.empty(0), np.empty(0, dtype=np.int64)
    return np.array(pos), np.array(conf), np.array(nl, dtype=np.int64)


def detect_laser_people(
    scan: LaserScan, classifier: PersonClassifier, *, config: LegConfig | None = None,
    background: StaticBackground | None = None,
) -> Detections3D:
    """People from one scan in the laser frame (z = 0, the scan plane). Covariance: (0.1 m)^2 per
    axis for a pair, (0.2 m)^2 for a single leg (the person's centre is up to a stride away)."""
    config = config or LegConfig()
    legs = detect_legs(scan, classifier, config=config, background=background)
    pos, conf, nl = pair_legs(legs, config=config)
    keep = conf >= config.threshold * (config.single_leg_factor if config.keep_single_legs else 1.0)
    pos, conf, nl = pos[keep], conf[keep], nl[keep]
    sigma = np.where(nl == 2, 0.1, 0.2)
    cov = np.zeros((len(pos), 2, 2))
    cov[:, 0, 0] = cov[:, 1, 1] = sigma**2
    return Detections3D(
        positions=np.column_stack([pos, np.zeros(len(pos))]) if len(pos) else np.empty((0, 3)),
        confidence=conf, sources=np.full(len(pos), SOURCE_LASER), covariances=cov,
        num_points=nl, frame=scan.frame, t=scan.t,
    )
