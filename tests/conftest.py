"""Shared test fixtures: golden files, the shared real-data folder, small logs.

- ``golden``: ``golden.check(name, text)`` compares ``text`` with ``tests/golden/<name>.txt``;
  ``pytest --update-golden`` rewrites the files instead (then review the diff and commit).
  Words, names and integers compare exactly; a decimal number printed with d decimals may differ
  by one unit of its last decimal (10^-d), because its rounding flips when the CPU's SIMD kernels
  move the last bits of the value (the goldens are made on one CPU and checked on others).
- ``shared_data``: Path of the real-data folder (``$MIP_SHARED_DATA``, else ``../shared/data``
  beside the repository); the test is skipped when it is absent (a user's clone has none).
- ``summarize_log`` (re-exported from :mod:`mipcli.log.summary`): readable text of a log's
  decoded messages with rounded floats, for goldens.
- ``fixture_logs``: Path of ``fixtures/logs`` (small MCAP, ROS 1 and ROS 2 bags).
- ``load_script(path)``: a script that is not a package module (``tests/benchmarks/*.py``,
  ``fixtures/make_*.py``) imported from its file, for tests of its functions.
- ``point_log``: ``point_log(path, n=400, chunk_size=1024)`` writes ``n`` geometry_msgs/Point on
  ``/p`` (x = 0, 1, ..., 10 ms apart) in small chunks: a log to cut or corrupt.
"""

from __future__ import annotations

import difflib
import importlib.util
import os
import re
from pathlib import Path

import pytest

from mipcli.log.summary import summarize_log  # noqa: F401 - re-exported for tests

REPO = Path(__file__).resolve().parent.parent
GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
FIXTURE_LOGS = REPO / "fixtures" / "logs"
BENCHMARKS = REPO / "tests" / "benchmarks"


def load_script(path: Path):
    """The module of the script at ``path`` (named after its file, prefixed so that it cannot
    shadow an installed module)."""
    spec = importlib.util.spec_from_file_location(f"mip_script_{Path(path).stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--update-golden", action="store_true", default=False, help="rewrite tests/golden/*.txt from the current output"
    )


_DECIMAL = re.compile(r"-?\d+\.(\d+)(?:e[-+]?\d+)?")


def _tolerant_equal(expected: str, text: str) -> bool:
    """Equal but for decimals that differ by at most one unit of their last printed digit."""
    parts_e, parts_t = _DECIMAL.split(expected), _DECIMAL.split(text)
    nums_e, nums_t = _DECIMAL.finditer(expected), _DECIMAL.finditer(text)
    # split() interleaves the captured decimals' digits; compare the text between numbers only.
    if parts_e[::2] != parts_t[::2]:
        return False
    for a, b in zip(nums_e, nums_t):
        if len(a.group(1)) != len(b.group(1)) or ("e" in a.group(0)) != ("e" in b.group(0)):
            return False
        unit = 10.0 ** -len(a.group(1))
        if "e" in a.group(0):
            unit *= abs(float(a.group(0))) / max(abs(float(a.group(0).split("e")[0])), 1e-300)
        if abs(float(a.group(0)) - float(b.group(0))) > unit * 1.0001:
            return False
    return True


class Golden:
    """Compares text with a stored golden file, or rewrites it under --update-golden."""

    def __init__(self, update: bool, directory: Path = GOLDEN_DIR):
        self.update = update
        self.directory = directory

    def path(self, name: str) -> Path:
        return self.directory / f"{name}.txt"

    def check(self, name: str, text: str) -> None:
        path = self.path(name)
        if self.update:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            return
        if not path.is_file():
            pytest.fail(f"golden file {path.relative_to(REPO)} is missing; run pytest --update-golden and review it")
        expected = path.read_text()
        if text != expected and not _tolerant_equal(expected, text):
            diff = "".join(
                list(
                    difflib.unified_diff(
                        expected.splitlines(keepends=True),
                        text.splitlines(keepends=True),
                        fromfile=f"golden/{name}.txt",
                        tofile="now",
                        n=1,
                    )
                )[:80]
            )
            pytest.fail(f"output differs from golden {name} (pytest --update-golden rewrites it):\n{diff}")


@pytest.fixture
def golden(request: pytest.FixtureRequest) -> Golden:
    return Golden(bool(request.config.getoption("--update-golden")))


def shared_data_path() -> Path | None:
    env = os.environ.get("MIP_SHARED_DATA")
    path = Path(env) if env else REPO.parent / "shared" / "data"
    return path if path.is_dir() else None


@pytest.fixture
def shared_data() -> Path:
    path = shared_data_path()
    if path is None:
        pytest.skip("shared real data (../shared/data or $MIP_SHARED_DATA) is not available")
    return path


@pytest.fixture
def fixture_logs() -> Path:
    if not FIXTURE_LOGS.is_dir():
        pytest.fail("fixtures/logs is missing; run python fixtures/make_log_fixtures.py")
    return FIXTURE_LOGS


@pytest.fixture
def point_log():
    from mipcli.log import LogWriter, messages

    def write(path: Path, n: int = 400, chunk_size: int = 1024) -> Path:
        with LogWriter(str(path), chunk_size=chunk_size) as writer:
            for k in range(n):
                writer.write("/p", "geometry_msgs/msg/Point", messages.point(k, 0), 10**9 + k * 10**7)
        return path

    return write
