"""mipcli.config: TOML loading, --set overrides, typed dataclass building, round trip."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from typing import Literal

import pytest

from mipcli.cli import main
from mipcli.config import SECTIONS, build, dumps_toml, load_config, section, to_table
from mipcli.errors import ConfigError


@dataclass(kw_only=True)
class Inner:
    gain: float = 1.0
    name: str = "a"


@dataclass(kw_only=True)
class Stage:
    m: int = 32
    horizon: float = 8.0
    mode: Literal["fast", "exact"] = "fast"
    enabled: bool = True
    weights: tuple[float, ...] = (1.0, 2.0)
    box: tuple[float, float] = (0.0, 1.0)
    limit: float | None = None
    inner: Inner = field(default_factory=Inner)


def test_file_and_overrides(tmp_path):
    cfg = tmp_path / "mip.toml"
    cfg.write_text('[stage]\nm = 64\nmode = "exact"\n[stage.inner]\ngain = 2\n[other]\nx = 1\n')
    data = load_config(cfg, ["stage.horizon=4.5", "stage.inner.name=bare_word", "stage.weights=[3, 4.5]", "new.k=true"],
                       sections=None)
    stage = build(Stage, section(data, "stage"), where="stage")
    assert stage == Stage(m=64, horizon=4.5, mode="exact", weights=(3.0, 4.5), inner=Inner(gain=2.0, name="bare_word"))
    assert isinstance(stage.inner.gain, float) and data["new"] == {"k": True}
    assert section(data, "absent") == {}
    assert build(Stage, {}, where="stage") == Stage()


@pytest.mark.parametrize(
    "table, match",
    [
        ({"bogus": 1}, r"unknown key\(s\) in \[stage\]: bogus"),
        ({"m": 1.5}, "stage.m must be an integer"),
        ({"m": True}, "stage.m must be an integer"),
        ({"horizon": "long"}, "stage.horizon must be a number"),
        ({"mode": "slow"}, "stage.mode must be one of"),
        ({"enabled": 1}, "stage.enabled must be true or false"),
        ({"box": [1.0]}, "stage.box must have 2 elements"),
        ({"weights": 3}, "stage.weights must be an array"),
        ({"inner": 3}, "stage.inner must be a table"),
        ({"inner": {"nope": 1}}, r"unknown key\(s\) in \[stage.inner\]"),
    ],
)
def test_bad_tables_name_the_key(table, match):
    with pytest.raises(ConfigError, match=match):
        build(Stage, table, where="stage")


def test_unknown_key_names_the_closest():
    with pytest.raises(ConfigError, match=r"unknown key\(s\) in \[stage\]: horizn; did you mean horizon\?"):
        build(Stage, {"horizn": 1.0}, where="stage")


@pytest.mark.parametrize(
    "override, closest",
    [("planer.rate=1", "planner"), ("trak.confirm_hits=2", "track"), ("metric.jerk_rate=1", "metrics"),
     ("Robot.preset=x", "robot")],
)
def test_unknown_set_section_names_the_closest(override, closest):
    with pytest.raises(ConfigError) as err:
        load_config(None, [override])
    section_name = override.split(".")[0]
    assert f"unknown section [{section_name}] in --set {override}; did you mean {closest}?" in err.value.message
    assert "(known: bench, detect, flow" in err.value.message
    with pytest.raises(ConfigError, match=r"unknown section \[zzz\] in --set zzz=1 \(known"):
        load_config(None, ["zzz=1"])  # a key with no section is no section either


def test_unknown_table_of_a_config_file(tmp_path):
    cfg = tmp_path / "mip.toml"
    cfg.write_text("[planner]\nrate = 5.0\n[gazee]\nx = 1\n")
    with pytest.raises(ConfigError, match=rf"unknown section \[gazee\] in config file {cfg}; did you mean gaze\?"):
        load_config(cfg)
    cfg.write_text("seed = 3\n")  # top-level keys are not sections either
    with pytest.raises(ConfigError, match=r"unknown section \[seed\]"):
        load_config(cfg)
    cfg.write_text("[planner]\nm = 1\n[policy.orca]\nx = 1\n")
    assert load_config(cfg, ["sim.dt=0.05"]) == {"planner": {"m": 1}, "policy": {"orca": {"x": 1}}, "sim": {"dt": 0.05}}


def test_every_section_a_command_reads_is_known():
    """The registry against the code: every section(...)/stage_params(...) name in the commands
    and the library is in SECTIONS, so no table a command reads can be refused."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    read: set[str] = set()
    pattern = re.compile(r"""(?:section\(\s*\w+\s*,|stage_params\(\s*[\w.]+\s*,)\s*"(\w+)\"""")
    for path in [*root.glob("commands/*.py"), *root.glob("mipcli/**/*.py")]:
        read |= set(pattern.findall(path.read_text()))
    from mipcli.pipeline import flowmap, plan

    read |= {stage[3] for stage in (*plan.STAGES, *flowmap._TRACK_STAGES)}  # in-process stages' tables
    assert {"planner", "track", "detect", "gaze", "flow", "sim", "robot", "metrics", "bench", "policy"} <= read
    assert read <= set(SECTIONS), sorted(read - set(SECTIONS))


def test_set_typo_is_a_config_error_on_the_command_line(tmp_path, capsys):
    assert main(["plan", "--show-config", "--set", "planer.rate=1"]) == 6
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did you mean planner?" in err


def test_bad_files_and_overrides(tmp_path):
    with pytest.raises(ConfigError, match="config file not found"):
        load_config(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[stage\nm = 1\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
    with pytest.raises(ConfigError, match="section.key=value"):
        load_config(None, ["stage.m"])
    with pytest.raises(ConfigError, match="is not a table"):
        load_config(None, ["a=1", "a.b=2"], sections=None)
    with pytest.raises(ConfigError, match=r"\[stage\] must be a table"):
        section({"stage": 3}, "stage")


def test_to_table_and_dumps_round_trip():
    stage = Stage(m=7, weights=(0.5,), limit=2.0, inner=Inner(name='q"uote'))
    text = dumps_toml({"stage": to_table(stage)})
    assert build(Stage, tomllib.loads(text)["stage"], where="stage") == stage
