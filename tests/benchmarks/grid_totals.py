"""Totals of a benchmark grid by policy, upstream (-UT) and with the flow / open apart (docs/benchmark.md).

    python tests/benchmarks/grid_totals.py G1/scores.csv C1-ut/scores.csv C1-dt/scores.csv
    python tests/benchmarks/grid_totals.py --by-scenario G1/scores.csv C1-ut/scores.csv

Several score tables are concatenated (e.g. the baselines' grid and a rerun of one policy). Prints
one Markdown row per group and policy: goal, collision at fault and walked into with 95 % Wilson
intervals, timeouts, left the area, mean complete ratio, frontal interactions per episode and per
minute and per route completed, freezing per episode and realised IDP. ``--by-scenario``: one
group per scenario instead.
"""

from __future__ import annotations

import argparse
import sys

import pandas as pd

from mipcli.bench.paired import policy_totals, upstream_groups


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scores", nargs="+", help="scores.csv files of `mip bench`")
    ap.add_argument("--by-scenario", action="store_true", help="one group per scenario instead of upstream / with the flow")
    args = ap.parse_args(argv)
    try:
        rows = pd.concat([pd.read_csv(path) for path in args.scores], ignore_index=True)
    except (OSError, ValueError) as exc:
        print(f"grid_totals: error: {exc}", file=sys.stderr)
        return 1
    if "error" in rows:
        rows = rows[rows["error"].isna()]
    table = policy_totals(rows, groups=rows["scenario"] if args.by_scenario else upstream_groups(rows))
    print("| rows | policy | episodes | goal % [95 %] | collision at fault % | walked into (not at fault) % | left area "
          "| timeout | complete % | frontal / ep | frontal / min | frontal / route | freezing / ep | realised IDP (m) |")
    print("|---" * 14 + "|")
    for r in table.itertuples(index=False):
        shares = " | ".join(f"{getattr(r, k + '_pct'):.1f} [{getattr(r, k + '_low'):.0f}, {getattr(r, k + '_high'):.0f}]"
                            for k in ("goal", "at_fault", "walked_into"))
        print(f"| {r.group} | {r.policy} | {r.episodes} | {shares} | {r.left_area} | {r.timeout} | "
              f"{r.complete_ratio_pct:.1f} | {r.frontal_interactions:.2f} | {r.frontal_per_min:.2f} | {r.frontal_per_route:.1f} | "
              f"{r.freezing_count:.2f} | {r.idp_realised_mean:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
