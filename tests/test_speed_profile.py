"""The speed-profile benchmark script on the bundled logs (tests/benchmarks/speed_profile.py)."""

import pytest
from conftest import BENCHMARKS, REPO, load_script


def _module():
    return load_script(BENCHMARKS / "speed_profile.py")


def test_a_straight_driver_is_at_its_logged_top_speed_and_a_social_force_robot_in_a_counterflow_is_not():
    bench = _module()
    straight = bench.profile(str(REPO / "fixtures" / "nc_small.mcap"))
    assert straight["policy"] == "straight"
    assert straight["max_speed"] == pytest.approx(1.2)  # from the log's provenance
    assert straight["at_cap"] > 0.6 and straight["standing"] < 0.05
    assert straight["mean_mps"] <= 1.2 + 1e-9
    blocked = bench.profile(str(REPO / "fixtures" / "nc_counterfactual.mcap"))
    assert blocked["at_cap"] == 0.0 and blocked["standing"] > 0.4
    assert blocked["p90_mps"] < straight["p90_mps"]


def test_the_top_speed_comes_from_the_last_provenance_step_that_names_one():
    bench = _module()

    class Reader:
        provenance = [{"params": {"robot": {"max_speed": 1.5}}}, {"params": {"seed": 3}}]

    assert bench.top_speed(Reader(), 1.2) == 1.5
    Reader.provenance = []
    assert bench.top_speed(Reader(), 1.2) == 1.2
