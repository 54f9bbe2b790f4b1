"""The crowd model against real experiments (Juelich archive), measured with PedPy on both.

    python tests/benchmarks/sim_validation.py [--data ../shared/data/juelich] [--plot docs/img/sim_validation.png]

1. Uni-directional corridor UNI_CORR_500_01 (5 m wide): every real pedestrian is spawned in the
   simulator at the time and place it first appears in the recording and walks straight on to the
   corridor's far end (the same inflow); both trajectory sets are cut to the camera's field
   (x in [-5.5, 4.7] m). PedPy's classic density and mean speed (speeds over +-5 frames) in the
   measurement area x in [-1.5, 1.5] m, y in [0.5, 4.5] m give the speed-density relation, compared
   by density bin; a second run gives each simulated person the median speed its real counterpart
   walked (desired speed), which separates the interaction model from the speed distribution.
2. Bottleneck 040_c_56_h- (0.5 m wide, 75 people, the geometry of PedPy's demo): the simulated crowd
   starts where the real one stands at frame 0 and leaves through the bottleneck; PedPy's N(t) at the
   line y = 0 gives the flow (N - 1) / (t_last - t_first) and the times of the first and last passage,
   and the classic density and mean speed in PedPy's area in front of it (x in [-0.4, 0.4] m,
   y in [0.5, 1.3] m) the high-density end of the speed-density relation.

Prints a table of numbers (also as JSON with --json) and writes the plot. Takes about a minute.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from mipcli.flow.evaluation import BOTTLENECK_040_C_56_BARRIERS
from mipcli.sim import CrowdParams, SocialForceParams
from mipcli.sim.crowd import CrowdSim, schedule_from_arrays
from mipcli.sim.scenario import Scenario

FPS = 25.0
DT = 1.0 / FPS
REPO = Path(__file__).resolve().parents[2]

CORRIDOR_FILE = "corridor_uni_UNI_CORR_500_01.txt"
BOTTLENECK_FILE = "bottleneck_040_c_56_h-.txt"
CAMERA_X = (-5.5, 4.7)
MEASUREMENT_AREA = [(-1.5, 0.5), (1.5, 0.5), (1.5, 4.5), (-1.5, 4.5)]
BOTTLENECK_AREA_IN_FRONT = [(-0.4, 0.5), (0.4, 0.5), (0.4, 1.3), (-0.4, 1.3)]  # PedPy's demo area
BOTTLENECK_BARRIERS = [list(b) for b in BOTTLENECK_040_C_56_BARRIERS]
BOTTLENECK_AREA = [(3.5, -2.0), (3.5, 8.0), (-3.5, 8.0), (-3.5, -2.0)]
LINE = [(0.25, 0.0), (-0.25, 0.0)]


def read_petrack(path: Path) -> pd.DataFrame:
    df = pd.read_csv(path, sep=r"\s+", comment="#", header=None, names=["id", "frame", "x", "y", "z"])
    return df[["id", "frame", "x", "y"]]


def geometry(name: str, bounds: tuple[float, float, float, float], obstacles: list) -> Scenario:
    return Scenario(
        name=name, family=name, mode="", counterflow=False, description=name, bounds=bounds,
        obstacles=tuple(np.asarray(p, dtype=float) for p in obstacles), flows=(), robot_start=(0.0, 0.0, 0.0),
        robot_goal=(0.0, 0.0), time_limit=0.0, warmup=0.0, distracted_fraction=0.0, goal_tolerance=0.5, wall_height=2.5,
    )


def desired_speeds(n: int, seed: int) -> np.ndarray:
    p = CrowdParams()
    rng = np.random.default_rng(seed)
    return np.clip(rng.normal(p.speed_mean, p.speed_std, n), p.speed_min, p.speed_max)


def run(sim: CrowdSim, frames: int) -> pd.DataFrame:
    rows = []
    for k in range(frames):
        sim.step(None)
        for pid, (x, y) in zip(sim.ids, sim.pos):
            rows.append((int(pid), k + 1, float(x), float(y)))
        if sim.cursor >= len(sim.schedule) and sim.ids.size == 0:
            break
    return pd.DataFrame(rows, columns=["id", "frame", "x", "y"])


def observed_speeds(real: pd.DataFrame) -> pd.Series:
    """Each person's median speed over the recording (m/s, from 5-frame displacements)."""
    r = real.sort_values(["id", "frame"])
    dx = r.groupby("id").x.diff(5)
    dy = r.groupby("id").y.diff(5)
    return (np.hypot(dx, dy) / (5 * DT)).groupby(r.id).median()


