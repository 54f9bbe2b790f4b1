"""Planning-cycle cost of the minimally-intrusive planner, by phase, beside the DistNav reference
(docs/performance.md, "Planner").

Fixed scenes: n pedestrians (10, 30, 60) in two opposing streams in a 14 m x 10 m area in front of
the robot (seeded positions and velocities), the robot at the origin at 0.8 m/s toward a goal 20 m
ahead, no walls. The flow map is predicted once per scene (as `mip flowmap` would supply it) and
passed in the observation, so the cycle times below do not include the flow prediction (its cost
is reported separately). Each configuration runs ``--cycles`` planning cycles at 10 Hz of
simulated time (new NID samples every cycle), after ``--warmup`` cycles, on one core (the process
is pinned to CPU 0, BLAS to one thread, numba single-threaded). Every time is the process's CPU
time (time.process_time), phases included: on a shared host the wall clock measures the other
jobs too.

DistNav reference (``--distnav``, on by default): the project's own DistNav baseline
(:mod:`mipcli.baselines.distnav`) configured like Sun et al.'s reference solve: the robot and every
pedestrian in one joint iterative best response, m = 64 samples each, T = 25 steps (2.5 s at
0.1 s), 151 sweeps with no early stop, every pair of agents coupled (no distance cut-off, no
neighbour limit). It runs on the same scene in the same process, one call per cycle, interleaved
with the planner's cycles; ratio = its CPU median (p95) over the planner's.

Agreement (``--compare``): each cycle is planned again with the exact TID (``tid_solver = "full"``:
every member of a touched group re-solved from the NID, the reference of the active-set solve),
from the same consistency state and seed: how often the same candidate is chosen, the Spearman
rank correlation of the evaluated candidates' IDP, and the largest IDP difference (m).

    python tests/benchmarks/plan_cycle.py [--cycles 30] [--peds 10,30,60] [--m 32,64]
        [--no-safety] [--no-fdp] [--wasserstein exact] [--no-distnav] [--compare]
        [--set idp.active_tolerance=1e-2]
"""

from __future__ import annotations

import argparse
import copy
import os
import platform
import time
import types
from dataclasses import replace

import numpy as np

import mipcli.planning.planner as planner_mod
from mipcli.baselines.distnav import DistNavConfig, DistNavPolicy
from mipcli.planning.config import IDPConfig, PlannerConfig
from mipcli.planning.planner import PHASES, Planner
from mipcli.robot import UNICYCLE
from mipcli.types import Crowd, Observation, RobotState

# The planner times its phases with time.perf_counter; read the process's CPU clock instead, so
# that a phase's figure is what it costs and not what the other jobs on the host took meanwhile.
planner_mod.time = types.SimpleNamespace(perf_counter=time.process_time)

SHOWN = ("triangulation", "candidates", "passive_safety", "nid", "pid", "tid", "wasserstein", "fdp")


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


def distnav_reference() -> DistNavPolicy:
    """DistNav configured like Sun et al.'s reference solve (module docstring)."""
    idp = replace(IDPConfig(), max_rounds=151, tolerance=0.0, epsilon=0.0, d_cut=float("inf"))
    return DistNavPolicy(DistNavConfig(samples=64, horizon=2.5, dt=0.1, neighbor_distance=float("inf"), idp=idp))


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    if a.size < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return float("nan")
    ra = np.argsort(np.argsort(a, kind="stable"), kind="stable")
    rb = np.argsort(np.argsort(b, kind="stable"), kind="stable")
    return float(np.corrcoef(ra, rb)[0, 1])


def _apply(cfg: PlannerConfig, settings: list[str]) -> PlannerConfig:
    """``table.field=value`` overrides of the planner's sub-tables (e.g. idp.active_tolerance=1e-2)."""
    for item in settings:
        key, value = item.split("=", 1)
        table, name = key.split(".", 1)
        sub = getattr(cfg, table)
        kind = type(getattr(sub, name))
        cfg = replace(cfg, **{table: replace(sub, **{name: kind(value) if kind is not bool else value == "true"})})
    return cfg


