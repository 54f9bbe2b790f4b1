"""Speed of `mip score`: a 10-minute log, 100 tracked pedestrians, 10 Hz (docs/performance.md, "Score").

The log is written once by ``write_episode_log`` from :func:`mipcli.metrics.synthetic.corridor_episode`
(robot driving up and down a 40 m corridor among a steady crowd of 100 people, /odom and
/mip/tracks at 10 Hz, 6000 messages each). Then, each in its own process (imports included,
as a user runs it) and ``--repeats`` times:

- ``mip score LOG -o scores.csv --set metrics.realised_rate=0``: everything but the realised
  IDP/FDP (the target is under 10 s);
- the same split into reading the log (``read_episode``) and scoring it (``score_episode``),
  timed inside one process;
- the realised IDP/FDP alone, with the planner's ``score_trajectory`` and the flow prediction,
  at 1 Hz over the first ``--realised-minutes`` minutes of the episode (the per-instant cost, and
  what a whole 10-minute log takes at the default 1 Hz, are printed).

    /work/venv/bin/python tests/benchmarks/score.py [--repeats 3] [--realised-minutes 1]
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def make_log(path: Path, *, minutes: float, people: int) -> None:
    from mipcli.log import LogWriter
    from mipcli.log.codecs.episode import write_episode_log
    from mipcli.metrics.synthetic import corridor_episode

    episode = corridor_episode(duration=60.0 * minutes, rate=10.0, count=people, seed=0)
    with LogWriter(str(path), command="benchmark") as writer:
        write_episode_log(writer, episode, people_as_tracks=True)


def _child_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def time_cli(log: Path, out: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one `mip score` process."""
    cpu0, t0 = _child_cpu(), time.perf_counter()
    subprocess.run([sys.executable, "-m", "mipcli.cli", "score", str(log), "-o", str(out), "-q",
                    "--set", "metrics.realised_rate=0"], check=True)
    return time.perf_counter() - t0, _child_cpu() - cpu0


def time_split(log: Path) -> tuple[float, float, int]:
    from mipcli.log import open_log
    from mipcli.log.codecs.episode import read_episode
    from mipcli.metrics import MetricsConfig, score_episode

    t0 = time.perf_counter()
    with open_log(str(log)) as reader:
        episode = read_episode(reader).episode
    t1 = time.perf_counter()
    score_episode(episode=episode, config=MetricsConfig(realised_rate=0.0))
    return t1 - t0, time.perf_counter() - t1, len(episode.pedestrians)


def time_realised(log: Path, minutes: float) -> tuple[float, int, float]:
    """Wall seconds, instants scored and CPU seconds of the realised IDP/FDP over the first minutes."""
    from mipcli.log import open_log
    from mipcli.log.codecs.episode import read_episode
    from mipcli.metrics import realised_disturbance
    from mipcli.metrics.episode import Episode

    with open_log(str(log)) as reader:
        episode = read_episode(reader).episode
    end = episode.robot.t[0] + 60.0 * minutes
    short = Episode(robot=episode.robot.truncated(end), pedestrians=episode.pedestrians, tracks=episode.tracks,
                    goal=episode.goal, robot_model=episode.robot_model)
    cpu0, t0 = time.process_time(), time.perf_counter()
    table = realised_disturbance(episode=short, rate=1.0)
    return time.perf_counter() - t0, len(table), time.process_time() - cpu0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--people", type=int, default=100)
    parser.add_argument("--realised-minutes", type=float, default=1.0)
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.1f}, Python {platform.python_version()}")
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "long.mcap"
        t0 = time.perf_counter()
        make_log(log, minutes=args.minutes, people=args.people)
        print(f"log: {args.minutes:g} min, {args.people} tracks at 10 Hz, {log.stat().st_size / 1e6:.1f} MB "
              f"(written in {time.perf_counter() - t0:.1f} s)")
        cli = [time_cli(log, Path(tmp) / "s.csv") for _ in range(args.repeats)]
        walls, cpus = zip(*cli)
        print(f"mip score (no realised IDP/FDP), own process: median {statistics.median(walls):.2f} s wall, "
              f"{statistics.median(cpus):.2f} s CPU (runs: {', '.join(f'{w:.2f}' for w in walls)})")
        split = [time_split(log) for _ in range(args.repeats)]
        reads, scores, rows = zip(*split)
        print(f"  of which reading the log: median {statistics.median(reads):.2f} s; scoring {rows[0]} rows: "
              f"median {statistics.median(scores):.2f} s")
        wall, instants, cpu = time_realised(log, args.realised_minutes)
        per = wall / max(instants, 1)
        full = per * 60.0 * args.minutes
        print(f"realised IDP/FDP at 1 Hz over {args.realised_minutes:g} min: {instants} instants in {wall:.1f} s wall "
              f"({cpu:.1f} s CPU), {per * 1e3:.0f} ms per instant -> about {full / 60:.1f} min for the whole "
              f"{args.minutes:g}-minute log")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
