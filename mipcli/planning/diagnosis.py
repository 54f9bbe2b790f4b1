"""What became of the forward candidates in one planning cycle (docs/method.md, "Progress
against a flow: diagnosis").

``classify_cycle(table, position=, goal=, config=)`` reads one cycle's candidates table (a
:attr:`Decision.candidates` or :func:`mipcli.log.codecs.planning.candidates_from_msg` frame) and
says why the robot did or did not head for the goal. The advance of a candidate is
|p_0 - g| - |p_T - g| (m over the horizon); *forward* means an advance above ``forward`` m,
*retreat* one below -``forward`` m. Categories, first match:

- ``"fallback"``: no candidate survived (nothing chosen);
- ``"forward chosen"``;
- ``"no forward candidate"``: none was generated;
- ``"every forward dropped"``: all were dropped; ``reason`` is the commonest drop reason;
- ``"excluded by no-contact preference"``: a forward survivor had a lower effective cost than
  the choice (only the no-contact preference chooses otherwise);
- ``"lost on cost"``: the cheapest forward survivor cost more; ``term`` is the cost term with
  the largest share of the difference (``idp``, ``fdp``, ``progress``, ``smooth`` weighted by
  ``config``, or ``consistency``, the difference of the discounts).

Beside the category, ``best_advance`` and ``survivor_advance`` are the largest advance of any
candidate and of any survivor (NaN when none survived): against a stream the first is what the
robot could drive and the second what the safety layer lets it, so their gap is the cap.
Which check makes it: for the *fast* candidates (an advance of at least ``fast`` m, 1.6 m = 0.4
m/s over 4 s by default, and clear of the walls), ``fast_passive`` says whether some fast one
passed passive safety and ``fast_survives`` whether some fast one passed every check (so
``fast_passive and not fast_survives`` is a cycle in which the post-check removed them).
``survivor_term``: when the choice advances ``short`` m (0.5) or more less than the fastest
survivor, what made that survivor lose, as for ``"lost on cost"`` (a cost term or
``consistency``) or ``"no-contact preference"`` when its effective cost was lower (""
otherwise).
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pandas as pd

from mipcli.planning.config import PlannerConfig


def classify_cycle(table: pd.DataFrame, *, position: np.ndarray, goal: np.ndarray,
                   config: PlannerConfig | None = None, forward: float = 0.3, fast: float = 1.6,
                   short: float = 0.5) -> dict:
    """One cycle's diagnosis: ``category``, ``reason`` (drop reason, or ""), ``term`` (losing
    cost term, or ""), ``advance`` (m, of the chosen candidate; 0 on a fallback),
    ``retreat`` (the choice is a retreat), ``stop_unsafe`` (the stop failed passive safety),
    ``best_advance`` and ``survivor_advance`` (m, the largest advance of all candidates and of
    the survivors), ``fast_passive`` and ``fast_survives`` (some candidate advancing ``fast`` m or
    more and clear of the walls passed passive safety / every check; both False without one),
    ``survivor_term`` (why the fastest survivor lost when the choice is ``short`` m or more behind
    it, else "")."""
    cfg = config or PlannerConfig()
    goal = np.asarray(goal, dtype=float)[:2]
    d_now = float(np.linalg.norm(np.asarray(position, dtype=float)[:2] - goal))
    advance = d_now - np.hypot(table.end_x.to_numpy() - goal[0], table.end_y.to_numpy() - goal[1])
    dropped = table.dropped.to_numpy().astype(str)
    ok = dropped == ""
    fwd = advance > forward
    stop = (table.kind == "stop").to_numpy()
    out = dict(category="", reason="", term="", advance=0.0, retreat=False,
               stop_unsafe=bool((stop & (dropped == "passive_safety")).any()),
               best_advance=float(advance.max()) if advance.size else float("nan"),
               survivor_advance=float(advance[ok].max()) if ok.any() else float("nan"))
    quick = (advance >= fast) & (dropped != "static")
    out.update(fast_passive=bool((quick & (dropped != "passive_safety")).any()), fast_survives=bool((quick & ok).any()))
    out["survivor_term"] = ""
    chosen = np.flatnonzero(table.chosen.to_numpy())
    if chosen.size == 0:
        return dict(out, category="fallback")
    k = int(chosen[0])
    out.update(advance=float(advance[k]), retreat=bool(advance[k] < -forward))
    eff = table.effective_cost.to_numpy(dtype=float)
    if ok.any():
        best = int(np.flatnonzero(ok)[np.argmax(advance[ok])])
        if advance[best] >= advance[k] + short:
            out["survivor_term"] = ("no-contact preference" if eff[best] < eff[k]
                                    else _losing_term(table.iloc[best], table.iloc[k], cfg))
    if fwd[k]:
        return dict(out, category="forward chosen")
    if not fwd.any():
        return dict(out, category="no forward candidate")
    if not (fwd & ok).any():
        return dict(out, category="every forward dropped", reason=str(Counter(dropped[fwd]).most_common(1)[0][0]))
    live = np.flatnonzero(fwd & ok)
    j = int(live[np.argmin(eff[live])])
    if eff[j] < eff[k]:
        return dict(out, category="excluded by no-contact preference")
    return dict(out, category="lost on cost", term=_losing_term(table.iloc[j], table.iloc[k], cfg))


def _losing_term(a: pd.Series, b: pd.Series, cfg: PlannerConfig) -> str:
    """The cost term with the largest share of candidate ``a``'s excess over the choice ``b``."""
    gap = {"idp": cfg.w_idp * (np.nan_to_num(a.idp) - np.nan_to_num(b.idp)),
           "fdp": cfg.w_fdp * (np.nan_to_num(a.fdp) - np.nan_to_num(b.fdp)),
           "progress": cfg.w_progress * (a.lost_progress - b.lost_progress),
           "smooth": cfg.w_smooth * (a.effort - b.effort),
           "consistency": (a.effective_cost - a.cost) - (b.effective_cost - b.cost)}
    return max(gap, key=gap.get)


__all__ = ["classify_cycle"]
