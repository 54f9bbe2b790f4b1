"""Signals, closed pipes and full disks through real processes: the exit codes of docs/cli.md, no
temporary file or spool left after SIGINT/SIGTERM, the old output intact, nothing that outlives a
killed parent."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
FIXTURE = REPO / "fixtures" / "nc_small.mcap"
OLD = b"OLD OUTPUT\n"


def _mip(args: list[str], *, cwd: Path, tmpdir: Path, **kw) -> subprocess.Popen:
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    env.pop("MIP_DEBUG", None)
    return subprocess.Popen([sys.executable, "-c", "import sys; from mipcli.cli import main; sys.exit(main())", *args],
                            cwd=cwd, env=env, stderr=subprocess.PIPE, **kw)


def _wait_for(predicate, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.05)
    pytest.fail("the run never reached the state the test waits for")


def _temps(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.fixture
def place(tmp_path):
    work, tmpdir = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmpdir.mkdir()
    (work / "out.mcap").write_bytes(OLD)
    return work, tmpdir


@pytest.mark.slow
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["INT", "TERM"])
def test_a_signal_mid_write_of_plan_cleans_up_and_keeps_the_old_output(place, sig, code):
    work, tmpdir = place
    proc = _mip(["plan", str(FIXTURE), "-o", "out.mcap"], cwd=work, tmpdir=tmpdir)
    _wait_for(lambda: _temps(work) or proc.poll() is not None)  # the output's temporary file exists
    assert proc.poll() is None, proc.stderr.read().decode()
    assert any(p.name.startswith("mip-plan-") for p in tmpdir.iterdir())  # the in-process stages' folder
    proc.send_signal(sig)
    err = proc.communicate(timeout=60)[1].decode()
    assert proc.returncode == code, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("mip: ")
    assert (work / "out.mcap").read_bytes() == OLD
    assert _temps(work) == [] and list(tmpdir.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["INT", "TERM"])
def test_a_signal_during_simulate_exits_with_its_code(place, sig, code):
    work, tmpdir = place
    # The planner's episode: 30 simulated seconds cost several CPU seconds even after the simulator
    # became fast enough to finish a cheap policy's episode before a fixed sleep ran out.
    proc = _mip(["simulate", "NC-DT", "--policy", "mip", "--duration", "30", "-o", "out.mcap"], cwd=work, tmpdir=tmpdir)
    _wait_for(lambda: _temps(work) or proc.poll() is not None)  # the episode log is being written
    time.sleep(1.0)
    assert proc.poll() is None, proc.stderr.read().decode()
    proc.send_signal(sig)
    err = proc.communicate(timeout=60)[1].decode()
    assert proc.returncode == code, err
    assert (work / "out.mcap").read_bytes() == OLD and _temps(work) == []


@pytest.mark.slow
def test_a_stdin_spool_is_removed_on_sigterm(place):
    work, tmpdir = place
    with FIXTURE.open("rb") as stdin:
        proc = _mip(["plan", "-", "-o", "out.mcap"], cwd=work, tmpdir=tmpdir, stdin=stdin)
        _wait_for(lambda: _temps(work) or proc.poll() is not None)
        assert any(p.name.startswith("mip-stdin-") for p in tmpdir.iterdir())
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=60)
    assert proc.returncode == 143 and list(tmpdir.iterdir()) == [] and _temps(work) == []


@pytest.mark.slow
def test_sigkill_leaves_temporaries_that_the_next_run_removes(place):
    work, tmpdir = place
    proc = _mip(["plan", str(FIXTURE), "-o", "out.mcap"], cwd=work, tmpdir=tmpdir)
    _wait_for(lambda: _temps(work) or proc.poll() is not None)
    proc.kill()
    proc.communicate(timeout=30)
    assert _temps(work) and list(tmpdir.iterdir()) and (work / "out.mcap").read_bytes() == OLD
    # The next command writing beside that output sweeps both the output's temporary file and
    # the dead process's scratch folder.
    again = _mip(["import", str(FIXTURE), "-o", "other.mcap"], cwd=work, tmpdir=tmpdir)
    err = again.communicate(timeout=120)[1].decode()
    assert again.returncode == 0, err
    assert "left by killed runs" in err
    assert _temps(work) == [] and list(tmpdir.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("command", [["simulate", "NC-DT", "--duration", "30", "--sensors", "none"], ["import", str(FIXTURE)]],
                         ids=["simulate", "import"])
def test_a_closed_pipe_exits_141_quietly(tmp_path, command):
    proc = _mip([*command, "-o", "-"], cwd=tmp_path, tmpdir=tmp_path, stdout=subprocess.PIPE)
    proc.stdout.read(1000)
    proc.stdout.close()  # what `| head -c 1000` does
    err = proc.communicate(timeout=120)[1].decode()
    assert proc.returncode == 141, err
    assert "Traceback" not in err and "internal error" not in err


def test_a_full_disk_is_an_output_error_and_keeps_the_old_output(tmp_path, monkeypatch, capsys):
    from mipcli.cli import main
    from mipcli.log import writer as writer_module

    def no_space(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    target = tmp_path / "out.mcap"
    target.write_bytes(OLD)
    monkeypatch.setattr(writer_module._McapBackend, "write", no_space)
    code = main(["import", str(FIXTURE), "-o", str(target), "-q"])
    err = capsys.readouterr().err
    assert code == 5, err
    assert err.count("\n") == 1 and "No space left on device" in err and "out.mcap" in err
    assert target.read_bytes() == OLD and _temps(tmp_path) == []


def test_a_real_full_file_system_when_one_can_be_mounted(tmp_path, capsys):
    """A 1 MiB tmpfs (needs root; skipped elsewhere): the same outcome as the injected error."""
    from mipcli.cli import main

    small = tmp_path / "small"
    small.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(small)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (not root, or no mount namespace)")
    try:
        (small / "out.mcap").write_bytes(OLD)
        code = main(["import", str(FIXTURE), "-o", str(small / "out.mcap"), "-q"])
        err = capsys.readouterr().err
        assert code == 5 and "No space left on device" in err, err
        assert (small / "out.mcap").read_bytes() == OLD and sorted(p.name for p in small.iterdir()) == ["out.mcap"]
    finally:
        subprocess.run(["umount", str(small)], check=False)


def _children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie (dead, not yet reaped) counts as gone.
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


BENCH = ["bench", "--scenarios", "NC-DT", "--policies", "straight", "--episodes", "12", "--workers", "2",
         "--duration", "4", "--no-report"]


@pytest.mark.slow
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["INT", "TERM"])
def test_an_interrupted_bench_stops_within_seconds_and_keeps_the_finished_episodes(tmp_path, sig, code):
    out = tmp_path / "bench"
    proc = _mip([*BENCH, "-o", str(out)], cwd=tmp_path, tmpdir=tmp_path, start_new_session=True)
    _wait_for(lambda: len(list(out.rglob("*.json"))) >= 2 or proc.poll() is not None, timeout=300)
    assert proc.poll() is None, proc.stderr.read().decode()
    workers = _children_of(proc.pid)
    done_at_signal = len(list(out.rglob("*.json")))
    # A terminal's Ctrl-C goes to the whole process group; SIGTERM (timeout, systemd) to the parent only.
    (os.killpg(proc.pid, sig) if sig == signal.SIGINT else proc.send_signal(sig))
    err = proc.communicate(timeout=60)[1].decode()
    assert proc.returncode == code, err
    # No queued episode started after the signal: at most the ones running then (one a worker) finished.
    assert len(list(out.rglob("*.json"))) <= done_at_signal + len(workers), "the grid went on running its queue"
    import pandas as pd

    scores = pd.read_csv(out / "scores.csv")
    finished = len(list(out.rglob("*.json")))
    assert 2 <= len(scores) == finished < 12
    assert not list(out.rglob("*.tmp"))
    time.sleep(1.0)
    assert not [p for p in workers if _alive(p)], "workers outlived the interrupted grid"


@pytest.mark.slow
def test_bench_workers_exit_when_the_parent_is_killed_and_resume_finishes_the_grid(tmp_path):
    out = tmp_path / "bench"
    proc = _mip([*BENCH, "-o", str(out)], cwd=tmp_path, tmpdir=tmp_path, start_new_session=True)
    _wait_for(lambda: len(list(out.rglob("*.json"))) >= 1 or proc.poll() is not None, timeout=300)
    workers = _children_of(proc.pid)
    assert workers
    proc.kill()
    proc.communicate(timeout=60)  # returns once the workers, which share its stderr, are gone too
    _wait_for(lambda: not [p for p in workers if _alive(p)], timeout=20)
    resumed = _mip([*BENCH, "-o", str(out), "--resume", "-q"], cwd=tmp_path, tmpdir=tmp_path)
    err = resumed.communicate(timeout=600)[1].decode()
    assert resumed.returncode == 0, err
    import pandas as pd

    assert len(pd.read_csv(out / "scores.csv")) == 12
    assert not list(out.rglob("*.tmp"))
