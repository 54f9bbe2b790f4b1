"""2-D laser legs: segmentation, geometric features, classification, pairing; the real leg_tracker
bags (shared data) for precision and recall of the shipped classifier."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _perception_scenes import leg_scan

from mipcli.perception import (
    LaserScan, LegConfig, PersonClassifier, detect_laser_people, detect_legs, pair_legs, segment_scan, train_classifier,
)
from mipcli.perception.detector import DetectConfig, load_leg_classifier
from mipcli.perception.evaluation import MatchCounts, match_points
from mipcli.perception.laser import LEG_FEATURES, Legs, StaticBackground

LEGS = np.array([(2.0, 0.15), (2.0, -0.15), (3.5, 1.2), (3.6, 1.45)])


def test_segments_have_leg_geometry():
    scan = leg_scan()
    segs = segment_scan(scan)
    f = dict(zip(LEG_FEATURES, segs.features.T))
    d = np.hypot(segs.centres[:, None, 0] - LEGS[None, :, 0], segs.centres[:, None, 1] - LEGS[None, :, 1])
    leg_rows = d.min(axis=1) < 0.1
    assert leg_rows.sum() == 4
    # A leg's fitted circle has the leg's radius and its readings bend with 1 / radius.
    assert np.allclose(f["radius"][leg_rows], 0.06, atol=0.015)
    assert np.all(f["circularity"][leg_rows] < 1e-4)
    assert np.allclose(f["mean_curvature"][leg_rows], 1 / 0.06, rtol=0.35)
    assert np.all(f["mean_curvature"][~leg_rows] < 5)
    # Wall segments are straight: linearity ~ 0 yet no small radius, or wider than a leg (dropped).
    assert np.all(f["width"] <= LegConfig().max_width)


def test_nan_and_out_of_range_readings_split_segments_and_are_ignored():
    scan = leg_scan(nan_every=7)
    segs = segment_scan(scan)
    assert np.isfinite(segs.features).all()
    assert len(segs.points) == int(scan.valid.sum())
    empty = LaserScan(ranges=np.full(100, np.nan), angle_min=0.0, angle_increment=0.01)
    assert len(segment_scan(empty)) == 0


def test_pairing_makes_people_at_midpoints():
    legs = Legs(centres=LEGS, confidence=np.array([0.9, 0.8, 0.7, 0.9]))
    pos, conf, n = pair_legs(legs)
    order = np.argsort(pos[:, 0])
    assert np.allclose(pos[order], [(2.0, 0.0), (3.55, 1.325)])
    assert np.allclose(conf[order], [0.85, 0.8]) and np.all(n == 2)
    lone = Legs(centres=np.array([(1.0, 1.0)]), confidence=np.array([0.9]))
    pos, conf, n = pair_legs(lone)
    assert np.allclose(pos, [(1.0, 1.0)]) and conf[0] == pytest.approx(0.72) and n[0] == 1
    pos, _, _ = pair_legs(lone, config=LegConfig(keep_single_legs=False))
    assert len(pos) == 0


def _synthetic_leg_classifier():
    rows, labels = [], []
    rng = np.random.default_rng(0)
    for k in range(30):
        legs = [(rng.uniform(1.5, 4), rng.uniform(-2, 2))]
        legs.append((legs[0][0] + 0.05, legs[0][1] + 0.3))
        scan = leg_scan(legs=legs, leg_radius=rng.uniform(0.05, 0.08), wall_x=rng.uniform(5, 7))
        segs = segment_scan(scan)
        d = np.hypot(segs.centres[:, None, 0] - np.array(legs)[None, :, 0], segs.centres[:, None, 1] - np.array(legs)[None, :, 1]).min(axis=1)
        rows.append(segs.features)
        labels.append(d < 0.1)
    return train_classifier(np.vstack(rows), np.concatenate(labels), feature_names=LEG_FEATURES)


def test_classifier_on_synthetic_legs_detects_both_people():
    clf = _synthetic_leg_classifier()
    legs = detect_legs(leg_scan(), clf)
    c = match_points(legs.centres, LEGS, radius=0.15)
    assert c.tp == 4 and c.fp == 0
    people = detect_laser_people(leg_scan(), clf)
    assert len(people) == 2 and np.all(people.sources == 4)
    assert np.allclose(np.sort(people.positions[:, 0]), [2.0, 3.55], atol=0.05)


def test_static_background_drops_what_stays_and_keeps_walking_legs():
    """A fixed laser: a chair leg at (2.5, -1) stays while a leg walks along y = 0.5; once the
    history holds min_history scans, the chair leg is static and the walking leg is not."""
    cfg = LegConfig()
    bg = StaticBackground(cfg)
    flags = []
    for k in range(12):
        legs = [(1.5 + 0.15 * k, 0.5), (2.5, -1.0)]
        scan = leg_scan(legs=legs, leg_radius=0.06, wall_x=6.0)
        segs = segment_scan(scan, config=cfg)
        static = bg.static(scan, segs)
        d = np.hypot(segs.centres[:, None, 0] - np.array(legs)[None, :, 0], segs.centres[:, None, 1] - np.array(legs)[None, :, 1])
        flags.append((static[d[:, 0].argmin()], static[d[:, 1].argmin()]))
    walking, chair = np.array(flags).T
    # Before min_history scans everything waits (counts as static); then only the chair is.
    wait = cfg.min_history
    assert walking[:wait].all() and chair[:wait].all()
    assert not walking[wait:].any() and chair[wait + 1:].all()
    assert not StaticBackground(LegConfig(wait_for_background=False)).static(scan, segs).any()
    # Off with history = 0.
    off = StaticBackground(LegConfig(history=0))
    scan = leg_scan()
    for _ in range(10):
        assert not off.static(scan, segment_scan(scan)).any()


def _bag(path):
    from mipcli.log import open_log
    from mipcli.log.codecs.perception import scan_from_msg

    frames, legs = [], None
    with open_log(path) as reader:
        for m in reader.messages(topics=["/leg_cluster_positions", "/training_scan"]):
            msg = m.decode()
            if m.topic == "/leg_cluster_positions":
                legs = np.array([(p.position.x, p.position.y) for p in msg.poses]).reshape(-1, 2)
            else:
                frames.append((scan_from_msg(msg), legs))
    return frames


def _forest_trained_on(bags, tmp_path, *positives):
    """``mip detect --train`` on the given positive bags + the negatives bag (a leave-one-out fold)."""
    from mipcli.cli import main

    model = tmp_path / "legs.npz"
    train = [a for k in positives for a in ("--train", str(bags / f"leg_tracker_positive_{k}_extracted.bag"))]
    assert main(["detect", *train, "--negatives", str(bags / "leg_tracker_negative_2.bag"), "--sensor", "laser",
                 "-o", str(model), "--quiet"]) == 0
    return PersonClassifier.load(model)


@pytest.mark.shared_data
def test_leg_forest_trained_on_the_right_laser_finds_legs_on_the_rear_laser(shared_data, tmp_path):
    """Leave the rear laser's bag out: ``mip detect --train`` on positive_1 + positive_2 + the
    negatives bag, then positive_7 (another laser, a week later) with the static background.
    Individual legs at 0.15 m (docs/perception.md has every fold)."""
    bags = shared_data / "robot_bags"
    clf = _forest_trained_on(bags, tmp_path, 1, 2)
    frames = _bag(bags / "leg_tracker_positive_7_extracted.bag")
    bg, counts = StaticBackground(LegConfig()), MatchCounts()
    for scan, truth in frames:
        counts += match_points(detect_legs(scan, clf, background=bg).centres, truth, radius=0.15)
    assert counts.tp + counts.fn == 385
    assert counts.precision > 0.9 and counts.recall > 0.75 and counts.fp / len(frames) < 0.1


@pytest.mark.shared_data
def test_shipped_leg_forest_on_the_annotated_bags(shared_data):
    """The shipped forest saw these bags (in-sample, a check that the shipped file is the one
    docs/perception.md describes, not a generalisation figure)."""
    clf = load_leg_classifier(DetectConfig())
    assert clf.kind == "rtrees" and clf.feature_names == LEG_FEATURES
    for k in (1, 2, 7):
        bg, counts = StaticBackground(LegConfig()), MatchCounts()
        for scan, truth in _bag(shared_data / "robot_bags" / f"leg_tracker_positive_{k}_extracted.bag"):
            counts += match_points(detect_legs(scan, clf, background=bg).centres, truth, radius=0.15)
        assert counts.recall > 0.7 and counts.precision > 0.7


@pytest.mark.shared_data
def test_leg_forest_trained_without_positive_2_finds_its_thin_legs(shared_data, tmp_path):
    """The positive_2 fold (the walker with 0.04-0.08 m legs): trained on positive_1 + the rear
    laser + negatives, default threshold, static background. Recall as annotated; precision and
    false legs per scan with the annotations on the wall dropped and the people the annotations
    miss (tests/data/leg_annotation_gaps.csv) ignored."""
    import pandas as pd

    from mipcli.perception.evaluation import labels_on_structure

    bags = shared_data / "robot_bags"
    clf = _forest_trained_on(bags, tmp_path, 1, 7)
    frames = _bag(bags / "leg_tracker_positive_2_extracted.bag")
    s0 = frames[0][0]
    ranges = np.array([np.where(s.valid, s.ranges, np.nan) for s, _ in frames])
    gaps = pd.read_csv(Path(__file__).parent / "data" / "leg_annotation_gaps.csv", comment="#")
    gaps = gaps[gaps.bag == 2]
    bg, raw, fixed = StaticBackground(LegConfig()), MatchCounts(), MatchCounts()
    for i, (scan, truth) in enumerate(frames):
        found = detect_legs(scan, clf, background=bg).centres
        raw += match_points(found, truth, radius=0.15)
        kept = truth[~labels_on_structure(ranges, s0.angle_min, s0.angle_increment, truth)]
        boxes = gaps[(gaps.first_scan <= i) & (gaps.last_scan >= i)][["x_min", "y_min", "x_max", "y_max"]].to_numpy(float)
        fixed += match_points(found, kept, radius=0.15, ignore=boxes)
    assert raw.tp + raw.fn == 116 and fixed.tp + fixed.fn == 113
    assert raw.recall >= 0.7
    assert fixed.precision >= 0.8 and fixed.recall >= 0.7 and fixed.fp / len(frames) <= 0.3


def test_a_planted_foot_is_not_static_but_a_chair_is():
    """Nothing returns behind either (beyond the laser's range), so their places are never seen
    free: a foot planted for 5 scans (a stance phase at 7.5 Hz) before the next step is not static
    with the default min_static_time (1 s = 8 scans at 7.5 Hz) but was with 3 scans; a chair there
    all along is static once the warm-up is over."""
    def scan_at(k):
        foot = (2.0 + 0.5 * (k // 5), 0.6)  # steps every 5 scans
        scan = leg_scan(legs=[foot, (2.5, -1.0)], leg_radius=0.06, wall_x=40.0)
        scan.ranges[scan.ranges > 7.0] = np.nan  # no return from the room behind
        scan.scan_time = 1 / 7.5
        return scan, foot

    def flags(config):
        bg, out = StaticBackground(config), []
        for k in range(20):
            scan, foot = scan_at(k)
            segs = segment_scan(scan, config=config)
            static = bg.static(scan, segs)
            d = np.hypot(segs.centres[:, None, 0] - np.array([foot[0], 2.5])[None, :],
                         segs.centres[:, None, 1] - np.array([foot[1], -1.0])[None, :])
            out.append((static[d[:, 0].argmin()], static[d[:, 1].argmin()]))
        return np.array(out).T

    cfg = LegConfig()
    assert StaticBackground(cfg).required_scans(scan_at(0)[0]) == 8
    foot, chair = flags(cfg)
    assert not foot[8:].any() and chair[8:].all()
    foot3, chair3 = flags(LegConfig(min_static_time=0.0))
    # With 3, each stance's 4th and 5th scans are static (after the warm-up).
    assert foot3[[8, 9, 13, 14, 18, 19]].all() and not foot3[[5, 6, 7, 10, 11, 12]].any()


def test_required_scans_follow_the_laser_period():
    """min_static_time in scans: from scan_time, else from the stamps, else min_history alone."""
    cfg = LegConfig()  # 1 s, at least 3 scans
    bg = StaticBackground(cfg)
    scan = leg_scan()
    assert bg.required_scans(scan) == 3  # no period known yet
    for rate in (7.5, 10.0, 40.0):
        scan.scan_time = 1 / rate
        assert bg.required_scans(scan) == int(np.ceil(rate))
    scan.scan_time = 0.0
    for k in range(5):  # stamps 0.05 s apart: 20 Hz
        s = leg_scan()
        s.t = 10.0 + 0.05 * k
        bg.static(s, segment_scan(s))
    assert bg.required_scans(scan) == 20
    assert StaticBackground(LegConfig(min_static_time=0.0)).required_scans(scan) == 3
