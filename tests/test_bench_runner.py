import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mipcli.bench.grid import BenchGrid, episode_seed, parse_sweep
from mipcli.bench.runner import row_path, run_grid
from mipcli.errors import ConfigError

sys.path.insert(0, str(Path(__file__).parent))
from bench_tasks import fake_episode  # noqa: E402


def test_every_policy_meets_the_same_seed_and_seeds_differ_by_episode_and_scenario():
    grid = BenchGrid(scenarios=("NC-UT", "FI-DT"), policies=("mip", "orca"), episodes=3)
    specs = grid.specs()
    assert len(specs) == 12
    by_key = {}
    for s in specs:
        by_key.setdefault((s.scenario, s.episode), set()).add(s.seed)
    assert all(len(v) == 1 for v in by_key.values())
    assert len({next(iter(v)) for v in by_key.values()}) == 6
    # Pinned: a CRC and SeedSequence, not hash(), so it is the same in every process and release.
    assert episode_seed(scenario="NC-UT", episode=0) == 3028523868


def test_sweep_parsing_and_expansion():
    assert parse_sweep("max_speed=1.0,1.5") == ("robot.max_speed", [1.0, 1.5])
    assert parse_sweep("planner.m=32,64") == ("planner.m", [32, 64])
    with pytest.raises(ConfigError):
        parse_sweep("max_speed")
    grid = BenchGrid(scenarios=("NC-UT",), policies=("mip",), episodes=1, sweeps=(("robot.max_speed", (1.0, 2.0)),))
    specs = grid.specs()
    assert [s.variant for s in specs] == ["mip@robot.max_speed=1.0", "mip@robot.max_speed=2.0"]
    assert specs[0].seed == specs[1].seed


def test_local_processes_and_resume(tmp_path):
    grid = BenchGrid(scenarios=("NC-UT",), policies=("mip", "orca", "broken"), episodes=2)
    done = []
    table = run_grid(grid.specs(), outdir=tmp_path, config={}, episode_fn=fake_episode, workers=2,
                     on_done=lambda spec, row: done.append(spec))
    assert len(table) == 6 and len(done) == 6
    assert table.loc[table.policy == "broken", "error"].eq("this policy always fails").all()
    assert table.loc[table.policy != "broken", "value"].notna().all()
    # A resumed run recomputes nothing: change the config and the rows stay as they were.
    again = run_grid(grid.specs(), outdir=tmp_path, config={"offset": 100.0}, episode_fn=fake_episode, resume=True)
    assert again.equals(table)
    # Losing one row file reruns exactly that episode.
    spec = grid.specs()[0]
    row_path(tmp_path, spec).unlink()
    third = run_grid(grid.specs(), outdir=tmp_path, config={"offset": 100.0}, episode_fn=fake_episode, resume=True)
    changed = ~np.isclose(third["value"], table["value"], equal_nan=True)
    assert changed.sum() == 1 and third.loc[changed, "policy"].item() == spec.policy


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_table_as_local_processes(tmp_path):
    pytest.importorskip("dask.distributed")
    grid = BenchGrid(scenarios=("NC-UT", "BA-DT"), policies=("mip", "orca"), episodes=2)
    local = run_grid(grid.specs(), outdir=tmp_path / "local", config={}, episode_fn=fake_episode, workers=1)
    dask = run_grid(grid.specs(), outdir=tmp_path / "dask", config={}, episode_fn=fake_episode, workers=2, scheduler="local")
    assert local.equals(dask)


def test_sweep_points_reach_the_right_tables():
    from mipcli.bench.episode import apply_overrides
    from mipcli.bench.grid import EpisodeSpec

    spec = EpisodeSpec(scenario="NC-UT", policy="mip", episode=0, seed=1,
                       overrides=(("robot.max_speed", 1.5), ("planner.w_idp", 9.0)))
    cfg, policy = apply_overrides({"policy": {"mip": {"planner": {"w_fdp": 1.0}}}}, spec)
    assert policy == "mip" and cfg["robot"]["max_speed"] == 1.5
    assert cfg["policy"]["mip"]["planner"] == {"w_fdp": 1.0, "w_idp": 9.0}
    # The planner's candidates follow a swept top speed (their own cap is unset by default) and
    # keep a cap set explicitly in the config.
    from mipcli.planning.config import planner_config

    planner = planner_config(cfg["policy"]["mip"]["planner"])
    assert planner.candidates.speed_cap(cfg["robot"]["max_speed"]) == 1.5
    capped = {"policy": {"mip": {"planner": {"candidates": {"max_speed": 1.0}}}}}
    cfg, _ = apply_overrides(capped, spec)
    assert planner_config(cfg["policy"]["mip"]["planner"]).candidates.speed_cap(cfg["robot"]["max_speed"]) == 1.0
    cfg, _ = apply_overrides({}, EpisodeSpec(scenario="NC-UT", policy="orca", episode=0, seed=1,
                                             overrides=(("robot.max_speed", 2.0),)))
    assert cfg == {"robot": {"max_speed": 2.0}}  # a sweep point touches nothing else
    # The paper's "horizon 0 s" is the FDP-only planner, with the planner table carried over.
    zero = EpisodeSpec(scenario="NC-UT", policy="mip", episode=0, seed=1, overrides=(("planner.candidates.horizon", 0),))
    cfg, policy = apply_overrides({"policy": {"mip": {"planner": {"w_fdp": 2.0}}}}, zero)
    assert policy == "mip-fdp-only" and cfg["policy"]["mip-fdp-only"]["planner"] == {"w_fdp": 2.0}
    with pytest.raises(ConfigError):
        apply_overrides({}, EpisodeSpec(scenario="NC-UT", policy="mip", episode=0, seed=1, overrides=(("nope.x", 1),)))


def test_cost_by_policy_is_cpu_over_simulated_time_and_stays_out_of_the_scores():
    from mipcli.bench.estimate import cost_table

    rows = pd.DataFrame([
        {"policy": "mip", "cpu_s": 6.0, "simulated_s": 20.0},
        {"policy": "mip", "cpu_s": 4.0, "simulated_s": 5.0},   # a short episode weighs by its length
        {"policy": "orca", "cpu_s": 0.5, "simulated_s": 20.0},
        {"policy": "orca", "cpu_s": np.nan, "simulated_s": np.nan},  # a failed episode
    ])
    cost = cost_table(rows).set_index("policy")
    assert cost.loc["mip", "cpu_per_simulated_s"] == pytest.approx(10.0 / 25.0)
    assert cost.loc["orca", "episodes"] == 1 and cost.loc["orca", "cpu_per_simulated_s"] == pytest.approx(0.025)
    assert cost_table(pd.DataFrame([{"policy": "mip"}])).empty  # rows of an older run


def test_a_grid_writes_its_cost_apart_from_its_scores(tmp_path):
    from mipcli.bench import COST_FILE, SCORES_FILE, read_cost, run_benchmark

    grid = BenchGrid(scenarios=("OPEN-LOW-DT",), policies=("straight",), episodes=1)
    table = run_benchmark(grid, outdir=tmp_path, config={"bench": {"duration": 1.0}}, workers=1)
    scores = pd.read_csv(tmp_path / SCORES_FILE)
    assert "cpu_s" not in scores.columns and "cpu_s" not in table.columns  # scores repeat run to run
    cost = read_cost(tmp_path)
    assert (tmp_path / COST_FILE).is_file() and list(cost["policy"]) == ["straight"]
    assert cost["simulated_s"].iloc[0] == pytest.approx(1.0, abs=0.11) and cost["cpu_s"].iloc[0] > 0
    assert read_cost(tmp_path / "nothing").empty
