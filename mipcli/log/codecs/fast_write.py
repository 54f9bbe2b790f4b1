"""Fast CDR encoders for the planner's per-cycle messages, straight from numpy arrays.

Building a ``visualization_msgs/MarkerArray`` of ~60 LINE_STRIPs of ~40 ``geometry_msgs/Point``
objects and a ``PlanCandidates`` of ~60 candidates as rosbags dataclasses, then serialising
them, cost about a quarter of a closed-loop ``mip`` episode's CPU (docs/performance.md, "Log
I/O"). These encoders write the same bytes directly: little-endian CDR (the encapsulation
header ``00 01 00 00``), every primitive aligned to its size counted from after that header,
strings as a uint32 length with the NUL counted, sequences as a uint32 count then the items,
with no padding for an empty one, exactly as rosbags' generated serialiser lays them out
(tests/test_log_fast_write.py compares them byte for byte on random and edge-case messages).

They cover two types, and only while the registered definitions are the ones they were written
for (:func:`available` compares the schema texts' SHA-256 with the ones pinned here; a changed
``.msg`` file turns the fast path off, and a test fails until the encoder follows). On a
big-endian host rosbags writes big-endian CDR, so the fast path is off there too.

An encoded message is an :class:`Encoded`: the bytes plus the type name; :class:`LogWriter`
writes its bytes as they are, and reading an attribute decodes it (once) with rosbags, so code
that inspects a codec's output still sees the message's fields.
"""

from __future__ import annotations

import functools
import hashlib
import struct
import sys
from typing import Any

import numpy as np

from mipcli.log import messages as _messages

MARKER_ARRAY_MSGTYPE = "visualization_msgs/msg/MarkerArray"
PLAN_CANDIDATES_MSGTYPE = "mip_msgs/msg/PlanCandidates"

# SHA-256 of the ros2msg schema text (messages.msgdef) each encoder was written for.
PINNED_SCHEMAS = {
    MARKER_ARRAY_MSGTYPE: "5bf06d49e3cce3539ef6fe97b5663305fb6d9240ae9668fc9ae54ae55b726580",
    PLAN_CANDIDATES_MSGTYPE: "9a23806733d791d39ce5430f5128ea3c11e9b10dd80973dedd0c60f5d703f58e",
}

_CDR_LE = b"\x00\x01\x00\x00"
_I32 = struct.Struct("<i")
_U32 = struct.Struct("<I")
_F64 = struct.Struct("<d")
_F32X4 = struct.Struct("<4f")
_ZEROS = bytes(8)


@functools.lru_cache(maxsize=None)
def _f64s(n: int) -> struct.Struct:
    return struct.Struct(f"<{n}d")


def schema_sha256(msgtype: str) -> str:
    """SHA-256 (hex) of the registered ros2msg schema text of ``msgtype``."""
    return hashlib.sha256(_messages.msgdef(msgtype).encode()).hexdigest()


_available: dict[str, bool] = {}


def available(msgtype: str) -> bool:
    """Whether the fast encoder of ``msgtype`` may be used: a little-endian host and the
    registered definition the one pinned in :data:`PINNED_SCHEMAS`."""
    ok = _available.get(msgtype)
    if ok is None:
        ok = _available[msgtype] = (sys.byteorder == "little" and msgtype in PINNED_SCHEMAS
                                    and _messages.has_type(msgtype) and schema_sha256(msgtype) == PINNED_SCHEMAS[msgtype])
    return ok


class Encoded:
    """A message already serialised to CDR: ``data`` (bytes, with the encapsulation header) of
    type ``msgtype``. Attribute access decodes it once with rosbags and reads the decoded
    message's field."""

    __slots__ = ("msgtype", "data", "_decoded")

    def __init__(self, msgtype: str, data: bytes):
        self.msgtype = msgtype
        self.data = data
        self._decoded = None

    def decode(self) -> Any:
        """The message as a rosbags dataclass."""
        if self._decoded is None:
            self._decoded = _messages.TYPESTORE.deserialize_cdr(self.data, self.msgtype)
        return self._decoded

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.decode(), name)

    def __repr__(self) -> str:
        return f"Encoded({self.msgtype!r}, {len(self.data)} bytes)"


