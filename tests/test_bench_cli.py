import re

import pandas as pd
import pytest
from typer.testing import CliRunner

from mipcli.cli import app, main
from mipcli.errors import EXIT_CONFIG, EXIT_USAGE

runner = CliRunner()

TINY = ["--scenarios", "OPEN-LOW-DT", "--policies", "straight,orca", "--episodes", "1", "--duration", "3",
        "--workers", "1", "--no-report", "--quiet"]


def test_bench_runs_scores_and_resumes(tmp_path):
    out = tmp_path / "b"
    result = runner.invoke(app, ["bench", "-o", str(out), *TINY])
    assert result.exit_code == 0, result.output
    table = pd.read_csv(out / "scores.csv")
    assert sorted(table.policy) == ["orca", "straight"]
    assert table.seed.nunique() == 1  # both policies met the same crowd
    assert (table.execution_time_s <= 3.0 + 1e-9).all()
    assert (out / "episodes" / "OPEN-LOW-DT" / "orca" / "ep000.mcap").is_file()
    again = runner.invoke(app, ["bench", "-o", str(out), *TINY, "--resume"])
    assert again.exit_code == 0
    pd.testing.assert_frame_equal(pd.read_csv(out / "scores.csv"), table)


def test_each_episode_log_records_the_settings_that_made_it(tmp_path):
    from mipcli.log import open_log

    out = tmp_path / "b"
    args = ["bench", "-o", str(out), "--scenarios", "OPEN-LOW-DT", "--policies", "mip", "--episodes", "1",
            "--duration", "0.5", "--workers", "1", "--no-report", "--quiet",
            "--set", "policy.mip.planner.safety.contact_horizon=1.25", "--set", "sim.observation.position_noise=0.02"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    with open_log(str(out / "episodes" / "OPEN-LOW-DT" / "mip" / "ep000.mcap")) as log:
        params = log.provenance[-1]["params"]
    assert params["policy_config"]["planner"]["safety"]["contact_horizon"] == 1.25
    assert params["sim"]["observation"]["position_noise"] == 0.02
    assert params["robot"]["radius"] > 0 and params["duration"] == 0.5


def test_bench_rejects_unknown_names_before_running(tmp_path, capsys):
    out = str(tmp_path / "b")
    assert main(["bench", "-o", out, "--scenarios", "NOPE", "--policies", "straight", "--quiet"]) == EXIT_CONFIG
    assert "unknown scenario NOPE;" in capsys.readouterr().err
    assert main(["bench", "-o", out, "--scenarios", "NC-UT", "--policies", "teleport", "--quiet"]) == EXIT_CONFIG
    err = capsys.readouterr().err
    assert "teleport" in err and "Traceback" not in err
    assert main(["bench", "-o", out, "--sweep", "max_speed", "--quiet"]) == EXIT_CONFIG
    assert not (tmp_path / "b" / "scores.csv").exists()


def test_the_full_grid_prints_its_size_and_time_and_needs_yes(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["bench", "-o", str(out)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "14 scenarios x 8 policies x 40 episodes = 4480 episodes" in err
    assert re.search(r"up to about [0-9.]+ (h|days) on \d+ workers?", err)
    assert "--yes" in err.splitlines()[-1] and err.splitlines()[-1].startswith("mip: error:")
    assert not out.exists()  # refused before any work


def test_a_chosen_grid_says_its_size_in_words(tmp_path, capsys):
    one = ["--scenarios", "OPEN-LOW-DT", "--policies", "straight", "--episodes", "1", "--duration", "1",
           "--workers", "1", "--no-report"]
    assert main(["bench", "-o", str(tmp_path / "b"), *one]) == 0
    err = capsys.readouterr().err
    assert "1 scenario x 1 policy x 1 episode = 1 episode on 1 worker; up to about" in err
    assert "polic(ies)" not in err and "(s)" not in err


def test_the_estimate_is_rate_times_length_over_the_grid():
    from mipcli.bench import BenchGrid
    from mipcli.bench.estimate import CPU_PER_SIM_SECOND, format_duration, grid_cpu_seconds

    grid = BenchGrid(scenarios=("NC-UT", "FI-DT"), policies=("mip", "orca", "mip-fdp-only"), episodes=3)
    lengths = {"NC-UT": 60.0, "FI-DT": 30.0}
    expected = 3 * 90.0 * (2 * CPU_PER_SIM_SECOND["mip"] + CPU_PER_SIM_SECOND["orca"])
    assert grid_cpu_seconds(grid.specs(), lengths) == pytest.approx(expected)
    assert [format_duration(s) for s in (45, 720, 3 * 3600, 3 * 86400)] == ["45 s", "12 min", "3.0 h", "3.0 days"]


@pytest.mark.slow
def test_bench_on_a_dask_local_cluster_matches_the_local_run(tmp_path):
    pytest.importorskip("dask.distributed")
    local = runner.invoke(app, ["bench", "-o", str(tmp_path / "local"), *TINY])
    assert local.exit_code == 0, local.output
    dask = runner.invoke(app, ["bench", "-o", str(tmp_path / "dask"), *TINY[:-4], "--workers", "2", "--scheduler", "local", "--no-report", "--quiet"])
    assert dask.exit_code == 0, dask.output
    a = pd.read_csv(tmp_path / "local" / "scores.csv")
    b = pd.read_csv(tmp_path / "dask" / "scores.csv")
    pd.testing.assert_frame_equal(a, b)
