"""Does the planner's Individual Disturbance predict the true (robot-absent) disturbance, per unit,
better than a plain distance predictor? (docs/metrics.md, "Disturbance validity")

For each scenario and seed the simulator runs an episode driven by ``mip``. Every ``--every`` s the
crowd is forked (:mod:`mipcli.sim.forks`, exact counterfactual copies) and stepped over the
planner's horizon H:

- without the robot (the truth's reference),
- with the robot driven open loop along candidates of that cycle (the chosen one and up to
  ``--candidates`` - 1 others spread evenly over the set),
- and, after the episode, the real continuation (the path actually driven, closed loop) over the
  same H; instants whose H runs past the episode's end are left out of that part.

Truth per pedestrian: mean displacement from the robot-absent copy over H (m). Predictors: the
planner's W_i of the path in its three forms (argmax, exact W1, mean shift; recomputed with the
planner's own NID seed and configuration, :func:`mipcli.planning.individual_disturbances`), and the baselines
1/min distance and 1/time-to-collision of the pedestrian's observed constant-velocity path to
the robot path. Aggregates per candidate: worst pedestrian (max) and total (sum).

Output: the per-pedestrian and per-candidate tables (CSV), a summary table with 95 % bootstrap
intervals clustered by episode (and by instant for within-instant figures), and a plot.

``--set planner.idp.KEY=VALUE`` changes the planner that drives *and* predicts (so the episodes
change too). ``--variant "NAME planner.idp.KEY=VALUE ..."`` (repeatable) adds the exact-W1
predictor of another planner configuration as the column ``w_exact@NAME``, computed on the same
instants and candidates as the default's while the default planner drives: a paired comparison of
model variants at the cost of one more IDP evaluation per instant. When the variant's aggregate
skips people below the running max (``max``, or ``max_sum`` without ``exact_sum``), the
column ``w_planner@NAME`` holds what that planner aggregates (the skipped people at their lower
bound), and the candidate tables judge it in every aggregate form too. The per-pedestrian table also
carries diagnostics that no predictor sees: the simulator's true awareness at the instant
(``sim_aware0``) and at any step of the horizon (``sim_aware_any``), whether the person is
``distracted``, and the closest actual centre distance to the robot over the horizon
(``robot_dmin``, m).

    python tests/benchmarks/disturbance_validity.py --episodes 10 --out validity/
    python tests/benchmarks/disturbance_validity.py --episodes 2 --duration 20 --out /tmp/v   # quick
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from mipcli.config import load_config, section
from mipcli.metrics.validity import (
    aggregate_forms,
    aggregate_names,
    auc,
    cluster_bootstrap,
    fork_disturbance,
    inverse_min_distance,
    inverse_time_to_collision,
    spearman,
    within_instant,
)
from mipcli.planning.candidates import time_grid
from mipcli.planning.config import IDPConfig, planner_config
from mipcli.planning.idp import AwarenessMemory, skips_below_max
from mipcli.planning.planner import awareness_flags, individual_disturbances
from mipcli.policies import make_policy
from mipcli.robot import UNICYCLE
from mipcli.sim import SimParams, load_scenario, run_episode
from mipcli.sim.forks import positions_of, robot_states_along, roll_fork

SCENARIOS = ("NC-DT", "NC-UT", "FI-DT", "FI-UT", "BA-DT", "BA-UT")
DISTURBED_M = 0.1
PREDICTORS = ("w_argmax", "w_exact", "w_mean", "inv_distance", "inv_ttc")


FORMS = ("argmax", "exact", "mean")


def planner_table(overrides: list[str]) -> dict:
    """The ``[planner]`` table of ``--set planner.KEY=VALUE`` overrides (checked by building it)."""
    table = section(load_config(None, overrides), "planner")
    planner_config(table)
    return table


def parse_variant(text: str) -> tuple[str, list[str]]:
    """'NAME planner.idp.k=v ...' -> (NAME, overrides)."""
    name, *overrides = text.split()
    if not overrides or any(not o.startswith("planner.") for o in overrides):
        raise SystemExit(f"--variant {text!r}: expected 'NAME planner.KEY=VALUE ...'")
    return name, overrides


def _pick_candidates(K: int, chosen: int, cap: int) -> list[int]:
    """The chosen candidate and up to cap - 1 others, evenly spread over the set (deterministic)."""
    others = [k for k in range(K) if k != chosen]
    if len(others) > cap - 1:
        others = [others[int(j)] for j in np.linspace(0, len(others) - 1, cap - 1).round().astype(int)]
    return sorted(set(([chosen] if 0 <= chosen < K else []) + others))


class Collector:
    """Forks and rolls out the crowd at every ``every`` s of a running episode."""

    def __init__(self, *, policy, every: float, dt: float, episode: str, scenario: str, cap: int,
                 variants: dict | None = None):
        self.policy = policy
        self.variants = variants or {}  # name -> PlannerConfig (seeded like the driving planner)
        self.every = every
        self.dt = dt
        self.episode = episode
        self.scenario = scenario
        self.cap = cap
        self.next_t = 0.0
        # The planner's awareness memory (idp.awareness_memory) replayed for every configuration:
        # it depends only on the observations, so the same updates give the same flags.
        self.memory = {name: AwarenessMemory() for name in (None, *self.variants)}
        self.instants: list[dict] = []
        self.candidate_rows: list[dict] = []

    def _aware(self, obs) -> dict:
        """{config name (None: the driving planner's): the robot term's awareness flags of now}."""
        configs = {None: self.policy.planner.config, **self.variants}
        if len(obs.crowd) == 0:
            return {name: None for name in configs}
        out = {}
        for name, cfg in configs.items():
            now = awareness_flags(obs.crowd, obs.robot.position, cfg.idp)
            out[name] = self.memory[name].update(obs.crowd.ids, now, obs.time, cfg.idp.awareness_memory)
        return out

    def __call__(self, obs, crowd, decision) -> None:
        aware_by = self._aware(obs)
        if decision is None or obs.time + 1e-9 < self.next_t or len(obs.crowd) == 0 or decision.candidate_xy is None:
            return
        self.next_t = obs.time + self.every
        cfg = self.policy.planner.config
        grid = time_grid(cfg.candidates)
        steps = int(round(float(grid[-1]) / self.dt))
        sim_times = obs.time + self.dt * np.arange(steps + 1)
        absent = roll_fork(crowd, steps=steps, robot_radius=obs.robot_model.radius)
        fork_col = {int(i): k for k, i in enumerate(absent.ids)}
        picked = _pick_candidates(decision.candidate_xy.shape[0], int(decision.chosen), self.cap)
        paths = np.asarray(decision.candidate_xy)[picked]
        ids, forms = individual_disturbances(obs, paths, cfg, modes=FORMS, aware=aware_by[None])
        for name, vcfg in self.variants.items():
            vforms = _variant_forms(obs, paths, vcfg, name, aware_by[name], ids)
            forms.update(vforms)
        observed = {int(i): k for k, i in enumerate(np.asarray(obs.crowd.ids))}
        people = [int(i) for i in ids if int(i) in fork_col]
        if not people:
            return
        cols = [list(map(int, ids)).index(i) for i in people]
        ped_xy = np.asarray(obs.crowd.positions)[[observed[i] for i in people]]
        ped_v = np.asarray(obs.crowd.velocities)[[observed[i] for i in people]]
        instant = f"{self.episode}@{obs.time:.2f}"
        collision = obs.robot_model.collision_distance
        rel = grid[1:]
        for row, k in enumerate(picked):
            robot_xy, robot_v = robot_states_along(obs.time + grid, paths[row], sim_times)
            rolled = roll_fork(crowd, steps=steps, robot_radius=obs.robot_model.radius, robot_xy=robot_xy, robot_velocity=robot_v)
            truth = fork_disturbance(rolled.xy, absent.xy)[[fork_col[i] for i in people]]
            ok = np.isfinite(truth)
            values = {f"w_{m}": forms[m][row, cols] for m in forms}
            values["inv_distance"] = inverse_min_distance(ped_xy, ped_v, paths[row][1:], rel)
            values["inv_ttc"] = inverse_time_to_collision(ped_xy, ped_v, paths[row][1:], rel, collision)
            record = {"episode": self.episode, "scenario": self.scenario, "instant": instant, "t": obs.time,
                      "candidate": k, "chosen": k == int(decision.chosen), "n": int(ok.sum()),
                      "truth_max": float(truth[ok].max()) if ok.any() else np.nan, "truth_sum": float(truth[ok].sum())}
            for name, v in values.items():
                record[f"{name}_max"] = float(np.nanmax(v)) if v.size else 0.0
                record[f"{name}_sum"] = float(np.nansum(v))
            self.candidate_rows.append(record)
        self.instants.append({
            "instant": instant, "t0": obs.time, "steps": steps, "absent": absent, "people": people, "obs": obs,
            "fork_col": fork_col, "ped_xy": ped_xy, "ped_v": ped_v, "grid": grid, "cols": cols,
            "aware": np.asarray(obs.crowd.aware, bool)[[observed[i] for i in people]], "aware_by": aware_by,
        })


def _variant_forms(obs, paths: np.ndarray, cfg, name: str, aware, ids: np.ndarray | None = None) -> dict:
    """{"exact@NAME": every touched person's W1} of a variant configuration and, when its aggregate
    skips people below the running max (:func:`mipcli.planning.idp.skips_below_max`),
    {"planner@NAME": the values its planner aggregates}: the skipped people at their lower bound."""
    vids, vforms = individual_disturbances(obs, paths, cfg, modes=("exact",), aware=aware)
    assert ids is None or np.array_equal(vids, ids)
    out = {f"exact@{name}": vforms["exact"]}
    if skips_below_max(cfg.idp):
        out[f"planner@{name}"] = individual_disturbances(obs, paths, cfg, modes=("exact",), aware=aware,
                                                         as_planner=True)[1]["exact"]
    return out


def _flag_of(ids: np.ndarray, frame_ids: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """(n,) bool ``flags`` of ``ids`` in a frame whose rows are ``frame_ids`` (sorted); False if absent."""
    out = np.zeros(np.asarray(ids).size, dtype=bool)
    if len(frame_ids):
        rows = np.clip(np.searchsorted(frame_ids, ids), 0, len(frame_ids) - 1)
        here = frame_ids[rows] == ids
        out[here] = np.asarray(flags, bool)[rows[here]]
    return out


def _driven_rows(collector: Collector, ep, collision: float) -> list[dict]:
    """Per pedestrian-instant truth of the path actually driven (closed loop) and predictors."""
    rows = []
    frames = ep.crowd
    times = np.array([f.t for f in frames])
    robot = np.array([[s.x, s.y] for s in ep.robot])
    cfg = collector.policy.planner.config
    for item in collector.instants:
        k0 = int(round(item["t0"] / collector.dt))
        k1 = k0 + item["steps"]
        if k1 >= len(frames) or abs(times[k0] - item["t0"]) > 1e-6:
            continue  # the episode ended inside the horizon: no full-length truth
        absent = item["absent"]
        actual = np.stack([positions_of(absent.ids, f.ids, f.positions) for f in frames[k0:k1 + 1]])
        cols_fork = [item["fork_col"][i] for i in item["people"]]
        truth = fork_disturbance(actual, absent.xy)[cols_fork]
        # Diagnostics (not predictors): the simulator's own awareness and the actual closest approach.
        aware_t = np.stack([_flag_of(absent.ids, f.ids, f.aware) for f in frames[k0:k1 + 1]])[:, cols_fork]
        distracted = _flag_of(absent.ids, frames[k0].ids, frames[k0].distracted)[cols_fork]
        gaps = np.linalg.norm(actual[:, cols_fork] - robot[k0:k1 + 1, None, :], axis=2)
        robot_dmin = np.where(np.isfinite(gaps), gaps, np.inf).min(axis=0)
        grid = item["grid"]
        path = np.stack([np.interp(item["t0"] + grid, times[: len(robot)], robot[:, j]) for j in (0, 1)], axis=1)
        aware_by = item["aware_by"]
        _, forms = individual_disturbances(item["obs"], path[None], cfg, modes=FORMS, aware=aware_by[None])
        for name, vcfg in collector.variants.items():
            forms.update(_variant_forms(item["obs"], path[None], vcfg, name, aware_by[name]))
        rel = grid[1:]
        values = {f"w_{m}": forms[m][0, item["cols"]] for m in forms}
        values["inv_distance"] = inverse_min_distance(item["ped_xy"], item["ped_v"], path[1:], rel)
        values["inv_ttc"] = inverse_time_to_collision(item["ped_xy"], item["ped_v"], path[1:], rel, collision)
        for j, pid in enumerate(item["people"]):
            rows.append({"episode": collector.episode, "scenario": collector.scenario, "instant": item["instant"],
                         "pedestrian": pid, "aware": bool(item["aware"][j]), "truth": truth[j],
                         "sim_aware0": bool(aware_t[0, j]), "sim_aware_any": bool(aware_t[:, j].any()),
                         "distracted": bool(distracted[j]), "robot_dmin": float(robot_dmin[j]),
                         **{name: float(v[j]) for name, v in values.items()}})
    return rows


def run(scenarios, episodes: int, *, duration: float | None, every: float, seed0: int, cap: int,
        out: Path | None = None, planner: dict | None = None,
        variants: dict[str, dict] | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every episode's rows; with ``out``, the tables so far are rewritten after each episode, so
    an interrupted run keeps what it measured."""
    peds, cands = [], []
    params = SimParams()
    for name in scenarios:
        sc = load_scenario(name)
        for e in range(episodes):
            seed = seed0 + e
            policy = make_policy("mip", {"planner": dict(planner or {})})
            # A variant is seeded like the driving planner (MIPPolicy.reset), so its NID samples are the same.
            vcfgs = {v: replace(planner_config(table), seed=seed) for v, table in (variants or {}).items()}
            collector = Collector(policy=policy, every=every, dt=params.dt, episode=f"{name}#{seed}", scenario=name, cap=cap,
                                  variants=vcfgs)
            started = time.process_time()
            ep = run_episode(sc, policy=policy, seed=seed, duration=duration, robot=UNICYCLE, params=params,
                             on_control=collector)
            peds += _driven_rows(collector, ep, UNICYCLE.collision_distance)
            cands += collector.candidate_rows
            if out is not None:
                pd.DataFrame(peds).to_csv(out / "per_pedestrian.csv", index=False)
                pd.DataFrame(cands).to_csv(out / "per_candidate.csv", index=False)
            print(f"{name} seed {seed}: {ep.outcome.outcome} at {ep.outcome.time:.1f} s, "
                  f"{len(collector.instants)} instants, {len(collector.candidate_rows)} candidate rollouts, "
                  f"{time.process_time() - started:.0f} CPU s", file=sys.stderr, flush=True)
    return pd.DataFrame(peds), pd.DataFrame(cands)


VARIANT_PREFIXES = ("w_exact@", "w_planner@")


def predictors_of(peds: pd.DataFrame, cands: pd.DataFrame) -> tuple[str, ...]:
    """The standard predictors and the variant columns (``w_exact@NAME``, ``w_planner@NAME``) of the tables."""
    names = {c for c in peds.columns if c.startswith(VARIANT_PREFIXES)}
    names |= {c[:-4] for c in cands.columns if c.startswith(VARIANT_PREFIXES) and c.endswith("_max")}
    return PREDICTORS + tuple(sorted(names))


AGGREGATED = ("w_exact", "inv_distance")  # the planner's default form and the distance rule


def aggregated_of(predictors: tuple[str, ...]) -> tuple[str, ...]:
    """The predictors judged in every aggregate form: :data:`AGGREGATED` and each variant's
    planner view (``w_planner@NAME``, whose sum is the one its planner adds to the max)."""
    return AGGREGATED + tuple(p for p in predictors if p.startswith("w_planner@"))


def summarise(peds: pd.DataFrame, cands: pd.DataFrame, *, boot: int, sum_weights: tuple[float, ...] | None = None) -> pd.DataFrame:
    """One row per (unit, figure, predictor): estimate and 95 % interval (episode clusters).
    Between candidates, the predictors of :data:`AGGREGATED` are also judged in every aggregate
    form against both truths (``w_exact.sum`` ranking the worst pedestrian, ...; the candidate
    choice of ``planner.idp.aggregate``), with ``max+{w}sum`` for each of ``sum_weights``
    (default: the planner's ``idp.sum_weight``)."""
    rows = []
    predictors = predictors_of(peds, cands)
    compared = tuple(p for p in predictors if p.startswith("w_"))
    weights = tuple(sum_weights) if sum_weights else (IDPConfig().sum_weight,)
    cross: tuple[str, ...] = ()
    if not cands.empty:
        aggregated = aggregated_of(predictors)
        for p in aggregated:
            cands = aggregate_forms(cands, p, sum_weights=weights)
        cross = tuple(name for p in aggregated for name in aggregate_names(p, weights))
    cand_predictors = predictors + cross
    cand_compared = compared + tuple(c for c in cross if c.startswith("w_"))

    def add(unit, figure, predictor, frame, statistic):
        est, lo, hi = cluster_bootstrap(frame, statistic, cluster="episode", n=boot)
        _, lo_i, hi_i = cluster_bootstrap(frame, statistic, cluster="instant", n=boot)
        rows.append({"unit": unit, "figure": figure, "predictor": predictor, "estimate": est, "low": lo, "high": hi,
                     "low_by_instant": lo_i, "high_by_instant": hi_i, "n": len(frame)})

    if not peds.empty:
        for p in (p for p in predictors if p in peds):
            add("pedestrian-instant", "spearman rho", p, peds, lambda f, p=p: spearman(f[p], f["truth"]))
            add("pedestrian-instant", f"AUC (truth > {DISTURBED_M} m)", p, peds,
                lambda f, p=p: auc(f[p], f["truth"] > DISTURBED_M))
        for p in (p for p in compared if p in peds):
            add("pedestrian-instant", "rho minus the distance predictor's", p, peds,
                lambda f, p=p: spearman(f[p], f["truth"]) - spearman(f["inv_distance"], f["truth"]))
        rows.append({"unit": "pedestrian-instant", "figure": f"share truly disturbed (> {DISTURBED_M} m)", "predictor": "",
                     "estimate": float((peds["truth"] > DISTURBED_M).mean()), "low": np.nan, "high": np.nan, "n": len(peds)})
    if not cands.empty:
        for agg in ("max", "sum"):
            table = within_instant(cands, truth=f"truth_{agg}", predictors=[f"{p}_{agg}" for p in cand_predictors])
            for p in cand_predictors:
                part = table[table["predictor"] == f"{p}_{agg}"].dropna(subset=["rho"])
                for figure, column in (("within-instant rho", "rho"), ("picks the least disturbing", "best"),
                                       ("regret (m)", "regret_m")):
                    add(f"candidate ({agg})", figure, p, part, lambda f, c=column: float(f[c].mean()))
            # Paired, instant by instant: the same candidates and truth, two predictors.
            wide = table.pivot_table(index=["instant", "episode"], columns="predictor", values=["rho", "regret_m"])
            wide.columns = [f"{a}|{b}" for a, b in wide.columns]
            wide = wide.reset_index()
            base = f"inv_distance_{agg}"
            for p in cand_compared:
                name = f"{p}_{agg}"
                pair = wide.dropna(subset=[f"rho|{name}", f"rho|{base}"])
                add(f"candidate ({agg})", "rho minus the distance predictor's", p, pair,
                    lambda f, a=name: float((f[f"rho|{a}"] - f[f"rho|{base}"]).mean()))
                add(f"candidate ({agg})", "regret minus the distance predictor's (m)", p, pair,
                    lambda f, a=name: float((f[f"regret_m|{a}"] - f[f"regret_m|{base}"]).mean()))
            chance = table.drop_duplicates("instant")
            rows.append({"unit": f"candidate ({agg})", "figure": "picks the least disturbing", "predictor": "chance",
                         "estimate": float((1.0 / chance["k"].clip(lower=1)).mean()), "low": np.nan, "high": np.nan,
                         "n": len(chance)})
    return pd.DataFrame(rows)


def plot(peds: pd.DataFrame, summary: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(18, 4.4))
    panels = (("w_argmax", "W_i, argmax form (m)"), ("w_exact", "W_i, exact W1 (m)"), ("inv_distance", "1 / min distance (1/m)"))
    for ax, (p, label) in zip(axes[:3], panels):
        if not peds.empty:
            ax.scatter(peds[p], peds["truth"], s=4, alpha=0.4)
        ax.set_xlabel(label)
        ax.set_ylabel("true disturbance over H (m)")
        ax.set_yscale("symlog", linthresh=0.01)
        ax.set_xscale("symlog", linthresh=0.01)
        rho = summary[(summary.unit == "pedestrian-instant") & (summary.figure == "spearman rho") & (summary.predictor == p)]
        if not rho.empty:
            r = rho.iloc[0]
            ax.set_title(f"rho {r.estimate:.2f} [{r.low:.2f}, {r.high:.2f}]")
    ax = axes[3]
    part = summary[(summary.figure == "within-instant rho")]
    labels = [f"{r.predictor}\n{r.unit.split('(')[1][:-1]}" for r in part.itertuples()]
    ax.errorbar(range(len(part)), part["estimate"], yerr=[part["estimate"] - part["low"], part["high"] - part["estimate"]],
                fmt="o")
    ax.set_xticks(range(len(part)), labels, fontsize=7, rotation=60)
    ax.axhline(0, color="grey", lw=0.5)
    ax.set_title("within-instant rho across candidates")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--duration", type=float, default=None, help="episode limit, s (default: the scenario's)")
    ap.add_argument("--every", type=float, default=1.0, help="fork interval, s")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--boot", type=int, default=1000)
    ap.add_argument("--candidates", type=int, default=12, help="candidates rolled out per instant (the chosen + evenly spread others)")
    ap.add_argument("--out", type=Path, default=Path("validity"))
    ap.add_argument("--summarise", action="store_true", help="only summarise the tables already in --out")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="planner.KEY=VALUE",
                    help="planner override for the planner that drives and predicts (repeatable)")
    ap.add_argument("--sum-weight", dest="sum_weights", type=float, action="append", default=None, metavar="W",
                    help="judge the candidate aggregate max + W sum too (repeatable; default the planner's idp.sum_weight)")
    ap.add_argument("--variant", action="append", default=[], metavar="'NAME planner.KEY=VALUE ...'",
                    help="an extra exact-W1 predictor column w_exact@NAME from this planner configuration, "
                         "the default planner driving (repeatable); when its idp.aggregate skips people "
                         "below the max, also w_planner@NAME: the values that planner aggregates")
    args = ap.parse_args()
    if any(not o.startswith("planner.") for o in args.overrides):
        raise SystemExit("--set takes planner.KEY=VALUE overrides only")
    planner = planner_table(args.overrides)
    variants = {}
    for text in args.variant:
        name, overrides = parse_variant(text)
        variants[name] = planner_table(args.overrides + overrides)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.time()
    if args.summarise:
        peds, cands = pd.read_csv(args.out / "per_pedestrian.csv"), pd.read_csv(args.out / "per_candidate.csv")
    else:
        peds, cands = run(args.scenarios.split(","), args.episodes, duration=args.duration, every=args.every, seed0=args.seed,
                      cap=args.candidates, out=args.out, planner=planner, variants=variants)
    peds.to_csv(args.out / "per_pedestrian.csv", index=False)
    cands.to_csv(args.out / "per_candidate.csv", index=False)
    summary = summarise(peds, cands, boot=args.boot, sum_weights=args.sum_weights)
    summary.to_csv(args.out / "summary.csv", index=False)
    plot(peds, summary, args.out / "validity.png")
    print(f"# --set {' '.join(args.overrides) or '(defaults)'}; variants: {'; '.join(args.variant) or 'none'}")
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores; {time.time() - started:.0f} s wall;"
          f" {len(peds)} pedestrian-instants, {cands['instant'].nunique() if not cands.empty else 0} instants,"
          f" {len(cands)} candidate rollouts")
    with pd.option_context("display.width", 160, "display.max_rows", 200):
        print(summary.to_string(index=False, float_format=lambda v: f"{v:.3f}"))


if __name__ == "__main__":
    main()
