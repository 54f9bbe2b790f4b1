"""Defaults that do not punish a new user: a refused output is refused before any work, policies
can be listed, the first compile of numba kernels is announced, smoke episodes can succeed."""

from __future__ import annotations

import importlib
import math
import sys

import pytest

from mipcli.cli import main
from mipcli.errors import EXIT_OUTPUT

FIXTURE = "fixtures/nc_small.mcap"

# Each command writing a log, with its arguments; -o - (standard output) is the default but for score.
STAGES = {
    "import": [FIXTURE],
    "simulate": ["NC-UT"],
    "detect": [FIXTURE],
    "track": [FIXTURE],
    "gaze": [FIXTURE],
    "flowmap": [FIXTURE],
    "plan": [FIXTURE],
    "score": [FIXTURE, "-o", "-"],  # -o has no default here
}


def _no_work(*args, **kwargs):
    raise AssertionError("the command started work before refusing its output")


@pytest.mark.parametrize("name", sorted(STAGES))
def test_stdout_on_a_terminal_is_refused_before_any_work(name, monkeypatch, capsys):
    module = importlib.import_module(f"mipcli.commands.{name.replace('import', 'import_')}")
    if hasattr(module, "open_input"):
        monkeypatch.setattr(module, "open_input", _no_work)
    import mipcli.sim

    monkeypatch.setattr(mipcli.sim, "run_episode", _no_work)
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True)
    assert main([name, *STAGES[name], "-q"]) == EXIT_OUTPUT
    err = capsys.readouterr().err
    assert "standard output is a terminal" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("name", ["simulate", "bench"])
def test_list_policies_prints_one_line_per_policy(name, capsys):
    from mipcli.policies import available_policies

    assert main([name, "--list-policies"]) == 0
    lines = capsys.readouterr().out.splitlines()
    policies = available_policies()
    assert [line.split()[0] for line in lines] == list(policies)
    assert all(policies[line.split()[0]] in line for line in lines)


def test_cold_numba_kernels_are_found_and_warm_after_a_call(tmp_path, monkeypatch):
    pytest.importorskip("numba")
    from mipcli.jit import cold_kernels

    # A fresh module of our own: its cache lives in tmp_path/__pycache__, so nothing else warms it.
    (tmp_path / "mip_jit_probe.py").write_text(
        "import numba\n\n"
        "@numba.njit(cache=True)\n"
        "def twice(x):\n    return 2.0 * x\n\n"
        "@numba.njit(cache=True, inline='always')\n"
        "def inlined(x):\n    return x\n\n"
        "@numba.njit\n"
        "def uncached(x):\n    return x\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    assert cold_kernels(["mip_jit_probe"]) == ["mip_jit_probe.twice"]
    importlib.import_module("mip_jit_probe").twice(1.5)
    assert cold_kernels(["mip_jit_probe"]) == []


def test_the_compile_note_is_one_line_and_only_when_cold(monkeypatch, capsys):
    import mipcli.jit
    from mipcli.commands._common import say_if_compiling

    monkeypatch.setattr(mipcli.jit, "cold_kernels", lambda modules: ["m.kernel"])
    say_if_compiling()
    say_if_compiling(quiet=True)
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "compiling 1 numba kernel on" in err and "(s)" not in err
    monkeypatch.setattr(mipcli.jit, "cold_kernels", lambda modules: ["m.a", "m.b"])
    say_if_compiling()
    assert "compiling 2 numba kernels on" in capsys.readouterr().err
    monkeypatch.setattr(mipcli.jit, "cold_kernels", lambda modules: [])
    say_if_compiling()
    assert capsys.readouterr().err == ""


def test_episodes_check_the_simulator_kernels_and_the_planner_only_for_mip():
    import numba.core.registry

    from mipcli.jit import BASELINE_KERNELS, PLANNER_KERNELS, SIM_KERNELS, episode_kernels

    assert episode_kernels(["orca", "dwa"]) == SIM_KERNELS
    assert set(episode_kernels(["orca", "mip-noawareness"])) == set(SIM_KERNELS + PLANNER_KERNELS)
    assert episode_kernels(["risk-rrt", "risk-rrt"]) == SIM_KERNELS + BASELINE_KERNELS["risk-rrt"]
    # Every listed module holds compiled kernels, so a renamed module cannot silently drop its note.
    for name in SIM_KERNELS + PLANNER_KERNELS + sum(BASELINE_KERNELS.values(), ()):
        module = importlib.import_module(name)
        assert any(isinstance(v, numba.core.registry.CPUDispatcher) for v in vars(module).values()), name


def test_smoke_episodes_leave_time_to_reach_the_goal():
    from mipcli.bench.grid import SMOKE_ROUTE_MARGIN, SMOKE_SCENARIOS, smoke_duration
    from mipcli.robot import robot_from_config
    from mipcli.sim import load_scenario

    top = robot_from_config({}).max_speed
    duration = smoke_duration(SMOKE_SCENARIOS, max_speed=top)
    for name in SMOKE_SCENARIOS:
        sc = load_scenario(name)
        route = math.dist(sc.robot_start[:2], sc.robot_goal[:2]) - sc.goal_tolerance
        assert SMOKE_ROUTE_MARGIN * route / top <= duration <= sc.time_limit, name
    assert smoke_duration(("FI-DT",), max_speed=top) < duration  # sized by the longest route
