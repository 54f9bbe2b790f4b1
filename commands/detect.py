"""``mip detect``: pedestrian detection from lidar, laser and camera (docs/perception.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Optional

import typer

from mipcli.commands._common import (
    check_paths,
    ConfigOpt,
    OutputOpt,
    QuietOpt,
    SetOpt,
    TopicOpt,
    derived_writer,
    open_input,
    progress,
    remaps,
    say,
    stage_params,
)
from mipcli.config import dumps_toml, to_table
from mipcli.errors import ConfigError, DataError
from mipcli.pipeline import detect as pipeline
from mipcli.perception.detector import DetectConfig
from mipcli.perception.training import LabelConfig, add_synthetic_examples, leg_training_set, lidar_training_set

EXAMPLES = """Examples:
mip detect sim.mcap -o detected.mcap
mip detect robot.bag -o d.mcap --topic lidar=/velodyne_points
mip detect --train sim1.mcap --synthetic 300 -o lidar_svm.npz
"""


def register(app: typer.Typer) -> None:
    @app.command(epilog=EXAMPLES)
    def detect(
        log: Annotated[Optional[str], typer.Argument(metavar="LOG", help="Input log (MCAP, rosbag2 folder, ROS 1 bag, or - for stdin).", show_default=False)] = None,
        output: OutputOpt = "-",
        config: ConfigOpt = None,
        set_: SetOpt = None,
        topic: TopicOpt = None,
        camera_model: Annotated[Optional[Path], typer.Option("--camera-model", metavar="FILE.onnx", help="A YOLOv5-style ONNX person detector run by cv2.dnn instead of OpenCV's HOG.", show_default=False)] = None,
        lidar_model: Annotated[Optional[Path], typer.Option("--lidar-model", metavar="FILE.npz", help="Lidar SVM to use instead of the shipped one (from --train).", show_default=False)] = None,
        laser_model: Annotated[Optional[Path], typer.Option("--laser-model", metavar="FILE.npz", help="Leg classifier to use instead of the shipped one (from --train --sensor laser).", show_default=False)] = None,
        train: Annotated[Optional[list[str]], typer.Option("--train", metavar="LABELLED", help="Train a classifier from this labelled log instead of detecting (repeatable); -o names the model file.", show_default=False)] = None,
        negatives: Annotated[Optional[list[str]], typer.Option("--negatives", metavar="LOG", help="With --train: a log that shows nobody (every candidate is a negative); repeatable.", show_default=False)] = None,
        sensor: Annotated[Literal["lidar", "laser"], typer.Option("--sensor", help="With --train: which classifier to train.")] = "lidar",
        synthetic: Annotated[int, typer.Option("--synthetic", metavar="N", help="With --train (lidar): add N ray-cast street scenes of people and clutter (poles, bins, cars, hedges) to the training set.")] = 0,
        show_config: Annotated[bool, typer.Option("--show-config", help="Print every [detect] parameter as TOML (loadable with --config) and exit.")] = False,
        quiet: QuietOpt = False,
    ) -> None:
        """Detect pedestrians in lidar, laser and camera data and write /mip/detections.

        3-D lidar (ground and wall removal, DP-means, SVM), 2-D laser legs and camera boxes (HOG or
        ONNX), fused into /mip/detections in the world frame.

        With --train, fit the lidar SVM (labels: /sim/pedestrians; --synthetic N adds ray-cast
        street scenes) or the leg classifier (labels: /leg_cluster_positions) from labelled logs
        and write it to -o FILE.npz.
        """
        params = stage_params(DetectConfig, "detect", config, set_)
        if camera_model is not None:
            params.camera_model = str(camera_model)
        if lidar_model is not None:
            params.lidar_model = str(lidar_model)
        if laser_model is not None:
            params.laser_model = str(laser_model)
        if show_config:
            typer.echo(dumps_toml({"detect": to_table(params)}), nl=False)
            return
        names = remaps(topic, defaults=pipeline.TOPICS)
        warn = lambda text: say(f"mip detect: warning: {text}", quiet=quiet)  # noqa: E731
        if train or negatives or synthetic:
            _train(train or [], negatives or [], output, params, sensor, names, warn, quiet, synthetic)
            return
        if log is None:
            raise ConfigError("mip detect needs a LOG to detect in (or --train LABELLED to train)")
        check_paths(output, log)
        with open_input(log) as reader, derived_writer(
            output, reader, "detect", to_table(params), replaces=[names["detections"]]
        ) as writer:
            summary = pipeline.run(
                reader, writer, config=params, topics=names, warn=warn,
                progress=lambda items: progress(items, total=reader.message_count, description="detecting", quiet=quiet),
            )
        by = ", ".join(f"{k} {v}" for k, v in summary.by_source.items())
        say(f"mip detect: {summary.frames} frames, {summary.detections} detections ({by}), primary {summary.primary}, "
            f"frame {summary.frame_id or '-'}", quiet=quiet)


def _train(logs, negative_logs, output, params, sensor, names, warn, quiet, synthetic) -> None:
    if not logs and not (synthetic and sensor == "lidar"):
        raise ConfigError("training needs at least one --train LABELLED log with people in it (or --synthetic N for the lidar)")
    if synthetic and sensor != "lidar":
        raise ConfigError("--synthetic scenes are lidar scenes; use it with --sensor lidar")
    if output == "-" or not output.endswith(".npz"):
        raise ConfigError(f"with --train, -o must name the model file to write (FILE.npz), not {output!r}")
    lidar_set = lidar_training_set(params.lidar) if sensor == "lidar" else None
    leg_set = leg_training_set() if sensor == "laser" else None
    labels = LabelConfig()
    # leg_tracker's annotations mark every leg, so near-misses are rare: one radius for both.
    leg_labels = LabelConfig(match_radius=0.15, negative_radius=0.5)
    frames = 0
    for path, is_negative in [(p, False) for p in logs] + [(p, True) for p in negative_logs]:
        with open_input(path) as reader:
            out = pipeline.collect_training(
                reader, lidar_set=lidar_set, leg_set=leg_set, config=params, labels=labels, leg_labels=leg_labels,
                negatives=is_negative, topics=names, warn=warn,
            )
            frames += out.frames
    if synthetic:
        frames += add_synthetic_examples(lidar_set, synthetic, config=params.lidar, labels=labels)
    dataset = lidar_set if lidar_set is not None else leg_set
    n_pos, n_neg = dataset.counts()
    if frames == 0:
        raise DataError(f"no labelled {sensor} frames in {', '.join(logs)}")
    model = dataset.train(notes={"sensor": sensor, "logs": " ".join(Path(p).name for p in logs + negative_logs),
                                 "synthetic_scenes": synthetic})
    model.save(output)
    say(f"mip detect: trained the {sensor} classifier on {frames} frames ({n_pos} people, {n_neg} others) -> {output}",
        quiet=quiet)
