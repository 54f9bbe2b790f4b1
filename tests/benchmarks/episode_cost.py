"""What a closed-loop episode costs besides the planner: CPU seconds per simulated second, by phase.

    python tests/benchmarks/episode_cost.py [--scenarios NC-DT,NC-UT,BA-DT,FI-DT,OPEN-HIGH-DT] [--policy straight]
        [--duration 30] [--seed 0] [--tracker auto] [--counterfactual]

Runs :func:`mipcli.sim.run_episode` with a cheap policy (``straight`` by default) and writes the
episode as ``mip simulate`` does (an MCAP log in a temporary directory), once with ``--sensors
none`` and once with every sensor. The phases are timed by wrapping the functions that do them
(CPU time of the process, ``time.process_time``; the wrappers add about 1 us per call):

- sim step: :meth:`CrowdSim.step` (crowd forces, integration, waypoints);
- awareness: :meth:`CrowdSim.update_perception` (the truth: field of view, memory, gaze);
- frames: :meth:`CrowdSim.frame` (the per-step copy of the crowd's state the episode keeps);
- observation: the policy's observation (noise, histories, the observed awareness estimate);
- policy: the policy's ``act``; tracker: the trajectory tracker's command (MPC or pure pursuit);
- flow map at 1 Hz: :func:`mipcli.flow.predict_flow` on the observed crowd once per simulated
  second, with the planner's default flow configuration, as the ``mip`` policy does (called from
  the control hook, for the policies that do not predict it themselves: with ``mip`` it is inside
  "policy");
- loop rest: the rest of the episode loop (robot integration, end conditions);
- sensors: generating the lidar, scan and camera frames while writing;
- logging: encoding and writing every message of the log, sensors excluded.

With ``--counterfactual`` the robot-absent crowd is stepped and logged too, as ``mip bench`` does
by default. Prints one row per scenario and sensor setting, and the load average.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

import mipcli.sim.episode as episode_module
from mipcli.sim import SENSOR_NAMES, SimParams, load_scenario, run_episode
from mipcli.sim.crowd import CrowdSim

PHASES = ("sim step", "awareness", "frames", "observation", "policy", "tracker", "flow map 1 Hz", "loop rest", "sensors", "logging")


class Clock:
    """CPU seconds per phase, accumulated by wrapped functions (nested calls are not subtracted,
    none of the wrapped ones nest)."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)

    def wrap(self, phase: str, fn):
        def timed(*args, **kwargs):
            t0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.total[phase] += time.process_time() - t0

        return timed


def patch(clock: Clock, monkey: list) -> None:
    """Wrap the phases' functions (undone by :func:`unpatch`)."""

    def put(owner, name, phase):
        original = getattr(owner, name)
        monkey.append((owner, name, original))
        setattr(owner, name, clock.wrap(phase, original))

    put(CrowdSim, "step", "sim step")
    put(CrowdSim, "update_perception", "awareness")
    put(CrowdSim, "frame", "frames")
    put(episode_module._Observer, "crowd", "observation")
    for name in ("lidar_frame", "scan_frame", "camera_frame"):
        put(episode_module, name, "sensors")
    original_make = episode_module.make_tracker

    def make_tracker(*args, **kwargs):
        tracker = original_make(*args, **kwargs)
        tracker.command = clock.wrap("tracker", tracker.command)
        return tracker

    monkey.append((episode_module, "make_tracker", original_make))
    episode_module.make_tracker = make_tracker


def unpatch(monkey: list) -> None:
    for owner, name, original in reversed(monkey):
        setattr(owner, name, original)
    monkey.clear()


def flow_hook(clock: Clock, warm: dict[str, float], *, predict: bool = True):
    """An ``on_control`` hook that predicts the flow map once per simulated second, as the planner
    does; at its first call (t = 0, the warm-up done) it copies the clock's totals into ``warm``."""
    from mipcli.flow import predict_flow
    from mipcli.planning.config import PlannerConfig

    config = PlannerConfig().fdp.flow
    last = [-np.inf]

    def hook(obs, crowd, decision) -> None:
        if not warm:
            warm.update(clock.total, cpu=time.process_time())
        if not predict or obs.time - last[0] < 1.0 - 1e-9 or len(obs.crowd) == 0:
            return
        last[0] = obs.time
        t0 = time.process_time()
        predict_flow(crowd=obs.crowd, t0=obs.time, config=config, static_map=obs.static_map, robot=obs.robot.position,
                     goal=obs.goal)
        clock.total["flow map 1 Hz"] += time.process_time() - t0

    return hook


