"""Planner decisions <-> messages (topics ``/mip/plan/path``, ``/mip/plan/candidates``,
``/mip/plan/markers``; docs/topics.md, "Planning").

- :func:`decision_messages` a :class:`~mipcli.planning.Decision` -> ``[(topic, msgtype, msg)]``
  (the hook ``mip simulate`` calls; ``include_path`` adds the chosen path, which the simulator
  writes on its own);
- :func:`candidates_to_msg` / :func:`candidates_from_msg` the ``PlanCandidates`` message and back
  to a tidy DataFrame (one row per candidate, with its IBR diagnostics) plus the cycle's timings;
  :func:`pid_groups_from_msg` its per-group PID diagnostics (rounds, converged, effective sample size);
- :func:`markers_msg` a ``MarkerArray`` for Foxglove: the chosen path (green, thick), surviving
  candidates (blue, lighter for higher cost) and dropped ones (red, thin).
"""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
import pandas as pd

from mipcli.log.codecs import fast_write
from mipcli.log.messages import header, new, path_msg, point, to_sec
from mipcli.types import Trajectory

CANDIDATES_MSGTYPE = "mip_msgs/msg/PlanCandidates"
CANDIDATE_MSGTYPE = "mip_msgs/msg/PlanCandidate"
PATH_MSGTYPE = "nav_msgs/msg/Path"
MARKERS_MSGTYPE = "visualization_msgs/msg/MarkerArray"
TOPICS = {"path": "/mip/plan/path", "candidates": "/mip/plan/candidates", "markers": "/mip/plan/markers"}


def path_to_msg(trajectory: Trajectory, *, time: float, frame_id: str) -> Any:
    """``nav_msgs/Path`` of a trajectory; pose stamps are its times."""
    rows = np.column_stack([np.asarray(trajectory.xy, float), np.asarray(trajectory.theta, float)])
    return path_msg(float(time), frame_id, rows, np.asarray(trajectory.t, dtype=float))


def candidates_to_msg(decision: Any, *, time: float, frame_id: str) -> Any:
    """The ``PlanCandidates`` message of a decision."""
    table = decision.candidates
    xy = np.asarray(decision.candidate_xy, dtype=float)
    t_rel = fast_write.candidate_times(decision, xy)
    items = []
    for k, row in enumerate(table.itertuples(index=False)):
        items.append(new(
            CANDIDATE_MSGTYPE,
            index=int(row.candidate), kind=str(row.kind), face=int(row.face),
            t=np.ascontiguousarray(t_rel), x=np.ascontiguousarray(xy[k, :, 0]), y=np.ascontiguousarray(xy[k, :, 1]),
            idp=float(row.idp), fdp=float(row.fdp), lost_progress=float(row.lost_progress), effort=float(row.effort),
            cost=float(row.cost), effective_cost=float(row.effective_cost), static_ok=bool(row.static_ok),
            passive_safe=bool(row.passive_safe), post_collision=bool(row.post_collision), dropped=str(row.dropped),
            chosen=bool(row.chosen), **_ibr_fields(row),
        ))
    phases = list(decision.timings)
    return new(
        CANDIDATES_MSGTYPE, header=header(float(time), frame_id), chosen=int(decision.chosen),
        fallback=bool(decision.fallback), reached_goal=bool(decision.reached_goal), candidates=items,
        timing_phases=phases, timing_ms=np.array([decision.timings[p] for p in phases], dtype=float),
        notes=[str(n) for n in decision.notes], **_pid_group_fields(getattr(decision, "pid_groups", None)),
    )


def _ibr_fields(row: Any) -> dict[str, Any]:
    """A candidate's IBR diagnostics (0 rounds, converged, NaN ESS where the table has none)."""
    return {"ibr_rounds": int(getattr(row, "ibr_rounds", 0)), "ibr_converged": bool(getattr(row, "ibr_converged", True)),
            "ess_min": float(getattr(row, "ess_min", math.nan)), "ess_median": float(getattr(row, "ess_median", math.nan))}


