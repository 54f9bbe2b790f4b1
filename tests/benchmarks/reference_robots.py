"""How the simulated crowd treats a robot that does the simplest things (docs/benchmark.md,
"Against the stream").

Runs the simulator's built-in ``straight`` policy (drive the straight line to the goal at a fixed
speed, ignoring everyone; speed 0 = stand at the start) through ``mip simulate`` and ``mip score``,
one episode at a time, and prints per scenario and speed: outcomes, collisions at fault / walked
into, when, the smallest body gap to the footprint, and whether the person in the first contact
was a distracted walker (the simulator's own flag, from ``/sim/pedestrians``).

    python tests/benchmarks/reference_robots.py --scenarios NC-UT,FI-UT,BA-UT --speeds 0,0.4 --seeds 0-5 --out DIR
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from counterflow_check import run_episode  # noqa: E402  (the same simulate-and-score step)


def seeds_of(text: str) -> list[int]:
    if "-" in text:
        a, b = (int(s) for s in text.split("-"))
        return list(range(a, b + 1))
    return [int(s) for s in text.split(",")]


def distracted_in_contact(log: Path) -> bool | None:
    from mipcli.log import open_log

    with open_log(str(log)) as reader:
        outcome = next(m.decode() for m in reader.messages(topics=["/sim/outcome"]))
        if outcome.collision_with != "pedestrian":
            return None
        last = None
        for m in reader.messages(topics=["/sim/pedestrians"]):
            last = m.decode()
    person = [p for p in last.persons if p.id == outcome.collision_person_id]
    return bool(person[0].distracted) if person else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default="NC-UT,FI-UT,BA-UT")
    ap.add_argument("--speeds", default="0,0.4")
    ap.add_argument("--seeds", default="0-5")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for scen in args.scenarios.split(","):
        for speed in (float(s) for s in args.speeds.split(",")):
            for seed in seeds_of(args.seeds):
                row = run_episode(scen, seed, args.out, [f"speed={speed}"], args.duration, policy="straight",
                                  tag=f"_v{speed:g}")
                row.update(speed=speed, distracted=distracted_in_contact(args.out / row["log"]))
                rows.append(row)
    table = pd.DataFrame(rows)
    table.to_csv(args.out / "episodes.csv", index=False)
    lines = ["| scenario | speed m/s | episodes | goal | at fault | walked into | timeout | contact times s | "
             "smallest body gap m | contacts with a distracted walker |", "|" + " --- |" * 10]
    for (scen, speed), g in table.groupby(["scenario", "speed"], sort=False):
        hit = g[g.collision > 0]
        times = ", ".join(f"{t:.1f}" for t in hit.execution_time_s) or "-"
        lines.append(f"| {scen} | {speed:g} | {len(g)} | {int(g.success.sum())} | {int(g.collisions_at_fault.sum())} | "
                     f"{int(g.collisions_not_at_fault.sum())} | {int(g.timeout.sum())} | {times} | "
                     f"{g.min_body_gap_m.min():.2f} | {int(hit.distracted.fillna(False).astype(bool).sum())} of {len(hit)} |")
    text = "\n".join(lines) + "\n"
    (args.out / "summary.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
