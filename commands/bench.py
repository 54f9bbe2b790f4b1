"""`mip bench`: run the benchmark grid, score every episode and write the report."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Optional

import typer

from mipcli.commands._common import (
    ConfigOpt,
    QuietOpt,
    SetOpt,
    echo_policies,
    full_config,
    progress_bar,
    say,
    say_if_compiling,
)
from mipcli.errors import EXIT_USAGE, MipError
from mipcli.jit import episode_kernels

DEFAULT_EPISODES = 40


def _names(text: str | None, default: tuple[str, ...]) -> tuple[str, ...]:
    if not text:
        return default
    return tuple(n.strip() for n in text.split(",") if n.strip())


EXAMPLES = """Examples:
mip bench --smoke -o /tmp/smoke
mip bench --scenarios NC-UT,FI-DT --policies mip,orca --episodes 5 -o bench/
mip bench -o bench/ --yes --workers 2
mip bench --list-policies
"""


class _ConfirmationNeeded(MipError):
    """The full grid asked for without --yes: a command-line matter (exit 2)."""

    exit_code = EXIT_USAGE


def register(app: typer.Typer) -> None:
    @app.command(epilog=EXAMPLES)
    def bench(
        output: Annotated[Path, typer.Option("-o", "--output", metavar="DIR", help="Folder for episode logs, scores.csv, cost.csv and the report.")] = Path("bench"),
        scenarios: Annotated[Optional[str], typer.Option("--scenarios", metavar="A,B", help="Comma-separated scenarios (default: the paper's 12 configurations + 2 open-terrain densities).", show_default=False)] = None,
        policies: Annotated[Optional[str], typer.Option("--policies", metavar="P,Q", help="Comma-separated policies (default: mip and every baseline; see --list-policies).", show_default=False)] = None,
        episodes: Annotated[Optional[int], typer.Option("--episodes", metavar="N", help=f"Episodes per scenario and policy (default: {DEFAULT_EPISODES}).", show_default=False)] = None,
        seed: Annotated[int, typer.Option("--seed", metavar="N", help="Base seed; episode seeds derive from it, the scenario and the index, never from the policy.")] = 0,
        workers: Annotated[int, typer.Option("--workers", metavar="N", help="Parallel worker processes (default: all cores).", show_default=False)] = 0,
        scheduler: Annotated[Optional[str], typer.Option("--scheduler", metavar="local|tcp://HOST:PORT", help="Run on Dask: 'local' (a LocalCluster) or a scheduler's address (needs mipcli[cluster]).", show_default=False)] = None,
        resume: Annotated[bool, typer.Option("--resume", help="Skip episodes whose results are already in DIR.")] = False,
        smoke: Annotated[bool, typer.Option("--smoke", help="A reduced grid for CI: 2 scenarios x 3 policies x 2 episodes, each long enough to reach the goal (45 s with the default robot).")] = False,
        sweep: Annotated[Optional[list[str]], typer.Option("--sweep", metavar="PARAM=V1,V2", help="Ablation sweep, repeatable: max_speed=1.0,1.5 / horizon=0,2,4 / ratio=1,5,9 / any section.key.", show_default=False)] = None,
        sensors: Annotated[str, typer.Option("--sensors", metavar="LIST", help="Sensors to keep in the episode logs (none, all, or lidar,scan,camera).")] = "none",
        duration: Annotated[Optional[float], typer.Option("--duration", metavar="S", help="Episode time limit override, s.", show_default=False)] = None,
        report: Annotated[bool, typer.Option("--report/--no-report", help="Write the HTML/Markdown report into DIR/report (default), or not.", show_default=False)] = True,
        yes: Annotated[bool, typer.Option("--yes", "-y", help="Run the full grid (no --scenarios, --episodes or --smoke), which takes hours.")] = False,
        list_policies: Annotated[bool, typer.Option("--list-policies", help="List the robot policies, one a line, and exit.")] = False,
        config: ConfigOpt = None,
        set_: SetOpt = None,
        quiet: QuietOpt = False,
    ) -> None:
        """Run scenarios x policies x episodes, score every episode and write the report.

        Writes one MCAP log per episode, DIR/scores.csv, DIR/cost.csv (CPU seconds per simulated
        second by policy, also printed) and the report (DIR/report/). Every policy
        meets the same crowds. The size of the grid and an estimate of its time are printed first;
        the full grid runs only with --yes.
        """
        from mipcli.bench import (
            PAPER_POLICIES,
            PAPER_SCENARIOS,
            SMOKE_POLICIES,
            SMOKE_SCENARIOS,
            COST_FILE,
            BenchGrid,
            parse_sweep,
            read_cost,
            run_benchmark,
            validate_grid,
        )
        from mipcli.bench.estimate import count_words, describe_grid
        from mipcli.bench.grid import smoke_duration
        from mipcli.config import section
        from mipcli.robot import robot_from_config
        from mipcli.sim import SENSOR_NAMES

        if list_policies:
            echo_policies()
            return
        cfg = full_config(config, set_)
        bench_cfg = cfg.setdefault("bench", {})
        if sensors == "all":
            bench_cfg["sensors"] = list(SENSOR_NAMES)
        elif sensors != "none":
            bench_cfg["sensors"] = [s.strip() for s in sensors.split(",") if s.strip()]
        if smoke:
            grid = BenchGrid(scenarios=_names(scenarios, SMOKE_SCENARIOS), policies=_names(policies, SMOKE_POLICIES),
                             episodes=2 if episodes is None else episodes, base_seed=seed)
            validate_grid(grid)
            if duration is None:
                duration = smoke_duration(grid.scenarios, max_speed=robot_from_config(section(cfg, "robot")).max_speed)
            bench_cfg.setdefault("duration", duration)
        else:
            grid = BenchGrid(scenarios=_names(scenarios, PAPER_SCENARIOS), policies=_names(policies, PAPER_POLICIES),
                             episodes=DEFAULT_EPISODES if episodes is None else episodes, base_seed=seed,
                             sweeps=tuple((k, tuple(v)) for k, v in map(parse_sweep, sweep or [])))
            validate_grid(grid)
            if duration is not None:
                bench_cfg["duration"] = duration
        n_workers = workers or os.cpu_count() or 1
        total = len(grid.specs())
        size, estimate = describe_grid(grid, duration=bench_cfg.get("duration"), workers=n_workers)
        where = f"{count_words(n_workers, 'worker')}" + (f" via Dask {scheduler}" if scheduler else "")
        full = scenarios is None and episodes is None and not smoke
        if full and not yes:
            say(f"benchmark: {size}, up to about {estimate} on {where} (measured per-episode rates; docs/benchmark.md)")
            raise _ConfirmationNeeded("the full grid runs only with --yes (or choose --scenarios, --episodes or --smoke)")
        say(f"benchmark: {size} on {where}; up to about {estimate}", quiet=quiet)
        say_if_compiling(episode_kernels(grid.policies), quiet=quiet)

        failures: list[str] = []
        finished = 0
        with progress_bar("episodes", total=total, quiet=quiet) as update:

            def done(spec, row) -> None:
                nonlocal finished
                if row.get("error"):
                    failures.append(f"{spec.scenario}/{spec.variant}/ep{spec.episode}: {row['error']}")
                finished += 1
                update(finished)

            table = run_benchmark(grid, outdir=output, config=cfg, workers=n_workers, scheduler=scheduler,
                                  resume=resume, on_done=done)
        for line in failures:
            say(f"failed: {line}", quiet=quiet)
        say(f"scores: {output / 'scores.csv'} ({count_words(len(table), 'episode')}, {len(failures)} failed)", quiet=quiet)
        cost = read_cost(output)
        if len(cost):
            rates = ", ".join(f"{r.policy} {r.cpu_per_simulated_s:.2f}" for r in cost.itertuples())
            say(f"CPU s per simulated second: {rates} ({output / COST_FILE})", quiet=quiet)
        if report:
            from mipcli.report import summary_report

            result = summary_report(scores=table, folder=output / "report", title="mip bench")
            say(f"report: {result.html}", quiet=quiet)