def _pid_group_fields(groups: dict[str, np.ndarray] | None) -> dict[str, np.ndarray]:
    g = groups or {}
    return {
        "pid_group_size": np.asarray(g.get("size", []), dtype=np.uint32),
        "pid_group_rounds": np.asarray(g.get("rounds", []), dtype=np.uint32),
        "pid_group_converged": np.asarray(g.get("converged", []), dtype=bool),
        "pid_group_ess_min": np.asarray(g.get("ess_min", []), dtype=float),
        "pid_group_ess_median": np.asarray(g.get("ess_median", []), dtype=float),
    }


def candidates_from_msg(msg: Any) -> tuple[pd.DataFrame, dict[str, float]]:
    """(one row per candidate, timings ms by phase) of a ``PlanCandidates`` message. Columns as
    in :attr:`Decision.candidates`, plus ``time`` (the header stamp, s)."""
    t = to_sec(msg.header)
    rows = [{
        "time": t, "candidate": int(c.index), "kind": str(c.kind), "face": int(c.face),
        "end_x": float(c.x[-1]) if len(c.x) else math.nan, "end_y": float(c.y[-1]) if len(c.y) else math.nan,
        "static_ok": bool(c.static_ok), "passive_safe": bool(c.passive_safe), "post_collision": bool(c.post_collision),
        "idp": float(c.idp), "fdp": float(c.fdp), "lost_progress": float(c.lost_progress), "effort": float(c.effort),
        "cost": float(c.cost), "effective_cost": float(c.effective_cost), "dropped": str(c.dropped),
        "chosen": bool(c.chosen),
        # Logs written before the IBR diagnostics existed lack these fields.
        "ibr_rounds": int(getattr(c, "ibr_rounds", 0)), "ibr_converged": bool(getattr(c, "ibr_converged", True)),
        "ess_min": float(getattr(c, "ess_min", math.nan)), "ess_median": float(getattr(c, "ess_median", math.nan)),
    } for c in msg.candidates]
    timings = {str(p): float(v) for p, v in zip(msg.timing_phases, msg.timing_ms)}
    return pd.DataFrame(rows), timings


def pid_groups_from_msg(msg: Any) -> pd.DataFrame:
    """One row per PID interaction group of a ``PlanCandidates`` message: ``time``, ``size``,
    ``rounds``, ``converged``, ``ess_min``, ``ess_median`` (empty for logs without them)."""
    cols = {"size": "pid_group_size", "rounds": "pid_group_rounds", "converged": "pid_group_converged",
            "ess_min": "pid_group_ess_min", "ess_median": "pid_group_ess_median"}
    data = {k: np.asarray(getattr(msg, f, []) if getattr(msg, f, None) is not None else []) for k, f in cols.items()}
    frame = pd.DataFrame({k: v.astype(bool) if k == "converged" else v for k, v in data.items()})
    frame.insert(0, "time", to_sec(msg.header))
    return frame


def plan_cycle_from_msg(msg: Any) -> dict[str, Any]:
    """One ``PlanCandidates`` message as the keyword arguments of
    :meth:`mipcli.report.driving.PlanCycles.add`: ``t`` (s), ``fallback``, and the chosen
    candidate's ``kind`` and path (``path_t``, ``path_x``, ``path_y``; None without a chosen one)."""
    chosen = next((c for c in msg.candidates if c.chosen), None)
    cycle: dict[str, Any] = {"t": to_sec(msg.header), "fallback": bool(msg.fallback) or chosen is None}
    if chosen is not None:
        cycle.update(kind=str(chosen.kind), path_t=chosen.t, path_x=chosen.x, path_y=chosen.y)
    return cycle


def _color(r: float, g: float, b: float, a: float) -> Any:
    return new("std_msgs/msg/ColorRGBA", r=float(r), g=float(g), b=float(b), a=float(a))