class _Out:
    """A growing CDR body; positions count from after the encapsulation header."""

    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray()

    def align(self, n: int) -> None:
        pad = -len(self.buf) % n
        if pad:
            self.buf += _ZEROS[:pad]

    def i32(self, v: int) -> None:
        self.align(4)
        self.buf += _I32.pack(v)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += _U32.pack(v)

    def f64(self, v: float) -> None:
        self.align(8)
        self.buf += _F64.pack(v)

    def f64s(self, *v: float) -> None:
        self.align(8)
        self.buf += _f64s(len(v)).pack(*v)

    def boolean(self, v: bool) -> None:
        self.buf.append(1 if v else 0)

    def string(self, s: str) -> None:
        raw = s.encode()
        self.align(4)
        self.buf += _U32.pack(len(raw) + 1)
        self.buf += raw
        self.buf.append(0)

    def strings(self, items: list[str]) -> None:
        self.u32(len(items))
        for s in items:
            self.string(s)

    def array(self, values: np.ndarray, itemsize: int) -> None:
        """A sequence of a primitive type: count, then (aligned to the item size when not
        empty) the items' little-endian bytes."""
        self.u32(len(values))
        if len(values):
            self.align(itemsize)
            self.buf += np.ascontiguousarray(values).tobytes()

    def header(self, sec: int, nanosec: int, frame_id: str) -> None:
        self.i32(sec)
        self.u32(nanosec)
        self.string(frame_id)

    def bytes(self) -> bytes:
        return _CDR_LE + bytes(self.buf)


def _stamp(t_sec: float) -> tuple[int, int]:
    # As messages.stamp: rounded to the nearest nanosecond.
    sec, nanosec = divmod(int(round(float(t_sec) * 1e9)), 1_000_000_000)
    return sec, nanosec


def _marker_tail() -> bytes:
    """The Marker fields after ``points``, all at their defaults: no colors, no texture (an
    empty CompressedImage), no UV coordinates, no text or mesh. None needs more than 4-byte
    alignment, so from a 4-aligned start (where ``points`` ends) the bytes are always these."""
    out = _Out()
    out.u32(0)  # colors
    out.string("")  # texture_resource
    out.header(0, 0, "")  # texture.header
    out.string("")  # texture.format
    out.u32(0)  # texture.data
    out.u32(0)  # uv_coordinates
    out.string("")  # text
    out.string("")  # mesh_resource
    out.string("")  # mesh_file.filename
    out.u32(0)  # mesh_file.data
    out.boolean(False)  # mesh_use_embedded_materials
    return bytes(out.buf)


_MARKER_TAIL = _marker_tail()
_CANDIDATE_SCORES = struct.Struct("<6d3?")  # idp ... effective_cost, static_ok, passive_safe, post_collision
_F64X2 = struct.Struct("<2d")
_MARKER_IDS = struct.Struct("<3i")  # id, type, action
_MARKER_BODY = struct.Struct("<10d4f8xx")  # pose, scale, color, lifetime (0 s), frame_locked (False)


def _cdr_string(s: str) -> bytes:
    raw = s.encode()
    return _U32.pack(len(raw) + 1) + raw + b"\x00"


