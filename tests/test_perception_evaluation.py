"""Scoring rules of the leg benchmark: ignore boxes for people the labels miss, labels lying on the
room, and the thinner-leg copies of the training scans."""

from __future__ import annotations

import numpy as np
import pytest
from _perception_scenes import leg_scan

from mipcli.perception import LegConfig, segment_scan
from mipcli.perception.evaluation import labels_on_structure, match_points
from mipcli.perception.training import LEG_SCAN_VARIANTS, LabelConfig, TrainingSet, add_scan_examples


def test_match_points_ignore_boxes_drop_unmatched_detections_only():
    truth = np.array([(1.0, 0.0)])
    found = np.array([(1.05, 0.0), (2.0, 2.0), (3.0, -1.0)])
    plain = match_points(found, truth, radius=0.15)
    assert (plain.tp, plain.fp, plain.fn) == (1, 2, 0)
    # A box around the unlabelled person at (2, 2): that detection is neither TP nor FP.
    box = np.array([(1.8, 1.8, 2.2, 2.2)])
    c = match_points(found, truth, radius=0.15, ignore=box)
    assert (c.tp, c.fp, c.fn) == (1, 1, 0)
    # A box over the labelled leg does not turn its match into "ignored", nor hide a miss.
    c = match_points(np.array([(1.05, 0.0)]), truth, radius=0.15, ignore=np.array([(0.5, -0.5, 1.5, 0.5)]))
    assert (c.tp, c.fp, c.fn) == (1, 0, 0)
    c = match_points(np.empty((0, 2)), truth, radius=0.15, ignore=box)
    assert (c.tp, c.fp, c.fn) == (0, 0, 1)
    c = match_points(found, None, radius=0.15, ignore=box)
    assert (c.tp, c.fp, c.fn) == (0, 2, 0)


def test_labels_on_the_wall_are_found_and_labels_on_walking_legs_are_not():
    """A wall at x = 4 m in every scan, a leg walking along y = 0.5: a label on the wall is on the
    room; labels on the leg, wherever it went, are not (it stood in each place for one scan)."""
    scans = [leg_scan(legs=[(1.0 + 0.2 * k, 0.5)], leg_radius=0.06, wall_x=4.0) for k in range(12)]
    s0 = scans[0]
    ranges = np.array([np.where(s.valid, s.ranges, np.nan) for s in scans])
    walking = np.array([(1.0 + 0.2 * k - 0.06, 0.5) for k in range(12)])
    on_wall = np.array([(4.0, -0.3), (4.0, 1.0)])
    flags = labels_on_structure(ranges, s0.angle_min, s0.angle_increment, np.vstack([walking, on_wall]))
    assert not flags[:12].any() and flags[12:].all()
    # A label where the laser reads nothing is not on the room either.
    assert not labels_on_structure(ranges, s0.angle_min, s0.angle_increment, np.array([(8.0, 0.0)])).any()
    assert len(labels_on_structure(ranges, s0.angle_min, s0.angle_increment, np.empty((0, 2)))) == 0


def test_training_scans_include_a_copy_with_legs_40_percent_thinner():
    """Every scan enters training as each variant; the 0.6 copy gives legs 0.6 times as wide at 0.6
    times the distance with the same readings (bare shins, tight trousers)."""
    assert (0.6, 1) in LEG_SCAN_VARIANTS
    leg = np.array([(2.5, 0.3)])
    scan = leg_scan(legs=[tuple(leg[0])], leg_radius=0.07, wall_x=6.0)
    widths = {}
    for variant in ((1.0, 1), (0.6, 1)):
        ds = TrainingSet(names=("",) * 12, kind="rtrees", scan_variants=(variant,))
        add_scan_examples(ds, scan, leg + [-0.04, 0], config=LegConfig(), labels=LabelConfig(match_radius=0.15, negative_radius=0.5))
        f, y = ds.features, ds.targets
        assert y.sum() == 1
        widths[variant] = (f[y][0, 3], f[y][0, 0], f[y][0, -1])
    (w1, n1, d1), (w6, n6, d6) = widths[(1.0, 1)], widths[(0.6, 1)]
    assert w6 == pytest.approx(0.6 * w1, rel=0.02) and n6 == n1 and d6 == pytest.approx(0.6 * d1, rel=0.02)

