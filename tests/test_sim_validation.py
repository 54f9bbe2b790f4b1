"""The crowd model against real Juelich experiments (tests/benchmarks/sim_validation.py, docs/simulation.md)."""

from __future__ import annotations

import pytest
from conftest import BENCHMARKS, load_script

pytest.importorskip("pedpy")


def _validation():
    return load_script(BENCHMARKS / "sim_validation.py")


@pytest.mark.slow
@pytest.mark.shared_data
def test_bottleneck_flow_and_corridor_speed_are_close_to_the_experiments(shared_data):
    v = _validation()
    data = shared_data / "juelich"
    real_b = v.read_petrack(data / v.BOTTLENECK_FILE)
    real_flow = v.bottleneck_flow(real_b)
    sim_flow = v.bottleneck_flow(v.simulate_bottleneck(real_b, 0))
    assert sim_flow["passed"] == real_flow["passed"] == 75
    assert sim_flow["flow_per_s"] == pytest.approx(real_flow["flow_per_s"], rel=0.2)
    real_c = v.read_petrack(data / v.CORRIDOR_FILE)
    fd_real = v.fundamental_diagram(real_c)
    fd_own = v.fundamental_diagram(v.simulate_corridor(real_c, 0, own_speeds=True))
    assert fd_own.speed.mean() == pytest.approx(fd_real.speed.mean(), rel=0.1)
    assert fd_own.density.mean() == pytest.approx(fd_real.density.mean(), rel=0.2)
