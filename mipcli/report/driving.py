"""Who drove the robot in a log, and what the planner decided in each cycle.

A log's ``/mip/plan/*`` topics are not always what moved the robot: ``mip plan`` replays a
recorded log, so over a log driven by another policy (``mip simulate --policy straight``, a real
robot) its choices are what the planner *would* have done. A report must say so, and show where
the planner would have acted differently from what the robot did.

- :func:`who_drove`: the driving policy (from ``/sim/outcome``, else the ``simulate`` step of the
  provenance chain) and whether a ``plan`` step replayed the log afterwards.
- :class:`PlanCycles`: per planning cycle, the chosen candidate's kind, whether the cycle fell
  back to braking, and the speed the chosen path starts at and reaches ``ahead`` s later; the
  cycles that brake.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Driving:
    """``driver``: the policy that moved the robot ("" unknown); ``source``: where that was
    read; ``replayed``: a ``mip plan`` step ran over the log after it was recorded, so the
    planner's topics in it were not executed."""

    driver: str = ""
    source: str = ""
    replayed: bool = False

    @property
    def driver_text(self) -> str:
        if self.driver:
            return f"the {self.driver} policy" if self.source else self.driver
        return "whatever recorded the log (neither /sim/outcome nor a simulate step names it)"

    def banner(self) -> str:
        """One sentence for the top of a page: who drove, and for a replay that the plan shown
        did not move the robot ("" when there is nothing to say)."""
        if self.replayed:
            return (f"The plan was not executed: the robot was driven by {self.driver_text}; the planner's choices "
                    "(mip plan, replayed over the log) are shown but did not move the robot.")
        if self.driver:
            return f"The robot was driven by {self.driver_text} ({self.source})."
        return ""


def who_drove(*, provenance: list[dict[str, Any]], outcome_policy: str = "") -> Driving:
    """The driving policy and whether the planner's output is a replay.

    ``provenance``: the log's ``mip.provenance`` records oldest first
    (:attr:`mipcli.log.LogReader.provenance`); ``outcome_policy``: the policy of ``/sim/outcome``
    ("" without one). ``mip plan`` never moves a robot (it reads recorded odometry), so any
    ``plan`` step makes the log a replay; the driver is the outcome's policy, else the policy
    parameter of the last ``simulate`` step before the first ``plan`` step, else, for an
    imported log, the recorded robot."""
    commands = [str(step.get("command", "")) for step in provenance]
    first_plan = commands.index("plan") if "plan" in commands else len(commands)
    replayed = first_plan < len(commands)
    if outcome_policy:
        return Driving(driver=outcome_policy, source="/sim/outcome", replayed=replayed)
    for step in reversed(provenance[:first_plan]):
        params = step.get("params")
        if step.get("command") == "simulate" and isinstance(params, dict) and params.get("policy"):
            return Driving(driver=str(params["policy"]), source="the simulate step's parameters", replayed=replayed)
    if "import" in commands[:first_plan]:
        return Driving(driver="the recorded robot (an imported log)", replayed=replayed)
    return Driving(replayed=replayed)


@dataclass
class PlanCycles:
    """The planner's decision per cycle (``/mip/plan/candidates``), gathered with :meth:`add`
    (:func:`mipcli.pipeline.report.record_cycles` feeds it while an episode log is read).

    Per cycle: ``t`` (s, the cycle stamp), ``fallback`` (nothing survived the checks: the
    braking trajectory), ``kind`` (the chosen candidate's kind, "" for a fallback),
    ``start_speed`` and ``planned_speed`` (m/s: the chosen path's speed over its first step, and
    over the step ending ``ahead`` s after the cycle; NaN for a fallback, whose path is not a
    candidate). ``ahead`` = 1 s: long enough for the robot's acceleration limit to show the
    speed the path settles to, short enough to be the near-term command.
    """

    ahead: float = 1.0
    brake_margin: float = 0.1
    t: list[float] = field(default_factory=list)
    fallback: list[bool] = field(default_factory=list)
    kind: list[str] = field(default_factory=list)
    start_speed: list[float] = field(default_factory=list)
    planned_speed: list[float] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.t)

    def add(self, *, t: float, fallback: bool, kind: str = "", path_t: Any = None, path_x: Any = None,
            path_y: Any = None) -> None:
        """Record one cycle: its stamp ``t`` (s), whether it fell back to braking, and the chosen
        candidate's ``kind`` and path (``path_t`` s, ``path_x``, ``path_y`` m; None for a
        fallback). :func:`mipcli.log.codecs.planning.plan_cycle_from_msg` reads these from a
        ``/mip/plan/candidates`` message."""
        self.t.append(float(t))
        self.fallback.append(bool(fallback) or path_t is None)
        self.kind.append(str(kind) if path_t is not None else "")
        start, later = np.nan, np.nan
        if path_t is not None:
            t_, x, y = (np.asarray(v, dtype=float) for v in (path_t, path_x, path_y))
            if t_.size >= 2:
                speed = np.hypot(np.diff(x), np.diff(y)) / np.maximum(np.diff(t_), 1e-9)
                start = float(speed[0])
                later = float(speed[min(int(np.searchsorted(t_[1:], self.ahead - 1e-9)), speed.size - 1)])
        self.start_speed.append(start)
        self.planned_speed.append(later)

    def braked(self) -> np.ndarray:
        r"""(C,) bool: the cycles where the planner braked: a fallback, a chosen ``stop``, or a
        chosen path that slows down, :math:`v_{ahead} < v_{start} - m` with the margin
        :math:`m` = ``brake_margin`` m/s (so the tracker's small speed corrections do not
        count)."""
        start, later = np.asarray(self.start_speed, float), np.asarray(self.planned_speed, float)
        with np.errstate(invalid="ignore"):
            slows = later < start - self.brake_margin
        return np.asarray(self.fallback, bool) | (np.asarray(self.kind) == "stop") | slows

    def period(self) -> float:
        """The median time between cycles, s (0.1 s with fewer than two cycles)."""
        return float(np.median(np.diff(self.t))) if len(self.t) > 1 else 0.1


__all__ = ["Driving", "PlanCycles", "who_drove"]