def simulate_corridor(real: pd.DataFrame, seed: int, *, own_speeds: bool = False) -> pd.DataFrame:
    first = real.sort_values("frame").groupby("id").first()
    n = len(first)
    walls = [[(-9.0, -0.5), (8.0, -0.5), (8.0, 0.0), (-9.0, 0.0)], [(-9.0, 5.0), (8.0, 5.0), (8.0, 5.5), (-9.0, 5.5)]]
    sc = geometry("UNI_CORR_500", (-9.0, -1.0, 8.0, 6.0), walls)
    targets = np.stack([np.full(n, -8.0), first.y.to_numpy()], axis=1)[:, None, :]
    speeds = observed_speeds(real).reindex(first.index).to_numpy() if own_speeds else desired_speeds(n, seed)
    sched = schedule_from_arrays(
        spawn_time=first.frame.to_numpy() * DT, position=first[["x", "y"]].to_numpy(), targets=targets,
        desired_speed=speeds,
    )
    sim = CrowdSim.from_schedule(sc, sched, t_start=0.0, dt=DT, sf=SocialForceParams(), params=CrowdParams(), pedestrian_radius=0.25)
    out = run(sim, int(real.frame.max()) + 1)
    out["id"] = first.index.to_numpy()[out["id"].to_numpy()]  # schedule order == sorted entry order
    return out[(out.x >= CAMERA_X[0]) & (out.x <= CAMERA_X[1])]


def simulate_bottleneck(real: pd.DataFrame, seed: int) -> pd.DataFrame:
    start = real[real.frame == real.frame.min()].sort_values("id")
    n = len(start)
    sc = geometry("BOTTLENECK_040", (-3.5, -2.0, 3.5, 8.0), BOTTLENECK_BARRIERS)
    route = np.array([[0.0, 0.3], [0.0, -1.1], [0.0, -1.9]])
    sched = schedule_from_arrays(
        spawn_time=np.zeros(n), position=start[["x", "y"]].to_numpy(), targets=route, desired_speed=desired_speeds(n, seed),
    )
    sim = CrowdSim.from_schedule(sc, sched, t_start=0.0, dt=DT, sf=SocialForceParams(), params=CrowdParams(), pedestrian_radius=0.25)
    return run(sim, 4000)


def fundamental_diagram(traj: pd.DataFrame, area: list = MEASUREMENT_AREA) -> pd.DataFrame:
    """PedPy's classic density (people in the area / its size, 1/m^2) and the mean speed (m/s) of
    those people, per frame with someone in the measurement area."""
    import pedpy

    data = pedpy.TrajectoryData(data=traj.copy(), frame_rate=FPS)
    ma = pedpy.MeasurementArea(area)
    speed = pedpy.compute_individual_speed(traj_data=data, frame_step=5, speed_calculation=pedpy.SpeedCalculation.BORDER_SINGLE_SIDED)
    density = pedpy.compute_classic_density(traj_data=data, measurement_area=ma)
    mean_speed = pedpy.compute_mean_speed_per_frame(traj_data=data, individual_speed=speed, measurement_area=ma)
    fd = density.reset_index(drop="frame" in density.columns).merge(mean_speed.reset_index(drop="frame" in mean_speed.columns), on="frame")
    return fd[(fd.density > 0) & fd.speed.notna()]