def _marker(buf: bytearray, head: bytes, ns: bytes, marker_id: int, marker_type: int, action: int, orientation_w: float,
            scale_x: float, color: tuple[float, float, float, float], points: np.ndarray | None) -> None:
    """Append one Marker to ``buf``: ``head`` the CDR of its header (stamp, frame id), ``ns``
    that of its namespace, ``points`` (n, 3) float64 or None for none."""
    buf += _ZEROS[:-len(buf) % 4]
    buf += head
    buf += _ZEROS[:-len(buf) % 4]
    buf += ns
    buf += _ZEROS[:-len(buf) % 4]
    buf += _MARKER_IDS.pack(marker_id, marker_type, action)
    buf += _ZEROS[:-len(buf) % 8]
    buf += _MARKER_BODY.pack(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, orientation_w, scale_x, 0.0, 0.0, *color)
    buf += _ZEROS[:-len(buf) % 4]
    if points is None or not len(points):
        buf += _U32.pack(0)
    else:
        buf += _U32.pack(len(points))
        buf += _ZEROS[:-len(buf) % 8]
        buf += points.tobytes()
    buf += _ZEROS[:-len(buf) % 4]
    buf += _MARKER_TAIL


def encode_markers(decision: Any, *, time: float, frame_id: str) -> Encoded:
    """The bytes :func:`mipcli.log.codecs.planning.markers_msg` serialises to (same rules:
    DELETEALL, then one LINE_STRIP per candidate, styled by ``chosen``/``dropped``/cost)."""
    table = decision.candidates
    xy = np.asarray(decision.candidate_xy, dtype=float)
    sec, nanosec = _stamp(time)
    head = _I32.pack(sec) + _U32.pack(nanosec) + _cdr_string(frame_id)
    out = _Out()
    n = len(table)
    out.u32(n + 1)
    _marker(out.buf, head, _cdr_string("mip"), 0, 0, 3, 0.0, 0.0, (0.0, 0.0, 0.0, 0.0), None)  # DELETEALL
    if n == 0:
        return Encoded(MARKER_ARRAY_MSGTYPE, out.bytes())
    if xy.ndim != 3 or xy.shape[0] < n or xy.shape[2] != 2:
        raise ValueError(f"candidate_xy of shape {xy.shape} for {n} candidates")
    dropped = table["dropped"].tolist()
    chosen = table["chosen"].tolist()
    cost = table["effective_cost"].tolist()
    alive = table.dropped.to_numpy() == ""
    costs = table.effective_cost.to_numpy()[alive]
    lo, hi = (float(costs.min()), float(costs.max())) if costs.size else (0.0, 1.0)
    points = np.zeros(xy.shape[:2] + (3,), dtype=np.float64)
    points[..., :2] = xy
    names = {ns: _cdr_string(ns) for ns in ("chosen", "candidates", "dropped")}
    for k in range(n):
        if chosen[k]:
            ns, width, color = "chosen", 0.08, (0.1, 0.8, 0.2, 1.0)
        elif dropped[k] == "":
            shade = 0.0 if hi <= lo else (float(cost[k]) - lo) / (hi - lo)
            ns, width, color = "candidates", 0.03, (0.1, 0.3 + 0.5 * shade, 1.0, 0.8 - 0.5 * shade)
        else:
            ns, width, color = "dropped", 0.015, (0.9, 0.2, 0.2, 0.35)
        _marker(out.buf, head, names[ns], k + 1, 4, 0, 1.0, width, color, points[k])
    return Encoded(MARKER_ARRAY_MSGTYPE, out.bytes())


def _column(table: Any, name: str, default: Any) -> list[Any]:
    return table[name].tolist() if name in table.columns else [default] * len(table)


def candidate_times(decision: Any, xy: np.ndarray) -> np.ndarray:
    """The candidates' common times (s after the cycle): the chosen trajectory's, or, where its
    length is not the paths', the paths' steps at its time step (0.1 s when it has one point)."""
    t_rel = np.asarray(decision.trajectory.t, dtype=float) - float(decision.trajectory.t[0])
    if xy.shape[1] != t_rel.size:
        t_rel = np.arange(xy.shape[1]) * (t_rel[1] - t_rel[0] if t_rel.size > 1 else 0.1)
    return t_rel


