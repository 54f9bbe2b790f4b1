"""How long a benchmark grid will take, before it runs (``mip bench`` prints it).

An episode's cost is its simulated length times its policy's measured CPU cost per simulated
second (simulation with the counterfactual run, the log written and scored, as ``run_spec`` does).
Episodes run until their time limit at most (a goal or a collision ends them sooner), so in
length the estimate is an upper bound; the rates are those of a sparse crowd, and dense
configurations cost more per second (see ``CPU_PER_SIM_SECOND``). Workers divide it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from mipcli.bench.grid import BenchGrid, EpisodeSpec

# CPU seconds per simulated second of one benchmark episode: run_spec's CPU time (process_time) over
# the episode's simulated length, measured on OPEN-LOW-DT (20 s limit, seed 1, after a warm-up
# episode so that imports and numba's compilation are not counted; median of 3) by
# tests/benchmarks/policy_cost.py on the 2-core x86_64 machine of docs/benchmark.md, "Cost",
# 2026-12-24 03:50 UTC at commit 545eff2, load average 5.2-5.6 (other jobs sharing it), one library
# thread; mip again at 04:00 after the planner's commit 8e59ed6, load average 3.1. Fixed costs (log
# writing, scoring) are spread over the 20 s. Variants of mip (mip-fdp-only, ...) cost what mip
# costs; an unknown policy is charged the most expensive baseline. OPEN-LOW-DT is the sparsest
# configuration (about 30 people): in the dense ones the policies that look at every person cost
# more, mip 0.51 (NC-UT), 0.66 (BA-DT) at 545eff2, 0.66 (OPEN-HIGH-DT) and 0.92 (FI-DT-CF) at
# 8e59ed6, DistNav up to 0.42, Risk-RRT up to 0.16 (one run each), so with FI-DT-CF's rates the
# paper's grid takes about 3x this estimate. mip's planner is still changing: re-measure after it
# does.
CPU_PER_SIM_SECOND = {
    "straight": 0.062,  # 1.0 s for 13.3 s (a collision ended it)
    "social-force": 0.017,  # 0.3 s for 20 s
    "orca": 0.019,  # 0.4 s
    "dwa": 0.030,  # 0.6 s
    "dynamic-channel": 0.041,  # 0.9 s
    "crowd-planner": 0.039,  # 0.8 s
    "distnav": 0.074,  # 1.5 s
    "risk-rrt": 0.071,  # 1.2 s for 17.1 s (a collision ended it); 3.05 before its compiled tree
    "mip": 0.26,  # 5.1 s for 20 s (0.24-0.26; 0.30 at 545eff2)
}


def _rate(policy: str) -> float:
    if policy in CPU_PER_SIM_SECOND:
        return CPU_PER_SIM_SECOND[policy]
    if policy.startswith("mip"):
        return CPU_PER_SIM_SECOND["mip"]
    return max(v for k, v in CPU_PER_SIM_SECOND.items() if k != "mip")


def grid_cpu_seconds(specs: Iterable[EpisodeSpec], durations: Mapping[str, float]) -> float:
    """Upper bound of the CPU time (s) of ``specs``: sum over episodes of the policy's
    CPU-per-simulated-second times the scenario's episode length ``durations[scenario]`` (s)."""
    return sum(_rate(s.policy) * float(durations[s.scenario]) for s in specs)


# Per-episode cost, measured by run_spec; not scores (they change with the machine and its load).
COST_COLUMNS = ("cpu_s", "simulated_s")


def cost_table(rows: "pd.DataFrame") -> "pd.DataFrame":
    """CPU per simulated second by policy from a grid's rows: ``policy``, ``episodes``, ``cpu_s``
    (s, the episodes' process CPU time from simulation to score), ``simulated_s`` (s, their
    simulated length) and ``cpu_per_simulated_s`` = cpu_s / simulated_s, the quantity of
    :data:`CPU_PER_SIM_SECOND`. Rows without the cost columns (failed episodes, rows of an older
    run) are left out; empty when none has them."""
    import pandas as pd

    names = ["policy", "episodes", "cpu_s", "simulated_s", "cpu_per_simulated_s"]
    if rows.empty or not set(COST_COLUMNS) <= set(rows.columns):
        return pd.DataFrame(columns=names)
    have = rows.dropna(subset=list(COST_COLUMNS))
    have = have[have["simulated_s"] > 0]
    out = have.groupby("policy", sort=True).agg(episodes=("cpu_s", "size"), cpu_s=("cpu_s", "sum"),
                                                 simulated_s=("simulated_s", "sum")).reset_index()
    out["cpu_per_simulated_s"] = out["cpu_s"] / out["simulated_s"]
    return out[names]


def count_words(n: int, singular: str, plural: str | None = None) -> str:
    """``1 policy``, ``3 policies``."""
    return f"{n} {singular if n == 1 else (plural or singular + 's')}"


def describe_grid(grid: "BenchGrid", *, duration: float | None, workers: int) -> tuple[str, str]:
    """(size, estimate) of a grid in words: ``2 scenarios x 3 policies x 2 episodes = 12 episodes``
    and the upper-bound time on ``workers`` (:func:`grid_cpu_seconds`); ``duration`` (s) is the
    episodes' limit, None for each scenario's own."""
    from mipcli.sim import load_scenario

    specs = grid.specs()
    lengths = {name: float(duration) if duration is not None else load_scenario(name).time_limit
               for name in grid.scenarios}
    factors = [count_words(len(grid.scenarios), "scenario"), count_words(len(grid.policies), "policy", "policies"),
               count_words(grid.episodes, "episode")]
    if grid.sweeps:
        points = len(specs) // (len(grid.scenarios) * len(grid.policies) * grid.episodes)
        factors.append(count_words(points, "sweep point"))
    size = " x ".join(factors) + f" = {count_words(len(specs), 'episode')}"
    return size, format_duration(grid_cpu_seconds(specs, lengths) / max(workers, 1))


def format_duration(seconds: float) -> str:
    """``45 s``, ``12 min``, ``3.5 h`` or ``2.1 days``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    if seconds < 48 * 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


__all__ = ["CPU_PER_SIM_SECOND", "COST_COLUMNS", "cost_table", "grid_cpu_seconds", "format_duration", "describe_grid", "count_words"]