def bottleneck_flow(traj: pd.DataFrame) -> dict[str, float]:
    import pedpy

    data = pedpy.TrajectoryData(data=traj.copy(), frame_rate=FPS)
    nt, crossing = pedpy.compute_n_t(traj_data=data, measurement_line=pedpy.MeasurementLine(LINE))
    t = np.sort(crossing.frame.to_numpy()) / FPS
    n = t.size
    return {
        "passed": int(n),
        "first_s": float(t[0]) if n else math.nan,
        "last_s": float(t[-1]) if n else math.nan,
        "flow_per_s": float((n - 1) / (t[-1] - t[0])) if n > 1 else math.nan,
        "median_headway_s": float(np.median(np.diff(t))) if n > 2 else math.nan,
    }


def binned(fd: pd.DataFrame, edges: np.ndarray) -> pd.DataFrame:
    cut = pd.cut(fd.density, edges)
    return fd.groupby(cut, observed=True).agg(speed=("speed", "mean"), samples=("speed", "size"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "juelich")
    ap.add_argument("--plot", type=Path, default=REPO / "docs" / "img" / "sim_validation.png")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    real_c = read_petrack(args.data / CORRIDOR_FILE)
    sim_c = simulate_corridor(real_c, args.seed)
    fd_real = fundamental_diagram(real_c)
    fd_sim = fundamental_diagram(sim_c)
    fd_own = fundamental_diagram(simulate_corridor(real_c, args.seed, own_speeds=True))
    edges = np.arange(0.0, max(fd_real.density.max(), fd_sim.density.max()) + 0.25, 0.25)
    table = (
        binned(fd_real, edges).add_suffix("_real")
        .join(binned(fd_sim, edges).add_suffix("_sim"), how="outer")
        .join(binned(fd_own, edges).add_suffix("_sim_own_speed"), how="outer")
    )

    real_b = read_petrack(args.data / BOTTLENECK_FILE)
    sim_b = simulate_bottleneck(real_b, args.seed)
    flow_real, flow_sim = bottleneck_flow(real_b), bottleneck_flow(sim_b)
    fdb_real = fundamental_diagram(real_b, BOTTLENECK_AREA_IN_FRONT)
    fdb_sim = fundamental_diagram(sim_b, BOTTLENECK_AREA_IN_FRONT)
    edges_b = np.arange(0.0, max(fdb_real.density.max(), fdb_sim.density.max()) + 1.0, 1.0)
    table_b = binned(fdb_real, edges_b).add_suffix("_real").join(binned(fdb_sim, edges_b).add_suffix("_sim"), how="outer")

    summary = {
        "corridor": {
            "real": {"mean_density": float(fd_real.density.mean()), "mean_speed": float(fd_real.speed.mean()), "frames": int(len(fd_real))},
            "sim": {"mean_density": float(fd_sim.density.mean()), "mean_speed": float(fd_sim.speed.mean()), "frames": int(len(fd_sim))},
            "sim_own_speed": {"mean_density": float(fd_own.density.mean()), "mean_speed": float(fd_own.speed.mean()), "frames": int(len(fd_own))},
            "by_density": {str(k): {c: (None if pd.isna(v) else float(v)) for c, v in row.items()} for k, row in table.iterrows()},
        },
        "bottleneck": {
            "real": flow_real,
            "sim": flow_sim,
            "in_front": {
                "real": {"mean_density": float(fdb_real.density.mean()), "mean_speed": float(fdb_real.speed.mean())},
                "sim": {"mean_density": float(fdb_sim.density.mean()), "mean_speed": float(fdb_sim.speed.mean())},
                "by_density": {str(k): {c: (None if pd.isna(v) else float(v)) for c, v in row.items()} for k, row in table_b.iterrows()},
            },
        },
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        c = summary["corridor"]
        print("corridor UNI_CORR_500_01, measurement area x in [-1.5, 1.5] m:")
        print(f"  real: mean density {c['real']['mean_density']:.2f} 1/m^2, mean speed {c['real']['mean_speed']:.2f} m/s ({c['real']['frames']} frames)")
        print(f"  sim:  mean density {c['sim']['mean_density']:.2f} 1/m^2, mean speed {c['sim']['mean_speed']:.2f} m/s ({c['sim']['frames']} frames)")
        o = c["sim_own_speed"]
        print(f"  sim, each person's observed median speed as desired speed: mean density {o['mean_density']:.2f} 1/m^2, mean speed {o['mean_speed']:.2f} m/s")
        print(table.to_string(float_format=lambda v: f"{v:.2f}"))
        print("bottleneck 040_c_56_h- (0.5 m), line y = 0:")
        for label, f in (("real", flow_real), ("sim", flow_sim)):
            print(f"  {label}: {f['passed']} passed, flow {f['flow_per_s']:.2f} 1/s, first {f['first_s']:.1f} s, last {f['last_s']:.1f} s, median headway {f['median_headway_s']:.2f} s")
        b = summary["bottleneck"]["in_front"]
        print("bottleneck, area in front of it (x in [-0.4, 0.4] m, y in [0.5, 1.3] m):")
        for label in ("real", "sim"):
            print(f"  {label}: mean density {b[label]['mean_density']:.2f} 1/m^2, mean speed {b[label]['mean_speed']:.2f} m/s")
        print(table_b.to_string(float_format=lambda v: f"{v:.2f}"))
    plot(fd_real, fd_sim, fd_own, real_b, sim_b, fdb_real, fdb_sim, args.plot)


def plot(fd_real, fd_sim, fd_own, real_b, sim_b, fdb_real, fdb_sim, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pedpy

    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    # Classic density takes the values n / area: one point (mean +- std of the speed) per value.
    for k, (label, fd) in enumerate((("UNI_CORR_500_01 (real)", fd_real), ("mip.sim, same inflow", fd_sim), ("mip.sim, real desired speeds", fd_own))):
        g = fd.groupby(fd.density.round(4)).speed.agg(["mean", "std", "size"])
        g = g[g["size"] >= 10]
        ax[0].errorbar(g.index + 0.008 * (k - 1), g["mean"], yerr=g["std"], fmt="o-", ms=4, capsize=2, label=label)
    ax[0].set_ylim(0.0, 2.0)
    ax[0].set_xlabel("classic density in the measurement area (1/m²)")
    ax[0].set_ylabel("mean speed (m/s)")
    ax[0].set_title("Corridor 5 m: speed-density")
    ax[0].legend(loc="lower left")
    for label, traj in (("040_c_56_h- (real)", real_b), ("mip.sim, same start", sim_b)):
        data = pedpy.TrajectoryData(data=traj.copy(), frame_rate=FPS)
        nt, _ = pedpy.compute_n_t(traj_data=data, measurement_line=pedpy.MeasurementLine(LINE))
        ax[1].step(nt.time, nt.cumulative_pedestrians, where="post", label=label)
    ax[1].set_xlim(0, 90)
    ax[1].set_xlabel("time (s)")
    ax[1].set_ylabel("N(t) passed y = 0")
    ax[1].set_title("Bottleneck 0.5 m: N(t)")
    ax[1].legend()
    for label, fd in (("040_c_56_h- (real)", fdb_real), ("mip.sim, same start", fdb_sim)):
        g = fd.groupby(np.floor(fd.density)).speed.agg(["mean", "std", "size"])
        g = g[g["size"] >= 10]
        ax[2].errorbar(g.index + 0.5, g["mean"], yerr=g["std"], fmt="o-", ms=4, capsize=2, label=label)
    ax[2].set_xlabel("classic density in front of the bottleneck (1/m²), 1/m² bins")
    ax[2].set_ylabel("mean speed (m/s)")
    ax[2].set_title("Bottleneck: speed-density in front of it")
    ax[2].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
