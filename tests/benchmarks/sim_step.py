"""Speed of the crowd simulator against JuPedSim's social force model, and of a whole episode.

    python tests/benchmarks/sim_step.py [--agents 50,100,200,500,1000] [--steps 1000] [--repeats 5] [--no-episode]

Both simulators step the same scene: ``--agents`` pedestrians (each size in turn) placed on a grid
in the first 40 m (n / 5 m beyond 200 people, so about 1 person per m^2 at every size) of a 5 m
wide corridor 60 m longer than that, walking to its far end at dt = 0.01 s (they stay inside for
the whole measurement). Reported per size: median steps per CPU second (the process's
CPU time, ``time.process_time``; both run in this process) of each over ``--repeats`` interleaved
runs, every run, and the ratio (ours / JuPedSim's); the load average before and after. Then the
wall and CPU time of a 60 s episode on a promenade with about 125 pedestrians and the ``straight``
policy (pure-pursuit tracker, no sensors, with the counterfactual, and generating scan and camera
frames). BLAS is pinned to one thread. Needs the ``bench`` extra (jupedsim).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
from threadpoolctl import threadpool_limits

from mipcli.sim import CrowdParams, SimParams, SocialForceParams, run_episode
from mipcli.sim.crowd import CrowdSim, schedule_from_arrays
from mipcli.sim.scenario import Scenario

WIDTH, DT = 5.0, 0.01


def fill_length(n: int) -> float:
    """Length of the corridor the crowd starts in, m: 40 m up to 200 people (about 1 person per
    m^2), longer beyond so that the density stays at that (500 or 1000 people in 40 m would be
    2.5-5 per m^2, where JuPedSim's social force model pushes people out of its geometry)."""
    return max(40.0, n / 5.0)


def corridor_length(n: int) -> float:
    return fill_length(n) + 60.0


def start_positions(n: int) -> np.ndarray:
    cols = int(np.ceil(n / 6))
    xs = np.linspace(1.0, fill_length(n), cols)
    ys = np.linspace(1.0, WIDTH - 1.0, 6)
    grid = np.array([(x, y) for x in xs for y in ys])[:n]
    return grid + np.random.default_rng(0).uniform(-0.05, 0.05, size=grid.shape)


def corridor_scenario(n: int) -> Scenario:
    length = corridor_length(n)
    walls = (
        np.array([[-1.0, -0.5], [length + 1, -0.5], [length + 1, 0.0], [-1.0, 0.0]]),
        np.array([[-1.0, WIDTH], [length + 1, WIDTH], [length + 1, WIDTH + 0.5], [-1.0, WIDTH + 0.5]]),
    )
    return Scenario(
        name="BENCH", family="BENCH", mode="", counterflow=False, description="benchmark corridor",
        bounds=(-1.0, -1.0, length + 1.0, WIDTH + 1.0), obstacles=walls, flows=(), robot_start=(0.0, 2.5, 0.0),
        robot_goal=(length, 2.5), time_limit=60.0, warmup=0.0, distracted_fraction=0.0, goal_tolerance=0.5, wall_height=2.5,
    )


def ours(n: int, steps: int, *, compiled: bool = True) -> float:
    pos = start_positions(n)
    sched = schedule_from_arrays(
        spawn_time=np.zeros(n), position=pos, targets=np.stack([np.full(n, corridor_length(n) - 0.5), pos[:, 1]], axis=1)[:, None, :],
        desired_speed=np.clip(np.random.default_rng(1).normal(1.34, 0.26, n), 0.5, 2.0),
    )
    sim = CrowdSim.from_schedule(corridor_scenario(n), sched, t_start=0.0, dt=DT, sf=SocialForceParams(), params=CrowdParams(), pedestrian_radius=0.25)
    sim.compiled = compiled
    sim.step(None)
    t0 = time.process_time()
    for _ in range(steps):
        sim.step(None)
    elapsed = time.process_time() - t0
    assert sim.ids.size == n
    return steps / elapsed


def jupedsim(n: int, steps: int) -> float:
    import jupedsim as jps

    length = corridor_length(n)
    area = [(0.0, 0.0), (length, 0.0), (length, WIDTH), (0.0, WIDTH)]
    sim = jps.Simulation(model=jps.SocialForceModel(), geometry=area, dt=DT)
    exit_id = sim.add_exit_stage([(length - 1.0, 0.0), (length, 0.0), (length, WIDTH), (length - 1.0, WIDTH)])
    journey = sim.add_journey(jps.JourneyDescription([exit_id]))
    speeds = np.clip(np.random.default_rng(1).normal(1.34, 0.26, n), 0.5, 2.0)
    for (x, y), v in zip(start_positions(n), speeds):
        sim.add_agent(jps.SocialForceModelAgentParameters(
            journey_id=journey, stage_id=exit_id, position=(float(x), float(y)), orientation=(1.0, 0.0), desired_speed=float(v), radius=0.25,
        ))
    sim.iterate()
    t0 = time.process_time()
    for _ in range(steps):
        sim.iterate()
    elapsed = time.process_time() - t0
    assert sim.agent_count() == n
    return steps / elapsed


# A 100 m x 6 m promenade with one-way traffic holding about 100 people, the robot going with it; its
# goal is 90 m away, so that the episode runs its full 60 s (or ends in a collision, reported).
PROMENADE = """
name = "PROMENADE"
bounds = [-1.5, -1.0, 101.5, 7.0]
time_limit = 60.0
warmup = 80.0
obstacles = [[[-1.5, -0.5], [101.5, -0.5], [101.5, 0.0], [-1.5, 0.0]], [[-1.5, 6.0], [101.5, 6.0], [101.5, 6.5], [-1.5, 6.5]]]
[[flows]]
name = "east"
rate = 1.35
source = [[-1.0, 0.4], [-1.0, 5.6]]
route = [[101.0, 3.0, 5.0]]
[modes.DT]
start = [5.0, 3.0, 0.0]
goal = [95.0, 3.0]
"""


def episode_time(tmp: str, **kwargs) -> tuple[float, float, float, object]:
    """Wall and CPU seconds of the promenade episode (sensor frames generated too), mean people."""
    path = os.path.join(tmp, "promenade.toml")
    with open(path, "w") as f:
        f.write(PROMENADE)
    t0, c0 = time.perf_counter(), time.process_time()
    ep = run_episode(path, policy="straight", seed=2, params=SimParams(tracker="pure-pursuit"), **kwargs)
    frames = sum(1 for _ in ep.sensor_frames())
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return wall, cpu, float(np.mean([len(f) for f in ep.crowd])), (ep.outcome, frames)


def load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", default="50,100,200,500,1000", help="comma-separated crowd sizes")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--numpy", action="store_true", help="also time the numpy path of the step (CrowdSim.compiled = False)")
    ap.add_argument("--no-episode", action="store_true", help="skip the 60 s episodes")
    args = ap.parse_args()
    sizes = [int(x) for x in args.agents.split(",")]
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}")
    print(f"{load()} before; dt {DT} s, {args.steps} steps x {args.repeats} runs per size, steps per CPU second (median; runs)")
    with threadpool_limits(1):
        ours(sizes[0], 10)  # compile the kernels outside the timing
        print(f"{'agents':>7} {'mip.sim':>9} {'JuPedSim':>9} {'ratio':>6}  runs mip | JuPedSim" + ("  | numpy path" if args.numpy else ""))
        for n in sizes:
            a, b, c = [], [], []
            for _ in range(args.repeats):  # interleaved, so that both see the same machine load
                a.append(ours(n, args.steps))
                b.append(jupedsim(n, args.steps))
                if args.numpy:
                    c.append(ours(n, max(args.steps // 5, 50), compiled=False))
            ma, mb = statistics.median(a), statistics.median(b)
            extra = f"  | {statistics.median(c):.0f}" if args.numpy else ""
            print(f"{n:>7} {ma:>9.0f} {mb:>9.0f} {ma / mb:>6.2f}  {', '.join(f'{x:.0f}' for x in a)} | {', '.join(f'{x:.0f}' for x in b)}{extra}")
        print(f"{load()} after")
        if args.no_episode:
            return
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            for label, kwargs in (
                ("no sensors", {}),
                ("with the counterfactual", {"counterfactual": True}),
                ("scan and camera frames generated", {"sensors": ("scan", "camera")}),
            ):
                wall, cpu, people, (outcome, frames) = episode_time(tmp, **kwargs)
                print(
                    f"  60 s episode, 'straight', {people:.0f} people on average ({label}; ends '{outcome.outcome}' "
                    f"at {outcome.time:.1f} s, {frames} sensor frames, warm-up 80 s included): {wall:.2f} s wall, {cpu:.2f} s CPU"
                )
        print(f"{load()} at the end")


if __name__ == "__main__":
    main()
