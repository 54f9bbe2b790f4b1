"""Options and I/O helpers shared by every subcommand.

A stage command is a few lines with these::

    from mipcli.commands._common import (LogArg, OutputOpt, ConfigOpt, SetOpt, QuietOpt, TopicOpt,
                                         stage_params, remaps, open_input, derived_writer, progress)

    def register(app):
        @app.command()
        def track(log: LogArg, output: OutputOpt = "-", config: ConfigOpt = None,
                  set_: SetOpt = None, topic: TopicOpt = None, quiet: QuietOpt = False):
            \"\"\"Track pedestrians.\"\"\"
            params = stage_params(TrackParams, "track", config, set_)
            names = remaps(topic, defaults={"tracks": "/mip/tracks"})
            with open_input(log) as reader, derived_writer(output, reader, "track", params,
                                                          replaces=[names["tracks"]]) as writer:
                for m in progress(reader.messages(), total=reader.message_count, quiet=quiet):
                    writer.copy(m)
                    ...

Data goes to files or stdout; progress and messages go to stderr (:func:`say`).
"""

from __future__ import annotations

import sys
from pathlib import Path
from contextlib import contextmanager
from typing import Annotated, Any, Callable, Iterable, Iterator, Optional, TypeVar

import typer

from mipcli.config import build, load_config, section
from mipcli.errors import ConfigError
from mipcli.log import LogReader, LogWriter, open_log

T = TypeVar("T")

# -- options (use as parameter annotations) ------------------------------------------------------
LogArg = Annotated[
    str,
    typer.Argument(
        metavar="LOG",
        help="Input log: an MCAP file, a rosbag2 folder, a ROS 1 .bag, or - for standard input.",
        show_default=False,
    ),
]
OutputOpt = Annotated[
    str,
    typer.Option(
        "-o",
        "--output",
        metavar="OUT",
        help="Output: FILE.mcap, a folder name (written as a rosbag2 bag for ros2 bag play), "
        "or - for standard output (an MCAP stream for a pipe).",
    ),
]
ConfigOpt = Annotated[
    Optional[Path],
    typer.Option("--config", metavar="FILE", help="TOML configuration (a table per stage; see docs/).", show_default=False),
]
SetOpt = Annotated[
    Optional[list[str]],
    typer.Option(
        "--set",
        metavar="SECTION.KEY=VALUE",
        help="Override one configuration value (TOML syntax for the value); repeatable.",
        show_default=False,
    ),
]
SeedOpt = Annotated[int, typer.Option("--seed", metavar="N", help="Seed of every random draw (same seed, same output).")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar or notes on stderr.")]
TopicOpt = Annotated[
    Optional[list[str]],
    typer.Option(
        "--topic",
        metavar="NAME=TOPIC",
        help="Read or write a topic under another name (NAME is the role or default topic); repeatable.",
        show_default=False,
    ),
]


MapOpt = Annotated[
    Optional[Path],
    typer.Option(
        "--map",
        metavar="MAP.yaml",
        help="Static map as a ROS map_server YAML + image (default: the log's /map OccupancyGrid).",
        show_default=False,
    ),
]


# -- configuration ----------------------------------------------------------------------------------
def stage_params(cls: type[T], name: str, config: Path | str | None, overrides: list[str] | None) -> T:
    """The stage dataclass ``cls`` from ``[name]`` of the config file with ``--set`` overrides applied.

    Overrides of other sections are allowed (they belong to other stages) but must parse.
    """
    data = load_config(config, tuple(overrides or ()))
    return build(cls, section(data, name), where=name)


def full_config(config: Path | str | None, overrides: list[str] | None) -> dict[str, Any]:
    """The whole configuration (all sections) for commands that use several stages."""
    return load_config(config, tuple(overrides or ()))


def remaps(items: list[str] | None, *, defaults: dict[str, str] | None = None) -> dict[str, str]:
    """``--topic name=override`` items as a mapping.

    With ``defaults`` (role -> default topic), the result holds every role, remapped where asked;
    ``name`` may be the role or its default topic (``--topic tracks=/x`` or
    ``--topic /mip/tracks=/x``). Without, it maps each given name to its override.
    """
    result = dict(defaults or {})
    by_topic = {topic: role for role, topic in (defaults or {}).items()}
    for item in items or ():
        name, sep, override = item.partition("=")
        name, override = name.strip(), override.strip()
        if not sep or not name or not override:
            raise ConfigError(f"--topic {item!r}: expected NAME=TOPIC")
        if defaults is not None:
            role = name if name in result else by_topic.get(name)
            if role is None:
                known = ", ".join(f"{r} ({t})" for r, t in sorted(defaults.items()))
                raise ConfigError(f"--topic {item!r}: {name} is not a topic of this command; known: {known}")
            result[role] = override
        else:
            result[name] = override
    return result


def parse_xy(text: str, *, option: str = "--goal") -> tuple[float, float]:
    """``"X,Y"`` (m, world frame) as a pair of floats."""
    parts = text.replace(" ", "").split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise ConfigError(f"{option} {text!r}: expected X,Y in metres, e.g. 12.5,-3") from None


# -- logs --------------------------------------------------------------------------------------------
def open_input(log: str, *, salvage: bool = False) -> LogReader:
    """Open the input log (context manager); errors are InputErrors with one-line messages.

    ``salvage`` opens a truncated/damaged MCAP with what is readable before the break.
    """
    return open_log(log, salvage=salvage)


def check_paths(output: str | None, *inputs: str | None) -> None:
    """Before any work: every input exists and the output may be written (not a terminal, not an
    input by path, device and inode, its folder writable). Raises InputError / OutputError."""
    import os

    from mipcli.errors import InputError
    from mipcli.log.writer import check_output

    from mipcli.scratch import sweep, sweep_temp_folder

    given = [str(i) for i in inputs if i is not None]
    for name in given:
        if name != "-" and not os.path.exists(name):
            raise InputError(f"{name}: no such file or folder")
    if output is not None:
        check_output(output, given)
    # What killed runs (SIGKILL) of earlier processes left behind; a live process's files stay.
    stale = sweep_temp_folder()
    if output not in (None, "-"):
        stale += sweep(Path(str(output)).parent or Path("."))
    if stale:
        say(f"mip: removed {len(stale)} temporary file(s) left by killed runs (e.g. {stale[0]})")


def derived_writer(
    output: str, reader: LogReader, command: str, params: Any = None, *, replaces: Iterable[str] = ()
) -> LogWriter:
    """The output log of a stage: input metadata carried over, ``replaces`` topics not copied,
    provenance (this command line, ``params``, input hash) appended."""
    return LogWriter.derived(output, reader, command=command, params=params, replaces=replaces, argv=["mip", *sys.argv[1:]])


# -- terminal ----------------------------------------------------------------------------------------
def _stderr_console() -> Any:
    from rich.console import Console

    return Console(stderr=True)


def show_progress(quiet: bool) -> bool:
    """Progress bars only for a human: stderr is a terminal and ``--quiet`` is off."""
    return not quiet and sys.stderr.isatty()


@contextmanager
def progress_bar(description: str, *, total: int | None = None, quiet: bool = False) -> Iterator[Callable[..., None]]:
    """A rich bar on stderr counting units of work (cycles, episodes, messages) with the elapsed
    time and an estimate of the time left; yields ``update(done, total=None)``. No bar when stderr
    is not a terminal or with ``--quiet``."""
    if not show_progress(quiet):
        yield lambda done, total=None: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        console=_stderr_console(),
        transient=True,
    ) as bar:
        task = bar.add_task(description, total=total)

        def update(done: int, total: int | None = None) -> None:
            bar.update(task, completed=done, **({} if total is None else {"total": total}))

        yield update


