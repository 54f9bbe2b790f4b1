"""The ``mip`` command line: a thin typer layer over the library.

Every subcommand lives in its own module of :mod:`mipcli.commands` and registers itself through a
``register(app)`` function. Errors a user can cause (:class:`mipcli.errors.MipError`) become one
line on stderr and the documented exit code (docs/cli.md); nothing prints a traceback unless
``MIP_DEBUG=1`` is set.
"""

from __future__ import annotations

import errno
import importlib
import inspect
import os
import signal
import sys

import typer

from mipcli import __version__
from mipcli.errors import EXIT_INTERNAL, EXIT_OUTPUT, EXIT_USAGE, MipError, Terminated

# Order is the order of `mip --help`.
COMMAND_MODULES = (
    "info",
    "import_",
    "simulate",
    "detect",
    "track",
    "gaze",
    "flowmap",
    "plan",
    "score",
    "report",
    "bench",
)

HELP = (
    "Minimally-intrusive navigation in dense crowds: perception, flow maps, planning and "
    "evaluation over ROS 2 MCAP logs. Every stage reads a log and writes a new one, so stages "
    "chain in shell pipelines (use - for stdin/stdout)."
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"mip {__version__}")
        raise typer.Exit()


def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version and exit."),
) -> None:
    """Minimally-intrusive navigation in dense crowds."""


def _command_name(module: str) -> str:
    return module.rstrip("_")


# -- help pages ------------------------------------------------------------------------------------
# Help strings are written as plain text. typer's rich mode would read `[planner]` or `[cluster]` as
# markup and print nothing in their place, and it keeps a docstring's line breaks in the command
# list; help_text() is the one place that turns plain text into what typer renders. The parameter
# classes below name what an option takes instead of its Python type (`<bool>`, `<str>`).


def help_text(text: str | None, *, keep_lines: bool = False) -> str | None:
    """Plain help text as typer's rich renderer shows it verbatim.

    Rich markup is escaped; within each paragraph (blank-line separated) line breaks become spaces
    unless ``keep_lines`` (epilogs: one example per line).
    """
    if not text:
        return text
    from rich.markup import escape

    paragraphs = inspect.cleandoc(text).split("\n\n")
    if not keep_lines:
        paragraphs = [" ".join(line.strip() for line in p.splitlines()) for p in paragraphs]
    return "\n\n".join(escape(p) for p in paragraphs)


def _option_metavar(option: typer.core.TyperOption) -> str | None:
    """What an option takes: its metavar, its choices (``lidar|laser``), else its name (``--seed
    SEED``, as argparse does); nothing for a flag."""
    if option.is_flag or option.count:
        return None
    if option.metavar is not None:
        return option.metavar
    choices = option.type_descriptor.choices if option.type_descriptor.is_choice else None
    if choices:
        return "|".join(str(getattr(c, "value", c)) for c in choices)
    longest = max(option.opts, key=len)
    return longest.lstrip("-").replace("-", "_").upper()


class _Option(typer.core.TyperOption):
    def display_type_rich(self, ctx: object) -> str | None:
        return _option_metavar(self)


class _Argument(typer.core.TyperArgument):
    """An argument shown by its metavar alone: ``LOG`` (required), ``[LOG]`` (optional),
    ``LOG...`` (several), never typer's ``{LOG}`` or ``<str>``."""

    def display_type_rich(self, ctx: object) -> str | None:
        return None

    def _rich_display_name(self) -> str:
        name = self.display_name_raw
        return name + "..." if self.nargs != 1 and not name.endswith("...") else name

    def _usage_display_name(self) -> str:
        name = self._rich_display_name()
        return name if self.required else f"[{name}]"


def _plain_param(param: object) -> None:
    # typer builds its parameters with fixed classes and offers no hook for another; the subclasses
    # only override how a parameter is displayed, so switching the class of the instance is safe.
    if getattr(param, "_mip_plain", False):
        return
    if type(param) is typer.core.TyperOption:
        param.__class__ = _Option
    elif type(param) is typer.core.TyperArgument:
        param.__class__ = _Argument
    if hasattr(param, "help"):
        param.help = help_text(param.help)
    param._mip_plain = True


def _plain_command(kwargs: dict) -> dict:
    for key in ("help", "short_help"):
        kwargs[key] = help_text(kwargs.get(key))
    kwargs["epilog"] = help_text(kwargs.get("epilog"), keep_lines=True)
    return kwargs


