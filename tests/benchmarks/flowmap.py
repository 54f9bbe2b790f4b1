"""Speed of the flow stage: field build and 8 s prediction on a 40 x 40 m grid at 0.25 m.

Run: /work/venv/bin/python tests/benchmarks/flowmap.py [--repeats 7] [--peds 50,200,1000]
     /work/venv/bin/python tests/benchmarks/flowmap.py --accuracy [--data ../shared/data]
       (the prediction error table and the figures of docs/flow.md, docs/img/flow_*.png)

Pedestrians are placed uniformly at random (seeded) and walk in four streams (+x, -x, +y, -y) at
1.0-1.5 m/s with noise, so that every heading class of the model is populated. Prints the median
wall time of each stage and writes nothing. Targets (issue 4): build < 20 ms and predict < 50 ms at
200 pedestrians. The reference is the same field built by a direct per-pedestrian loop over the
cut-off window (the obvious implementation), reported as a ratio. Then the 8 s prediction on two
more scenes: the FDP benchmark's hall with walls, and UCY zara01's busiest instant (20 people) on
a 40 x 40 m grid (skipped without ../shared/data).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from mipcli.flow import FlowConfig, FlowGrid, density_velocity_fields, predict_flow
from mipcli.types import Crowd


def scene(n: int, seed: int = 0) -> Crowd:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.5, 39.5, (n, 2))
    heading = rng.integers(0, 4, n) * (np.pi / 2) + rng.normal(0, 0.2, n)
    speed = rng.uniform(1.0, 1.5, n)
    vel = speed[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
    return Crowd(ids=np.arange(n), positions=pos, velocities=vel)


def direct_loop(crowd: Crowd, grid: FlowGrid, radius: float, cutoff: float) -> np.ndarray:
    """Reference: each pedestrian adds its kernel over its cut-off window, one at a time."""
    rho = np.zeros(grid.shape)
    k = int(np.ceil(cutoff * radius / grid.resolution))
    xc, yc = grid.x_centres, grid.y_centres
    for p in crowd.positions:
        row, col = grid.cell_of(p)
        r0, r1 = max(row - k, 0), min(row + k + 1, grid.shape[0])
        c0, c1 = max(col - k, 0), min(col + k + 1, grid.shape[1])
        dx = xc[c0:c1][None, :] - p[0]
        dy = yc[r0:r1][:, None] - p[1]
        rho[r0:r1, c0:c1] += np.exp(-(dx * dx + dy * dy) / radius**2) / (np.pi * radius**2)
    return rho


def median_ms(fn, repeats: int) -> tuple[float, float]:
    """Median wall time and median CPU time of this process (ms): on a shared machine the CPU
    time is the steadier figure."""
    fn()  # warm-up (numba compile or cache load, allocator)
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return 1e3 * float(np.median(wall)), 1e3 * float(np.median(cpu))


RECORDINGS = {  # label: (trajectories, step between start times (s), geometry or None)
    "ETH hotel": ("eth_ucy/biwi_hotel.txt", 2.0, None),
    "UCY zara01": ("eth_ucy/crowds_zara01.txt", 2.0, None),
    "Juelich bottleneck, no map": ("juelich/bottleneck_040_c_56_h-.txt", 2.0, None),
    "Juelich bottleneck, walls": ("juelich/bottleneck_040_c_56_h-.txt", 2.0, "barriers"),
    "Juelich corridor": ("juelich/corridor_uni_UNI_CORR_500_01.txt", 2.0, None),
    "Juelich corner, no map": ("juelich/corner_traj_16fps.txt", 2.0, None),
    "Juelich corner, walls": ("juelich/corner_traj_16fps.txt", 2.0, "juelich/corner_geo.xml"),
}


def accuracy(data: Path, img: Path) -> None:
    """Prediction errors on the real recordings (t0 every 2 s), as a Markdown table and a figure,
    plus a figure of one prediction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from mipcli.flow.evaluation import bottleneck_040_c_56_map, prediction_errors, summarise
    from mipcli.trajectories import crowd_at, frame_times, read_jps_geometry, read_trajectories

    cfg = FlowConfig()
    tables = {}
    for label, (name, step, geometry) in RECORDINGS.items():
        df = read_trajectories(data / name)
        if geometry == "barriers":
            smap = bottleneck_040_c_56_map()
        else:
            smap = None if geometry is None else read_jps_geometry(data / geometry, inside=df[["x_m", "y_m"]].to_numpy())
        ts = frame_times(df)
        t = time.perf_counter()
        errors = prediction_errors(df, config=cfg, t0s=np.arange(ts[0] + 1.0, ts[-1] - 8.0, step), static_map=smap)
        tables[label] = summarise(errors)
        print(f"{label}: {errors['t0'].nunique()} start times, {time.perf_counter() - t:.0f} s", flush=True)
    methods = [("pde", "PDE"), ("frozen", "frozen"), ("constant_velocity", "const. velocity")]
    for error, unit in (("density_error", ""), ("flux_error", " (m/s)")):
        print(f"\n{error}{unit}, mean over start times\n")
        print("| recording | method | 1 s | 2 s | 4 s | 8 s |\n|---|---|---|---|---|---|")
        for label, table in tables.items():
            for key, name in methods:
                cells = " | ".join(f"{table[error].loc[h, key]:.3f}" for h in (1.0, 2.0, 4.0, 8.0))
                print(f"| {label} | {name} | {cells} |")
    cols = 3
    fig, axes = plt.subplots((len(tables) + cols - 1) // cols, cols, figsize=(4.2 * cols, 3.2 * ((len(tables) + cols - 1) // cols)),
                             squeeze=False)
    axes = axes.ravel()
    for ax, (label, table) in zip(axes, tables.items()):
        for key, name in methods:
            ax.plot(table.index, table["density_error"][key], marker="o", label=name)
        ax.set_title(label)
        ax.set_xlabel("horizon (s)")
        ax.set_xticks([1, 2, 4, 8])
        ax.grid(alpha=0.3)
    for ax in axes[len(tables):]:
        ax.axis("off")
    axes[0].set_ylabel("density error per person")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(img / "flow_accuracy.png", dpi=110)
    # One prediction against what happened: UCY zara01 at the instant with the most people.
    df = read_trajectories(data / RECORDINGS["UCY zara01"][0])
    counts = df.groupby("t_s")["id"].count()
    t0 = float(counts[counts.index <= counts.index.max() - 8.0].idxmax())
    crowd = crowd_at(df, t0)
    from mipcli.flow.evaluation import recording_grid

    grid = recording_grid(df, resolution=cfg.resolution)
    pred = predict_flow(crowd=crowd, t0=t0, config=cfg, grid=grid)
    fig, axes = plt.subplots(2, 4, figsize=(15, 6.5))
    extent = pred.grid.bounds
    for col, h in enumerate((0.0, 2.0, 4.0, 8.0)):
        rho, v = pred.frame_at(t0 + h)
        truth = crowd_at(df, t0 + h)
        keep = np.isin(truth.ids, crowd.ids)
        for row, (field, title) in enumerate(((rho, "predicted"), (None, "kernel field of what happened"))):
            ax = axes[row, col]
            if field is None:
                field, _ = density_velocity_fields(positions=truth.positions[keep], velocities=truth.velocities[keep],
                                                   grid=pred.grid, radius=cfg.radius, cutoff=cfg.cutoff)
            ax.imshow(field, origin="lower", extent=(extent[0], extent[2], extent[1], extent[3]), vmin=0, vmax=0.8,
                      cmap="magma")
            ax.plot(truth.positions[keep, 0], truth.positions[keep, 1], "c.", ms=4)
            if row == 0:
                step = 3
                cx, cy = pred.grid.x_centres[::step], pred.grid.y_centres[::step]
                vv = v[::step, ::step]
                some = rho[::step, ::step] > 0.05
                xx, yy = np.meshgrid(cx, cy)
                ax.quiver(xx[some], yy[some], vv[some, 0], vv[some, 1], color="w", scale=25, width=0.004)
            ax.set_title(f"{title}, t0 + {h:g} s", fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(f"UCY zara01: density (1/m^2) predicted from t0 = {t0:g} s (top; arrows: velocity) and the kernel "
                 "field of the same people where they actually were (bottom; dots: people)", fontsize=10)
    fig.tight_layout()
    fig.savefig(img / "flow_fields.png", dpi=100)
    pd.set_option("display.width", 160)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--peds", default="50,200,1000")
    parser.add_argument("--accuracy", action="store_true", help="the accuracy table and figures instead of speed")
    root = Path(__file__).resolve().parents[2]
    parser.add_argument("--data", type=Path, default=root.parent / "shared" / "data")
    parser.add_argument("--img", type=Path, default=root / "docs" / "img")
    args = parser.parse_args()
    if args.accuracy:
        args.img.mkdir(parents=True, exist_ok=True)
        accuracy(args.data, args.img)
        return
    cfg = FlowConfig()
    grid = FlowGrid.covering((0.0, 0.0, 40.0, 40.0), resolution=cfg.resolution)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load {load:.1f}; "
          f"grid {grid.shape[1]} x {grid.shape[0]} cells at {grid.resolution} m; R = {cfg.radius} m, "
          f"cut-off {cfg.cutoff} R; horizon {cfg.horizon} s, {cfg.classes} heading classes, scheme {cfg.scheme}")
    print("median of each, ms: wall (CPU)")
    print(f"{'peds':>6} {'build':>15} {'loop reference':>15} {'ratio':>6} {'predict 8 s':>15}")
    with threadpool_limits(1):
        for n in [int(x) for x in args.peds.split(",")]:
            crowd = scene(n)
            build = median_ms(
                lambda: density_velocity_fields(
                    positions=crowd.positions, velocities=crowd.velocities, grid=grid, radius=cfg.radius,
                    cutoff=cfg.cutoff,
                ),
                args.repeats,
            )
            ref = median_ms(lambda: direct_loop(crowd, grid, cfg.radius, cfg.cutoff), max(3, args.repeats // 2))
            predict = median_ms(lambda: predict_flow(crowd=crowd, t0=0.0, config=cfg, grid=grid), args.repeats)
            print(f"{n:>6} {build[0]:>7.2f} ({build[1]:>5.2f}) {ref[0]:>7.2f} ({ref[1]:>5.2f}) {ref[1] / build[1]:>6.1f} "
                  f"{predict[0]:>7.1f} ({predict[1]:>5.1f})")
        other_scenes(args.data, args.repeats)


def other_scenes(data: Path, repeats: int) -> None:
    """The 8 s prediction on a sparse real scene and in a hall with walls, ms: wall (CPU)."""
    import fdp  # the FDP benchmark's hall: 30 x 16 m, two pillars, 99 people in two streams
    from mipcli.trajectories import crowd_at, read_trajectories

    cfg = FlowConfig()
    smap, crowd = fdp.scene(99)[:2]
    hall = median_ms(lambda: predict_flow(crowd=crowd, t0=0.0, config=cfg, static_map=smap), repeats)
    print(f"hall with walls ({len(crowd)} people, map-covering grid): {hall[0]:.1f} ({hall[1]:.1f})")
    zara = data / "eth_ucy" / "crowds_zara01.txt"
    if not zara.exists():
        print(f"sparse scene: skipped ({zara} not found)")
        return
    df = read_trajectories(zara)
    counts = df.groupby("t_s")["id"].count()
    t0 = float(counts.idxmax())
    busiest = crowd_at(df, t0)
    lo = busiest.positions.mean(axis=0) - 20.0
    grid = FlowGrid.covering((lo[0], lo[1], lo[0] + 40.0, lo[1] + 40.0), resolution=cfg.resolution)
    sparse = median_ms(lambda: predict_flow(crowd=busiest, t0=t0, config=cfg, grid=grid), repeats)
    print(f"sparse scene (zara01's busiest instant, {len(busiest)} people, 40 x 40 m): {sparse[0]:.1f} ({sparse[1]:.1f})")


if __name__ == "__main__":
    main()
