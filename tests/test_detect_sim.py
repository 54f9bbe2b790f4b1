"""The shipped detectors on the simulator fixture (fixtures/nc_small.mcap, held out from training):
precision and recall at 0.3 m against /sim/pedestrians."""

from __future__ import annotations

from pathlib import Path

import pytest

from mipcli.cli import main
from mipcli.log import open_log
from mipcli.pipeline.detect import evaluate_against_truth

FIXTURE = Path(__file__).resolve().parent.parent / "fixtures" / "nc_small.mcap"


@pytest.fixture(scope="module")
def detected(tmp_path_factory):
    if not FIXTURE.is_file():
        pytest.skip("fixtures/nc_small.mcap is missing")
    out = tmp_path_factory.mktemp("det") / "det.mcap"
    assert main(["detect", str(FIXTURE), "-o", str(out), "--quiet"]) == 0
    return out


def _score(path, sources):
    with open_log(path) as r:
        df = evaluate_against_truth(r, sources=sources, radius=0.3)
    s = df.sum()
    return len(df), s.tp / (s.tp + s.fp), s.tp / (s.tp + s.fn)


def test_lidar_precision_recall_on_the_simulator(detected):
    frames, precision, recall = _score(detected, 1)
    assert frames == 41
    assert precision > 0.95 and recall > 0.85


def test_fused_detections_keep_the_lidar_recall(detected):
    _, precision, recall = _score(detected, 0xFF)
    assert recall > 0.9 and precision > 0.8


@pytest.mark.slow
def test_leg_classifier_retrained_on_a_simulator_log(tmp_path):
    """A short simulator log (labels: /sim/pedestrians) retrains the leg forest for the
    simulator's laser, tested on the held-out fixture. (Recall 0.80: leg_tracker's Euclidean
    clusters join the simulator's touching cylinder legs into one segment more often than the
    sequential split did, 0.93 before #16.)"""
    if not FIXTURE.is_file():
        pytest.skip("fixtures/nc_small.mcap is missing")
    sim = tmp_path / "sim.mcap"
    assert main(["simulate", "NC-DT", "--seed", "2", "--duration", "3", "--sensors", "scan", "-o", str(sim), "--quiet"]) == 0
    model = tmp_path / "legs.npz"
    assert main(["detect", "--train", str(sim), "--sensor", "laser", "-o", str(model), "--quiet"]) == 0
    out = tmp_path / "det.mcap"
    # The fixture is 4 s long: the background's default 1 s warm-up would be a quarter of it; 3
    # scans, as when this figure was set, so that the test measures the classifier.
    assert main(["detect", str(FIXTURE), "-o", str(out), "--laser-model", str(model), "--quiet",
                 "--set", "detect.laser.min_static_time=0"]) == 0
    _, precision, recall = _score(out, 4)
    assert precision > 0.9 and recall > 0.75


def test_same_log_same_detections(detected, tmp_path):
    again = tmp_path / "again.mcap"
    assert main(["detect", str(FIXTURE), "-o", str(again), "--quiet"]) == 0

    def payloads(path):
        with open_log(path) as r:
            return [m.data for m in r.messages(topics=["/mip/detections"])]

    assert payloads(again) == payloads(detected)
