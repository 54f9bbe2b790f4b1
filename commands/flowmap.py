"""``mip flowmap``: crowd density and velocity fields and their prediction (docs/flow.md)."""

from __future__ import annotations

import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Annotated, Optional

import typer

from mipcli.scratch import scratch_dir
from mipcli.commands._common import (
    check_paths,
    ConfigOpt,
    MapOpt,
    OutputOpt,
    QuietOpt,
    SetOpt,
    TopicOpt,
    derived_writer,
    full_config,
    open_input,
    parse_xy,
    progress,
    remaps,
    say,
)


EXAMPLES = """Examples:
mip flowmap tracked.mcap -o flow.mcap
mip flowmap --from-trajectories seq_eth.txt --format eth_ucy -o eth_flow.mcap
"""


def register(app: typer.Typer) -> None:
    @app.command(epilog=EXAMPLES)
    def flowmap(
        log: Annotated[Optional[str], typer.Argument(
            metavar="LOG", help="Input log: an MCAP file, a rosbag2 folder, a ROS 1 .bag, or - for standard input "
            "(omit with --from-trajectories).", show_default=False)] = None,
        output: OutputOpt = "-",
        from_trajectories: Annotated[Optional[Path], typer.Option(
            "--from-trajectories", metavar="FILE",
            help="Build tracks and flow from a trajectory table instead of a log: ETH/UCY 'frame id x y', "
            "ETH obsmat 'frame id x z y vx vz vy' or Juelich PeTrack 'id frame x y z'.", show_default=False)] = None,
        fmt: Annotated[str, typer.Option("--format", metavar="FORMAT", help="Trajectory table format: auto (by column count and "
            "values; an ambiguous file is refused), eth_ucy, obsmat or petrack.")] = "auto",
        fps: Annotated[Optional[float], typer.Option(
            "--fps", metavar="HZ", help="Frame rate of the trajectory table (default: ETH/UCY 25; obsmat from its velocity "
            "columns; PeTrack from its header or file name).", show_default=False)] = None,
        unit: Annotated[str, typer.Option("--unit", metavar="UNIT", help="Unit of the trajectory table: auto, m or cm.")] = "auto",
        geometry: Annotated[Optional[Path], typer.Option(
            "--geometry", metavar="FILE.xml",
            help="Walls for a trajectory table: a JuPedSim/JPSreport geometry XML (as the Juelich archive ships).",
            show_default=False)] = None,
        frame_id: Annotated[str, typer.Option(
            "--frame-id", metavar="FRAME", help="Frame written for a trajectory table's coordinates.")] = "map",
        map_: MapOpt = None,
        goal: Annotated[Optional[str], typer.Option(
            "--goal", metavar="X,Y", help="Goal in the world frame, m, for a grid spanning the robot's route "
            "(default: /goal_pose).", show_default=False)] = None,
        rate: Annotated[Optional[float], typer.Option(
            "--rate", metavar="HZ", help="Outputs per second of track time (default: flow.output_rate, 1).",
            show_default=False)] = None,
        full_scale: Annotated[float, typer.Option(
            "--full-scale", metavar="DENSITY", help="Density (1/m^2) shown as 100 in /mip/flow/density_grid.")] = 4.0,
        config: ConfigOpt = None,
        set_: SetOpt = None,
        topic: TopicOpt = None,
        quiet: QuietOpt = False,
    ) -> None:
        """Crowd flow fields and their prediction: /mip/tracks -> /mip/flow/*.

        Writes /mip/flow/current and /mip/flow/prediction (mip_msgs/FlowField: kernel density and
        velocity, predicted by continuity + momentum over flow.horizon) and /mip/flow/density_grid
        (OccupancyGrid for Foxglove). Missing tracks are made in-process.

        Configuration: the [flow] table of --config (mipcli.flow.FlowConfig); stages run in-process
        read their own tables.
        """
        check_paths(output, log, None if from_trajectories is None else str(from_trajectories))
        from dataclasses import replace

        from mipcli.config import build, section, to_table
        from mipcli.errors import ConfigError
        from mipcli.flow import FlowConfig
        from mipcli.log import LogWriter
        from mipcli.log.frames import load_static_map
        from mipcli.pipeline import flowmap as pipeline

        cfg = full_config(config, set_)
        params = build(FlowConfig, section(cfg, "flow"), where="flow")
        if rate is not None:
            if not rate > 0:
                raise ConfigError(f"--rate must be positive, not {rate}")
            params = replace(params, output_rate=float(rate))
        if not full_scale > 0:
            raise ConfigError(f"--full-scale must be positive, not {full_scale}")
        names = remaps(topic, defaults=pipeline.TOPICS)
        replaced = [names[role] for role in pipeline.OUTPUTS]
        if (log is None) == (from_trajectories is None):
            raise ConfigError("give either a LOG or --from-trajectories FILE")
        if geometry is not None and (from_trajectories is None or map_ is not None):
            raise ConfigError("--geometry goes with --from-trajectories, instead of --map")
        if from_trajectories is not None:
            from mipcli.trajectories import read_jps_geometry, read_trajectories

            table = read_trajectories(from_trajectories, format=fmt, fps=fps, unit=unit)  # type: ignore[arg-type]
            say(f"mip flowmap: {from_trajectories} read as {table.attrs['format']} at {table.attrs['fps']:g} fps "
                f"(from {table.attrs['fps_source']})", quiet=quiet)
            for note in table.attrs["notes"]:
                say(f"mip flowmap: warning: {note}", quiet=quiet)
            static_map = load_static_map(None, map_path=map_) if map_ is not None else None
            if geometry is not None:
                static_map = read_jps_geometry(geometry, inside=table[["x_m", "y_m"]].to_numpy())
            with LogWriter(output, command="flowmap", params=to_table(params), argv=["mip", *sys.argv[1:]]) as writer:
                summary = pipeline.run_trajectories(
                    table, writer, config=params, static_map=static_map, frame_id=frame_id, full_scale=full_scale,
                    topics=names,
                    progress=lambda items: progress(items, total=len(items), description="flow", quiet=quiet),
                )
        else:
            goal_xy = parse_xy(goal) if goal is not None else None
            with ExitStack() as stack:
                reader = stack.enter_context(open_input(log))
                workdir = stack.enter_context(scratch_dir("flowmap"))
                summary = pipeline.FlowmapSummary()
                reader = pipeline.prepare_tracks(
                    reader, config=cfg, workdir=workdir, stack=stack, topics=names, summary=summary,
                    warn=lambda text: say(f"mip flowmap: {text}", quiet=quiet),
                )
                for stage in summary.stages_run:
                    say(f"mip flowmap: ran `mip {stage}` in-process", quiet=quiet)
                static_map = load_static_map(reader, map_path=map_)
                writer = stack.enter_context(derived_writer(output, reader, "flowmap", to_table(params),
                                                            replaces=replaced))
                pipeline.run(
                    reader, writer, config=params, static_map=static_map, goal=goal_xy, topics=names,
                    full_scale=full_scale, summary=summary,
                    progress=lambda items: progress(items, total=reader.message_count, description="flow", quiet=quiet),
                    warn=lambda text: say(f"mip flowmap: warning: {text}", quiet=quiet),
                )
        say(f"mip flowmap: {summary.outputs} flow outputs from {summary.track_frames} track frames "
            f"({summary.source}); median {summary.median_ms:.0f} ms each", quiet=quiet)
