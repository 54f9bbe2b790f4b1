"""Raw-CDR readers for the hot message types: the few fields scoring and reports need, read
straight from the serialised bytes instead of through rosbags.

rosbags deserialises every field of every person (covariances, histories, strings): about 20 us a
person. Scoring needs id, position, velocity (and the simulator's aware / minor_flow flags), so the
CDR of ``mip_msgs/msg/PersonArray`` and ``mip_msgs/msg/TrackedPersonArray`` is walked here
directly: only the variable-length fields are read in Python, the fixed ones are gathered with
numpy (7x faster). :func:`header_stamp_ns` reads the ``std_msgs/Header`` stamp that opens any
message with a header, so a caller can pick one message by time and decode only that one.

Valid only for little-endian CDR (:func:`is_little_endian`) of this package's own definitions
(:func:`fast_topics` checks a log's embedded schema); anything else goes through rosbags.
tests/test_log_fast_codecs.py checks every reader against rosbags' full deserialisation.
"""

from __future__ import annotations

import struct
from typing import Any, Iterable

import numpy as np

PERSONS_MSGTYPE = "mip_msgs/msg/PersonArray"
TRACKS_MSGTYPE = "mip_msgs/msg/TrackedPersonArray"
FAST_MSGTYPES = (PERSONS_MSGTYPE, TRACKS_MSGTYPE)

_U32 = struct.Struct("<I")
_I32_SEC = struct.Struct("<iI")
_CDR_LE = b"\x00\x01"


def is_little_endian(buf: bytes) -> bool:
    """Whether ``buf`` is little-endian plain CDR (the encapsulation header 00 01)."""
    return buf[:2] == _CDR_LE


def _align(p: int, a: int) -> int:
    """Offset p aligned to a (alignment counts from the payload, after the 4-byte header)."""
    return 4 + ((p - 4 + a - 1) & ~(a - 1))


def _after_header(buf: bytes) -> tuple[int, int]:
    """(stamp ns, offset after std_msgs/Header)."""
    sec, nanosec = _I32_SEC.unpack_from(buf, 4)
    (length,) = _U32.unpack_from(buf, 12)
    return sec * 1_000_000_000 + nanosec, 16 + length


def header_stamp_ns(buf: bytes) -> int:
    """The header stamp (ns) of a little-endian CDR message whose first field is a std_msgs/Header."""
    return _after_header(buf)[0]


def _gather_f8(raw: np.ndarray, offsets: np.ndarray, count: int) -> np.ndarray:
    return raw[(offsets[:, None] + np.arange(8 * count)).ravel()].view("<f8").reshape(-1, count)


def tracked_people(buf: bytes) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """TrackedPersonArray: (stamp ns, ids, (n, 2) positions m, (n, 2) velocities m/s)."""
    stamp, p = _after_header(buf)
    p = _align(p + 1, 4)  # bool ego_motion
    (n,) = _U32.unpack_from(buf, p)
    p += 4
    starts = [0] * n
    unpack = _U32.unpack_from
    for k in range(n):
        p = _align(p, 8)
        starts[k] = p
        p += 208  # id, position, velocity, covariance, age, hits, time_since_update
        for _ in range(3):  # history_t, history_x, history_y
            (m,) = unpack(buf, p)
            p += 4
            if m:
                p = _align(p, 8) + 8 * m
    offsets = np.asarray(starts, dtype=np.int64)
    raw = np.frombuffer(buf, dtype=np.uint8)
    ids = raw[(offsets[:, None] + np.arange(8)).ravel()].view("<u8").astype(np.int64)
    state = _gather_f8(raw, offsets + 8, 6)  # position xyz, velocity xyz
    return stamp, ids, state[:, [0, 1]], state[:, [3, 4]]


def sim_people(buf: bytes) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """PersonArray: (stamp ns, ids, (n, 2) positions m, (n, 2) velocities m/s, aware, minor_flow)."""
    stamp, p = _after_header(buf)
    p = _align(p, 4)
    (n,) = _U32.unpack_from(buf, p)
    p += 4
    id_at, pos_at, minor_at = [0] * n, [0] * n, [0] * n
    unpack = _U32.unpack_from
    for k in range(n):
        p = _align(p, 4)
        id_at[k] = p
        q = _align(p + 4, 8)
        pos_at[k] = q
        p = q + 68  # position, velocity, body_yaw, gaze_yaw, aware, distracted, to the kind length
        (m,) = unpack(buf, p)
        p = _align(p + 4 + m, 4) + 4  # kind, group
        (m,) = unpack(buf, p)
        minor_at[k] = p + 4 + m
        p = _align(p + 5 + m, 8) + 24  # minor_flow, desired_speed, radius, gait_phase
    raw = np.frombuffer(buf, dtype=np.uint8)
    ids = raw[(np.asarray(id_at, dtype=np.int64)[:, None] + np.arange(4)).ravel()].view("<i4").astype(np.int64)
    pos = np.asarray(pos_at, dtype=np.int64)
    state = _gather_f8(raw, pos, 6)
    aware = raw[pos + 64].astype(bool)
    minor = raw[np.asarray(minor_at, dtype=np.int64)].astype(bool)
    return stamp, ids, state[:, [0, 1]], state[:, [3, 4]], aware, minor


def fast_topics(reader: Any, topics: Iterable[str]) -> set[str]:
    """Those of ``topics`` whose type has a fast reader here and whose embedded schema is this
    package's definition (so the byte layout is the one the readers walk)."""
    from mipcli.log.messages import msgdef

    fast = set()
    for topic in topics:
        info = reader.topics.get(topic)
        if (info is not None and info.msgtype in FAST_MSGTYPES and info.schema_encoding == "ros2msg"
                and info.schema.strip() == msgdef(info.msgtype).strip()):
            fast.add(topic)
    return fast


__all__ = ["FAST_MSGTYPES", "PERSONS_MSGTYPE", "TRACKS_MSGTYPE", "is_little_endian", "header_stamp_ns",
           "tracked_people", "sim_people", "fast_topics"]