class _PlainHelp:
    """Help text through :func:`help_text`, parameters through :func:`_plain_param`."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **_plain_command(kwargs))

    def get_params(self, ctx: object) -> list:
        params = super().get_params(ctx)
        for param in params:
            _plain_param(param)
        return params


class MipCommand(_PlainHelp, typer.core.TyperCommand):
    """A subcommand whose help reads as written."""


class MipGroup(_PlainHelp, typer.core.TyperGroup):
    """``mip`` itself, with the same help conventions as its subcommands."""


def build_app(command: str | None = None) -> typer.Typer:
    """The typer app with every subcommand, or only ``command``'s module when it is named.

    Registering one command keeps ``mip info`` from importing every stage (the planner,
    perception and report stacks take seconds to import); ``--help`` and completion get all.
    """
    app = typer.Typer(name="mip", help=HELP, no_args_is_help=True, pretty_exceptions_enable=False, rich_markup_mode="rich",
                      cls=MipGroup)
    app.callback()(_root)
    modules = COMMAND_MODULES if command is None else [m for m in COMMAND_MODULES if _command_name(m) == command]
    for name in modules:
        try:
            module = importlib.import_module(f"mipcli.commands.{name}")
        except ModuleNotFoundError as exc:
            # A subcommand exists only once its module does; a missing dependency inside it is a bug.
            if exc.name != f"mipcli.commands.{name}":
                raise
            continue
        module.register(app)
    for info in app.registered_commands:  # typer's default class, unless a command chose its own
        if info.cls in (None, typer.core.TyperCommand):
            info.cls = MipCommand
    return app


_full_app: typer.Typer | None = None


def __getattr__(name: str) -> typer.Typer:
    """``mipcli.cli.app``: the full app, built on first use."""
    global _full_app
    if name == "app":
        if _full_app is None:
            _full_app = build_app()
        return _full_app
    raise AttributeError(name)


def _app_for(args: list[str]) -> typer.Typer:
    first = next((a for a in args if not a.startswith("-")), None)
    if first is not None and any(_command_name(m) == first for m in COMMAND_MODULES):
        one = build_app(first)
        if one.registered_commands:
            return one
    return __getattr__("app")


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated()


def _quiet_stdout() -> None:
    # Python flushes stdout at exit; with the reader gone that flush would raise again.
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except OSError:
        pass


def _invoke(args: list[str]) -> int:
    """Run the app without typer's standalone handling, so that every outcome reaches main()."""
    from typer.main import get_command

    command = get_command(_app_for(args))
    try:
        command._main_shell_completion({}, "mip", None)  # `mip` completion scripts (typer's env var)
    except AttributeError:  # pragma: no cover - a typer without the hook
        pass
    with command.make_context("mip", args) as ctx:
        command.invoke(ctx)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Console entry point: run the app, turning user errors into one line and an exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    previous_term = signal.signal(signal.SIGTERM, _raise_terminated) if _main_thread() else None
    try:
        return _invoke(args)
    except MipError as exc:
        typer.echo(f"mip: error: {_printable(exc.message)}", err=True)
        return exc.exit_code
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except SystemExit as exc:
        return int(exc.code or 0)
    except typer.TyperException as exc:  # typer's click: usage errors (exit 2) and the like
        show = getattr(exc, "show", None)
        if show is not None:
            show()
        else:  # pragma: no cover
            typer.echo(f"mip: error: {exc.format_message()}", err=True)
        return int(getattr(exc, "exit_code", EXIT_USAGE))
    except typer.Abort:
        typer.echo("mip: aborted", err=True)
        return 1
    except KeyboardInterrupt:
        return _interrupted(KeyboardInterrupt())
    except Terminated:
        return _interrupted(Terminated())
    except BrokenPipeError:
        # A downstream reader (head, a failed stage) closed the pipe; not our error to report.
        _quiet_stdout()
        return 141
    except OSError as exc:
        if exc.errno == errno.EPIPE:
            _quiet_stdout()
            return 141
        if exc.errno in _OUTPUT_ERRNOS:
            typer.echo(f"mip: error: cannot write the output: {exc.strerror or exc}", err=True)
            return EXIT_OUTPUT
        return _internal(exc)
    except Exception as exc:  # noqa: BLE001 - the last line of defence for a user-facing tool
        signal_exc = _signal_cause(exc)
        if signal_exc is not None:
            return _interrupted(signal_exc)
        return _internal(exc)
    finally:
        if previous_term is not None:
            signal.signal(signal.SIGTERM, previous_term)


# Errors of the output's file system, whatever call they come from.
_OUTPUT_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG})


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _printable(text: str) -> str:
    """One line of printable text: control bytes of a corrupt file escaped, newlines joined."""
    text = " ".join(str(text).splitlines())
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)


def _interrupted(exc: BaseException) -> int:
    if isinstance(exc, Terminated):
        typer.echo("mip: terminated (SIGTERM); unfinished outputs were discarded, existing ones kept", err=True)
        return 143
    typer.echo("mip: interrupted; unfinished outputs were discarded, existing ones kept", err=True)
    return 130


def _signal_cause(exc: BaseException) -> BaseException | None:
    """The Ctrl-C or SIGTERM behind ``exc``, if any. A signal handler that raises while compiled
    code (numba's dispatcher, a C extension) is on the stack surfaces as that code's SystemError
    "returned a result with an exception set", with the signal's exception as its cause."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, (KeyboardInterrupt, Terminated)):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _internal(exc: BaseException) -> int:
    if os.environ.get("MIP_DEBUG"):
        raise exc
    typer.echo(f"mip: internal error: {type(exc).__name__}: {_printable(str(exc))} (set MIP_DEBUG=1 for a traceback)", err=True)
    return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
