"""The fast CDR encoders of mipcli.log.codecs.fast_write write exactly the bytes rosbags'
serialiser makes of the generic codec's messages (planning.markers_msg, candidates_to_msg), on
random decisions and on every format edge: no candidates, no points, NaN and signed zeros,
strings of every length modulo 4 (and multi-byte UTF-8), 1-byte items before 8-byte ones,
empty and non-empty optional arrays, columns missing from older tables."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from mipcli.errors import DataError
from mipcli.log import LogWriter, open_log
from mipcli.log import messages as M
from mipcli.log.codecs import fast_write as F
from mipcli.log.codecs import planning as P

KINDS = ["previous", "goal", "stop", "face", "free", "", "x", "ab", "abc", "ünï"]
DROPPED = ["", "", "static", "passive_safety", "post_check"]


def _decision(rng, n: int, steps: int = 41, *, chosen: int | None = 0, ibr: bool = True, pid: int | None = 2,
              timings: bool = True, notes=("no pedestrians",), nan: bool = False, t_steps: int | None = None):
    """A planner decision with ``n`` candidates of ``steps`` points (``t_steps`` trajectory
    times, default ``steps``), random scores and verdicts."""
    dropped = [DROPPED[i] for i in rng.integers(0, len(DROPPED), n)]
    chosen_flags = [False] * n
    if chosen is not None and 0 <= chosen < n:
        chosen_flags[chosen] = True
        dropped[chosen] = ""
    cost = rng.uniform(0.0, 20.0, n)
    if nan and n:
        cost[rng.integers(0, n)] = math.nan
    table = pd.DataFrame({
        "candidate": np.arange(n, dtype=np.int64), "kind": [KINDS[i] for i in rng.integers(0, len(KINDS), n)],
        "face": rng.integers(-1, 300, n), "end_x": rng.normal(size=n), "end_y": rng.normal(size=n),
        "static_ok": rng.integers(0, 2, n).astype(bool), "passive_safe": rng.integers(0, 2, n).astype(bool),
        "post_collision": rng.integers(0, 2, n).astype(bool),
        "idp": np.where(rng.random(n) < 0.3, math.nan, rng.random(n)), "fdp": rng.random(n) * (-1.0 if nan else 1.0),
        "lost_progress": rng.random(n), "effort": rng.random(n), "cost": cost, "effective_cost": cost * 0.9,
        "dropped": dropped, "chosen": chosen_flags,
    })
    if ibr:
        table["ibr_rounds"] = rng.integers(0, 9, n)
        table["ibr_converged"] = rng.integers(0, 2, n).astype(bool)
        table["ess_min"] = np.where(rng.random(n) < 0.3, math.nan, rng.random(n) * 10)
        table["ess_median"] = rng.random(n) * 20
    xy = rng.normal(size=(n, steps, 2)) * 5
    if nan and n and steps:
        xy[0, 0, 0], xy[-1, -1, 1] = math.nan, -0.0
    t = 12.5 + 0.1 * np.arange(steps if t_steps is None else t_steps)
    groups = None if pid is None else {
        "size": rng.integers(1, 20, pid), "rounds": rng.integers(0, 9, pid), "converged": rng.integers(0, 2, pid).astype(bool),
        "ess_min": rng.random(pid), "ess_median": rng.random(pid)}
    return SimpleNamespace(
        candidates=table, candidate_xy=xy, trajectory=SimpleNamespace(t=t), chosen=-1 if chosen is None else chosen,
        fallback=chosen is None, reached_goal=bool(rng.integers(0, 2)),
        timings={"triangulation": 1.25, "tid": float(rng.random() * 100), "total": 7.0} if timings else {},
        notes=list(notes), pid_groups=groups)


def _generic(build, msgtype, decision, time, frame_id) -> bytes:
    return bytes(M.TYPESTORE.serialize_cdr(build(decision, time=time, frame_id=frame_id), msgtype))


def _check(decision, time: float = 3.25, frame_id: str = "map") -> None:
    markers = F.encode_markers(decision, time=time, frame_id=frame_id)
    assert markers.data == _generic(P.markers_msg, P.MARKERS_MSGTYPE, decision, time, frame_id)
    candidates = F.encode_candidates(decision, time=time, frame_id=frame_id)
    assert candidates.data == _generic(P.candidates_to_msg, P.CANDIDATES_MSGTYPE, decision, time, frame_id)


def test_pinned_schemas_match_the_registered_definitions():
    # Fails when a .msg file (or rosbags' Marker) changes: the encoders must follow it, then the pins.
    for msgtype, digest in F.PINNED_SCHEMAS.items():
        assert F.schema_sha256(msgtype) == digest, msgtype
        assert F.available(msgtype)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n", [1, 2, 7, 60])
def test_random_decisions_encode_as_rosbags_serialises(seed, n):
    _check(_decision(np.random.default_rng(seed), n))


@pytest.mark.parametrize("frame_id", ["", "m", "ma", "map", "odom", "frame_ünicode", "x" * 301])
def test_frame_ids_of_every_length_modulo_4(frame_id):
    _check(_decision(np.random.default_rng(1), 5), frame_id=frame_id)


@pytest.mark.parametrize("time", [0.0, 1e-9, 0.1, 12.3456789012, 2_000_000.5, 2_147_483_647.25])
def test_stamps(time):
    _check(_decision(np.random.default_rng(2), 3), time=time)


def test_no_candidates():
    _check(_decision(np.random.default_rng(3), 0, chosen=None))


@pytest.mark.parametrize("steps", [0, 1, 2, 41])
def test_points_per_candidate(steps):
    _check(_decision(np.random.default_rng(4), 4, steps=steps, t_steps=max(steps, 1)))


def test_trajectory_times_of_another_length_than_the_paths():
    _check(_decision(np.random.default_rng(5), 4, steps=10, t_steps=3))
    _check(_decision(np.random.default_rng(5), 4, steps=10, t_steps=1))


def test_nan_costs_and_coordinates_and_negative_zero():
    _check(_decision(np.random.default_rng(6), 9, nan=True))


def test_all_dropped_or_equal_costs_shade():
    rng = np.random.default_rng(7)
    d = _decision(rng, 6, chosen=None)
    d.candidates["dropped"] = "static"
    _check(d)
    d = _decision(rng, 6, chosen=2)
    d.candidates["effective_cost"] = 4.0
    _check(d)


def test_table_without_ibr_columns_and_decision_without_pid_groups():
    _check(_decision(np.random.default_rng(8), 5, ibr=False, pid=None))
    _check(_decision(np.random.default_rng(8), 5, pid=0))


@pytest.mark.parametrize("notes", [(), ("",), ("a", "bc", "def", "ghij"), ("ü" * 7, "long note " * 40)])
def test_notes_and_timings(notes):
    _check(_decision(np.random.default_rng(9), 3, notes=notes))
    _check(_decision(np.random.default_rng(9), 3, notes=notes, timings=False))


def test_encoded_message_reads_as_the_decoded_message():
    d = _decision(np.random.default_rng(10), 4, chosen=1)
    markers = F.encode_markers(d, time=2.0, frame_id="map")
    assert len(markers.markers) == 5
    assert [m.ns for m in markers.markers].count("chosen") == 1
    assert markers.markers[2].points[3].x == d.candidate_xy[1, 3, 0]
    cand = F.encode_candidates(d, time=2.0, frame_id="map")
    table, timings = P.candidates_from_msg(cand)
    assert table["kind"].tolist() == d.candidates["kind"].tolist()
    assert timings == d.timings


def test_decision_messages_use_the_fast_path_and_fall_back(monkeypatch):
    d = _decision(np.random.default_rng(11), 4)
    out = P.decision_messages(d, time=1.0, frame_id="map")
    assert all(isinstance(m, F.Encoded) for _, _, m in out)
    monkeypatch.setattr(P, "FAST_ENCODING", False)
    assert not any(isinstance(m, F.Encoded) for _, _, m in P.decision_messages(d, time=1.0, frame_id="map"))
    monkeypatch.setattr(P, "FAST_ENCODING", True)
    # A candidate index a uint32 cannot hold: the fast encoder refuses it and the generic
    # message (which the writer then fails to serialise, as before) is returned.
    d.candidates.loc[0, "candidate"] = -1
    _, msgtype, msg = P.decision_messages(d, time=1.0, frame_id="map")[0]
    assert not isinstance(msg, F.Encoded) and msg.candidates[0].index == -1
    # Likewise a stamp past 2**31 s (int32 seconds).
    _, _, markers = P.decision_messages(d, time=2.0**31, frame_id="map")[1]
    assert not isinstance(markers, F.Encoded) and markers.markers[0].header.stamp.sec == 2**31


def test_writer_writes_encoded_bytes_and_checks_the_type(tmp_path):
    d = _decision(np.random.default_rng(12), 3)
    msg = F.encode_markers(d, time=1.5, frame_id="map")
    with LogWriter(tmp_path / "a.mcap") as w:
        w.write("/mip/plan/markers", P.MARKERS_MSGTYPE, msg, 1_500_000_000)
        with pytest.raises(DataError, match="written as"):
            w.write("/mip/plan/candidates", P.CANDIDATES_MSGTYPE, msg, 1_500_000_000)
    with open_log(tmp_path / "a.mcap") as reader:
        (got,) = list(reader.messages(["/mip/plan/markers"]))
        assert bytes(got.data) == msg.data
    with LogWriter(tmp_path / "bag") as w:  # a rosbag2 folder
        w.write("/mip/plan/markers", P.MARKERS_MSGTYPE, msg, 1_500_000_000)
    with open_log(tmp_path / "bag") as reader:
        (got,) = list(reader.messages(["/mip/plan/markers"]))
        assert bytes(got.data) == msg.data and len(got.decode().markers) == 4


def test_whole_episode_writes_the_same_bytes(tmp_path, monkeypatch):
    """A 2 s closed-loop ``mip`` episode written with the fast encoders and with the generic
    path: the two MCAP files are identical."""
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    from mipcli.pipeline.simulate import write_episode
    from mipcli.policies import make_policy
    from mipcli.sim import load_scenario, run_episode

    ep = run_episode(load_scenario("NC-DT"), policy=make_policy("mip", None), seed=1, duration=2.0, sensors=())
    assert any(getattr(c, "decision", None) is not None for c in ep.controls)
    data = {}
    for fast in (True, False):
        monkeypatch.setattr(P, "FAST_ENCODING", fast)
        with LogWriter(tmp_path / f"{fast}.mcap", command="simulate", params={}, argv=["test"]) as w:
            write_episode(ep, w)
        data[fast] = (tmp_path / f"{fast}.mcap").read_bytes()
    assert data[True] == data[False]