def encode_candidates(decision: Any, *, time: float, frame_id: str) -> Encoded:
    """The bytes :func:`mipcli.log.codecs.planning.candidates_to_msg` serialises to."""
    table = decision.candidates
    xy = np.asarray(decision.candidate_xy, dtype=float)
    t_rel = candidate_times(decision, xy)
    t_bytes = np.ascontiguousarray(t_rel, dtype=np.float64).tobytes()
    n_t = t_rel.size
    n = len(table)
    cols = {c: table[c].tolist() for c in ("candidate", "kind", "face", "idp", "fdp", "lost_progress", "effort", "cost",
                                           "effective_cost", "static_ok", "passive_safe", "post_collision", "dropped",
                                           "chosen")}
    rounds, converged = _column(table, "ibr_rounds", 0), _column(table, "ibr_converged", True)
    ess_min, ess_median = _column(table, "ess_min", float("nan")), _column(table, "ess_median", float("nan"))
    out = _Out()
    out.header(*_stamp(time), frame_id)
    out.i32(int(decision.chosen))
    out.boolean(bool(decision.fallback))
    out.boolean(bool(decision.reached_goal))
    out.u32(n)
    buf = out.buf
    # t is the same for every candidate; its count and bytes are joined once (the bytes are
    # 8-aligned, so a 4-aligned count may need 4 bytes of padding in between: both variants).
    t_seq = {pad: _U32.pack(n_t) + (_ZEROS[:pad] + t_bytes if n_t else b"") for pad in (0, 4)}
    for k in range(n):
        buf += _ZEROS[:-len(buf) % 4]
        buf += _U32.pack(int(cols["candidate"][k]))
        buf += _cdr_string(str(cols["kind"][k]))
        buf += _ZEROS[:-len(buf) % 4]
        buf += _I32.pack(int(cols["face"][k]))
        buf += t_seq[-(len(buf) + 4) % 8]
        for axis in (0, 1):
            line = xy[k, :, axis]
            buf += _ZEROS[:-len(buf) % 4]
            buf += _U32.pack(line.size)
            if line.size:
                buf += _ZEROS[:-len(buf) % 8]
                buf += line.tobytes()
        buf += _ZEROS[:-len(buf) % 8]
        buf += _CANDIDATE_SCORES.pack(
            float(cols["idp"][k]), float(cols["fdp"][k]), float(cols["lost_progress"][k]), float(cols["effort"][k]),
            float(cols["cost"][k]), float(cols["effective_cost"][k]), bool(cols["static_ok"][k]),
            bool(cols["passive_safe"][k]), bool(cols["post_collision"][k]))
        buf += _ZEROS[:-len(buf) % 4]
        buf += _cdr_string(str(cols["dropped"][k]))
        buf.append(1 if cols["chosen"][k] else 0)
        buf += _ZEROS[:-len(buf) % 4]
        buf += _U32.pack(int(rounds[k]))
        buf.append(1 if converged[k] else 0)
        buf += _ZEROS[:-len(buf) % 8]
        buf += _F64X2.pack(float(ess_min[k]), float(ess_median[k]))
    phases = list(decision.timings)
    out.strings([str(p) for p in phases])
    out.array(np.array([decision.timings[p] for p in phases], dtype=float), 8)
    out.strings([str(s) for s in decision.notes])
    groups = getattr(decision, "pid_groups", None) or {}
    out.array(np.asarray(groups.get("size", []), dtype=np.uint32), 4)
    out.array(np.asarray(groups.get("rounds", []), dtype=np.uint32), 4)
    out.array(np.asarray(groups.get("converged", []), dtype=bool), 1)
    out.array(np.asarray(groups.get("ess_min", []), dtype=float), 8)
    out.array(np.asarray(groups.get("ess_median", []), dtype=float), 8)
    return Encoded(PLAN_CANDIDATES_MSGTYPE, out.bytes())


__all__ = ["Encoded", "available", "candidate_times", "encode_markers", "encode_candidates", "schema_sha256", "PINNED_SCHEMAS",
           "MARKER_ARRAY_MSGTYPE", "PLAN_CANDIDATES_MSGTYPE"]