def markers_msg(decision: Any, *, time: float, frame_id: str) -> Any:
    """A ``MarkerArray``: DELETEALL, then one LINE_STRIP per candidate (namespace ``chosen``,
    ``candidates`` or ``dropped``)."""
    table = decision.candidates
    xy = np.asarray(decision.candidate_xy, dtype=float)
    hdr = header(float(time), frame_id)
    markers = [new("visualization_msgs/msg/Marker", header=hdr, ns="mip", id=0, action=3)]  # DELETEALL
    alive = table.dropped.to_numpy() == ""
    costs = table.effective_cost.to_numpy()[alive]
    lo, hi = (float(costs.min()), float(costs.max())) if costs.size else (0.0, 1.0)
    for k, row in enumerate(table.itertuples(index=False)):
        if row.chosen:
            ns, width, color = "chosen", 0.08, _color(0.1, 0.8, 0.2, 1.0)
        elif row.dropped == "":
            shade = 0.0 if hi <= lo else (float(row.effective_cost) - lo) / (hi - lo)
            ns, width, color = "candidates", 0.03, _color(0.1, 0.3 + 0.5 * shade, 1.0, 0.8 - 0.5 * shade)
        else:
            ns, width, color = "dropped", 0.015, _color(0.9, 0.2, 0.2, 0.35)
        markers.append(new(
            "visualization_msgs/msg/Marker", header=hdr, ns=ns, id=k + 1, type=4, action=0,
            pose=new("geometry_msgs/msg/Pose", orientation=new("geometry_msgs/msg/Quaternion", w=1.0)),
            scale=new("geometry_msgs/msg/Vector3", x=width, y=0.0, z=0.0), color=color,
            points=[point(float(x), float(y)) for x, y in xy[k]],
        ))
    return new(MARKERS_MSGTYPE, markers=markers)


def decision_messages(decision: Any, *, time: float, frame_id: str, include_path: bool = False,
                      topics: dict[str, str] | None = None) -> list[tuple[str, str, Any]]:
    """``[(topic, msgtype, message)]`` of a decision: candidates and markers (and the chosen path
    when ``include_path``). The candidates and markers come already serialised (an
    :class:`~mipcli.log.codecs.fast_write.Encoded`, which :class:`~mipcli.log.LogWriter` writes as
    is and whose attributes read the decoded message) unless :data:`FAST_ENCODING` is off."""
    names = {**TOPICS, **(topics or {})}
    out = []
    if include_path:
        out.append((names["path"], PATH_MSGTYPE, path_to_msg(decision.trajectory, time=time, frame_id=frame_id)))
    out.append((names["candidates"], CANDIDATES_MSGTYPE,
                _encoded(fast_write.encode_candidates, candidates_to_msg, CANDIDATES_MSGTYPE, decision, time, frame_id)))
    out.append((names["markers"], MARKERS_MSGTYPE,
                _encoded(fast_write.encode_markers, markers_msg, MARKERS_MSGTYPE, decision, time, frame_id)))
    return out


FAST_ENCODING = True
"""Whether :func:`decision_messages` returns the candidates and markers pre-serialised by
:mod:`mipcli.log.codecs.fast_write` (same bytes, a fraction of the CPU); False builds rosbags
messages for the writer to serialise (the reference the tests compare against)."""


def _encoded(fast: Any, generic: Any, msgtype: str, decision: Any, time: float, frame_id: str) -> Any:
    """The fast encoder's :class:`~mipcli.log.codecs.fast_write.Encoded` message where it applies,
    else the rosbags message; a decision the fast encoder refuses (a value out of its field's
    range, an odd array shape) goes the generic way, which raises what it always raised."""
    if FAST_ENCODING and fast_write.available(msgtype):
        try:
            return fast(decision, time=time, frame_id=frame_id)
        except (ValueError, TypeError, IndexError, KeyError, AttributeError, OverflowError, struct.error):
            pass
    return generic(decision, time=time, frame_id=frame_id)


__all__ = [
    "TOPICS",
    "plan_cycle_from_msg",
    "CANDIDATES_MSGTYPE",
    "decision_messages",
    "candidates_to_msg",
    "candidates_from_msg",
    "pid_groups_from_msg",
    "markers_msg",
    "path_to_msg",
]
