"""Compare two `mip bench` folders on the crowds both finished (docs/benchmark.md).

    python tests/benchmarks/paired_runs.py G4-ut C1-ut --labels "contact 2 s" "contact 1 s"

Prints, as Markdown: per scenario, each run's outcome counts (goal, collision at fault, walked
into, timeout, other) and mean complete ratio, time, frontal interactions and freezing; then the
paired differences (second minus first) with 95 % bootstrap intervals over crowds, upstream
(-UT) and with the flow / open apart. Several folders per side may be given joined by commas
(e.g. the -UT and the DT runs of one setting).
"""

from __future__ import annotations

import argparse
import sys

import pandas as pd

from mipcli.bench.paired import OUTCOMES, PAIR_KEYS, load_runs_rows, outcome_summary, pair_runs, paired_differences, upstream_groups
from mipcli.errors import MipError

COLUMNS = ("success", "complete_ratio_pct", "execution_time_s", "frontal_interactions", "freezing_count",
           "collisions_at_fault", "collisions_not_at_fault", "idp_realised_mean")


def _load(spec: str, policy: str) -> pd.DataFrame:
    return pd.concat([load_runs_rows(d, policy=policy) for d in spec.split(",")], ignore_index=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("first", help="benchmark folder(s), comma-separated")
    ap.add_argument("second", help="benchmark folder(s), comma-separated")
    ap.add_argument("--policy", default="mip", help="the policy column to compare (default: mip)")
    ap.add_argument("--policy-second", default=None, help="the second run's policy, if it differs")
    ap.add_argument("--labels", nargs=2, default=("first", "second"))
    ap.add_argument("--columns", default=",".join(COLUMNS), help="columns to difference, comma-separated")
    ap.add_argument("--boot", type=int, default=2000)
    ap.add_argument("--by-scenario", action="store_true", help="also difference each scenario on its own")
    args = ap.parse_args(argv)
    try:
        a = _load(args.first, args.policy)
        b = _load(args.second, args.policy_second or args.policy)
        pairs = pair_runs(a, b)
    except MipError as exc:
        print(f"paired_runs: error: {exc.message}", file=sys.stderr)
        return 1
    keys = pairs[list(PAIR_KEYS)]
    shared = [r.merge(keys, on=list(PAIR_KEYS)) for r in (a, b)]
    print(f"{len(pairs)} crowds in both runs ({len(a)} and {len(b)} finished)\n")
    tables = [outcome_summary(r).assign(run=label) for r, label in zip(shared, args.labels)]
    order = list(dict.fromkeys(pairs["scenario"]))
    table = pd.concat(tables).set_index(["scenario", "run"]).loc[[(s, l) for s in order for l in args.labels]]
    print("| scenario | run | episodes | " + " | ".join(OUTCOMES) + " | complete % | time s | frontal / ep | freezing / ep |")
    print("|---" * (7 + len(OUTCOMES)) + "|")
    for (scenario, run), row in table.iterrows():
        counts = " | ".join(str(int(row[o])) for o in OUTCOMES)
        print(f"| {scenario} | {run} | {int(row['episodes'])} | {counts} | {row.get('complete_ratio_pct', float('nan')):.1f} | "
              f"{row.get('execution_time_s', float('nan')):.1f} | {row.get('frontal_interactions', float('nan')):.2f} | "
              f"{row.get('freezing_count', float('nan')):.2f} |")
    columns = [c for c in args.columns.split(",") if c + "_a" in pairs and c + "_b" in pairs]
    groups = upstream_groups(pairs)
    if args.by_scenario:
        groups = groups + ": " + pairs["scenario"]
    diffs = paired_differences(pairs, columns, groups=groups, n_boot=args.boot)
    print(f"\nPaired differences, {args.labels[1]} minus {args.labels[0]} (95 % bootstrap over crowds):\n")
    print(f"| group | column | crowds | {args.labels[0]} | {args.labels[1]} | difference [95 %] |")
    print("|---|---|---|---|---|---|")
    for _, row in diffs.iterrows():
        print(f"| {row['group']} | {row['column']} | {row['n']} | {row['mean_a']:.3f} | {row['mean_b']:.3f} | "
              f"{row['diff']:+.3f} [{row['low']:+.3f}, {row['high']:+.3f}] |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
