"""The simulated fixtures are what fixtures/make_sim_fixtures.py makes now (rerun it after a change).

Regenerated logs are compared with :func:`mipcli.log.compare.compare_logs`, not byte for byte:
the fixtures were made on one CPU and are checked on others, whose SIMD kernels (numpy, numba)
round differently in the last bits. Measured between an Intel Xeon (where the fixtures were made)
and an AMD EPYC: every float within 4e-15 over the 10 s episode. The first ``SETTLE_S`` seconds
are compared message by message at rtol = atol = 1e-6 (a million times that), the rest by each
float field's mean and spread within 5 %, because a social force crowd amplifies last-bit
differences over long episodes while its statistics do not move.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import load_script

from mipcli.log import open_log
from mipcli.log.compare import compare_logs

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
SETTLE_S = 5.0


def _maker():
    return load_script(FIXTURES / "make_sim_fixtures.py")


@pytest.mark.slow
def test_fixtures_are_current(tmp_path):
    maker = _maker()
    for fresh in maker.make(tmp_path):
        committed = FIXTURES / fresh.name
        assert committed.is_file(), f"{committed} is missing: run python fixtures/make_sim_fixtures.py"
        with open_log(str(fresh)) as a, open_log(str(committed)) as b:
            result = compare_logs(a, b, settle_ns=int(SETTLE_S * 1e9))
        assert result.ok, f"{committed.name} is stale (run python fixtures/make_sim_fixtures.py):\n{result}"
        assert result.messages_compared > 100
        assert committed.stat().st_size < 3_000_000
