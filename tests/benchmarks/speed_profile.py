"""How fast did the robot actually drive? Speed profile of episode logs, per scenario and policy
(docs/benchmark.md, "Speed and horizon at 10 episodes per point").

For each log: the mean forward speed (m/s), its 90th percentile, the share of the time standing
(below 0.05 m/s) and the share at its top speed (within 5 % of ``robot.max_speed``, read from the
log's provenance, else the robot model's). One row per (scenario, policy; a ``mip bench`` folder's
label such as ``mip@robot.max_speed=1.5``) with the means over its
episodes; a top-speed sweep whose robot is rarely at its cap is limited by the crowd, not the cap.

    python tests/benchmarks/speed_profile.py 'A10-speed/episodes/FI-UT/*/ep*.mcap' 'C1-ut/episodes/FI-UT/mip/ep*.mcap'
"""

from __future__ import annotations

import argparse
import glob
from pathlib import Path

import numpy as np
import pandas as pd

from mipcli.log import open_log
from mipcli.log.codecs.episode import read_episode

STANDING_MPS = 0.05
AT_CAP = 0.95


def top_speed(reader, default: float) -> float:
    """``robot.max_speed`` of the log's last provenance step that names one, else ``default``."""
    for step in reversed(reader.provenance):
        robot = (step.get("params") or {}).get("robot") or {}
        if "max_speed" in robot:
            return float(robot["max_speed"])
    return default


def profile(path: str) -> dict:
    with open_log(path) as reader:
        log = read_episode(reader)
        cap = top_speed(reader, log.episode.robot_model.max_speed)
    ep = log.episode
    v = np.abs(ep.robot.v)
    if not np.isfinite(v).all():  # no logged speed: from the positions
        v = np.hypot(np.gradient(ep.robot.x, ep.robot.t), np.gradient(ep.robot.y, ep.robot.t))
    # A bench folder is named by the run's policy label (mip@robot.max_speed=1.5), the log by its base policy.
    label = Path(path).parent.name if Path(path).parent.name.startswith(ep.policy) else ep.policy
    return {"scenario": ep.scenario, "policy": label, "log": path, "max_speed": cap,
            "mean_mps": float(v.mean()), "p90_mps": float(np.quantile(v, 0.9)),
            "standing": float((v < STANDING_MPS).mean()), "at_cap": float((v >= AT_CAP * cap).mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("globs", nargs="+", help="episode logs (quoted globs)")
    args = ap.parse_args()
    paths = sorted({p for g in args.globs for p in glob.glob(g)})
    if not paths:
        raise SystemExit("no log matches " + " ".join(args.globs))
    rows = pd.DataFrame([profile(p) for p in paths])
    table = rows.groupby(["scenario", "policy"]).agg(
        episodes=("log", "size"), max_speed=("max_speed", "first"), mean_mps=("mean_mps", "mean"),
        p90_mps=("p90_mps", "mean"), standing=("standing", "mean"), at_cap=("at_cap", "mean"))
    print(table.to_string(float_format=lambda x: f"{x:.2f}"))


if __name__ == "__main__":
    main()
