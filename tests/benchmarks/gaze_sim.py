"""Awareness on simulator logs: judged (``mip track`` + ``mip gaze`` on the log's camera boxes)
against the simulator's true awareness; docs/perception.md quotes the output.

    /work/venv/bin/python tests/benchmarks/gaze_sim.py LOG.mcap [LOG.mcap ...]

Each log is judged with the paper's instantaneous test (memory 0) and with a 1.5 s memory (the
simulator's own: a person who saw the robot keeps avoiding it for 1.5 s). The logs need
``/sim/pedestrians`` and the camera (``/camera/detections``, ``/camera/camera_info``,
tf). Detections for the tracker are the ground truth at 10 Hz with 0.1 m noise, 10 % misses and
1 false alarm per frame (a tracker-only stand-in for ``mip detect``). Default parameters. Not run
in CI.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from mipcli.log import LogWriter, open_log
from mipcli.log import messages as M
from mipcli.pipeline import gaze as gaze_pipeline
from mipcli.pipeline import track as track_pipeline
from mipcli.tracking import DetectionNoise, TrackerConfig, noisy_detections


def with_detections(src: Path, dst: Path) -> None:
    with open_log(src) as reader:
        truth = track_pipeline.truth_table(reader)
        world = "map" if "/map" in reader.topics else "odom"
        truth = truth[truth["frame"] % 2 == 0]
        det = noisy_detections(truth, noise=DetectionNoise(), seed=0)
        by_time = {round(t, 6): g for t, g in det.groupby("t_s")}
        frame_times = set(np.round(truth["t_s"].unique(), 6).tolist())
        with LogWriter(dst) as w:
            for m in reader.messages():
                w.copy(m)
                if m.topic != "/sim/pedestrians":
                    continue
                t = round(m.log_time_ns * 1e-9, 6)
                if t not in frame_times:
                    continue
                g = by_time.get(t)
                xy = np.empty((0, 2)) if g is None else g[["x_m", "y_m"]].to_numpy()
                dets = [M.new("mip_msgs/msg/Detection", position=M.point(x, y), confidence=0.9, sources=1) for x, y in xy]
                w.write("/mip/detections", "mip_msgs/msg/DetectionArray",
                        M.new("mip_msgs/msg/DetectionArray", header=M.header(t, world), detections=dets), m.log_time_ns + 1)


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__, file=sys.stderr)
        return 1
    for path, memory in ((Path(p), mem) for p in argv for mem in (0.0, 1.5)):
        with tempfile.TemporaryDirectory() as tmp:
            det, trk, gz = (Path(tmp) / n for n in ("det.mcap", "trk.mcap", "gaze.mcap"))
            with_detections(path, det)
            with open_log(det) as r, LogWriter(trk) as w:
                track_pipeline.run(r, w, config=TrackerConfig())
            with open_log(trk) as r, LogWriter(gz) as w:
                cfg = gaze_pipeline.GazeConfig(awareness=gaze_pipeline.AwarenessConfig(memory=memory))
                s = gaze_pipeline.run(r, w, config=cfg)
            with open_log(gz) as r:
                scores = gaze_pipeline.score_awareness(
                    gaze_pipeline.awareness_table(r), track_pipeline.tracks_table(r), track_pipeline.truth_table(r))
        print(f"{path.name}, memory {memory:g} s: {s.frames} frames, {s.camera_frames} camera frames, evidence {s.evidence}")
        print(scores.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
