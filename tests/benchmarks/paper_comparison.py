"""Our benchmark scores beside the paper's Tables II-IV (docs/benchmark.md quotes the output).

    python tests/benchmarks/paper_comparison.py bench/scores.csv [--paper ../shared/design/paper-tables.csv]

Prints, for both readings of Tables II and III's captions, each paper row's best method per metric
in the paper and in ours with Kendall's tau between the two orderings, then the count of rows the
minimally-intrusive planner is best in, and our per-scenario means in the paper's layout.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from mipcli.bench.compare import compare, read_paper_tables, summary
from mipcli.metrics.table import read_table


def markdown(frame: pd.DataFrame, *, index: bool = True) -> str:
    """A pipe table (pandas' to_markdown needs the tabulate package, which mip does not use)."""
    frame = frame.reset_index() if index else frame
    rows = [[f"{v:.2f}" if isinstance(v, float) else str(v) for v in row] for row in frame.itertuples(index=False)]
    head = [str(c) for c in frame.columns]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scores", type=Path)
    parser.add_argument("--paper", type=Path,
                        default=Path(__file__).resolve().parents[3] / "shared" / "design" / "paper-tables.csv")
    args = parser.parse_args()
    scores = read_table(str(args.scores))
    paper = read_paper_tables(args.paper)
    ok = scores[scores["error"].isna()] if "error" in scores else scores
    print(f"episodes: {len(scores)} ({len(scores) - len(ok)} failed); "
          f"scenarios {ok['scenario'].nunique()}, policies {', '.join(sorted(ok['policy'].unique()))}\n")
    means = ok.groupby(["scenario", "policy"]).agg(
        n=("success", "size"), success_pct=("success", "mean"), collision_pct=("collision", "mean"),
        timeout_pct=("timeout", "mean"), complete_pct=("complete_ratio_pct", "mean"),
        frontal=("frontal_interactions", "mean"), freezing=("freezing_count", "mean"),
        exec_s=("execution_time_s", "mean"),
    )
    for c in ("success_pct", "collision_pct", "timeout_pct"):
        means[c] *= 100
    print(markdown(means))
    for reading in ("captions", "swapped"):
        table = compare(ok, paper, reading=reading)
        print(f"\n### reading: {reading}\n")
        print(markdown(table[table.methods > 0][["table", "paper_scenario", "scenario", "metric", "paper_best",
                                                 "ours_best", "kendall_tau", "methods"]], index=False))
        print()
        print(markdown(summary(table), index=False))


if __name__ == "__main__":
    pd.set_option("display.width", 200)
    main()
