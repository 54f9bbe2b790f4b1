"""Robot paths over the scenario's map, two runs overlaid (red: the first, green: the second; a dot
at each episode's end). A run is a ``counterflow_check.py`` folder (its ``cycles.csv``) or a
``mip bench`` folder (the ``/odom`` of its ``episodes/<scenario>/mip/ep*.mcap``). Used for the
figures of docs/method.md, "Following the map's route", and docs/benchmark.md, "The 1 s safe zone
and post-check":

    python tests/benchmarks/route_paths.py BEFORE_DIR AFTER_DIR docs/img/route_guide_paths.png BA-UT,BA-DT
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mipcli.sim.scenario import load_scenario  # noqa: E402


def run_paths(run: Path, scenario: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """(x, y) of each episode of ``scenario`` in ``run``, in episode (or seed) order."""
    if (run / "episodes").is_dir():
        from mipcli.log import open_log
        from mipcli.log.codecs.episode import read_episode

        paths = []
        for log in sorted((run / "episodes" / scenario / "mip").glob("ep*.mcap")):
            with open_log(str(log)) as reader:
                robot = read_episode(reader).episode.robot
            paths.append((robot.x, robot.y))
        return paths
    frame = pd.read_csv(run / "cycles.csv")
    return [(g.x.to_numpy(), g.y.to_numpy()) for _, g in frame[frame.scenario == scenario].groupby("seed")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("out")
    ap.add_argument("scenarios", help="comma-separated, e.g. BA-UT,BA-DT")
    args = ap.parse_args(argv)
    scen = args.scenarios.split(",")
    fig, axes = plt.subplots(1, len(scen), figsize=(6.0 * len(scen), 3.0), squeeze=False)
    for ax, s in zip(axes[0], scen):
        sc = load_scenario(s)
        for poly in sc.obstacles:
            ax.fill(*zip(*poly), color="0.6")
        counts = []
        for run, colour, label in ((Path(args.before), "tab:red", "before"), (Path(args.after), "tab:green", "after")):
            paths = run_paths(run, s)
            counts.append(len(paths))
            for i, (x, y) in enumerate(paths):
                ax.plot(x, y, color=colour, lw=1.2, alpha=0.8, label=label if i == 0 else None)
                ax.plot(x[-1], y[-1], "o", color=colour, ms=3)
        ax.plot(*sc.robot_start[:2], "k^")
        ax.plot(*sc.robot_goal[:2], "k*", ms=10)
        ax.set_title(f"{s}, episodes: {counts[0]} before, {counts[1]} after")
        ax.set_aspect("equal")
        x0, y0, x1, y1 = sc.bounds  # the whole area: nothing clipped
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_xlabel("x, m")
        ax.set_ylabel("y, m")
    axes[0][0].legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