def run(scenario: str, *, policy: str, seed: int, duration: float, sensors: tuple[str, ...], tracker: str, tmp: Path,
        counterfactual: bool = False):
    from mipcli.log import LogWriter
    from mipcli.pipeline.simulate import write_episode
    from mipcli.policies import make_policy

    clock = Clock()
    monkey: list = []
    patch(clock, monkey)
    try:
        pol = make_policy(policy, None)
        pol.act = clock.wrap("policy", pol.act)
        warm: dict[str, float] = {}
        c0 = time.process_time()
        ep = run_episode(load_scenario(scenario), policy=pol, seed=seed, duration=duration, sensors=sensors,
                         params=SimParams(tracker=tracker), counterfactual=counterfactual,
                         on_control=flow_hook(clock, warm, predict=not policy.startswith("mip")))
        c1 = time.process_time()
        # From t = 0 on: the warm-up (crowd steps and awareness before the robot starts, and the
        # set-up) is reported apart, as total CPU seconds.
        warm_cpu = warm["cpu"] - c0 - warm.get("flow map 1 Hz", 0.0) - warm.get("policy", 0.0) - warm.get("tracker", 0.0) \
            - warm.get("observation", 0.0)
        after = {p: clock.total[p] - warm.get(p, 0.0) for p in ("sim step", "awareness", "frames")}
        clock.total.update(after)
        loop = c1 - c0 - warm_cpu - clock.total["flow map 1 Hz"]
        clock.total["loop rest"] = loop - sum(clock.total[p] for p in ("sim step", "awareness", "frames", "observation", "policy", "tracker"))
        with LogWriter(tmp / f"{scenario}.mcap", command="simulate", params={}, argv=["benchmark"]) as writer:
            write_episode(ep, writer)
        c2 = time.process_time()
        clock.total["logging"] = c2 - c1 - clock.total["sensors"]
    finally:
        unpatch(monkey)
    people = float(np.mean([len(f) for f in ep.crowd]))
    return clock.total, ep.outcome, people, (ep.scenario.warmup, warm_cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="NC-DT,NC-UT,BA-DT,FI-DT,OPEN-HIGH-DT")
    ap.add_argument("--policy", default="straight")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tracker", default="auto", choices=("auto", "mpc", "pure-pursuit"))
    ap.add_argument("--counterfactual", action="store_true", help="step and log the robot-absent crowd too (mip bench's default)")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}; load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"policy {args.policy}, tracker {args.tracker}, {args.duration:.0f} s episodes, seed {args.seed}"
          f"{', with the counterfactual' if args.counterfactual else ''}; "
          "CPU seconds per simulated second from t = 0; the warm-up (crowd only, before t = 0) as CPU seconds for its length")
    print(f"{'scenario':<14} {'sensors':<7} {'people':>6} {'outcome':<16} " + " ".join(f"{p:>13}" for p in PHASES)
          + f" {'total':>7} {'warm-up':>14}")
    with threadpool_limits(1), tempfile.TemporaryDirectory() as tmp:
        run(args.scenarios.split(",")[0], policy=args.policy, seed=args.seed, duration=2.0, sensors=SENSOR_NAMES,
            tracker=args.tracker, tmp=Path(tmp))  # compile / load the kernels outside the timing
        for name in args.scenarios.split(","):
            for label, sensors in (("none", ()), ("all", SENSOR_NAMES)):
                total, outcome, people, (warm_s, warm_cpu) = run(name, policy=args.policy, seed=args.seed, duration=args.duration,
                                                                 sensors=sensors, tracker=args.tracker, tmp=Path(tmp),
                                                                 counterfactual=args.counterfactual)
                sim_s = outcome.time
                cells = " ".join(f"{total[p] / sim_s:>13.4f}" for p in PHASES)
                print(f"{name:<14} {label:<7} {people:>6.0f} {outcome.outcome + f' {sim_s:.1f} s':<16} {cells} "
                      f"{sum(total[p] for p in PHASES) / sim_s:>7.3f} {f'{warm_cpu:.2f} s / {warm_s:.0f} s':>14}")
    print(f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())} at the end")


if __name__ == "__main__":
    main()
