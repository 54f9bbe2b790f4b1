"""Robot paths over the scenario's map, two runs of ``counterflow_check.py`` overlaid (red: the first,
green: the second; a dot at each episode's end), from their ``cycles.csv``. Used for the figure
of docs/method.md, "Following the map's route":

    python tests/benchmarks/route_paths.py BEFORE_DIR AFTER_DIR docs/img/route_guide_paths.png BA-UT,BA-DT
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from mipcli.sim.scenario import load_scenario  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("out")
    ap.add_argument("scenarios", help="comma-separated, e.g. BA-UT,BA-DT")
    args = ap.parse_args(argv)
    scen = args.scenarios.split(",")
    b, a = pd.read_csv(f"{args.before}/cycles.csv"), pd.read_csv(f"{args.after}/cycles.csv")
    fig, axes = plt.subplots(1, len(scen), figsize=(6.0 * len(scen), 3.0), squeeze=False)
    for ax, s in zip(axes[0], scen):
        sc = load_scenario(s)
        for poly in sc.obstacles:
            ax.fill(*zip(*poly), color="0.6")
        for frame, colour, label in ((b, "tab:red", "before"), (a, "tab:green", "after")):
            for i, (_, g) in enumerate(frame[frame.scenario == s].groupby("seed")):
                ax.plot(g.x, g.y, color=colour, lw=1.2, alpha=0.8, label=label if i == 0 else None)
                ax.plot(g.x.iloc[-1], g.y.iloc[-1], "o", color=colour, ms=3)
        ax.plot(*sc.robot_start[:2], "k^")
        ax.plot(*sc.robot_goal[:2], "k*", ms=10)
        ax.set_title(f"{s}, 30 s, seeds {sorted(set(a[a.scenario == s].seed))}")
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
