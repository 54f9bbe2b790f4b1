"""Planning-cycle latency of the minimally-intrusive planner, by phase (docs/performance.md, "Planner").

Fixed scenes: n pedestrians (10, 30, 60) in two opposing streams in a 14 m x 10 m area in front of
the robot (seeded positions and velocities), the robot at the origin at 0.8 m/s toward a goal 20 m
ahead, no walls. The flow map is predicted once per scene (as `mip flowmap` would supply it) and
passed in the observation, so the cycle times below do not include the flow prediction (its cost
is reported separately). Each configuration runs ``--cycles`` planning cycles at 10 Hz of
simulated time (new NID samples every cycle), after ``--warmup`` cycles, on one core (the process
is pinned to CPU 0, BLAS to one thread, numba single-threaded).

    /work/venv/bin/python tests/benchmarks/plan_cycle.py [--cycles 30] [--peds 10,30,60] [--m 32,64]
        [--no-safety] [--no-fdp] [--wasserstein exact]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from dataclasses import replace

import numpy as np

from mipcli.planning.config import PlannerConfig
from mipcli.planning.planner import PHASES, Planner
from mipcli.robot import UNICYCLE
from mipcli.types import Crowd, Observation, RobotState


def scene(n: int, seed: int = 0) -> Crowd:
    rng = np.random.default_rng(seed)
    pts: list[np.ndarray] = []
    while len(pts) < n:  # rejection sampling keeps people 0.7 m apart and 1.5 m from the robot
        p = rng.uniform([-1.0, -5.0], [13.0, 5.0])
        if np.linalg.norm(p) < 1.5 or any(np.linalg.norm(p - q) < 0.7 for q in pts):
            continue
        pts.append(p)
    pos = np.array(pts)
    direction = np.where(pos[:, 1] > 0, -1.0, 1.0)  # upper half walks toward the robot
    speed = rng.uniform(0.8, 1.4, n)
    vel = np.stack([direction * speed, rng.normal(0.0, 0.1, n)], axis=1)
    return Crowd(ids=np.arange(n), positions=pos, velocities=vel)


def run(n: int, m: int, cycles: int, warmup: int, fdp: bool, safety: bool = True, wasserstein: str | None = None) -> dict:
    from mipcli.flow import predict_flow

    crowd = scene(n)
    goal = np.array([20.0, 0.0])
    cfg = replace(PlannerConfig(), nid=replace(PlannerConfig().nid, m=m))
    if not fdp:
        cfg = replace(cfg, w_fdp=0.0, fdp=replace(cfg.fdp, enabled=False))
    if wasserstein is not None:
        cfg = replace(cfg, idp=replace(cfg.idp, wasserstein=wasserstein))
    if not safety:  # every candidate reaches IDP (the worst case for the TID batch)
        cfg = replace(cfg, safety=replace(cfg.safety, passive=False))
    if fdp:  # the first call loads the compiled solver from numba's cache (0.2-0.3 s): not a per-map cost
        predict_flow(crowd=crowd, t0=0.0, robot=np.zeros(2), goal=goal)
    t0 = time.perf_counter()
    flow = predict_flow(crowd=crowd, t0=0.0, robot=np.zeros(2), goal=goal) if fdp else None
    flow_ms = 1e3 * (time.perf_counter() - t0)
    planner = Planner(cfg, UNICYCLE)
    rows = []
    counts = []
    for k in range(warmup + cycles):
        t = 0.1 * k
        obs = Observation(time=t, robot=RobotState(t=t, x=0.0, y=0.0, theta=0.0, v=0.8), robot_model=UNICYCLE,
                          goal=goal, crowd=crowd, flow=flow)
        c0 = time.process_time()
        d = planner.plan(obs)
        cpu = 1e3 * (time.process_time() - c0)
        if k >= warmup:
            rows.append([d.timings[p] for p in PHASES] + [cpu])
            counts.append((len(d.candidates), int(d.candidates.idp.notna().sum())))
    arr = np.array(rows)
    return {
        "n": n, "m": m, "candidates": int(np.median([c[0] for c in counts])),
        "evaluated": int(np.median([c[1] for c in counts])),
        "median": dict(zip(PHASES + ("cpu",), np.median(arr, axis=0))),
        "p95": dict(zip(PHASES + ("cpu",), np.percentile(arr, 95, axis=0))),
        "flow_ms": flow_ms,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--peds", default="10,30,60")
    ap.add_argument("--m", default="32,64")
    ap.add_argument("--no-fdp", action="store_true", help="leave FDP out (w_fdp = 0)")
    ap.add_argument("--no-safety", action="store_true",
                    help="no passive-safety filter, so that every candidate is scored by IDP")
    ap.add_argument("--wasserstein", choices=("argmax", "exact"), default=None, help="override idp.wasserstein")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {0})
    print(f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} CPUs, pinned to 1; "
          f"python {platform.python_version()}, numpy {np.__version__}")
    shown = ("triangulation", "candidates", "passive_safety", "pid", "tid", "wasserstein", "fdp", "total")
    print(f"load average at start: {os.getloadavg()[0]:.1f}; phases are wall-clock medians (ms); cpu = the "
          "process's CPU time per cycle (what the cycle costs without the other jobs)")
    print("| peds | m | candidates (IDP-evaluated) | " + " | ".join(shown)
          + " | total p95 | cpu median | cpu p95 | flow map (once) |")
    print("|---" * (len(shown) + 7) + "|")
    for n in [int(x) for x in args.peds.split(",")]:
        for m in [int(x) for x in args.m.split(",")]:
            r = run(n, m, args.cycles, args.warmup, not args.no_fdp, not args.no_safety, args.wasserstein)
            med = r["median"]
            cells = " | ".join(f"{med[p]:.1f}" for p in shown)
            print(f"| {n} | {m} | {r['candidates']} ({r['evaluated']}) | {cells} | {r['p95']['total']:.1f} | "
                  f"{r['median']['cpu']:.1f} | {r['p95']['cpu']:.1f} | {r['flow_ms']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
