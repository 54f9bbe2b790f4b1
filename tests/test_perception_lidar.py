"""Lidar detector pieces on small synthetic scenes: ground fit, static structure, DP-means, features,
the SVM detector."""

from __future__ import annotations

import numpy as np
import pytest
from _perception_scenes import SENSOR_HEIGHT, lidar_scene

from mipcli.perception import (
    ClusterConfig,
    LidarConfig,
    PointCloud,
    cluster_features,
    detect_lidar,
    dp_means,
    fit_ground,
    segment_cloud,
    train_classifier,
)
from mipcli.perception.lidar import GroundConfig, feature_names, static_structure_mask

PEOPLE = np.array([(4.0, 1.0), (6.0, -2.0), (3.0, -4.0), (-5.0, 3.0)])


def test_ground_plane_is_recovered_even_tilted():
    for tilt in (0.0, np.radians(5)):
        cloud = lidar_scene(1, tilt=tilt)
        g = fit_ground(cloud.xyz)
        a, b, c = g.plane
        # Tilting about x by +tilt makes z rise with y by tan(tilt) (z = y tan + c / cos).
        assert a == pytest.approx(0.0, abs=0.01)
        assert b == pytest.approx(np.tan(tilt), abs=0.01)
        assert c == pytest.approx(-SENSOR_HEIGHT / np.cos(tilt), abs=0.03)
        # The ground disc (the first 6000 points) is ground; people's heads are not.
        assert g.ground[:6000].mean() > 0.98
        assert g.height[6000:6100].max() > 1.0


def test_ground_without_candidates_is_flat_fallback():
    g = fit_ground(np.array([[0.0, 0, 0], [1, 0, 0]]), config=GroundConfig())
    assert not g.ground.any()


def test_walls_poles_are_static_people_are_not():
    cloud = lidar_scene(2)
    g = fit_ground(cloud.xyz)
    rest = ~g.ground
    static, comp = static_structure_mask(cloud.xyz[rest, :2], g.height[rest])
    xy = cloud.xyz[rest, :2]
    on_wall = np.abs(xy[:, 1] - 7.0) < 0.1
    on_pole = np.hypot(xy[:, 0] - 8, xy[:, 1] - 4) < 0.2
    near_people = np.hypot(xy[:, None, 0] - PEOPLE[None, :, 0], xy[:, None, 1] - PEOPLE[None, :, 1]).min(axis=1) < 0.4
    assert static[on_wall].mean() > 0.99
    assert static[on_pole].all()
    assert not static[near_people].any()
    assert (comp[near_people] >= 0).all()


def test_dp_means_splits_large_clusters_and_is_order_independent():
    rng = np.random.default_rng(0)
    a = rng.normal((0, 0), 0.08, (40, 2))
    b = rng.normal((1.0, 0), 0.08, (40, 2))
    xy = np.vstack([a, b])
    w = np.ones(len(xy))
    one = dp_means(a, w[:40], radius=0.4)
    assert np.unique(one).size == 1
    lab = dp_means(xy, w, radius=0.4)
    assert np.unique(lab).size == 2
    assert np.unique(lab[:40]).size == 1 and np.unique(lab[40:]).size == 1
    perm = rng.permutation(len(xy))
    lab_p = dp_means(xy[perm], w[perm], radius=0.4)
    # Same partition, whatever the order (labels may be renamed).
    same = lab[perm][:, None] == lab[perm][None, :]
    assert np.array_equal(same, lab_p[:, None] == lab_p[None, :])


def test_dp_means_groups_never_mix():
    xy = np.array([[0.0, 0], [0.1, 0], [0.05, 0.05]])
    lab = dp_means(xy, np.ones(3), radius=1.0, groups=np.array([0, 1, 0]))
    assert lab[0] == lab[2] != lab[1]


def test_fine_and_strict_clusters_find_each_person():
    cloud = lidar_scene(3)
    ground, fine, strict = segment_cloud(cloud)
    for clusters in (fine, strict):
        d = np.hypot(clusters.centroids[:, None, 0] - PEOPLE[None, :, 0], clusters.centroids[:, None, 1] - PEOPLE[None, :, 1])
        assert (d.min(axis=0) < 0.15).all()
    # Strict keeps person-shaped clusters only: the 0.6 m cube is too low.
    assert len(strict) == len(PEOPLE)
    assert np.all((strict.top > 1.5) & (strict.top < 2.0))
    # The cluster's z is the ground below it.
    assert np.allclose(strict.centroids[:, 2], -SENSOR_HEIGHT, atol=0.05)
    # Fine clusters also keep the cube (association may still want it) but never the wall.
    assert len(fine) >= len(PEOPLE) + 1


