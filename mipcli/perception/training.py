"""Training sets and training of the shipped classifiers (``mip detect --train``).

Labels come from annotated positions: a candidate (lidar cluster or laser segment) is a person
when its centre lies within ``match_radius`` m of an annotated position, and not a person when it
is farther than ``negative_radius`` m from all of them; candidates in between are ambiguous and
left out of training. Frames known to hold nobody (a negatives log) give negatives only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mipcli.perception.classifier import PersonClassifier, SvmConfig, train_classifier, train_forest
from mipcli.perception.laser import LEG_FEATURES, LegConfig, segment_scan
from mipcli.perception.lidar import LidarConfig, cluster_features, feature_names, segment_cloud
from mipcli.perception.types import LaserScan, PointCloud


@dataclass(kw_only=True)
class LabelConfig:
    """How annotated positions label candidates (see the module docstring); distances in m."""

    match_radius: float = 0.3
    negative_radius: float = 0.8


@dataclass
class TrainingSet:
    """Feature rows and boolean labels accumulated over frames; ``kind`` the classifier trained on
    them (``svm`` for the lidar, ``rtrees`` for legs). Each scan is added as every variant
    ``(scale, stride)`` of ``scan_variants``: ranges (and labels) times ``scale``, every
    ``stride``-th beam (see :data:`LEG_SCAN_VARIANTS`)."""

    names: tuple[str, ...]
    kind: str = "svm"
    scan_variants: tuple[tuple[float, int], ...] = ((1.0, 1),)
    rows: list[np.ndarray] = field(default_factory=list)
    labels: list[np.ndarray] = field(default_factory=list)

    def add(self, features: np.ndarray, labels: np.ndarray) -> None:
        if len(features):
            self.rows.append(np.asarray(features, dtype=float))
            self.labels.append(np.asarray(labels, dtype=bool))

    @property
    def features(self) -> np.ndarray:
        return np.concatenate(self.rows) if self.rows else np.empty((0, len(self.names)))

    @property
    def targets(self) -> np.ndarray:
        return np.concatenate(self.labels) if self.labels else np.empty(0, dtype=bool)

    def counts(self) -> tuple[int, int]:
        y = self.targets
        return int(y.sum()), int((~y).sum())

    def train(self, *, config: SvmConfig | None = None, notes: dict | None = None) -> PersonClassifier:
        if self.kind == "rtrees":
            return train_forest(self.features, self.targets, feature_names=self.names, notes=notes)
        return train_classifier(self.features, self.targets, config=config, feature_names=self.names, notes=notes)


def label_candidates(centres: np.ndarray, truth: np.ndarray | None, *, config: LabelConfig) -> np.ndarray:
    """Per candidate centre (k, 2): 1 person, 0 not, -1 ambiguous. ``truth`` None = nobody there."""
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    if truth is None or len(truth) == 0:
        return np.zeros(len(c), dtype=np.int64)
    t = np.asarray(truth, dtype=float).reshape(-1, 2)
    d = np.hypot(c[:, None, 0] - t[None, :, 0], c[:, None, 1] - t[None, :, 1]).min(axis=1)
    return np.where(d <= config.match_radius, 1, np.where(d > config.negative_radius, 0, -1))


# Legs of other people and other lasers: the scene scaled by 0.6, 0.8 and 1.25 (legs 40 % or 20 %
# thinner, or 25 % wider, than the annotated ones, same number of readings) and seen at half the
# angular resolution (half the readings, as from twice the range or a coarser laser). Applied to
# every segment, legs and others alike, so that a variant tells nothing about the class. The 0.6
# copy: the annotated walkers' legs are 0.11-0.19 m wide at the laser's height in positive_1 and
# positive_7, but bare shins or tight trousers are 0.06-0.09 m (positive_2's walker); without it
# the forest trained on the other bags scored most such legs below 0.5 (docs/perception.md).
LEG_SCAN_VARIANTS = ((1.0, 1), (0.8, 1), (1.25, 1), (1.0, 2), (0.6, 1))


def scan_variant(scan: LaserScan, scale: float, stride: int) -> LaserScan:
    """The scan with every range times ``scale`` and only every ``stride``-th beam."""
    return LaserScan(
        ranges=scan.ranges[::stride] * scale, angle_min=scan.angle_min, angle_increment=scan.angle_increment * stride,
        range_min=scan.range_min * scale, range_max=scan.range_max * scale, frame=scan.frame, t=scan.t,
        scan_time=scan.scan_time,
    )


def add_scan_examples(
    dataset: TrainingSet, scan: LaserScan, legs: np.ndarray | None, *, config: LegConfig, labels: LabelConfig
) -> None:
    """Segments of one scan (each of ``dataset.scan_variants``) labelled by annotated leg positions
    (laser frame, (k, 2) m)."""
    for scale, stride in dataset.scan_variants:
        seen = scan if (scale, stride) == (1.0, 1) else scan_variant(scan, scale, stride)
        segs = segment_scan(seen, config=config)
        y = label_candidates(segs.centres, None if legs is None else np.asarray(legs) * scale, config=labels)
        ok = y >= 0
        dataset.add(segs.features[ok], y[ok] == 1)


def add_cloud_examples(
    dataset: TrainingSet, cloud: PointCloud, people: np.ndarray | None, *, config: LidarConfig, labels: LabelConfig
) -> None:
    """Strict clusters of one cloud labelled by people positions (sensor frame, (k, 2) m)."""
    ground, _, strict = segment_cloud(cloud, config=config)
    feats = cluster_features(cloud, ground.height, strict, config=config.features)
    y = label_candidates(strict.centroids[:, :2], people, config=labels)
    ok = y >= 0
    dataset.add(feats[ok], y[ok] == 1)


def leg_training_set() -> TrainingSet:
    return TrainingSet(names=LEG_FEATURES, kind="rtrees", scan_variants=LEG_SCAN_VARIANTS)


def lidar_training_set(config: LidarConfig | None = None) -> TrainingSet:
    return TrainingSet(names=feature_names((config or LidarConfig()).features))


def add_synthetic_examples(
    dataset: TrainingSet, scenes: int, *, config: LidarConfig, labels: LabelConfig, synthetic=None
) -> int:
    """Strict clusters of ``scenes`` ray-cast street scenes (:mod:`mipcli.perception.synthetic`),
    labelled by their people; returns the number of scenes added."""
    from mipcli.perception.synthetic import SyntheticConfig, synthetic_scene

    synthetic = synthetic or SyntheticConfig()
    for k in range(scenes):
        cloud, people = synthetic_scene(synthetic, index=k)
        add_cloud_examples(dataset, cloud, people, config=config, labels=labels)
    return scenes
