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
    """Run the grid and write ``outdir/scores.csv`` (one row per episode); returns the table."""
    from mipcli.metrics.table import write_table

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
            write_table(score_table(done), str(outdir / SCORES_FILE))
        raise
    write_table(table, str(outdir / SCORES_FILE))
    return table


__all__ = [
    "BenchGrid",
    "EpisodeSpec",
    "PAPER_POLICIES",
    "PAPER_SCENARIOS",
    "SMOKE_POLICIES",
    "SMOKE_SCENARIOS",
    "SCORES_FILE",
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