def test_small_clusters_merge_into_neighbours():
    rng = np.random.default_rng(4)
    body = rng.normal((5.0, 0.0), 0.1, (200, 2))
    stray = np.array([[5.0, 0.48], [5.02, 0.5]])  # 2 points just outside the radius
    xy = np.vstack([body, stray])
    xyz = np.column_stack([xy, np.full(len(xy), 1.0)])
    from mipcli.perception.lidar import cluster_points

    cfg = ClusterConfig(radius=0.35, merge_distance=0.6, min_points=3)
    clusters = cluster_points(xyz, np.full(len(xy), 1.0), np.zeros(len(xy), dtype=np.int64), config=cfg)
    assert len(clusters) == 1 and clusters.num_points[0] == len(xy)
    cfg_no = ClusterConfig(radius=0.35, merge_distance=0.1, min_points=3)
    clusters = cluster_points(xyz, np.full(len(xy), 1.0), np.zeros(len(xy), dtype=np.int64), config=cfg_no)
    # Without merging, the 2-point cluster is dropped as too small, never merged.
    assert len(clusters) == 1 and clusters.num_points[0] == 200


def test_slice_features_measure_contour_width():
    cloud = lidar_scene(5, people=((5.0, 0.0),), wall_y=None, pole=None, box=None)
    ground, _, strict = segment_cloud(cloud)
    f = cluster_features(cloud, ground.height, strict)
    names = feature_names()
    assert f.shape == (1, len(names))
    row = dict(zip(names, f[0]))
    # Legs slice (0.25-0.5 m): two 0.14 m legs 0.2 m apart -> width ~0.34 m; torso slice wider.
    assert row["slice1_width"] == pytest.approx(0.34, abs=0.06)
    assert row["slice4_width"] > row["slice1_width"]
    assert row["intensity_mean"] == pytest.approx(40 / 255, abs=0.02)
    assert sum(row[f"slice{s}_fraction"] for s in range(8)) == pytest.approx(1.0, abs=0.02)


def _trained_classifier():
    feats, labels = [], []
    cfg = LidarConfig()
    for seed in range(6):
        cloud = lidar_scene(10 + seed, people=((4.0 + seed * 0.3, 1.0), (6.0, -2.0 - seed * 0.2)), box=(-4.0, -4.0 + seed * 0.1))
        ground, _, strict = segment_cloud(cloud, config=cfg)
        # Also learn low boxes as negatives by making the strict setting keep them here.
        cfg_all = LidarConfig(strict=ClusterConfig(radius=0.4, merge_distance=0.4, min_points=8, strict=True, min_height=0.3))
        ground, _, strict = segment_cloud(cloud, config=cfg_all)
        f = cluster_features(cloud, ground.height, strict)
        is_person = strict.top > 1.2
        feats.append(f)
        labels.append(is_person)
    return train_classifier(np.vstack(feats), np.concatenate(labels), feature_names=feature_names())


def test_detector_finds_people_with_confidence_and_covariance():
    clf = _trained_classifier()
    cloud = lidar_scene(99)
    dets, frame = detect_lidar(cloud, clf)
    d = np.hypot(dets.positions[:, None, 0] - PEOPLE[None, :, 0], dets.positions[:, None, 1] - PEOPLE[None, :, 1])
    assert len(dets) == len(PEOPLE)
    assert (d.min(axis=0) < 0.15).all()
    assert np.all(dets.confidence > 0.5) and np.all(dets.sources == 1)
    assert np.all(np.linalg.eigvalsh(dets.covariances) > 0)


def test_detector_is_deterministic_and_tolerates_nan_points():
    clf = _trained_classifier()
    cloud = lidar_scene(7)
    xyz = cloud.xyz.copy()
    xyz[::50] = np.nan
    bad = PointCloud(xyz=xyz, intensity=cloud.intensity, frame="lidar")
    a, _ = detect_lidar(bad, clf)
    b, _ = detect_lidar(bad, clf)
    assert np.array_equal(a.positions, b.positions) and len(a) == len(PEOPLE)


def test_empty_cloud_gives_no_detections():
    clf = _trained_classifier()
    dets, frame = detect_lidar(PointCloud(xyz=np.empty((0, 3))), clf)
    assert len(dets) == 0


