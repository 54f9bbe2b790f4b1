"""The benchmark: a grid of scenarios x policies x episodes (x sweep values), run in parallel
processes or on a Dask cluster, each episode simulated, logged and scored (docs/benchmark.md).

    from mipcli.bench import BenchGrid, run_benchmark
    table = run_benchmark(BenchGrid(scenarios=("NC-UT",), policies=("mip", "orca"), episodes=2),
                          outdir=Path("bench"), config={}, workers=2)
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pandas as pd

from mipcli.bench.episode import apply_overrides, run_spec
from mipcli.bench.grid import (
    PAPER_POLICIES,
    PAPER_SCENARIOS,
    SMOKE_POLICIES,
    SMOKE_SCENARIOS,
    BenchGrid,
    EpisodeSpec,
    episode_seed,
    parse_sweep,
)
from mipcli.bench.runner import finished_rows, row_path, run_grid, score_table
from mipcli.errors import ConfigError

SCORES_FILE = "scores.csv"
COST_FILE = "cost.csv"


def validate_grid(grid: BenchGrid) -> None:
    """Fail before any work when a scenario or policy name is unknown."""
    from mipcli.policies import available_policies
    from mipcli.sim import list_scenarios

    known_scenarios = set(list_scenarios()["name"])
    unknown = [s for s in grid.scenarios if s not in known_scenarios and not s.endswith(".toml") and ".toml:" not in s]
    if unknown:
        noun = "scenario" if len(unknown) == 1 else "scenarios"
        raise ConfigError(f"unknown {noun} {', '.join(unknown)}; see mip simulate --list")
    known_policies = set(available_policies())
    bad = [p for p in grid.policies if p not in known_policies]
    if bad:
        noun = "policy" if len(bad) == 1 else "policies"
        raise ConfigError(f"unknown {noun} {', '.join(bad)}; known: {', '.join(sorted(known_policies))}")


def run_benchmark(
    grid: BenchGrid,
    *,
    outdir: Path,
    config: dict,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    on_done: Callable[[EpisodeSpec, dict], None] | None = None,
) -> pd.DataFrame:
    """Run the grid and write ``outdir/scores.csv`` (one row per episode) and ``outdir/cost.csv``
    (CPU per simulated second by policy); returns the scores."""
    validate_grid(grid)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    try:
        table = run_grid(grid.specs(), outdir=outdir, config=config, episode_fn=run_spec, workers=workers,
                         scheduler=scheduler, resume=resume, on_done=on_done)
    except BaseException:
        # Interrupted (Ctrl-C, SIGTERM) or failed: the finished episodes still get their table;
        # `--resume` runs the rest.
        done = finished_rows(grid.specs(), outdir)
        if done:
            _write_tables(score_table(done), outdir)
        raise
    return _write_tables(table, outdir)


def _write_tables(table: pd.DataFrame, outdir: Path) -> pd.DataFrame:
    """``scores.csv`` without the per-episode cost, which goes to ``cost.csv`` by policy (CPU time
    differs run to run; the scores must not). Returns the scores."""
    from mipcli.bench.estimate import COST_COLUMNS, cost_table
    from mipcli.metrics.table import write_table

    write_table(table.drop(columns=[c for c in COST_COLUMNS if c in table.columns]), str(outdir / SCORES_FILE))
    cost = cost_table(table)
    if len(cost):
        write_table(cost, str(outdir / COST_FILE))
    return table.drop(columns=[c for c in COST_COLUMNS if c in table.columns])


def read_cost(outdir: Path) -> pd.DataFrame:
    """The grid's ``cost.csv`` (:func:`mipcli.bench.estimate.cost_table`), empty without one."""
    from mipcli.bench.estimate import cost_table

    path = Path(outdir) / COST_FILE
    return pd.read_csv(path) if path.is_file() else cost_table(pd.DataFrame())


__all__ = [
    "BenchGrid",
    "EpisodeSpec",
    "PAPER_POLICIES",
    "PAPER_SCENARIOS",
    "SMOKE_POLICIES",
    "SMOKE_SCENARIOS",
    "SCORES_FILE",
    "COST_FILE",
    "read_cost",
    "apply_overrides",
    "episode_seed",
    "finished_rows",
    "score_table",
    "parse_sweep",
    "row_path",
    "run_benchmark",
    "run_grid",
    "run_spec",
    "validate_grid",
]
