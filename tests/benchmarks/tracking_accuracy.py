"""Tracker accuracy (MOTA, IDF1, id switches) on real and simulated trajectories turned into noisy
detections; docs/perception.md quotes the output.

    /work/venv/bin/python tests/benchmarks/tracking_accuracy.py [--data ../shared/data] [--sim LOG.mcap ...]
        [--juelich-step 2] [--no-eth-ucy] [--no-juelich]

- ETH/UCY (biwi_hotel, crowds_zara01; 2.5 Hz annotations) at three detection-noise levels;
- the Juelich crowd experiments (``juelich/``: a bottleneck, ~38 people per frame, nearest
  neighbour 0.35 m median, mostly standing; a 90-degree corner; two corridors), every
  ``--juelich-step``-th frame (default 2: 12.5 Hz for the 25 fps recordings, 8 Hz for the 16 fps
  ones, near a lidar's 10 Hz), at the same levels;
- simulator logs (``/sim/pedestrians`` of ``mip simulate`` output, sub-sampled to 10 Hz, the lidar
  rate) at the same levels, run through the full ``mip track`` log path (detections written as
  ``/mip/detections``, tracks read back from ``/mip/tracks`` and scored with ``score_tracks``).

Match radius 0.5 m; default tracker parameters; seed 0. Not run in CI.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from mipcli.log import LogWriter, open_log
from mipcli.log import messages as M
from mipcli.pipeline import track as pipeline
from mipcli.tracking import DetectionNoise, TrackerConfig, evaluate_tracker, noisy_detections
from mipcli.trajectories import read_trajectories

LEVELS = {
    "none": DetectionNoise(position_std=0.0, miss_rate=0.0, false_alarms_per_frame=0.0),
    "moderate": DetectionNoise(position_std=0.1, miss_rate=0.1, false_alarms_per_frame=1.0),
    "heavy": DetectionNoise(position_std=0.2, miss_rate=0.25, false_alarms_per_frame=3.0),
}
JUELICH = ("bottleneck_040_c_56_h-", "corner_traj_16fps", "corridor_uni_UNI_CORR_500_01",
           "corridor_uo-050-180-180_cm_16fps")
COLUMNS = ["scene", "noise", "mota", "idf1", "id_switches", "fp", "fn", "gt", "motp"]


def levels(scene: str, truth: pd.DataFrame) -> list[dict]:
    rows = []
    for name, noise in LEVELS.items():
        m = evaluate_tracker(truth, noise=noise, seed=0).iloc[0]
        rows.append({"scene": scene, "noise": name, **{k: m[k] for k in COLUMNS[2:]}})
    return rows


def eth_ucy(data: Path) -> list[dict]:
    rows = []
    for scene in ("biwi_hotel", "crowds_zara01"):
        rows += levels(scene, read_trajectories(data / "eth_ucy" / f"{scene}.txt"))
    return rows


def juelich(data: Path, step: int) -> list[dict]:
    rows = []
    for scene in JUELICH:
        truth = read_trajectories(data / "juelich" / f"{scene}.txt")
        frames = np.unique(truth["frame"].to_numpy())[::step]
        rows += levels(scene, truth[truth["frame"].isin(frames)])
    return rows


def sim_log(path: Path, workdir: Path) -> list[dict]:
    with open_log(path) as reader:
        truth = pipeline.truth_table(reader)
        world = "map" if "/map" in reader.topics else "odom"
    truth = truth[truth["frame"] % 2 == 0]  # 20 Hz ground truth -> 10 Hz detections
    rows = []
    for name, noise in LEVELS.items():
        det = noisy_detections(truth, noise=noise, seed=0)
        log = workdir / f"det_{name}.mcap"
        with LogWriter(log) as w:
            for f, t in truth.groupby("frame", sort=True)["t_s"].first().items():
                d = det[det["frame"] == f]
                dets = [M.new("mip_msgs/msg/Detection", position=M.point(x, y), confidence=0.9, sources=1)
                        for x, y in d[["x_m", "y_m"]].to_numpy()]
                w.write("/mip/detections", "mip_msgs/msg/DetectionArray",
                        M.new("mip_msgs/msg/DetectionArray", header=M.header(t, world), detections=dets), int(t * 1e9) + 1)
        out = workdir / f"tracks_{name}.mcap"
        with open_log(log) as reader, LogWriter(out) as writer:
            summary = pipeline.run(reader, writer, config=TrackerConfig(), collect=True)
        m = pipeline.score_tracks(summary.tracks, truth, match_distance=0.5, frame_times=summary.frame_times).iloc[0]
        rows.append({"scene": f"sim {path.name}", "noise": name, **{k: m[k] for k in COLUMNS[2:]}})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[3] / "shared" / "data")
    parser.add_argument("--sim", type=Path, nargs="*", default=[])
    parser.add_argument("--juelich-step", type=int, default=2, help="use every n-th frame of the Juelich recordings")
    parser.add_argument("--no-eth-ucy", action="store_true")
    parser.add_argument("--no-juelich", action="store_true")
    args = parser.parse_args(argv)
    if args.juelich_step < 1:
        parser.error(f"--juelich-step must be at least 1, not {args.juelich_step}")
    rows = []
    for name, folder, run, skip in (("ETH/UCY", "eth_ucy", eth_ucy, args.no_eth_ucy),
                                     ("Juelich", "juelich", lambda d: juelich(d, args.juelich_step), args.no_juelich)):
        if skip:
            continue
        if (args.data / folder).is_dir():
            rows += run(args.data)
        else:
            print(f"no {args.data / folder}; {name} skipped", file=sys.stderr)
    with tempfile.TemporaryDirectory() as tmp:
        for path in args.sim:
            rows += sim_log(path, Path(tmp))
    print("noise levels: " + "; ".join(f"{k}: position std {v.position_std} m, miss rate {v.miss_rate}, "
                                       f"false alarms {v.false_alarms_per_frame}/frame" for k, v in LEVELS.items()))
    table = pd.DataFrame(rows, columns=COLUMNS)
    print("| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS))
    for r in table.itertuples(index=False):
        cells = [f"{v:.3f}" if k in ("mota", "idf1", "motp") else str(int(v)) if k in COLUMNS[4:8] else str(v)
                 for k, v in zip(COLUMNS, r)]
        print("| " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
