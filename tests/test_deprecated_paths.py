"""The import paths before issue 17 still work for one release, and say where each name lives now."""

from __future__ import annotations

import importlib
import sys
import warnings

import pytest

MOVED = [
    ("mipcli.log.pipeline.detect", "evaluate_against_truth", "mipcli.pipeline.detect"),
    ("mipcli.log.pipeline.track", "truth_table", "mipcli.pipeline.track"),
    ("mipcli.log.pipeline.track", "score_tracks", "mipcli.pipeline.track"),
    ("mipcli.log.pipeline.gaze", "score_awareness", "mipcli.pipeline.gaze"),
    ("mipcli.log.pipeline.gaze", "GazeConfig", "mipcli.pipeline.gaze"),
    ("mipcli.log.pipeline.flowmap", "run_trajectories", "mipcli.pipeline.flowmap"),
    ("mipcli.log.pipeline.plan", "run", "mipcli.pipeline.plan"),
    ("mipcli.log.pipeline.simulate", "write_episode", "mipcli.pipeline.simulate"),
    ("mipcli.log.pipeline.sensor_topics", "auto_topic", "mipcli.pipeline.sensor_topics"),
    ("mipcli.log.pipeline.score", "score_log", "mipcli.pipeline.score"),
    ("mipcli.log.pipeline.score", "read_metrics", "mipcli.pipeline.score"),
    ("mipcli.log.pipeline.score", "read_episode", "mipcli.log.codecs.episode"),
    ("mipcli.log.pipeline.score", "write_episode_log", "mipcli.log.codecs.episode"),
    ("mipcli.log.pipeline.score", "EpisodeLog", "mipcli.log.codecs.episode"),
    ("mipcli.log.pipeline.score", "chosen_disturbance", "mipcli.log.codecs.episode"),
    ("mipcli.log.pipeline.score", "read_table", "mipcli.metrics.table"),
    ("mipcli.log.pipeline.score", "write_table", "mipcli.metrics.table"),
    ("mipcli.log.pipeline.score", "TABLE_SUFFIXES", "mipcli.metrics.table"),
    ("mipcli.log.pipeline.score", "load_scores", "mipcli.pipeline.report"),
    ("mipcli.log.pipeline.score", "flow_field_at", "mipcli.pipeline.report"),
    ("mipcli.log.scratch", "sweep", "mipcli.scratch"),
]


def _fresh(name: str):
    """Import ``name`` anew (and its deprecated parent packages), so the import-time warning shows."""
    for key in [k for k in sys.modules if k == name or name.startswith(k + ".") and k.startswith("mipcli.log.")]:
        if key not in ("mipcli.log",):
            sys.modules.pop(key)
    return importlib.import_module(name)


# Importing a moved module anew imports its deprecated parent package anew too; that warning is
# tested on its own (test_from_import_of_an_old_path_works) and would only be noise here.
@pytest.mark.filterwarnings("ignore:mipcli.log.pipeline is deprecated:DeprecationWarning")
@pytest.mark.parametrize("old,name,home", MOVED, ids=[f"{o}.{n}" for o, n, _ in MOVED])
def test_an_old_path_gives_the_same_object_and_warns(old, name, home):
    with pytest.warns(DeprecationWarning, match=f"{old} is deprecated"):
        module = _fresh(old)
    with pytest.warns(DeprecationWarning, match=f"{old}.{name} is deprecated; use {home}.{name}"):
        value = getattr(module, name)
    assert value is getattr(importlib.import_module(home), name)


def test_the_moved_evaluations_are_the_stage_packages_own():
    import mipcli.awareness.evaluation as awareness
    import mipcli.pipeline.gaze as gaze
    import mipcli.pipeline.track as track
    import mipcli.tracking.evaluation as tracking

    assert track.score_tracks is tracking.score_tracks and gaze.score_awareness is awareness.score_awareness


def test_from_import_of_an_old_path_works():
    with pytest.warns(DeprecationWarning) as record:
        _fresh("mipcli.log.pipeline.score")
    said = [str(w.message) for w in record]
    # The old module and its old parent package each name their new home.
    assert any(m.startswith("mipcli.log.pipeline.score is deprecated") for m in said)
    assert any(m.startswith("mipcli.log.pipeline is deprecated") and "mipcli.pipeline" in m for m in said)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        from mipcli.log.pipeline.score import read_table, score_log  # noqa: F401
        from mipcli.log.pipeline import track  # noqa: F401
    assert any("read_table is deprecated; use mipcli.metrics.table.read_table" in str(w.message) for w in caught)
    with warnings.catch_warnings():  # the name's own warning is the first test's subject
        warnings.simplefilter("ignore", DeprecationWarning)
        assert track.truth_table is importlib.import_module("mipcli.pipeline.track").truth_table


def test_an_unknown_name_on_an_old_path_is_an_attribute_error():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        module = _fresh("mipcli.log.pipeline.score")
        with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
            module.no_such_name  # noqa: B018
        assert "read_episode" in dir(module) and "score_log" in dir(module)


def test_the_new_paths_import_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        for name in ("mipcli.pipeline.score", "mipcli.pipeline.report", "mipcli.log.codecs.episode",
                     "mipcli.log.codecs.fast", "mipcli.metrics.table", "mipcli.scratch"):
            importlib.reload(importlib.import_module(name))