def run(n: int, m: int, cycles: int, warmup: int, fdp: bool, safety: bool = True, wasserstein: str | None = None,
        distnav: bool = True, compare: bool = False, settings: list[str] | None = None) -> dict:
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
    cfg = _apply(cfg, settings or [])
    if fdp:  # the first call loads the compiled solver from numba's cache (0.2-0.3 s): not a per-map cost
        predict_flow(crowd=crowd, t0=0.0, robot=np.zeros(2), goal=goal)
    t0 = time.process_time()
    flow = predict_flow(crowd=crowd, t0=0.0, robot=np.zeros(2), goal=goal) if fdp else None
    flow_ms = 1e3 * (time.process_time() - t0)
    planner = Planner(cfg, UNICYCLE)
    exact = Planner(replace(cfg, idp=replace(cfg.idp, tid_solver="full")), UNICYCLE) if compare else None
    reference = distnav_reference() if distnav else None
    rows, counts, ref_ms, agree = [], [], [], []
    for k in range(warmup + cycles):
        t = 0.1 * k
        obs = Observation(time=t, robot=RobotState(t=t, x=0.0, y=0.0, theta=0.0, v=0.8), robot_model=UNICYCLE,
                          goal=goal, crowd=crowd, flow=flow)
        if exact is not None:
            exact.consistency, exact.cycle = copy.deepcopy(planner.consistency), planner.cycle
        c0 = time.process_time()
        d = planner.plan(obs)
        cpu = 1e3 * (time.process_time() - c0)
        if reference is not None:
            reference.reset(robot=UNICYCLE, seed=k)
            c0 = time.process_time()
            reference.act(obs)
            dn = 1e3 * (time.process_time() - c0)
        if k < warmup:
            continue
        rows.append([d.timings[p] for p in PHASES] + [cpu])
        counts.append((len(d.candidates), int(d.candidates.idp.notna().sum())))
        if reference is not None:
            ref_ms.append(dn)
        if exact is not None:
            e = exact.plan(obs)
            ok = d.candidates.idp.notna().to_numpy()
            a, b = d.candidates.idp.to_numpy()[ok], e.candidates.idp.to_numpy()[ok]
            agree.append((d.chosen == e.chosen, _spearman(a, b), float(np.abs(a - b).max(initial=0.0))))
    arr = np.array(rows)
    out = {
        "n": n, "m": m, "candidates": int(np.median([c[0] for c in counts])),
        "evaluated": int(np.median([c[1] for c in counts])),
        "median": dict(zip(PHASES + ("cpu",), np.median(arr, axis=0))),
        "p95": dict(zip(PHASES + ("cpu",), np.percentile(arr, 95, axis=0))),
        "flow_ms": flow_ms,
    }
    if ref_ms:
        out["distnav"] = (float(np.median(ref_ms)), float(np.percentile(ref_ms, 95)))
    if agree:
        same, rho, diff = zip(*agree)
        out["agreement"] = (100.0 * np.mean(same), float(np.nanmedian(rho)), float(np.nanmin(rho)), float(max(diff)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--peds", default="10,30,60")
    ap.add_argument("--m", default="32,64")
    ap.add_argument("--no-fdp", action="store_true", help="leave FDP out (w_fdp = 0)")
    ap.add_argument("--no-safety", action="store_true",
                    help="no passive-safety filter, so that every candidate is scored by IDP")
    ap.add_argument("--wasserstein", choices=("argmax", "exact", "mean"), default=None, help="override idp.wasserstein")
    ap.add_argument("--no-distnav", action="store_true", help="leave the DistNav reference out")
    ap.add_argument("--compare", action="store_true", help="agreement with the exact (full) TID, each cycle")
    ap.add_argument("--set", action="append", default=[], metavar="TABLE.FIELD=VALUE",
                    help="override a planner setting, e.g. idp.active_tolerance=1e-2 (repeatable)")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {0})
    print(f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} CPUs, pinned to 1; "
          f"python {platform.python_version()}, numpy {np.__version__}")
    print(f"load average at start: {' '.join(f'{x:.1f}' for x in os.getloadavg())}; every figure is CPU ms "
          "(phases: medians)" + (f"; settings {args.set}" if args.set else ""))
    if not args.no_distnav:
        print("DistNav ref. = the project's DistNav baseline (mipcli.baselines.distnav) configured like Sun et "
              "al.'s reference solve: robot + every pedestrian in one joint IBR, m = 64, T = 25 steps, 151 sweeps, "
              "every pair coupled; one call per cycle on the same scene")
    head = ["peds", "m", "candidates (IDP-evaluated)", *SHOWN, "CPU median", "CPU p95"]
    if not args.no_distnav:
        head += ["DistNav ref median / p95", "ratio median / p95"]
    if args.compare:
        head += ["same choice %", "IDP rank corr median (min)", "max IDP diff m"]
    head += ["load"]
    print("| " + " | ".join(head) + " |")
    print("|---" * len(head) + "|")
    for n in [int(x) for x in args.peds.split(",")]:
        for m in [int(x) for x in args.m.split(",")]:
            r = run(n, m, args.cycles, args.warmup, not args.no_fdp, not args.no_safety, args.wasserstein,
                    distnav=not args.no_distnav, compare=args.compare, settings=args.set)
            med, p95 = r["median"], r["p95"]
            cells = [str(n), str(m), f"{r['candidates']} ({r['evaluated']})", *(f"{med[p]:.1f}" for p in SHOWN),
                     f"{med['cpu']:.1f}", f"{p95['cpu']:.1f}"]
            if "distnav" in r:
                dn = r["distnav"]
                cells += [f"{dn[0]:.0f} / {dn[1]:.0f}", f"{dn[0] / med['cpu']:.1f} / {dn[1] / p95['cpu']:.1f}"]
            if "agreement" in r:
                a = r["agreement"]
                cells += [f"{a[0]:.0f}", f"{a[1]:.3f} ({a[2]:.3f})", f"{a[3]:.4f}"]
            cells.append(f"{os.getloadavg()[0]:.1f}")
            print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
