"""The time policy: which time a message has, how streams are paired, what happens out of order.

(Also written down in docs/topics.md.)

1. **Time base.** A message's time is its header stamp (``header.stamp``; for tf2 messages the
   stamp of each transform). When a message has no header or its stamp is zero (some drivers
   leave it unset), its log time is used instead. All times are seconds (float64) or
   nanoseconds (int) since the epoch of the log.
2. **Pairing.** A stage that combines two streams (a scan with the odometry, a camera image with
   a lidar sweep) pairs each reference message with the *nearest-in-time* message of the other
   stream, if it is within ``pairing_tolerance`` (default 0.05 s, half a 10 Hz period); otherwise
   the reference message is unpaired and the stage skips it (and says how many it skipped).
   Poses are not paired but interpolated from the transform buffer (``mipcli.tf``).
3. **Order.** Logs are read in log-time order (the reader guarantees it). Within a topic, a
   message whose stamp is older than the newest stamp already accepted on that topic by more
   than ``reorder_slack`` (default 0: any step back) is out of order: with ``out_of_order =
   "drop"`` (default) it is dropped and counted; with ``"error"`` it is a DataError naming the
   topic and times. Equal stamps are kept (duplicates are the stage's business).
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from mipcli.errors import DataError


@dataclass(kw_only=True)
class TimePolicy:
    """Parameters of the time policy (TOML table ``[time]``)."""

    pairing_tolerance: float = 0.05  # s: max |t_ref - t_other| for two messages to pair
    out_of_order: Literal["drop", "error"] = "drop"  # what to do with a stamp that goes back
    reorder_slack: float = 0.0  # s: a step back up to this much is still accepted


def pair_nearest(reference: np.ndarray, other: np.ndarray, *, tolerance: float) -> np.ndarray:
    """For each reference time, the index of the nearest ``other`` time within ``tolerance``, else -1.

    ``other`` must be sorted ascending (stream order). Ties go to the earlier message.
    Times in seconds; O((N + M) log M).
    """
    reference = np.asarray(reference, float)
    other = np.asarray(other, float)
    out = np.full(reference.shape, -1, dtype=np.int64)
    if other.size == 0 or reference.size == 0:
        return out
    if np.any(np.diff(other) < 0):
        raise ValueError("pair_nearest: other times must be sorted")
    hi = np.clip(np.searchsorted(other, reference, side="left"), 0, other.size - 1)
    lo = np.clip(hi - 1, 0, other.size - 1)
    d_hi = np.abs(other[hi] - reference)
    d_lo = np.abs(other[lo] - reference)
    best = np.where(d_lo <= d_hi, lo, hi)
    # Equal times (duplicates): the first of them.
    best = np.searchsorted(other, other[best], side="left")
    dist = np.minimum(d_lo, d_hi)
    ok = dist <= tolerance
    out[ok] = best[ok]
    return out


@dataclass
class OrderGuard:
    """Applies the out-of-order rule per topic as messages stream by."""

    policy: TimePolicy = field(default_factory=TimePolicy)
    dropped: dict[str, int] = field(default_factory=dict)
    _newest: dict[str, float] = field(default_factory=dict)

    def accept(self, topic: str, t: float) -> bool:
        """True if the message at stamp ``t`` (s) on ``topic`` is in order (and records it)."""
        newest = self._newest.get(topic)
        if newest is not None and t < newest - self.policy.reorder_slack:
            if self.policy.out_of_order == "error":
                raise DataError(
                    f"messages out of time order on {topic}: stamp {t:.3f} s after {newest:.3f} s "
                    "(set time.out_of_order=\"drop\" to skip such messages)"
                )
            self.dropped[topic] = self.dropped.get(topic, 0) + 1
            return False
        if newest is None or t > newest:
            self._newest[topic] = t
        return True

    def summary(self) -> str:
        """One line for stderr, empty when nothing was dropped."""
        if not self.dropped:
            return ""
        parts = ", ".join(f"{n} on {topic}" for topic, n in sorted(self.dropped.items()))
        return f"dropped out-of-order messages: {parts}"



class CycleClock:
    """When planning cycles fall: at the first odometry stamp, then at the first stamp at least
    1/rate s after the previous cycle's slot (slots advance by the period, so a late stamp does not
    shift the later ones)."""

    def __init__(self, rate: float) -> None:
        self.period = 1.0 / rate
        self.next = -math.inf

    def due(self, t: float) -> bool:
        """Whether a cycle falls at stamp ``t`` (s); if so, the next slot is booked."""
        if t + 1e-9 < self.next:
            return False
        self.next = max(self.next + self.period, t) if math.isfinite(self.next) else t + self.period
        return True

__all__ = ["CycleClock", "TimePolicy", "pair_nearest", "OrderGuard"]
