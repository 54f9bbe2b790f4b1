"""``mip plan``: replay a log and plan at every cycle with the minimally-intrusive planner."""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path
from typing import Annotated, Optional

import typer

from mipcli.scratch import scratch_dir
from mipcli.commands._common import (
    check_paths,
    ConfigOpt,
    OutputOpt,
    QuietOpt,
    SetOpt,
    TopicOpt,
    derived_writer,
    full_config,
    open_input,
    parse_xy,
    progress_bar,
    remaps,
    say,
    say_if_compiling,
)

EXAMPLES = """Examples:
mip plan fixtures/nc_small.mcap -o planned.mcap --goal 30,1.5
mip plan --show-config > planner.toml
mip plan sim.mcap -o p.mcap --config planner.toml --set planner.nid.m=64
"""


def register(app: typer.Typer) -> None:
    @app.command(epilog=EXAMPLES)
    def plan(
        log: Annotated[Optional[str], typer.Argument(metavar="LOG", help="Input log: an MCAP file, a rosbag2 folder, a ROS 1 .bag, or - for standard input.", show_default=False)] = None,
        output: OutputOpt = "-",
        goal: Annotated[Optional[str], typer.Option("--goal", metavar="X,Y", help="Goal in the world frame, m (default: /goal_pose, else the final logged position).", show_default=False)] = None,
        rate: Annotated[Optional[float], typer.Option("--rate", metavar="HZ", help="Planning cycles per second of odometry (default: planner.rate, 10).", show_default=False)] = None,
        seed: Annotated[Optional[int], typer.Option("--seed", metavar="N", help="Seed of the NID sampling (default: planner.seed).", show_default=False)] = None,
        robot: Annotated[Optional[str], typer.Option("--robot", metavar="PRESET", help="Robot preset (unicycle, hunter_se); default: [robot] of the config.", show_default=False)] = None,
        timings: Annotated[Optional[bool], typer.Option("--timings/--no-timings", help="Record each cycle's wall-clock phase timings in /mip/plan/candidates (default: on, off when SOURCE_DATE_EPOCH is set, so that the output is reproducible).", show_default=False)] = None,
        show_config: Annotated[bool, typer.Option("--show-config", help="Print every planner parameter (TOML) and exit.")] = False,
        config: ConfigOpt = None,
        set_: SetOpt = None,
        topic: TopicOpt = None,
        quiet: QuietOpt = False,
    ) -> None:
        """Replay a log and run the minimally-intrusive planner at every cycle.

        Writes /mip/plan/path, /mip/plan/candidates (every candidate's IDP, FDP, cost, verdict,
        timings) and /mip/plan/markers. Missing tracks and awareness are made in-process.

        Configuration: [planner] (mipcli.planning.PlannerConfig) and [robot]; stages run in-process
        read their own tables ([detect], [track], [gaze]).
        """
        if log is not None and not show_config:
            check_paths(output, log)  # before the planner stack takes seconds to import
            say_if_compiling(quiet=quiet)
        from dataclasses import replace

        from mipcli.config import dumps_toml, section
        from mipcli.pipeline import plan as pipeline
        from mipcli.planning.config import planner_config, planner_config_table
        from mipcli.robot import robot_from_config

        cfg = full_config(config, set_)
        params = planner_config(section(cfg, "planner"))
        if seed is not None:
            params = replace(params, seed=int(seed))
        if rate is not None:
            params = replace(params, rate=float(rate))
        if show_config:
            typer.echo(dumps_toml({"planner": _with_stage_defaults(planner_config_table(params))}), nl=False)
            return
        if log is None:
            from mipcli.errors import ConfigError

            raise ConfigError("give a LOG to plan over (or --show-config)")
        robot_table = dict(section(cfg, "robot"))
        if robot is not None:
            robot_table["preset"] = robot
        model = robot_from_config(robot_table)
        goal_xy = parse_xy(goal) if goal is not None else None
        names = remaps(topic, defaults=pipeline.TOPICS)
        with ExitStack() as stack:
            reader = stack.enter_context(open_input(log))
            workdir = stack.enter_context(scratch_dir("plan"))
            summary = pipeline.PlanSummary()
            reader = pipeline.prepare_inputs(reader, config=cfg, workdir=workdir, stack=stack, topics=names,
                                             warn=lambda text: say(f"mip plan: {text}", quiet=quiet), summary=summary)
            for stage in summary.stages_run:
                say(f"mip plan: ran `mip {stage}` in-process", quiet=quiet)
            writer = stack.enter_context(derived_writer(
                output, reader, "plan", planner_config_table(params),
                replaces=[names["path"], names["candidates"], names["markers"]]))
            with progress_bar("planning cycles", quiet=quiet) as update:
                summary = pipeline.run(
                    reader, writer, config=params, robot=model, goal=goal_xy, rate=params.rate, topics=names,
                    on_cycle=update, warn=lambda text: say(f"mip plan: warning: {text}", quiet=quiet),
                    record_timings=_record_timings(timings),
                )
        med = summary.median_timings()
        say(f"mip plan: {summary.cycles} cycles ({summary.fallbacks} braking fallbacks), goal from "
            f"{summary.goal_source}, pedestrians from {summary.pedestrian_source}, flow {summary.flow_source}; median cycle "
            f"{med.get('total', float('nan')):.1f} ms", quiet=quiet)


def _with_stage_defaults(table: dict) -> dict:
    """The planner table with the FDP and flow defaults filled into their pass-through tables."""
    from mipcli.config import build, to_table

    fdp = dict(table.get("fdp", {}))
    try:
        from mipcli.planning.fdp import FDPConfig

        fdp["options"] = to_table(build(FDPConfig, fdp.get("options") or {}, where="planner.fdp.options"))
    except ImportError:  # pragma: no cover
        pass
    from mipcli.flow import FlowConfig

    fdp["flow"] = to_table(build(FlowConfig, fdp.get("flow") or {}, where="planner.fdp.flow"))
    return {**table, "fdp": fdp}


def _record_timings(flag: bool | None) -> bool:
    """--timings/--no-timings, else on unless SOURCE_DATE_EPOCH asks for reproducible files."""
    import os

    return flag if flag is not None else not os.environ.get("SOURCE_DATE_EPOCH")
