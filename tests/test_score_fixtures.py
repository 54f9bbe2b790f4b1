"""Scoring the simulator's bundled fixture logs (written by `mip simulate`, fixtures/make_sim_fixtures.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mipcli.log import open_log
from mipcli.log.codecs.episode import read_episode
from mipcli.metrics import MetricsConfig, score_episode_detailed

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"
FAST = MetricsConfig(realised_rate=0.0)


def _score(name):
    path = FIXTURES / name
    if not path.is_file():
        pytest.skip(f"fixtures/{name} not generated yet")
    with open_log(str(path)) as reader:
        episode = read_episode(reader).episode
    return episode, score_episode_detailed(episode=episode, config=FAST)


def test_counterfactual_fixture_has_a_true_disturbance():
    episode, detail = _score("nc_counterfactual.mcap")
    row = detail.row.iloc[0]
    assert episode.counterfactual is not None and episode.outcome is not None
    assert (row["scenario"], row["outcome_source"]) == (episode.outcome.scenario, "log")
    assert row[["success", "timeout", "collision"]].sum() == 1.0
    # The robot moved through the crowd: some people were pushed off their robot-free paths,
    # people far from it not (the two runs share seeds and spawns).
    per = detail.deviation
    assert row["deviation_max_m"] > 0.1 and row["disturbed_pedestrians"] >= 1
    assert (per["deviation_max_m"] < 1e-9).any()
    assert row["pedestrians_met"] >= row["minor_flow_pedestrians_met"] >= 0
    assert np.isfinite(row["jerk_m_per_s3"]) and row["min_distance_m"] > 0


def test_small_fixture_scores_without_a_counterfactual():
    _, detail = _score("nc_small.mcap")
    row = detail.row.iloc[0]
    assert np.isnan(row["deviation_mean_m"]) and "counterfactual" in row["missing"]
    assert 0.0 <= row["complete_ratio_pct"] <= 100.0
    assert row["execution_time_s"] > 0 and not row["partial"]
