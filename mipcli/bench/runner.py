"""Running a benchmark grid: in local worker processes or on a Dask distributed cluster.

Each episode is an independent task (:func:`mipcli.bench.episode.run_spec`) that simulates, writes
its log atomically and scores it, returning one row. The row is stored as a small JSON file beside
the log as soon as the task finishes, so an interrupted run loses nothing already written and
``resume`` skips every episode whose row exists. The final table is sorted by (scenario, policy,
episode), so it does not depend on completion order: local and Dask runs give identical tables.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import tempfile
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import pandas as pd

from mipcli.bench.grid import EpisodeSpec
from mipcli.errors import ConfigError, MipError
from mipcli.scratch import output_temp_prefix, sweep, umask

EpisodeFn = Callable[[EpisodeSpec, str, dict], dict]


def row_path(outdir: Path, spec: EpisodeSpec) -> Path:
    return outdir / spec.relative_path().with_suffix(".json")


def _write_json_atomic(path: Path, row: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=output_temp_prefix(path.name), suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        json.dump(row, fh, sort_keys=True, default=_json_default)
    os.chmod(tmp, 0o666 & ~umask())
    os.replace(tmp, path)


def _json_default(value: Any) -> Any:
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"cannot store {type(value).__name__} in a score row")


def _failure_row(spec: EpisodeSpec, message: str) -> dict:
    return {**spec.as_row(), "error": message}


def run_grid(
    specs: Iterable[EpisodeSpec],
    *,
    outdir: Path,
    config: dict,
    episode_fn: EpisodeFn,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    on_done: Callable[[EpisodeSpec, dict], None] | None = None,
) -> pd.DataFrame:
    """Run every episode not already done and return the table of all rows.

    ``scheduler``: None for local processes (``workers`` of them; 1 runs in this process),
    ``"local"`` for a Dask LocalCluster of ``workers`` single-threaded processes, or a Dask
    scheduler address ``tcp://HOST:PORT``. A task that raises a :class:`MipError` gives a row
    with an ``error`` column instead of stopping the grid.
    """
    outdir = Path(outdir)
    specs = list(specs)
    if resume:
        sweep(outdir, recursive=True)  # temporary logs of episodes a killed run left half-written
    rows: dict[int, dict] = {}
    todo: list[tuple[int, EpisodeSpec]] = []
    for i, spec in enumerate(specs):
        path = row_path(outdir, spec)
        if resume and path.is_file():
            rows[i] = json.loads(path.read_text())
            if on_done:
                on_done(spec, rows[i])
        else:
            todo.append((i, spec))

    def finish(i: int, row: dict) -> None:
        _write_json_atomic(row_path(outdir, specs[i]), row)
        rows[i] = row
        if on_done:
            on_done(specs[i], row)

    if scheduler is None and workers <= 1:
        for i, spec in todo:
            finish(i, _guarded(episode_fn, spec, str(outdir), config))
    elif scheduler is None:
        ctx = multiprocessing.get_context("spawn")  # no inherited threads or RNG state
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),))
        try:
            futures = {pool.submit(_guarded, episode_fn, spec, str(outdir), config): i for i, spec in todo}
            for fut in as_completed(futures):
                finish(futures[fut], fut.result())
        except BaseException:
            # Ctrl-C, SIGTERM or a failed task: stop now rather than after every queued episode
            # (the pool's own exit waits for all of them).
            _stop_workers(pool)
            raise
        pool.shutdown(wait=True)
    else:
        _run_dask(todo, scheduler=scheduler, workers=workers, outdir=outdir, config=config,
                  episode_fn=episode_fn, finish=finish)

    return score_table([rows[i] for i in sorted(rows)])


def finished_rows(specs: Iterable[EpisodeSpec], outdir: Path) -> list[dict]:
    """The rows of the episodes of ``specs`` already finished under ``outdir`` (their JSON files),
    in spec order: what an interrupted grid has to show."""
    rows = []
    for spec in specs:
        path = row_path(Path(outdir), spec)
        if path.is_file():
            rows.append(json.loads(path.read_text()))
    return rows


def score_table(rows: list[dict]) -> pd.DataFrame:
    """Rows as the grid's table, in its canonical column and row order."""
    table = pd.DataFrame(rows)
    if not table.empty:
        # Canonical layout whatever produced the rows (fresh results or JSON files read back).
        ids = [c for c in ("scenario", "policy", "base_policy", "episode", "seed") if c in table]
        table = table[ids + sorted(c for c in table.columns if c not in ids)]
        table = table.sort_values(["scenario", "policy", "episode"], kind="stable").reset_index(drop=True)
    return table


def _worker_init(parent_pid: int) -> None:
    """Set up a local worker: the parent decides about Ctrl-C (a terminal sends it to the whole
    process group), SIGTERM unwinds like in the parent (the episode's temporary log is removed),
    and the worker ends when the parent is gone instead of running on as an orphan."""
    import signal
    import threading

    from mipcli.errors import Terminated

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def terminate(signum: int, frame: object) -> None:
        # Unwind the running episode (its temporary log is removed), but exit for sure soon after:
        # the executor's loop and queues may block for ever once the parent is gone (the workers
        # hold both ends of the result pipe, so nobody reads and nobody gets EPIPE).
        timer = threading.Timer(3.0, os._exit, (143,))
        timer.daemon = True
        timer.start()
        raise Terminated()

    signal.signal(signal.SIGTERM, terminate)
    try:  # Linux: the kernel sends SIGTERM when the parent dies, even by SIGKILL
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)

    def watch_parent() -> None:  # where prctl is missing (macOS, BSD)
        import time

        while os.getppid() == parent_pid:
            time.sleep(1.0)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch_parent, name="mip-parent-watch", daemon=True).start()


def _stop_workers(pool: ProcessPoolExecutor, grace_s: float = 5.0) -> None:
    """Cancel queued episodes and end the running ones: SIGTERM (they discard their temporary
    logs), then SIGKILL for any still there after ``grace_s``."""
    import time

    processes = list(multiprocessing.active_children())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    deadline = time.monotonic() + grace_s
    for proc in processes:
        proc.join(max(0.0, deadline - time.monotonic()))
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)


def _guarded(episode_fn: EpisodeFn, spec: EpisodeSpec, outdir: str, config: dict) -> dict:
    try:
        return episode_fn(spec, outdir, config)
    except MipError as exc:
        return _failure_row(spec, exc.message)


def _run_dask(todo, *, scheduler, workers, outdir, config, episode_fn, finish) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed as dask_completed
    except ImportError:
        raise ConfigError("--scheduler needs dask.distributed: pip install 'mipcli[cluster]'") from None
    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout="10s")
            except OSError as exc:
                raise ConfigError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        with client:
            futures = [client.submit(_guarded, episode_fn, spec, str(outdir), config, pure=False) for _, spec in todo]
            index = {fut.key: i for fut, (i, _) in zip(futures, todo)}
            try:
                for fut in dask_completed(futures):
                    finish(index[fut.key], fut.result())
            except BaseException:
                client.cancel(futures)
                raise
    finally:
        if cluster is not None:
            cluster.close()
