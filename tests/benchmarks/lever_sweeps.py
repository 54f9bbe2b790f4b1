"""Plot of the planner's safety and weighting levers against the stream (docs/benchmark.md,
"Against the stream: what caps the robot").

Reads ``mip bench --sweep`` score tables (and the grid's rows for the default point) and draws,
for each swept parameter, the mean complete ratio per scenario against the parameter's value,
with the episodes' at-fault and walked-into collisions written beside each point.

    python tests/benchmarks/lever_sweeps.py OUT.png \\
        "planner.w_idp=5:abl-ratio/scores.csv,default.csv" "planner.safety.aware_creep_speed=0.4:abl-creep/scores.csv,default.csv" ...

Each argument after the figure is PARAM=DEFAULT:CSV[,CSV...][#NOTE]: the policy ``mip@PARAM=V``
is the point V, plain ``mip`` the default; NOTE titles the panel (say what else was set).
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402


def load(spec: str) -> tuple[str, pd.DataFrame]:
    head, files = spec.split("#", 1)[0].split(":", 1)
    param, default = head.split("=")
    frame = pd.concat([pd.read_csv(f) for f in files.split(",")])
    frame = frame[(frame.policy == "mip") | frame.policy.str.startswith(f"mip@{param}=")].copy()
    frame["value"] = frame.policy.str.replace(f"mip@{param}=", "", regex=False).replace("mip", default).astype(float)
    return param, frame


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__)
        return 2
    out, specs = argv[0], argv[1:]
    cols = min(len(specs), 2)
    rows = (len(specs) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 3.6 * rows), sharey=True, squeeze=False)
    for ax in axes.flat[len(specs):]:
        ax.set_visible(False)
    for ax, spec in zip(axes.flat, specs):
        if "#" in spec:
            ax.set_title(spec.split("#", 1)[1], fontsize=8)
        param, frame = load(spec)
        for scen, g in frame.groupby("scenario"):
            per = g.groupby("value").agg(ratio=("complete_ratio_pct", "mean"), fault=("collisions_at_fault", "sum"),
                                         walked=("collisions_not_at_fault", "sum"), n=("episode", "size"))
            line, = ax.plot(per.index, per.ratio, marker="o", label=scen)
            for v, r in per.iterrows():
                ax.annotate(f"{int(r.fault)}/{int(r.walked)}", (v, r.ratio), textcoords="offset points", xytext=(3, 4),
                            fontsize=7, color="red" if r.fault else line.get_color())
        default = float(spec.split(":", 1)[0].split("=")[1])
        ax.axvline(default, color="grey", lw=0.8, ls="--")
        ax.set_xlabel(param.replace("planner.", ""))
        ax.grid(alpha=0.3)
    for row in axes:
        row[0].set_ylabel("complete ratio, mean %")
    axes[0][0].legend(fontsize=8)
    n = int(frame.groupby(["scenario", "value"]).size().median())
    fig.suptitle(f"What each lever buys ({n} episodes per point; labels: collisions at fault / walked into; "
                 "dashed: the default)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
