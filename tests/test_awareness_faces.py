"""Head orientation from OpenCV's face cascades on real images, image decoding, bad input."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mipcli.awareness import HeadOrientationEstimator
from mipcli.awareness.evaluation import head_class_accuracy, head_class_confusion
from mipcli.awareness.faces import to_gray
from mipcli.errors import DataError

cv2 = pytest.importorskip("cv2")


@pytest.fixture(scope="module")
def estimator():
    return HeadOrientationEstimator()


def test_frontal_portrait(shared_data, estimator):
    image = cv2.imread(str(shared_data / "images" / "astronaut.png"))
    (obs,) = estimator.observe(image, np.array([[20, 0, 470, 512]]))
    assert obs.head_class == "frontal" and abs(obs.yaw) < np.deg2rad(15)
    x, y, w, h = obs.face_box
    assert 150 < x < 200 and 40 < y < 90 and 80 < w < 130  # the face, not the shuttle


def test_near_profile_faces_the_image_right(shared_data, estimator):
    image = cv2.imread(str(shared_data / "images" / "camera.png"), cv2.IMREAD_GRAYSCALE)
    (obs,) = estimator.observe(image, np.array([[0, 60, 340, 452]]))
    assert obs.head_class == "profile_right" and obs.yaw == pytest.approx(np.pi / 2)
    # Mirrored, the same face points to the image's left.
    (mirrored,) = estimator.observe(cv2.flip(image, 1), np.array([[512 - 340, 60, 340, 452]]))
    assert mirrored.head_class == "profile_left" and mirrored.yaw == pytest.approx(-np.pi / 2)


def test_faceless_region_is_back_and_tiny_box_is_unknown(estimator):
    blank = np.full((200, 100), 127, np.uint8)
    back, tiny, bad = estimator.observe(blank, np.array([[0, 0, 100, 200], [0, 0, 4, 8], [np.nan, 0, 10, 10]]))
    assert back.head_class == "back" and back.yaw == pytest.approx(np.pi)
    assert tiny.head_class == "unknown" and np.isnan(tiny.yaw)
    assert bad.head_class == "unknown"


def test_labelled_set_accuracy_stays_above_the_documented_figure(shared_data, estimator):
    # tests/benchmarks/gaze_accuracy.py prints the full table for docs/perception.md.
    from conftest import BENCHMARKS, load_script

    module = load_script(BENCHMARKS / "gaze_accuracy.py")
    labels = pd.read_csv(module.LABELS)
    predicted = module.predict(labels, shared_data / "images", estimator)
    photos = (labels["source"] != "vtest.avi").to_numpy()
    truth = labels["head_class"].tolist()
    acc_photos = head_class_accuracy(truth=[t for t, p in zip(truth, photos) if p],
                                     predicted=[x for x, p in zip(predicted, photos) if p])
    assert acc_photos >= 5 / 7
    table = head_class_confusion(truth=truth, predicted=predicted)
    assert table.to_numpy().sum() == len(labels) and table.loc["back", "back"] == (labels["head_class"] == "back").sum()


def test_bad_input_names_the_problem():
    with pytest.raises(DataError, match="neither grey"):
        to_gray(np.zeros((4, 4, 2), np.uint8))
    with pytest.raises(DataError, match="no finite pixel"):
        to_gray(np.full((4, 4), np.nan))
    assert to_gray(np.arange(16, dtype=np.uint16).reshape(4, 4)).max() == 255  # 16-bit rescaled
