"""One benchmark episode: simulate, write the log, score it from the log.

Scoring reads the written log back (exactly what ``mip score`` does), so a benchmark row and a
later ``mip score`` of the same log agree, and a row depends only on the spec and the config,
not on the process or machine it ran in.
"""

from __future__ import annotations

import time

import copy
from pathlib import Path
from typing import Any

from mipcli.bench.grid import EpisodeSpec
from mipcli.config import build, section, to_table
from mipcli.errors import ConfigError

# The paper's ablation: a horizon of 0 s means the FDP-only planner (no IDP).
BENCH_REALISED_RATE = 0.2  # Hz
_FDP_ONLY = "mip-fdp-only"


def apply_overrides(config: dict, spec: EpisodeSpec) -> tuple[dict, str]:
    """The config with the spec's sweep point applied, and the policy to run.

    ``robot.*`` and ``sim.*`` keys go to those tables; ``planner.*`` keys go to the policy's
    planner table (``[policy.NAME.planner]``); ``policy.*`` keys to ``[policy.NAME]``.
    """
    cfg = copy.deepcopy(config)
    policy = spec.policy
    for key, value in spec.overrides:
        head, _, rest = key.partition(".")
        if head == "planner":
            if rest == "candidates.horizon" and float(value) == 0.0 and policy.startswith("mip"):
                policy = _FDP_ONLY
                continue
            node = cfg.setdefault("policy", {}).setdefault(policy, {}).setdefault("planner", {})
        elif head == "policy":
            node = cfg.setdefault("policy", {}).setdefault(policy, {})
        elif head in ("robot", "sim", "metrics"):
            node = cfg.setdefault(head, {})
        else:
            raise ConfigError(f"sweep key {key!r}: the first part must be robot, sim, planner, policy or metrics")
        parts = rest.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    if policy == _FDP_ONLY and spec.policy != _FDP_ONLY:
        # The planner table belongs to the variant now run.
        tables = cfg.setdefault("policy", {})
        tables[_FDP_ONLY] = tables.pop(spec.policy, tables.get(_FDP_ONLY, {}))
    return cfg, policy


def run_spec(spec: EpisodeSpec, outdir: str, config: dict) -> dict[str, Any]:
    """Simulate ``spec``, write its log under ``outdir`` and return its score row."""
    from mipcli.log import LogWriter, open_log
    from mipcli.pipeline.score import score_log
    from mipcli.pipeline.simulate import write_episode
    from mipcli.metrics import MetricsConfig
    from mipcli.robot import robot_from_config
    from mipcli.sim import SimParams, run_episode

    started = time.process_time()
    cfg, policy = apply_overrides(config, spec)
    bench = section(cfg, "bench")
    sensors = tuple(bench.get("sensors", ()))
    params = build(SimParams, section(cfg, "sim"), where="sim")
    model = robot_from_config(section(cfg, "robot"))
    policy_cfg = section(section(cfg, "policy"), policy)
    episode = run_episode(
        spec.scenario, policy=policy, seed=spec.seed, sensors=sensors, counterfactual=bool(bench.get("counterfactual", True)),
        robot=model, params=params, policy_config=policy_cfg, duration=bench.get("duration"),
    )
    path = Path(outdir) / spec.relative_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    # Everything that decided the episode, as `mip simulate` records it: a log must say which
    # settings (--config, --set, the sweep) produced it without the grid's command line.
    record = {**spec.as_row(), "policy_run": policy, "overrides": [list(o) for o in spec.overrides],
              "policy_config": policy_cfg, "robot": to_table(model), "sim": to_table(params),
              "sensors": list(sensors), "counterfactual": bool(bench.get("counterfactual", True)),
              "duration": bench.get("duration")}
    with LogWriter(str(path), command="bench", params=record, argv=["mip", "bench"]) as writer:
        write_episode(episode, writer, sensors=sensors)
    metrics_table = dict(section(cfg, "metrics"))
    # Realised IDP/FDP cost more than the rest of scoring together (the planner's models run on
    # the driven path); a grid samples them every 5 s unless [metrics] says otherwise.
    metrics_table.setdefault("realised_rate", BENCH_REALISED_RATE)
    metrics_cfg = build(MetricsConfig, metrics_table, where="metrics")
    with open_log(str(path)) as reader:
        row, _ = score_log(reader, config=metrics_cfg, model=model)
    out = {k: (v.item() if hasattr(v, "item") else v) for k, v in row.iloc[0].to_dict().items()}
    out.update(spec.as_row())
    out["log"] = str(spec.relative_path())
    # What the episode cost (this process's CPU, simulation to score) against what it simulated:
    # kept apart from the scores (mipcli.bench.estimate.COST_COLUMNS), which must repeat run to run.
    out["cpu_s"] = time.process_time() - started
    out["simulated_s"] = float(episode.outcome.time)
    return out
