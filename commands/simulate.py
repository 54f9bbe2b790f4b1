"""``mip simulate``: run a crowd scenario with a robot policy and write the episode as a log."""

from __future__ import annotations

import contextlib
import os
from typing import Annotated, Optional

import typer

from mipcli.jit import episode_kernels
from mipcli.commands._common import (
    ConfigOpt,
    OutputOpt,
    QuietOpt,
    SeedOpt,
    SetOpt,
    check_paths,
    echo_policies,
    full_config,
    progress,
    say,
    say_if_compiling,
)

EXAMPLES = """Examples:
mip simulate NC-UT -o sim.mcap --seed 3
mip simulate FI-DT --policy orca --sensors none --duration 30 -o - | mip score - -o scores.csv
mip simulate --list-policies
"""


def register(app: typer.Typer) -> None:
    @app.command(epilog=EXAMPLES)
    def simulate(
        scenario: Annotated[
            Optional[str],
            typer.Argument(metavar="SCENARIO", help="A built-in scenario (see --list), or a TOML file (FILE.toml[:VARIANT]).", show_default=False),
        ] = None,
        output: OutputOpt = "-",
        seed: SeedOpt = 0,
        policy: Annotated[str, typer.Option("--policy", metavar="NAME", help="Robot policy by name (see --list-policies).")] = "straight",
        duration: Annotated[Optional[float], typer.Option("--duration", metavar="S", help="Episode length limit, s (default: the scenario's time limit).", show_default=False)] = None,
        sensors: Annotated[str, typer.Option("--sensors", metavar="LIST", help="Comma-separated sensors to write: lidar, scan, camera; 'all' or 'none'.")] = "all",
        counterfactual: Annotated[bool, typer.Option("--counterfactual", help="Also run the episode without the robot and write /sim/counterfactual/pedestrians.")] = False,
        robot: Annotated[Optional[str], typer.Option("--robot", metavar="PRESET", help="Robot preset (unicycle, hunter_se); default: [robot] of the config, else unicycle.", show_default=False)] = None,
        list_: Annotated[bool, typer.Option("--list", help="List the built-in scenarios and exit.")] = False,
        list_policies: Annotated[bool, typer.Option("--list-policies", help="List the robot policies, one a line, and exit.")] = False,
        config: ConfigOpt = None,
        set_: SetOpt = None,
        quiet: QuietOpt = False,
    ) -> None:
        """Simulate a crowd scenario with a robot policy and write the episode as a log.

        The log holds the ground truth (/sim/pedestrians), odometry, tf, the map and the synthetic
        sensors chosen with --sensors. Configuration: [sim] (mipcli.sim.SimParams), [robot], and
        [policy.NAME] for the policy.
        """
        from mipcli.config import build, section, to_table
        from mipcli.errors import ConfigError
        from mipcli.log import LogWriter
        from mipcli.pipeline.simulate import write_episode
        from mipcli.robot import robot_from_config
        from mipcli.sim import SENSOR_NAMES, SimParams, list_scenarios, load_scenario, run_episode

        if list_:
            table = list_scenarios()
            for row in table.itertuples():
                typer.echo(f"{row.name:<18} {row.robot}; {row.description}")
            return
        if list_policies:
            echo_policies()
            return
        if scenario is None:
            raise ConfigError("give a SCENARIO (a name from mip simulate --list, or a TOML file)")
        check_paths(output)
        cfg = full_config(config, set_)
        params = build(SimParams, section(cfg, "sim"), where="sim")
        robot_table = dict(section(cfg, "robot"))
        if robot is not None:
            robot_table["preset"] = robot
        model = robot_from_config(robot_table)
        chosen = _parse_sensors(sensors, SENSOR_NAMES)
        policy_cfg = section(section(cfg, "policy"), policy) if "policy" in cfg else {}
        sc = load_scenario(scenario)
        say(f"simulating {sc.name} with {policy} (seed {seed})", quiet=quiet)
        say_if_compiling(episode_kernels([policy]), quiet=quiet)
        import math

        n_steps = int(math.ceil((sc.time_limit if duration is None else duration) / params.dt))
        sim_bar = progress(iter(range(n_steps)), total=n_steps, description="simulating", quiet=quiet)
        episode = run_episode(
            sc, policy=policy, seed=seed, duration=duration, sensors=chosen, counterfactual=counterfactual,
            robot=model, params=params, policy_config=policy_cfg, on_step=lambda *_: next(sim_bar, None),
        )
        sim_bar.close()
        record = {"scenario": sc.name, "scenario_source": sc.source, "seed": seed, "policy": policy,
                  "policy_config": policy_cfg, "robot": to_table(model), "sensors": list(chosen),
                  "counterfactual": counterfactual, "duration": duration, "sim": to_table(params)}
        # A simulated log is a function of its inputs: unless SOURCE_DATE_EPOCH says otherwise, the
        # provenance time is the episode's own epoch (0), so the same command gives the same bytes.
        with _source_date_epoch("0"):
            with LogWriter(output, command="simulate", params=record, argv=["mip", "simulate", *_argv_tail()]) as writer:
                steps = iter(range(len(episode.robot)))
                bar = progress(steps, total=len(episode.robot), description="writing", quiet=quiet)
                write_episode(episode, writer, on_progress=lambda *_: next(bar, None))
                bar.close()
        o = episode.outcome
        say(f"{o.outcome} at t = {o.time:.2f} s" + (f" ({o.collision_with})" if o.collision_with else ""), quiet=quiet)


@contextlib.contextmanager
def _source_date_epoch(default: str):
    old = os.environ.get("SOURCE_DATE_EPOCH")
    if old is None:
        os.environ["SOURCE_DATE_EPOCH"] = default
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("SOURCE_DATE_EPOCH", None)


def _argv_tail() -> list[str]:
    import sys

    return sys.argv[2:] if len(sys.argv) > 1 and sys.argv[1] == "simulate" else sys.argv[1:]


def _parse_sensors(text: str, known: tuple[str, ...]) -> tuple[str, ...]:
    from mipcli.errors import ConfigError

    words = [w.strip().lower() for w in text.split(",") if w.strip()]
    if words == ["all"]:
        return known
    if words in ([], ["none"]):
        return ()
    bad = [w for w in words if w not in known]
    if bad:
        raise ConfigError(f"--sensors: unknown sensor(s) {', '.join(bad)}; known: {', '.join(known)}, all, none")
    return tuple(s for s in known if s in words)
