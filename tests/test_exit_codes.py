"""docs/cli.md's exit-code table, row by row: each documented code has a case here that produces it
through ``mipcli.cli.main`` (in-process, fast), and every case's code is documented. The signal
rows are also run through real processes in tests/test_cli_signals.py."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mipcli.cli import main
from mipcli.errors import Terminated

REPO = Path(__file__).resolve().parent.parent
FIXTURE = REPO / "fixtures" / "nc_small.mcap"


def _documented_codes() -> set[int]:
    text = (REPO / "docs" / "cli.md").read_text()
    table = text.split("## Exit codes", 1)[1].split("\n\n", 2)[1]
    return {int(m.group(1)) for m in re.finditer(r"^\| (\d+) \|", table, flags=re.M)}


def _raise_in_open(monkeypatch, exc: BaseException) -> None:
    import mipcli.commands._common as common

    def boom(*args, **kwargs):
        raise exc

    monkeypatch.setattr(common, "open_log", boom)


def case_ok(tmp_path, monkeypatch):
    return ["info", str(FIXTURE)]


def case_internal(tmp_path, monkeypatch):
    _raise_in_open(monkeypatch, RuntimeError("a bug"))
    return ["info", str(FIXTURE)]


def case_usage(tmp_path, monkeypatch):
    return ["track", "--no-such-option"]


def case_input(tmp_path, monkeypatch):
    return ["info", str(tmp_path / "missing.mcap")]


def case_data(tmp_path, monkeypatch):
    return ["track", str(FIXTURE), "-o", str(tmp_path / "o.mcap"), "--topic", "detections=/nothing/here"]


def case_output(tmp_path, monkeypatch):
    return ["track", str(FIXTURE), "-o", str(FIXTURE)]


def case_config(tmp_path, monkeypatch):
    return ["track", str(FIXTURE), "-o", str(tmp_path / "o.mcap"), "--set", "track.no_such_key=1"]


def case_interrupt(tmp_path, monkeypatch):
    _raise_in_open(monkeypatch, KeyboardInterrupt())
    return ["info", str(FIXTURE)]


def case_pipe(tmp_path, monkeypatch):
    import mipcli.cli

    # main() points fd 1 at /dev/null after a closed pipe; here fd 1 is pytest's.
    monkeypatch.setattr(mipcli.cli, "_quiet_stdout", lambda: None)
    _raise_in_open(monkeypatch, BrokenPipeError())
    return ["info", str(FIXTURE)]


def case_terminated(tmp_path, monkeypatch):
    _raise_in_open(monkeypatch, Terminated())
    return ["info", str(FIXTURE)]


CASES = {0: case_ok, 1: case_internal, 2: case_usage, 3: case_input, 4: case_data, 5: case_output, 6: case_config,
         130: case_interrupt, 141: case_pipe, 143: case_terminated}


def test_every_documented_code_has_a_case_and_every_case_is_documented():
    assert _documented_codes() == set(CASES)


@pytest.mark.parametrize("code", sorted(CASES))
def test_each_row_of_the_table(code, tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("MIP_DEBUG", raising=False)
    args = CASES[code](tmp_path, monkeypatch)
    assert main(args) == code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    if code not in (0, 2, 141):
        assert err.count("\n") == 1 and err.startswith("mip: "), err
    if code == 141:
        assert err == ""


@pytest.mark.parametrize("signal_exc, code", [(Terminated(), 143), (KeyboardInterrupt(), 130)])
def test_a_signal_raised_inside_compiled_code_is_reported_as_the_signal(signal_exc, code, tmp_path, monkeypatch,
                                                                         capsys):
    """SIGTERM arriving while numba's dispatcher runs reaches the CLI as a SystemError whose cause
    is the handler's exception (seen on a stopped `mip bench`); it must read as the signal, not
    as an internal error."""
    monkeypatch.delenv("MIP_DEBUG", raising=False)
    wrapped = SystemError("CPUDispatcher(<function kernel>) returned a result with an exception set")
    wrapped.__cause__ = signal_exc
    _raise_in_open(monkeypatch, wrapped)
    assert main(["info", str(FIXTURE)]) == code
    err = capsys.readouterr().err
    assert "internal error" not in err and err.count("\n") == 1
    assert ("terminated (SIGTERM)" if code == 143 else "interrupted") in err