def test_static_map_removes_mapped_structure_before_clustering():
    from mipcli.geometry import StaticMap
    from mipcli.perception.detector import DetectConfig, PedestrianDetector

    # A low 0.6 m cube is a strict-cluster candidate only when its height test passes: make the
    # strict setting accept low clusters, then let the map (a square over the cube) remove it.
    cloud = lidar_scene(8, wall_y=None, pole=None)
    cfg = DetectConfig()
    cfg.lidar.strict.min_height = 0.3
    det = PedestrianDetector(cfg, lidar_classifier=_trained_classifier())
    to_world = np.eye(4)
    to_world[2, 3] = SENSOR_HEIGHT  # world z = 0 on the ground
    box = np.array([[-4.4, -4.4], [-3.6, -4.4], [-3.6, -3.6], [-4.4, -3.6]])
    smap = StaticMap.from_polygons([box], bounds=(-20, -20, 20, 20), resolution=0.1)
    without = det.detect(t=0.0, frame="map", cloud=cloud, cloud_to_ref=to_world)
    with_map = det.detect(t=0.0, frame="map", cloud=cloud, cloud_to_ref=to_world, static_map=smap)
    near_box = lambda c: (np.hypot(c[:, 0] + 4, c[:, 1] + 4) < 0.5).any()  # noqa: E731
    assert near_box(without.lidar_frame.strict.centroids)
    assert not near_box(with_map.lidar_frame.strict.centroids)
    # People are untouched.
    assert len(with_map.lidar_frame.strict) == len(PEOPLE)


def _hedge_in_pieces(rng, *, pieces=6, length=1.1, gap=0.15, x=-4.0, height=1.3):
    """A hedge line along y at x = ``x``: ``pieces`` pieces ``length`` m long, ``gap`` m apart
    (foliage returns with holes), 1.3 m high, 0.2 m thick; z above the ground."""
    pts = []
    for k in range(pieces):
        y0 = -3.0 + k * (length + gap)
        n = 220
        pts.append(np.column_stack([x + rng.uniform(0, 0.2, n), rng.uniform(y0, y0 + length, n), rng.uniform(0.2, height, n)]))
    return np.concatenate(pts)


def test_a_hedge_in_pieces_is_structure_when_its_gaps_are_bridged():
    """Six 1.1 m pieces with 0.15 m holes: no piece is longer than the wall or group limits, the
    bridged line (7.4 m) is; a person 1 m in front of it stays."""
    from _perception_scenes import person_points

    from mipcli.perception.lidar import StaticConfig

    rng = np.random.default_rng(7)
    hedge = _hedge_in_pieces(rng)
    person = person_points(rng, (-2.6, 0.5))
    xy = np.vstack([hedge, person])[:, :2]
    h = np.vstack([hedge, person])[:, 2]
    is_person = np.arange(len(xy)) >= len(hedge)
    static_off, _ = static_structure_mask(xy, h, config=StaticConfig(bridge_gap=0.0))
    static_on, comp = static_structure_mask(xy, h, config=StaticConfig())
    assert not static_off[~is_person].all()  # pieces survive without the bridge
    assert static_on[~is_person].all()
    assert not static_on[is_person].any() and (comp[is_person] >= 0).all()
    # Holes wider than the bridge keep the pieces apart.
    wide = _hedge_in_pieces(rng, gap=0.6)
    static_wide, _ = static_structure_mask(wide[:, :2], wide[:, 2], config=StaticConfig())
    assert not static_wide.all()


def test_strict_clusters_must_stand_on_the_ground():
    """A person-sized blob floating 1.4-1.65 m above the ground (a roof edge, a tree crown) is no
    strict cluster; a person (lowest points at the feet) is; max_bottom = inf keeps both."""
    from _perception_scenes import person_points

    from mipcli.perception.lidar import StrictClusterConfig

    rng = np.random.default_rng(8)
    g = rng.uniform(-10, 10, (4000, 2))
    ground = np.column_stack([g, rng.normal(0, 0.01, len(g))])
    person = person_points(rng, (4.0, 1.0))
    blob = np.column_stack([rng.normal(-3.0, 0.12, 150), rng.normal(3.0, 0.12, 150), rng.uniform(1.4, 1.65, 150)])
    xyz = np.vstack([ground, person, blob]) - [0, 0, SENSOR_HEIGHT]
    cloud = PointCloud(xyz=xyz, intensity=np.full(len(xyz), 30.0), frame="lidar", t=0.0)
    _, _, strict = segment_cloud(cloud)
    assert len(strict) == 1 and np.hypot(*(strict.centroids[0, :2] - (4.0, 1.0))) < 0.15
    assert strict.bottom[0] < 0.2
    _, _, loose = segment_cloud(cloud, config=LidarConfig(strict=StrictClusterConfig(max_bottom=float("inf"))))
    assert len(loose) >= 2 and (loose.bottom > 1.3).sum() == len(loose) - 1
