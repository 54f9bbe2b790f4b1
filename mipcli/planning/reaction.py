"""Who has been seen reacting to the robot: evidence of awareness from motion, not from heading.

The body-heading test (:func:`mipcli.awareness.body_heading_aware`) calls everyone who faces
the robot aware, so a distracted walker heading straight at it passes as aware: the one person
a robot creeping toward "aware" people must not meet while moving (docs/benchmark.md, "Against
the stream"). Olivier et al. (2012) describe what an aware walker does instead: once the minimal
predicted distance (MPD) to the other falls below about 1 m, it raises it (the reaction phase) and
then holds it (regulation). :class:`ReactionMemory` watches the MPD of each pedestrian's
constant-velocity path to the robot's position,

    MPD_i(t) = | (p_i - r) + v_i t* |,   t* = max(0, -(p_i - r) . v_i / |v_i|^2)     (m),

and calls a pedestrian *reacting* when the mean MPD over the newer half of the last ``window`` s
exceeds the mean over the older half by ``rise`` m or more (each half with at least three
observations), and keeps that for ``memory`` s (the regulation phase holds the raised MPD, so the
rise is seen once). Halves' means, not single values: a tracked velocity's noise moves the MPD
of someone 3 m away by about 0.17 m from one cycle to the next (0.1 m/s per component, docs/
simulation.md), and a rise above the window's minimum would see a reaction in everyone; a real
one takes the MPD from near 0 to about 1 m within a second (Olivier et al.). A standing pedestrian (below ``min_speed``) keeps the flag
it has: it walks into nobody. The robot's position is taken as fixed for the MPD: a robot that
creeps toward someone barely moves the line of that person's walk, and one that turns away is
clear of them anyway.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from mipcli.planning.safety import closest_approach


def minimal_predicted_distance(positions: np.ndarray, velocities: np.ndarray, robot_xy: np.ndarray) -> np.ndarray:
    """(n,) MPD (m) of each constant-velocity path to the point ``robot_xy``: the closest it
    comes from now on (the current distance for someone walking away or standing)."""
    return closest_approach(robot_xy, positions, velocities)[1][0]


class ReactionMemory:
    """Per pedestrian id, the MPD history of the last ``window`` s and the last time a rise of
    ``rise`` m was seen; :meth:`update` returns who counts as reacting now."""

    def __init__(self, *, window: float = 2.0, rise: float = 0.3, memory: float = 3.0, min_speed: float = 0.3) -> None:
        self.window, self.rise, self.memory, self.min_speed = float(window), float(rise), float(memory), float(min_speed)
        self._history: dict[int, deque[tuple[float, float]]] = {}
        self._reacted: dict[int, float] = {}

    def update(self, *, ids: np.ndarray, positions: np.ndarray, velocities: np.ndarray, robot_xy: np.ndarray,
               t: float, standing_flags: np.ndarray | None = None) -> np.ndarray:
        """(n,) bool: reacting within the last ``memory`` s; standing people get ``standing_flags``
        (default False)."""
        ids = np.asarray(ids).reshape(-1)
        mpd = minimal_predicted_distance(positions, velocities, robot_xy)
        speed = np.linalg.norm(np.asarray(velocities, dtype=float), axis=1)
        out = np.zeros(ids.size, dtype=bool)
        for k, i in enumerate(ids.tolist()):
            hist = self._history.setdefault(int(i), deque())
            hist.append((float(t), float(mpd[k])))
            while hist and hist[0][0] < t - self.window - 1e-9:
                hist.popleft()
            if speed[k] >= self.min_speed and self._risen(hist, t):
                self._reacted[int(i)] = float(t)
            out[k] = t - self._reacted.get(int(i), -np.inf) <= self.memory + 1e-9
        if standing_flags is not None:
            standing = speed < self.min_speed
            out[standing] = np.asarray(standing_flags, dtype=bool).reshape(ids.size)[standing]
        # Forget people not seen for a while, so a long run does not grow without bound.
        stale = [i for i, h in self._history.items() if h and h[-1][0] < t - max(self.window, self.memory) - 5.0]
        for i in stale:
            self._history.pop(i, None)
            self._reacted.pop(i, None)
        return out

    def _risen(self, hist: deque[tuple[float, float]], t: float) -> bool:
        middle = t - 0.5 * self.window
        older = [d for s, d in hist if s < middle - 1e-9]
        newer = [d for s, d in hist if s >= middle - 1e-9]
        if len(older) < 3 or len(newer) < 3:
            return False
        return float(np.mean(newer)) - float(np.mean(older)) >= self.rise - 1e-12


__all__ = ["ReactionMemory", "minimal_predicted_distance"]