def progress(items: Iterable[T], *, total: int | None = None, description: str = "reading", quiet: bool = False) -> Iterator[T]:
    """Iterate ``items`` with a :func:`progress_bar` on stderr (none when not a TTY or quiet)."""
    if not show_progress(quiet):
        yield from items
        return
    with progress_bar(description, total=total, quiet=quiet) as update:
        done = 0
        for done, item in enumerate(items, 1):
            yield item
            if done % 64 == 0:  # a redraw per item would cost more than the work on small messages
                update(done)
        update(done)


def echo_policies() -> None:
    """Every robot policy, one a line: name and description (``--list-policies``)."""
    from mipcli.policies import available_policies

    policies = available_policies()
    width = max(map(len, policies), default=0)
    for name, description in policies.items():
        typer.echo(f"{name:<{width}}  {description}")


def say(message: str, *, quiet: bool = False) -> None:
    """A note for the user on stderr (never stdout, which may carry a log)."""
    if not quiet:
        typer.echo(message, err=True)


def say_if_compiling(modules: Iterable[str] | None = None, *, quiet: bool = False) -> None:
    """One line on stderr when numba will compile kernels of ``modules`` (default: the planner's)
    before this run can start: the first run after an install or an update sits silent otherwise."""
    if quiet:
        return
    from mipcli.jit import PLANNER_KERNELS, cold_kernels

    cold = cold_kernels(PLANNER_KERNELS if modules is None else modules)
    if cold:
        from mipcli.bench.estimate import count_words

        say(f"mip: compiling {count_words(len(cold), 'numba kernel')} on first use (cached afterwards); "
            "this can take a minute")


__all__ = [
    "LogArg",
    "OutputOpt",
    "ConfigOpt",
    "SetOpt",
    "SeedOpt",
    "QuietOpt",
    "TopicOpt",
    "MapOpt",
    "stage_params",
    "full_config",
    "remaps",
    "parse_xy",
    "open_input",
    "derived_writer",
    "check_paths",
    "progress",
    "progress_bar",
    "echo_policies",
    "show_progress",
    "say",
    "say_if_compiling",
]
