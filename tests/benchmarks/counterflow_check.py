"""Closed-loop check of the planner against a flow (docs/method.md, "Progress against a flow").

Runs ``mip simulate SCENARIO --policy mip`` one episode at a time (seeds x scenarios, 30 s, no
sensors), scores each with ``mip score``, classifies every planning cycle of
``/mip/plan/candidates`` with :func:`mipcli.planning.diagnosis.classify_cycle`, and writes
``DIR/episodes.csv`` (one row per episode: outcome, progress %, collisions at fault / not at
fault, freezing, time, CPU user seconds), ``DIR/cycles.csv`` (one row per cycle) and
``DIR/summary.md`` (the tables of docs/method.md). ``--set`` passes planner overrides to every
episode (``--set planner.idp.wasserstein='"argmax"'``). ``--plot DIR_A DIR_B`` draws the goal
distance over time of two runs into ``DIR_B/goal_distance.png``.

    python tests/benchmarks/counterflow_check.py --scenarios NC-UT,FI-UT,BA-UT,NC-DT --seeds 0,1,2 --out DIR
    python tests/benchmarks/counterflow_check.py --plot BEFORE_DIR AFTER_DIR
    python tests/benchmarks/counterflow_check.py --head-on docs/img/post_check_head_on.png
    python tests/benchmarks/counterflow_check.py --classify 'GRID/episodes/*-UT/mip/ep*.mcap'

``--classify GLOB`` runs nothing: it classifies the cycles of existing episode logs (a ``mip
bench`` grid's, say; the scenario is read from each log's ``/sim/outcome``) and prints, per
scenario, how far toward the goal the best candidate, the best survivor of the safety checks and
the choice end over the horizon: against a stream, the gap between the first two is what the
safety layer takes.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd


def run_episode(scenario: str, seed: int, out: Path, overrides: list[str], duration: float, *,
                policy: str = "mip", tag: str = "") -> dict:
    """``mip simulate`` one episode (``overrides`` go to ``[policy.POLICY]``) and ``mip score`` it."""
    log = out / f"{scenario.lower().replace('-', '_')}{tag}_{seed}.mcap"
    cmd = ["mip", "simulate", scenario, "--policy", policy, "--seed", str(seed), "--duration", str(duration),
           "--sensors", "none", "-q", "-o", str(log)]
    for o in overrides:
        cmd += ["--set", f"policy.{policy}.{o}"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    subprocess.run(cmd, check=True)
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - before
    scores = out / (log.stem + ".csv")
    subprocess.run(["mip", "score", str(log), "-o", str(scores)], check=True, capture_output=True)
    row = pd.read_csv(scores).iloc[0].to_dict()
    row.update(log=log.name, cpu_user_s=cpu, load=os.getloadavg()[0])
    return row


def classify_log(log: Path, scenario: str, overrides: list[str]) -> pd.DataFrame:
    from mipcli.config import load_config
    from mipcli.log import open_log
    from mipcli.log.codecs.planning import candidates_from_msg
    from mipcli.planning.config import planner_config
    from mipcli.planning.diagnosis import classify_cycle
    from mipcli.sim.scenario import load_scenario

    table = load_config(None, list(overrides), sections=None).get("planner", {})
    cfg = planner_config(table)
    goal, rows = load_scenario(scenario).robot_goal, []
    with open_log(str(log)) as reader:
        for m in reader.messages(topics=["/mip/plan/candidates"]):
            msg = m.decode()
            cands, _ = candidates_from_msg(msg)
            if len(cands) and not msg.reached_goal:
                pos = (msg.candidates[0].x[0], msg.candidates[0].y[0])
                r = classify_cycle(cands, position=pos, goal=goal, config=cfg)
                r.update(x=pos[0], y=pos[1], goal_distance=float(np.hypot(pos[0] - goal[0], pos[1] - goal[1])),
                         t=msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
                rows.append(r)
    return pd.DataFrame(rows)


def scenario_of(log: Path) -> str:
    from mipcli.log import open_log

    with open_log(str(log)) as reader:
        for m in reader.messages(topics=["/sim/outcome"]):
            return m.decode().scenario
    raise SystemExit(f"{log}: no /sim/outcome, so no scenario to take the goal from")


def _shares(terms: pd.Series) -> str:
    terms = terms[terms != ""]
    return ", ".join(f"{k} {v:.0f}" for k, v in (terms.value_counts(normalize=True) * 100).items()) or "-"


def caps_table(cycles: pd.DataFrame, horizon: float = 4.0, creep: float = 0.4) -> str:
    """Per scenario: medians of the three advances (m over the horizon) and how often the best
    survivor is no faster than ``creep`` m/s (the aware creep speed), and in how many cycles some
    candidate at least that fast and clear of the walls passed passive safety, and every check
    (``classify_cycle``'s ``fast_passive`` / ``fast_survives`` at its default 1.6 m)."""
    lines = [f"| scenario | logs | cycles | best candidate m / {horizon:g} s | best survivor | chosen | "
             f"cycles whose best survivor gains < {creep * horizon:g} m ({creep:g} m/s) % | "
             "chosen 0.5 m or more short of the best survivor % | "
             f"some candidate gaining >= {creep * horizon:g} m passes passive safety % | ... and the post-check too % | "
             "why the fastest survivor lost, when 0.5 m ahead of the choice (% of those cycles) |",
             "|" + " --- |" * 11]
    for scen, g in cycles.groupby("scenario", sort=True):
        surv = g.survivor_advance.fillna(-np.inf)
        lines.append(f"| {scen} | {g.log.nunique()} | {len(g)} | {g.best_advance.median():.2f} | "
                     f"{g.survivor_advance.median():.2f} | {g.advance.median():.2f} | "
                     f"{100 * (surv < creep * horizon).mean():.0f} | {100 * (g.advance < surv - 0.5).mean():.0f} | "
                     f"{100 * g.fast_passive.mean():.0f} | {100 * g.fast_survives.mean():.0f} | {_shares(g.survivor_term)} |")
    return "\n".join(lines) + "\n"


def summarise(episodes: pd.DataFrame, cycles: pd.DataFrame) -> str:
    lines = ["| scenario | episodes | success | collision (at fault / not) | left area | timeout | progress % "
             "(per seed) | time s | freezing | frontal interactions | CPU s per simulated s |", "|" + " --- |" * 11]
    for scen, g in episodes.groupby("scenario", sort=False):
        per_seed = " / ".join(f"{p:.1f}" for p in g.complete_ratio_pct)
        lines.append(f"| {scen} | {len(g)} | {int(g.success.sum())} | {int(g.collision.sum())} "
                     f"({int(g.collisions_at_fault.sum())} / {int(g.collisions_not_at_fault.sum())}) | "
                     f"{int(g.left_area.sum())} | {int(g.timeout.sum())} | {g.complete_ratio_pct.mean():.1f} "
                     f"({per_seed}) | {g.execution_time_s.mean():.1f} | {int(g.freezing_count.sum())} | "
                     f"{g.frontal_interactions.mean():.1f} | {(g.cpu_user_s / g.execution_time_s).mean():.2f} |")
    lines += ["", "| scenario | cycles | forward chosen % | every forward dropped % | excluded by no-contact % | "
              "lost on cost % | fallback % | chose a retreat % | mean advance m / 4 s |", "|" + " --- |" * 9]
    for scen, g in cycles.groupby("scenario", sort=False):
        share = g.category.value_counts(normalize=True) * 100
        lines.append(f"| {scen} | {len(g)} | {share.get('forward chosen', 0):.0f} | "
                     f"{share.get('every forward dropped', 0):.0f} | "
                     f"{share.get('excluded by no-contact preference', 0):.0f} | {share.get('lost on cost', 0):.0f} | "
                     f"{share.get('fallback', 0):.0f} | {100 * g.retreat.mean():.0f} | {g.advance.mean():+.2f} |")
    hits = episodes[episodes.collision > 0]
    if len(hits):
        # Where each contact happened: the robot's last planned position and what that cycle was.
        lines += ["", "| scenario | seed | t s | x m | y m | at fault | robot advance m / 4 s | last cycle |",
                  "|" + " --- |" * 8]
        for _, e in hits.iterrows():
            c = cycles[(cycles.scenario == e.scenario) & (cycles.seed == e.seed)]
            last = c.iloc[-1] if len(c) else None
            lines.append(f"| {e.scenario} | {e.seed} | {e.execution_time_s:.1f} | "
                         + (f"{last.x:.2f} | {last.y:.2f} | " if last is not None else "| | ")
                         + f"{'yes' if e.collisions_at_fault else 'no'} | "
                         + (f"{last.advance:+.2f} | {last.category} |" if last is not None else " | |"))
    return "\n".join(lines) + "\n"


def plot(before: Path, after: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {"before": pd.read_csv(before / "cycles.csv"), "after": pd.read_csv(after / "cycles.csv")}
    scenarios = list(dict.fromkeys(runs["after"].scenario))
    fig, axes = plt.subplots(1, len(scenarios), figsize=(3.6 * len(scenarios), 3.2), sharey=False)
    for ax, scen in zip(np.atleast_1d(axes), scenarios):
        for name, colour in (("before", "tab:red"), ("after", "tab:green")):
            c = runs[name]
            for _, g in c[c.scenario == scen].groupby("seed"):
                ax.plot(g.t, g.goal_distance, color=colour, lw=1.2, alpha=0.8,
                        label=name if _ == c[c.scenario == scen].seed.min() else None)
        ax.set_title(scen)
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("distance to the goal (m)")
    np.atleast_1d(axes)[0].legend()
    fig.tight_layout()
    path = after / "goal_distance.png"
    fig.savefig(path, dpi=110)
    return path


def head_on_figure(path: Path) -> Path:
    """One planning cycle, an aware walker 6 m ahead coming at the robot (1 m/s each): the path
    chosen with the post-check against the TID argmax (the walker's predicted path once they
    have reacted to that candidate) and against their robot-absent path (the default)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mipcli.planning.config import planner_config
    from mipcli.planning.planner import Planner
    from mipcli.robot import UNICYCLE
    from mipcli.types import Crowd, Observation, RobotState

    crowd = Crowd(ids=np.arange(1), positions=np.array([[6.0, 0.0]]), velocities=np.array([[-1.0, 0.0]]), aware=[True])
    obs = Observation(time=0.0, robot=RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=1.0), robot_model=UNICYCLE,
                      goal=np.array([14.0, 0.0]), crowd=crowd, static_map=None, flow=None)
    fig, ax = plt.subplots(figsize=(7.5, 3.4))
    t = np.arange(41) * 0.1
    ax.plot(6.0 - t, 0 * t, "k--", lw=1.5, label="walker, robot absent (constant velocity)")
    for ref, colour in (("tid", "tab:red"), ("absent", "tab:green")):
        cfg = planner_config({"w_fdp": 0.0, "fdp": {"enabled": False}, "idp": {"wasserstein": "exact"},
                              "safety": {"post_check_reference": ref, "post_check_horizon": 4.0}})
        d = Planner(cfg, UNICYCLE).plan(obs)
        if ref == "tid":
            for xy in d.candidate_xy:
                ax.plot(xy[:, 0], xy[:, 1], color="0.85", lw=0.6, zorder=0)
        xy = d.trajectory.xy
        gaps = np.linalg.norm(xy - np.c_[6.0 - t[: len(xy)], 0 * t[: len(xy)]], axis=1)
        gap, k = gaps.min(), int(gaps.argmin())
        if ref == "tid":  # the walker's unreacting position when this path comes closest, collision distance
            ax.add_patch(plt.Circle((6.0 - t[k], 0.0), UNICYCLE.collision_distance, fill=False, ls=":", color="k"))
            ax.plot(*xy[k], "o", color=colour, ms=4)
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=2,
                label=f"chosen, post-check vs {'TID argmax' if ref == 'tid' else 'robot-absent path'}"
                      f" (closest {gap:.2f} m)")
    ax.set_aspect("equal")
    ax.set_xlim(-0.5, 7)
    ax.set_ylim(-2.4, 2.4)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default="NC-UT,FI-UT,BA-UT,NC-DT")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    help="planner override, e.g. planner.idp.wasserstein='\"argmax\"'")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--plot", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--head-on", type=Path, metavar="PNG", help="draw the post-check figure and exit")
    ap.add_argument("--classify", metavar="GLOB", help="classify the cycles of existing logs and exit")
    args = ap.parse_args(argv)
    if args.classify:
        import glob

        logs = sorted(Path(p) for p in glob.glob(args.classify))
        if not logs:
            ap.error(f"--classify: no file matches {args.classify}")
        parts = []
        for log in logs:
            c = classify_log(log, scenario_of(log), args.overrides)
            c["scenario"], c["log"] = scenario_of(log), str(log)
            parts.append(c)
        print(caps_table(pd.concat(parts)))
        return 0
    if args.head_on:
        print(head_on_figure(args.head_on))
        return 0
    if args.plot:
        print(plot(*args.plot))
        return 0
    if args.out is None:
        ap.error("--out is required")
    args.out.mkdir(parents=True, exist_ok=True)
    episodes, cycles = [], []
    for scen in args.scenarios.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            row = run_episode(scen, seed, args.out, args.overrides, args.duration)
            episodes.append(row)
            c = classify_log(args.out / row["log"], scen, args.overrides)
            c["scenario"], c["seed"] = scen, seed
            cycles.append(c)
            print(f"{scen} seed {seed}: {row['outcome']}, progress {row['complete_ratio_pct']:.1f} %, "
                  f"at fault {row['collisions_at_fault']}, CPU {row['cpu_user_s']:.0f} s, load {row['load']:.1f}",
                  flush=True)
            pd.DataFrame(episodes).to_csv(args.out / "episodes.csv", index=False)
            pd.concat(cycles).to_csv(args.out / "cycles.csv", index=False)
    text = summarise(pd.DataFrame(episodes), pd.concat(cycles))
    (args.out / "summary.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
