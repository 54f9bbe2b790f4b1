"""CPU seconds per simulated second of one benchmark episode, per policy (the table of ``mip bench``'s estimate).

    python tests/benchmarks/policy_cost.py [--policies mip,orca,...] [--scenarios OPEN-LOW-DT]
        [--duration 20] [--seed 1] [--repeats 1]

Measures what :data:`mipcli.bench.estimate.CPU_PER_SIM_SECOND` holds: the CPU time
(``time.process_time``) of :func:`mipcli.bench.episode.run_spec` (simulation with the
counterfactual run, the log written, scored from the log, with the default configuration, as
``mip bench`` runs an episode) over the episode's simulated length (``execution_time_s``: a goal or
a collision ends it before ``--duration``). Each policy first runs a 2 s warm-up episode, so that
imports and numba's compilation or cache loading are not counted. Library threads are limited to
one (a grid runs one episode per core). Policies run one after another, never in parallel; with
``--repeats`` > 1 the median is reported. Prints a row per policy with the load average before and
after it, then the entries to paste into ``CPU_PER_SIM_SECOND`` (measured on OPEN-LOW-DT); other
``--scenarios`` (comma-separated) show how much a denser crowd costs.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time

import numpy as np
from threadpoolctl import threadpool_limits

from mipcli.bench.episode import run_spec
from mipcli.bench.estimate import CPU_PER_SIM_SECOND
from mipcli.bench.grid import PAPER_POLICIES, EpisodeSpec
from mipcli.config import load_config

WARMUP_S = 2.0


def load() -> str:
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def episode_cost(policy: str, *, scenario: str, duration: float, seed: int, outdir: str) -> tuple[float, float, str]:
    """(CPU s, simulated s, outcome) of one ``run_spec`` episode of ``policy``."""
    config = load_config(None, ())
    config.setdefault("bench", {})["duration"] = duration
    spec = EpisodeSpec(scenario=scenario, policy=policy, episode=0, seed=seed)
    c0 = time.process_time()
    row = run_spec(spec, outdir, config)
    return time.process_time() - c0, float(row["execution_time_s"]), str(row["outcome"])


def measure(scenario: str, policies: list[str], *, duration: float, seed: int, repeats: int, tmp: str) -> None:
    """Print the table of ``policies`` on ``scenario`` and its ``CPU_PER_SIM_SECOND`` entries."""
    print(f"{scenario}, {duration:.0f} s limit, seed {seed}, run_spec with the default configuration, "
          f"1 library thread, {repeats} timed episode(s) per policy after a {WARMUP_S:.0f} s warm-up")
    print(f"{'policy':<16} {'outcome':<10} {'sim s':>6} {'CPU s':>7} {'CPU/sim s':>9} {'min-max':>13} {'table':>6}  "
          "load before -> after")
    rates: dict[str, float] = {}
    notes: dict[str, str] = {}
    for policy in policies:
        before = load()
        episode_cost(policy, scenario=scenario, duration=WARMUP_S, seed=seed, outdir=os.path.join(tmp, "warm"))
        runs = [episode_cost(policy, scenario=scenario, duration=duration, seed=seed, outdir=os.path.join(tmp, f"run{i}"))
                for i in range(repeats)]
        each = [cpu / sim for cpu, sim, _ in runs]
        rate = statistics.median(each)
        cpu, sim, outcome = runs[0]
        rates[policy] = rate
        ended = "" if outcome == "timeout" else f" ({'a collision' if outcome == 'collision' else outcome} ended it)"
        notes[policy] = f"{rate * sim:.1f} s for {sim:.1f} s{ended}"
        old = CPU_PER_SIM_SECOND.get(policy)
        print(f"{policy:<16} {outcome:<10} {sim:>6.1f} {cpu:>7.2f} {rate:>9.3f} {f'{min(each):.3f}-{max(each):.3f}':>13} "
              f"{'' if old is None else f'{old:.2f}':>6}  {before} -> {load()}", flush=True)
    print(f"\nCPU_PER_SIM_SECOND entries ({scenario}):")
    for policy, rate in rates.items():
        print(f'    "{policy}": {rate:.2g},  # {notes[policy]}')
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policies", default=",".join(("straight", *PAPER_POLICIES)))
    ap.add_argument("--scenarios", default="OPEN-LOW-DT", help="comma-separated; the table is OPEN-LOW-DT's")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}")
    with threadpool_limits(1), tempfile.TemporaryDirectory() as tmp:
        for scenario in args.scenarios.split(","):
            measure(scenario, args.policies.split(","), duration=args.duration, seed=args.seed, repeats=args.repeats, tmp=tmp)


if __name__ == "__main__":
    main()
