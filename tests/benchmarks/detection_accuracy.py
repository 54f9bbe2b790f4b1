"""Accuracy of ``mip detect``'s detectors on real and simulated data (the figures of
docs/perception.md).

    python tests/benchmarks/detection_accuracy.py [--only legs,hog,nuscenes,sim]
    python tests/benchmarks/detection_accuracy.py --only leg-misses [--leg-threshold 0.5] [--leg-variants before-0.6]
        [--leg-min-history 3]

- ``legs``: leave-one-bag-out over the annotated leg_tracker bags (positive_1, positive_2, the
  rear laser's positive_7): the leg forest trained by ``mip detect --train`` on the other two and
  the negatives bag, run with the static background on the held-out bag: precision / recall of
  individual legs at 0.15 m and false legs per scan, per fold and threshold, as annotated and with
  the labels corrected (annotations lying on the room dropped, the unannotated people of
  tests/data/leg_annotation_gaps.csv ignored).
- ``leg-misses``: the same folds, every annotated leg and false leg by cause (no segment, low
  confidence, static, warm-up; false legs inside or outside the boxes of
  tests/data/leg_annotation_gaps.csv).
- ``hog``: OpenCV HOG on the 20 hand-labelled frames of vtest.avi (tests/data/vtest_people.csv):
  precision / recall at IoU 0.5 over all labelled people and over the "reasonable" ones (>= 50 px
  tall, not occluded or truncated; the others are ignore regions), and the median time per frame.
- ``nuscenes``: the real nuScenes frame: projection check, lidar recall on pedestrians with >= 10
  and >= 5 returns, detections not near any pedestrian, lidar precision / recall with the
  static-structure and shape rules of #16 one by one (group extent, bridge_gap, max_bottom, min_range),
  association of the annotated CAM_BACK boxes and fusion with HOG boxes.
- ``sim``: fixtures/nc_small.mcap (8-beam lidar) and two simulator logs made on the fly (FI-DT
  seed 10, OPEN-HIGH-DT seed 11, 8 s, every sensor) run through ``mip detect``; precision / recall at 0.3 m against /sim/pedestrians within
  20 m of the robot hit by >= 5 lidar returns, per source and fused.

Needs ../shared/data (sections without their data are skipped).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
SHARED = REPO.parent / "shared" / "data"
sys.path.insert(0, str(HERE.parent))


def _bag_frames(path: Path):
    from mipcli.log import open_log
    from mipcli.log.codecs.perception import scan_from_msg

    out, legs = [], None
    with open_log(path) as reader:
        for m in reader.messages(topics=["/leg_cluster_positions", "/training_scan"]):
            msg = m.decode()
            if m.topic == "/leg_cluster_positions":
                legs = np.array([(p.position.x, p.position.y) for p in msg.poses]).reshape(-1, 2)
            else:
                out.append((scan_from_msg(msg), legs))
    return out


def _label_corrections(held: int, frames):
    """Per scan of the bag: the boolean mask of annotations lying on the room (dropped, see
    ``labels_on_structure``) and the ignore boxes of tests/data/leg_annotation_gaps.csv (people the
    annotations miss)."""
    import pandas as pd

    from mipcli.perception.evaluation import labels_on_structure

    s0 = frames[0][0]
    ranges = np.array([np.where(s.valid, s.ranges, np.nan) for s, _ in frames])
    on_room = [labels_on_structure(ranges, s0.angle_min, s0.angle_increment, t) if t is not None else np.zeros(0, bool)
               for _, t in frames]
    gaps = pd.read_csv(REPO / "tests" / "data" / "leg_annotation_gaps.csv", comment="#")
    gaps = gaps[gaps.bag == held]
    boxes = [gaps[(gaps.first_scan <= i) & (gaps.last_scan >= i)][["x_min", "y_min", "x_max", "y_max"]].to_numpy(float)
             for i in range(len(frames))]
    return on_room, boxes


def legs() -> None:
    from mipcli.cli import main as mip
    from mipcli.perception import LegConfig, PersonClassifier, detect_legs
    from mipcli.perception.evaluation import MatchCounts, match_points
    from mipcli.perception.laser import StaticBackground

    bags = SHARED / "robot_bags"
    if not bags.is_dir():
        print("legs: no shared robot_bags; skipped")
        return
    positives = {k: bags / f"leg_tracker_positive_{k}_extracted.bag" for k in (1, 2, 7)}
    neg = bags / "leg_tracker_negative_2.bag"
    print("legs: leave one bag out (train on the other positive bags + the negatives bag through mip detect --train);")
    print("      individual legs matched at 0.15 m on the held-out bag, static background on.")
    print("      'as annotated': every detection that is no annotated leg is false; 'corrected': annotations on the")
    print("      room dropped, detections in the boxes of tests/data/leg_annotation_gaps.csv ignored")
    print(f"{'held out':<12} {'thr':>4} {'legs':>5} {'TP':>4} {'FP':>5} {'P':>6} {'R':>6} {'FP/scan':>8}   corrected: legs TP FP P R FP/scan")
    pooled: dict[float, MatchCounts] = {}
    pooled_fixed: dict[float, MatchCounts] = {}
    scans = 0
    with tempfile.TemporaryDirectory() as tmp:
        for held, path in positives.items():
            model = Path(tmp) / f"legs_without_{held}.npz"
            train = [a for k, p in positives.items() if k != held for a in ("--train", str(p))]
            mip(["detect", *train, "--negatives", str(neg), "--sensor", "laser", "-o", str(model), "--quiet"])
            clf, frames = PersonClassifier.load(model), _bag_frames(path)
            on_room, boxes = _label_corrections(held, frames)
            scans += len(frames)
            for thr in (0.3, 0.4, 0.5, 0.6, 0.7):
                cfg = LegConfig(threshold=thr)
                background, c, fixed = StaticBackground(cfg), MatchCounts(), MatchCounts()
                for i, (scan, truth) in enumerate(frames):
                    found = detect_legs(scan, clf, config=cfg, background=background).centres
                    c += match_points(found, truth, radius=0.15)
                    kept = None if truth is None else truth[~on_room[i]]
                    fixed += match_points(found, kept, radius=0.15, ignore=boxes[i])
                pooled.setdefault(thr, MatchCounts())
                pooled_fixed.setdefault(thr, MatchCounts())
                pooled[thr] += c
                pooled_fixed[thr] += fixed
                print(f"positive_{held:<3} {thr:4.1f} {c.tp + c.fn:5d} {c.tp:4d} {c.fp:5d} {c.precision:6.3f} {c.recall:6.3f} {c.fp / len(frames):8.2f}"
                      f"   {fixed.tp + fixed.fn:4d} {fixed.tp:4d} {fixed.fp:4d} {fixed.precision:.3f} {fixed.recall:.3f} {fixed.fp / len(frames):.2f}")
    print("pooled over the held-out folds (the threshold is chosen on 'as annotated'):")
    for thr, c in pooled.items():
        f1 = 2 * c.precision * c.recall / (c.precision + c.recall)
        g = pooled_fixed[thr]
        print(f"  threshold {thr:.1f}: P {c.precision:.3f} R {c.recall:.3f} F1 {f1:.3f} false legs / scan {c.fp / scans:.2f}"
              f"   corrected: P {g.precision:.3f} R {g.recall:.3f} false legs / scan {g.fp / scans:.2f}")


def leg_misses(threshold: float = 0.5, variants: str = "current", min_history: int | None = None) -> None:
    """Why each held-out fold misses: every annotated leg and every false leg of the leave-one-out
    runs, by cause. ``variants`` "before-0.6" trains with the scan copies used before the 0.6 copy
    was added (the run the diagnosis of docs/perception.md describes)."""
    from mipcli.cli import main as mip
    from mipcli.perception import LegConfig, PersonClassifier
    from mipcli.perception import training
    from mipcli.perception.laser import StaticBackground, segment_scan

    bags = SHARED / "robot_bags"
    if not bags.is_dir():
        print("leg-misses: no shared robot_bags; skipped")
        return
    saved = training.LEG_SCAN_VARIANTS
    if variants == "before-0.6":
        training.LEG_SCAN_VARIANTS = tuple(v for v in saved if v != (0.6, 1))
    positives = {k: bags / f"leg_tracker_positive_{k}_extracted.bag" for k in (1, 2, 7)}
    wait = f"min_history {min_history} scans" if min_history else f"min_static_time {LegConfig().min_static_time} s"
    print(f"leg-misses: threshold {threshold}, {wait}, scan copies {training.LEG_SCAN_VARIANTS};")
    print("  an annotated leg is found when a")
    print("  detection is within 0.15 m (not one-to-one: up to a few more than the TP of 'legs'); otherwise by cause: no segment within 0.15 m, the forest below the threshold")
    print("  (median width of those segments), static with a confident forest, or the background's warm-up;")
    print("  false legs: inside a box of tests/data/leg_annotation_gaps.csv or not; annotations on the room")
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for held, path in positives.items():
                model = Path(tmp) / f"legs_without_{held}.npz"
                train = [a for k, p in positives.items() if k != held for a in ("--train", str(p))]
                mip(["detect", *train, "--negatives", str(bags / "leg_tracker_negative_2.bag"), "--sensor", "laser",
                     "-o", str(model), "--quiet"])
                clf, frames = PersonClassifier.load(model), _bag_frames(path)
                on_room, boxes = _label_corrections(held, frames)
                cfg = (LegConfig(threshold=threshold) if min_history is None
                       else LegConfig(threshold=threshold, min_history=min_history, min_static_time=0.0))
                bg = StaticBackground(cfg)
                cause = {"found": 0, "no segment": 0, "low confidence": 0, "static": 0, "warm-up": 0}
                low_widths, fp_in, fp_out = [], 0, 0
                for i, (scan, truth) in enumerate(frames):
                    segs = segment_scan(scan, config=cfg)
                    conf = clf.predict(segs.features) if len(segs) else np.empty(0)
                    warming = i < bg.required_scans(scan)
                    static = bg.static(scan, segs)
                    det = (conf >= threshold) & ~static
                    t = np.empty((0, 2)) if truth is None else truth
                    d = np.hypot(segs.centres[:, None, 0] - t[None, :, 0], segs.centres[:, None, 1] - t[None, :, 1])
                    for j in range(len(t)):
                        near = np.flatnonzero(d[:, j] <= 0.15)
                        if not len(near):
                            cause["no segment"] += 1
                        elif det[near].any():
                            cause["found"] += 1
                        elif (conf[near] < threshold).all():
                            cause["low confidence"] += 1
                            low_widths.append(segs.features[near[np.argmin(d[near, j])], 3])
                        else:
                            cause["warm-up" if warming else "static"] += 1
                    for k in np.flatnonzero(det):
                        if len(t) and d[k].min() <= 0.15:
                            continue
                        x, y = segs.centres[k]
                        b = boxes[i]
                        inside = bool(((x >= b[:, 0]) & (x <= b[:, 2]) & (y >= b[:, 1]) & (y <= b[:, 3])).any()) if len(b) else False
                        fp_in += inside
                        fp_out += not inside
                n_legs = sum(cause.values())
                width = f" (median width {np.median(low_widths):.3f} m)" if low_widths else ""
                print(f"  positive_{held}: {n_legs} annotated legs, {int(sum(r.sum() for r in on_room))} of them on the room; "
                      + ", ".join(f"{k} {v}" for k, v in cause.items()) + width
                      + f"; false legs {fp_in + fp_out}: {fp_in} in gap boxes, {fp_out} outside")
    finally:
        training.LEG_SCAN_VARIANTS = saved


def hog() -> None:
    import cv2
    import pandas as pd

    from mipcli.perception import HogConfig, HogPeopleDetector
    from mipcli.perception.evaluation import MatchCounts, match_boxes

    video = SHARED / "images" / "vtest.avi"
    if not video.is_file():
        print("hog: no vtest.avi; skipped")
        return
    lab = pd.read_csv(REPO / "tests" / "data" / "vtest_people.csv", comment="#").fillna("")
    wanted = set(lab.frame)
    cap = cv2.VideoCapture(str(video))
    frames, k = {}, 0
    while len(frames) < len(wanted):
        ok, img = cap.read()
        if not ok:
            break
        if k in wanted:
            frames[k] = img
        k += 1
    print(f"hog: {len(frames)} frames of vtest.avi, {len(lab)} labelled people ({int(((lab.flag == '') & (lab.y2 - lab.y1 >= 50)).sum())} reasonable), IoU 0.5")
    print(f"{'resize':>6} {'min conf':>8} {'P all':>6} {'R all':>6} {'P reas':>6} {'R reas':>6} {'ms/frame':>9}")
    for resize in (1.0, 1.5, 2.0):
        det = HogPeopleDetector(HogConfig(resize=resize, min_confidence=0.0))
        found, times = {}, []
        for f, img in frames.items():
            t0 = time.process_time()
            found[f] = det.detect(img)
            times.append(time.process_time() - t0)
        for thr in (0.2, 0.5, 0.8):
            a, r = MatchCounts(), MatchCounts()
            for f, g in lab.groupby("frame"):
                b = found[f]
                m = b.scores >= thr
                gt = g[["x1", "y1", "x2", "y2"]].to_numpy(float)
                reas = ((g.flag == "") & ((g.y2 - g.y1) >= 50)).to_numpy()
                a += match_boxes(b.boxes[m], b.scores[m], gt)
                r += match_boxes(b.boxes[m], b.scores[m], gt[reas], ignore=gt[~reas])
            print(f"{resize:6.1f} {thr:8.1f} {a.precision:6.3f} {a.recall:6.3f} {r.precision:6.3f} {r.recall:6.3f} {1e3 * np.median(times):9.0f}")


def nuscenes() -> None:
    import cv2

    from _nuscenes_frame import load_frame, projection_check
    from mipcli.perception import CameraModel, HogConfig, HogPeopleDetector, ImageBoxes, PointCloud, detect_lidar
    from mipcli.perception.detector import CameraView, DetectConfig, PedestrianDetector, load_lidar_classifier
    from mipcli.perception.lidar import LidarConfig, StaticConfig, StrictClusterConfig

    root = SHARED / "nuscenes_frame"
    if not root.is_dir():
        print("nuscenes: no frame; skipped")
        return
    fr = load_frame(root)
    cloud = PointCloud(xyz=fr.points[:, :3], intensity=fr.points[:, 3], ring=fr.points[:, 4], frame="lidar")
    _, inside, total = projection_check(fr)
    print(f"nuscenes: {len(fr.boxes)} pedestrians; projection: {inside}/{total} of their lidar points inside their 2-D boxes (2 px)")
    t0 = time.process_time()
    dets, lf = detect_lidar(cloud, load_lidar_classifier(DetectConfig()))
    cpu = time.process_time() - t0
    ctr = fr.boxes[:, :2]

    def dist(a):
        return np.hypot(a[:, None, 0] - ctr[None, :, 0], a[:, None, 1] - ctr[None, :, 1]) if len(a) else np.full((0, len(ctr)), np.inf)

    for k in (10, 5):
        enough = fr.num_points >= k
        seg = (dist(lf.strict.centroids).min(axis=0) < 0.4)[enough].sum()
        rec = (dist(dets.positions).min(axis=0) < 0.5)[enough].sum() if len(dets) else 0
        print(f"  pedestrians with >= {k:2d} returns: {enough.sum()}; strict cluster within 0.4 m: {seg}; lidar detection within 0.5 m: {rec}")
    far = dist(dets.positions).min(axis=1) > 0.5 if len(dets) else np.zeros(0, bool)
    print(f"  lidar detections: {len(dets)}, of which {int(far.sum())} not within 0.5 m of any pedestrian ({len(lf.strict)} strict clusters, {1e3 * cpu:.0f} ms CPU)")
    # Precision: detections within 0.5 m of any annotated pedestrian; recall: of those with >= 10 returns.
    enough = fr.num_points >= 10
    inf = float("inf")
    for label, static, strict in (
        ("before #16 (no group-extent rule, no bridge, no max_bottom)", StaticConfig(max_group_extent=inf, bridge_gap=0.0), StrictClusterConfig(max_bottom=inf)),
        ("group extent 5 m, no bridge, no max_bottom", StaticConfig(bridge_gap=0.0), StrictClusterConfig(max_bottom=inf)),
        ("  + min_range 1 m (the car's roof)", StaticConfig(bridge_gap=0.0, min_range=1.0), StrictClusterConfig(max_bottom=inf)),
        ("group extent 5 m + bridge_gap 0.2 m, no max_bottom", StaticConfig(), StrictClusterConfig(max_bottom=inf)),
        ("group extent 5 m + max_bottom 1.2 m, no bridge", StaticConfig(bridge_gap=0.0), StrictClusterConfig()),
        ("default (group extent 5 m + bridge_gap 0.2 m + max_bottom 1.2 m)", StaticConfig(), StrictClusterConfig()),
        ("  + min_range 1 m", StaticConfig(min_range=1.0), StrictClusterConfig()),
    ):
        d, _ = detect_lidar(cloud, load_lidar_classifier(DetectConfig()), config=LidarConfig(static=static, strict=strict))
        near = dist(d.positions).min(axis=1) < 0.5 if len(d) else np.zeros(0, bool)
        found = (dist(d.positions).min(axis=0) < 0.5)[enough].sum() if len(d) else 0
        print(f"  lidar, {label}: {len(d)} detections, precision {near.mean() if len(d) else float('nan'):.2f}, "
              f"recall (>= 10 returns) {found}/{enough.sum()}")
    cam = fr.cameras["CAM_BACK"]
    model = CameraModel(k=cam["k"], width=1600, height=900)
    to_ref = np.linalg.inv(cam["lidar2cam"])
    det = PedestrianDetector(DetectConfig())
    boxes = ImageBoxes(boxes=cam["boxes2d"], scores=np.full(len(cam["boxes2d"]), 0.9))
    res = det.detect(t=0.0, frame="lidar", cloud=cloud, cameras=[CameraView(boxes=boxes, camera=model, to_ref=to_ref)])
    d = dist(res.camera[0].positions).min(axis=1)
    print(f"  CAM_BACK annotated boxes: {len(boxes)}, associated with a lidar cluster: {len(res.matches[0])}, within 0.5 m of their pedestrian: {int((d < 0.5).sum())}")
    cfg = DetectConfig(hog=HogConfig(resize=2.0, min_confidence=0.05))
    hogb = HogPeopleDetector(cfg.hog).detect(cv2.imread(str(cam["image"])))
    res = PedestrianDetector(cfg).detect(t=0.0, frame="lidar", cloud=cloud, cameras=[CameraView(boxes=hogb, camera=model, to_ref=to_ref)])
    f = res.detections
    with_cam = f.subset((f.sources & 2) > 0)
    ok = (dist(with_cam.positions).min(axis=1) < 0.5).sum() if len(with_cam) else 0
    print(f"  CAM_BACK HOG (resize 2, min confidence 0.05): {len(hogb)} boxes, {len(res.matches[0])} associated; fused detections with the camera source: {len(with_cam)}, within 0.5 m of a pedestrian: {ok}")


def sim() -> None:
    from mipcli.cli import main as mip
    from mipcli.log import open_log
    from mipcli.pipeline.detect import evaluate_against_truth

    print("sim: P / R at 0.3 m vs pedestrians within 20 m hit by >= 5 lidar returns (shipped models, default config)")
    with tempfile.TemporaryDirectory() as tmp:
        for scenario, seed in (("nc_small fixture", None), ("FI-DT", 10), ("OPEN-HIGH-DT", 11)):
            log = Path(tmp) / f"{scenario}.mcap"
            out = Path(tmp) / f"{scenario}_det.mcap"
            if seed is None:
                log = REPO / "fixtures" / "nc_small.mcap"
            else:
                mip(["simulate", scenario, "--seed", str(seed), "--duration", "8", "--sensors", "all", "-o", str(log), "--quiet"])
            t0 = time.perf_counter()
            mip(["detect", str(log), "-o", str(out), "--quiet"])
            wall = time.perf_counter() - t0
            for name, mask in (("fused", 0xFF), ("lidar", 1), ("camera", 2), ("laser", 4)):
                with open_log(out) as r:
                    df = evaluate_against_truth(r, sources=mask)
                s = df.sum()
                p = s.tp / (s.tp + s.fp) if s.tp + s.fp else float("nan")
                rec = s.tp / (s.tp + s.fn) if s.tp + s.fn else float("nan")
                print(f"  {scenario:<13} {name:<7} frames {len(df):3d} visible {int(s.n_visible):5d} TP {int(s.tp):5d} FP {int(s.fp):4d} P {p:.3f} R {rec:.3f}")
            print(f"  {scenario:<13} mip detect: {'4.0' if seed is None else '8.0'} s of log in {wall:.1f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="legs,hog,nuscenes,sim",
                        help="comma-separated sections: legs, leg-misses, hog, nuscenes, sim")
    parser.add_argument("--leg-threshold", type=float, default=0.5, help="leg-misses: the forest's threshold")
    parser.add_argument("--leg-variants", choices=("current", "before-0.6"), default="current",
                        help="leg-misses: training scan copies (before-0.6: without the 0.6 copy)")
    parser.add_argument("--leg-min-history", type=int, default=None,
                        help="leg-misses: the static background's min_history in scans (min_static_time 0)")
    args = parser.parse_args()
    for name in args.only.split(","):
        if name.strip() == "leg-misses":
            leg_misses(args.leg_threshold, args.leg_variants, args.leg_min_history)
            continue
        {"legs": legs, "hog": hog, "nuscenes": nuscenes, "sim": sim}[name.strip()]()


if __name__ == "__main__":
    main()
