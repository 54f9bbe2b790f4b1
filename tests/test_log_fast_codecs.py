"""The raw-CDR readers of mipcli.log.codecs.fast agree with rosbags' full deserialisation on
every message type they cover (PersonArray, TrackedPersonArray, the header stamp of any stamped
message), and are chosen only for a log whose schema is this package's definition."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from mipcli.log import messages as M
from mipcli.log.codecs.fast import FAST_MSGTYPES, fast_topics, header_stamp_ns, is_little_endian, sim_people, tracked_people

RNG = np.random.default_rng(11)


def _text(n: int) -> str:
    return "".join(RNG.choice(list("abcdefgh-"), n)) if n else ""


def _people(n: int):
    return [
        M.new("mip_msgs/msg/Person", id=int(RNG.integers(-5, 10_000)),
              position=M.point(*RNG.normal(size=2)), velocity=M.vector3(*RNG.normal(size=2)),
              body_yaw=float(RNG.normal()), gaze_yaw=float(RNG.normal()), aware=bool(RNG.integers(2)),
              distracted=bool(RNG.integers(2)), kind=_text(int(RNG.integers(0, 13))), group=int(RNG.integers(-1, 5)),
              flow=_text(int(RNG.integers(0, 9))), minor_flow=bool(RNG.integers(2)),
              desired_speed=1.3, radius=0.25, gait_phase=0.5)
        for _ in range(n)
    ]


def _tracks(n: int):
    out = []
    for _ in range(n):
        k = int(RNG.integers(0, 7))
        out.append(M.new("mip_msgs/msg/TrackedPerson", id=int(RNG.integers(1, 2**40)),
                         position=M.point(*RNG.normal(size=2)), velocity=M.vector3(*RNG.normal(size=2)),
                         covariance=RNG.normal(size=16), age=1.0, hits=int(RNG.integers(0, 9)), time_since_update=0.1,
                         history_t=RNG.normal(size=k), history_x=RNG.normal(size=k), history_y=RNG.normal(size=k)))
    return out


@pytest.mark.parametrize("n", [0, 1, 2, 7, 40])
@pytest.mark.parametrize("frame", ["", "map", "a_longer_frame_name"])
def test_person_array_walk_matches_rosbags(n, frame):
    msg = M.new("mip_msgs/msg/PersonArray", header=M.header(12.25, frame), persons=_people(n))
    data = bytes(M.TYPESTORE.serialize_cdr(msg, "mip_msgs/msg/PersonArray"))
    stamp, ids, pos, vel, aware, minor = sim_people(data)
    ref = M.TYPESTORE.deserialize_cdr(data, "mip_msgs/msg/PersonArray")
    assert stamp == 12_250_000_000
    assert ids.tolist() == [p.id for p in ref.persons]
    assert np.array_equal(pos.reshape(-1, 2), np.array([[p.position.x, p.position.y] for p in ref.persons]).reshape(-1, 2))
    assert np.array_equal(vel.reshape(-1, 2), np.array([[p.velocity.x, p.velocity.y] for p in ref.persons]).reshape(-1, 2))
    assert aware.tolist() == [p.aware for p in ref.persons]
    assert minor.tolist() == [p.minor_flow for p in ref.persons]


@pytest.mark.parametrize("n", [0, 1, 3, 50])
@pytest.mark.parametrize("frame", ["", "odom"])
def test_tracked_person_array_walk_matches_rosbags(n, frame):
    msg = M.new("mip_msgs/msg/TrackedPersonArray", header=M.header(3.5, frame), ego_motion=bool(n % 2),
                tracks=_tracks(n))
    data = bytes(M.TYPESTORE.serialize_cdr(msg, "mip_msgs/msg/TrackedPersonArray"))
    stamp, ids, pos, vel = tracked_people(data)
    ref = M.TYPESTORE.deserialize_cdr(data, "mip_msgs/msg/TrackedPersonArray")
    assert stamp == 3_500_000_000
    assert ids.tolist() == [p.id for p in ref.tracks]
    assert np.array_equal(pos.reshape(-1, 2), np.array([[p.position.x, p.position.y] for p in ref.tracks]).reshape(-1, 2))
    assert np.array_equal(vel.reshape(-1, 2), np.array([[p.velocity.x, p.velocity.y] for p in ref.tracks]).reshape(-1, 2))


@pytest.mark.parametrize("msgtype,fields", [
    ("mip_msgs/msg/FlowField", {}),
    ("mip_msgs/msg/PlanCandidates", {}),
    ("mip_msgs/msg/PersonArray", {}),
    ("mip_msgs/msg/TrackedPersonArray", {}),
    ("nav_msgs/msg/Odometry", {"child_frame_id": "base_link"}),
])
@pytest.mark.parametrize("t,frame", [(0.0, ""), (4.3, "map"), (1_700_000_000.123456789, "a_longer_frame_name")])
def test_header_stamp_matches_rosbags(msgtype, fields, t, frame):
    msg = M.new(msgtype, header=M.header(t, frame), **fields)
    data = bytes(M.TYPESTORE.serialize_cdr(msg, msgtype))
    ref = M.TYPESTORE.deserialize_cdr(data, msgtype).header.stamp
    assert is_little_endian(data)
    assert header_stamp_ns(data) == ref.sec * 1_000_000_000 + ref.nanosec


def test_fast_readers_are_chosen_only_for_this_packages_schema(tmp_path):
    from mipcli.log import LogWriter, open_log

    path = tmp_path / "people.mcap"
    with LogWriter(str(path), command="test", params={}) as writer:
        writer.write("/sim/pedestrians", "mip_msgs/msg/PersonArray",
                     M.new("mip_msgs/msg/PersonArray", header=M.header(1.0, "map"), persons=_people(2)), 1_000_000_000)
        writer.write("/mip/tracks", "mip_msgs/msg/TrackedPersonArray",
                     M.new("mip_msgs/msg/TrackedPersonArray", header=M.header(1.0, "map"), tracks=_tracks(2)), 1_000_000_000)
        writer.write("/odom", "nav_msgs/msg/Odometry", M.odometry(1.0, "map", "base_link", 0.0, 0.0, 0.0), 1_000_000_000)
    with open_log(str(path)) as reader:
        assert fast_topics(reader, ["/sim/pedestrians", "/mip/tracks", "/odom", "/absent"]) == {"/sim/pedestrians", "/mip/tracks"}
        topics = dict(reader.topics)
    # Another definition under the same name (a newer mip_msgs, a foreign package): rosbags reads it.
    topics["/mip/tracks"] = replace(topics["/mip/tracks"], schema=topics["/mip/tracks"].schema + "\nfloat64 extra\n")
    assert fast_topics(SimpleNamespace(topics=topics), ["/sim/pedestrians", "/mip/tracks"]) == {"/sim/pedestrians"}
    assert set(FAST_MSGTYPES) == {"mip_msgs/msg/PersonArray", "mip_msgs/msg/TrackedPersonArray"}
