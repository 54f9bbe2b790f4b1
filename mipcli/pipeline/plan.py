"""``mip plan`` on a log: replay it and plan at every cycle (docs/method.md, "Planner").

Pass 1 reads the transforms (:func:`mipcli.log.frames.load_frames`), the static map
(``/map``), the goals (``/goal_pose``) and the odometry. Pass 2 streams every message through to
the output; at each planning cycle (every 1/``rate`` s of odometry stamps) it builds an
:class:`~mipcli.types.Observation` from the newest odometry (the robot pose brought into the
world frame through tf when it can be), the newest tracks (moved to the cycle's time with their
velocities, dropped when older than ``max_track_age``) with the newest awareness applied, the
newest ``/mip/flow/prediction`` (else the planner predicts the flow itself, ``planner.fdp.predict_flow``),
the map and the goal, calls :meth:`Planner.plan`, and writes ``/mip/plan/path``,
``/mip/plan/candidates`` and ``/mip/plan/markers`` at the odometry's log time.

The goal is ``goal`` if given, else the newest ``/goal_pose`` at the cycle, else the robot's final
logged position. Pedestrians come from ``/mip/tracks``; without it, from the simulator's ground
truth ``/sim/pedestrians`` (with a warning), else none (with a warning naming the command that
makes tracks). :func:`prepare_inputs` runs the missing stages in-process first (one-shot use).
"""

from __future__ import annotations

import importlib
import math
import sys
from contextlib import ExitStack
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from mipcli.config import build, section, to_table
from mipcli.errors import DataError, MipError
from mipcli.geometry import StaticMap
from mipcli.log.codecs import planning as plan_codec
from mipcli.log.codecs.awareness import apply_awareness_msg
from mipcli.log.codecs.sim import crowd_from_person_array
from mipcli.log.codecs.tracking import crowd_from_msg
from mipcli.log.frames import load_frames, message_stamp_ns, static_map_from_log
from mipcli.log.messages import yaw_from_quaternion
from mipcli.planning.config import PlannerConfig
from mipcli.planning.planner import Planner
from mipcli.robot import RobotModel
from mipcli.timing import CycleClock
from mipcli.types import Crowd, Observation, RobotState

TOPICS = {
    "odom": "/odom",
    "map": "/map",
    "goal": "/goal_pose",
    "tracks": "/mip/tracks",
    "awareness": "/mip/awareness",
    "flow": "/mip/flow/prediction",
    "pedestrians": "/sim/pedestrians",
    "detections": "/mip/detections",
    "path": "/mip/plan/path",
    "candidates": "/mip/plan/candidates",
    "markers": "/mip/plan/markers",
    "tf": "/tf",
    "tf_static": "/tf_static",
}

# The stages one-shot planning can run: (role made, module, config class "module:Name", TOML
# table, role needed, the command that makes it).
STAGES = (
    ("detections", "mipcli.pipeline.detect", "mipcli.pipeline.detect:DetectConfig", "detect", None,
     "mip detect"),
    ("tracks", "mipcli.pipeline.track", "mipcli.tracking:TrackerConfig", "track", "detections", "mip track"),
    ("awareness", "mipcli.pipeline.gaze", "mipcli.pipeline.gaze:GazeConfig", "gaze", "tracks", "mip gaze"),
)


@dataclass(kw_only=True)
class PlanSummary:
    """What a run did: cycles planned, braking fallbacks, the goal source, per-phase timing medians
    (ms), stages run in-process and the warnings met."""

    cycles: int = 0
    fallbacks: int = 0
    goal_source: str = ""
    pedestrian_source: str = ""
    flow_source: str = ""
    stages_run: list[str] = field(default_factory=list)
    timings_ms: dict[str, list[float]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def median_timings(self) -> dict[str, float]:
        return {k: float(np.median(v)) for k, v in self.timings_ms.items() if v}


def _load_class(spec: str):
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


def prepare_inputs(reader: Any, *, config: dict[str, Any], workdir: Path, stack: ExitStack,
                   warn: Callable[[str], None], topics: dict[str, str] | None = None,
                   summary: PlanSummary | None = None) -> Any:
    """Run, in-process and with their configs from ``config``, the stages that make what the log
    lacks (detections -> tracks -> awareness), chaining temporary logs in ``workdir``. A stage
    whose module is not available, or whose input is missing, is skipped with a warning naming the
    missing topic and the command that makes it. Returns the reader to plan from."""
    from mipcli.log import LogWriter, open_log

    names = {**TOPICS, **(topics or {})}
    reader.check_types(names, skip=())
    for role, module_name, cfg_spec, table, needs, command in STAGES:
        topic = names[role]
        if topic in reader.topics:
            continue
        if role == "detections" and names["tracks"] in reader.topics:
            continue
        if needs is not None and names[needs] not in reader.topics:
            continue  # the warning about the first missing topic is enough
        try:
            module = importlib.import_module(module_name)
            cfg_cls = _load_class(cfg_spec)
        except (ImportError, AttributeError):
            if role != "detections" or names["pedestrians"] not in reader.topics:
                warn(f"the log has no {topic} and this installation cannot make it in-process; run `{command}` first")
            continue
        params = build(cfg_cls, section(config, table), where=table)
        out = workdir / f"{table}.mcap"
        try:
            with LogWriter.derived(out, reader, command=table, params=to_table(params), replaces=[topic],
                                   argv=["mip", *sys.argv[1:]]) as writer:
                module.run(reader, writer, config=params, warn=lambda text, s=table: warn(f"{s}: {text}"))
        except MipError as exc:
            warn(f"could not make {topic} in-process ({exc.message}); run `{command}` first")
            continue
        reader = stack.enter_context(open_log(out)).stands_for(reader)
        if summary is not None:
            summary.stages_run.append(table)
    return reader


def _odometry(reader: Any, topic: str) -> list[tuple[int, float, Any]]:
    out = []
    for m in reader.messages(topics=[topic]):
        msg = m.decode()
        out.append((m.log_time_ns, message_stamp_ns(msg, m.log_time_ns) * 1e-9, msg))
    return out


def _robot_state(msg: Any, t: float, robot: RobotModel, world_pose: tuple[float, float, float] | None) -> RobotState:
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    x, y, yaw = (float(p.x), float(p.y), yaw_from_quaternion(q)) if world_pose is None else world_pose
    v = float(msg.twist.twist.linear.x)
    omega = float(msg.twist.twist.angular.z)
    steer = 0.0
    if robot.kinematics == "ackermann" and abs(v) > 1e-3:
        steer = float(np.clip(math.atan(omega * robot.wheelbase / v), -robot.max_steer, robot.max_steer))
    return RobotState(t=t, x=x, y=y, theta=yaw, v=v, omega=omega, steer=steer)


def run(
    reader: Any,
    writer: Any,
    *,
    config: PlannerConfig,
    robot: RobotModel,
    goal: tuple[float, float] | None = None,
    rate: float | None = None,
    topics: dict[str, str] | None = None,
    max_track_age: float = 1.0,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
    warn: Callable[[str], None] | None = None,
    static_map: StaticMap | None = None,
    on_cycle: Callable[[int, int], None] | None = None,
    record_timings: bool = True,
) -> PlanSummary:
    """Plan over the log; see the module docstring. Raises DataError when the log has no
    odometry. ``progress`` wraps the message iteration; ``on_cycle(started, total)`` is called as
    each planning cycle starts, with the number of cycles due over the whole log.
    ``record_timings=False`` writes every phase timing as 0 ms (a reproducible output)."""
    names = {**TOPICS, **(topics or {})}
    reader.check_types(names, skip=["path", "candidates", "markers"])
    summary = PlanSummary()

    def note(text: str) -> None:
        summary.warnings.append(text)
        if warn is not None:
            warn(text)

    if names["odom"] not in reader.topics:
        raise DataError(f"the log has no odometry ({names['odom']}): mip plan needs the robot's pose")
    reader.require(names["odom"], "nav_msgs/msg/Odometry")
    rate = float(rate if rate is not None else config.rate)
    if not rate > 0:
        raise DataError(f"planning rate must be positive, got {rate}")
    odom = _odometry(reader, names["odom"])
    if not odom:
        raise DataError(f"{names['odom']} has no messages")
    buffer, world = load_frames(reader, topics={"tf": names["tf"], "tf_static": names["tf_static"], "odom": names["odom"]})
    if static_map is None:
        static_map = static_map_from_log(reader, topic=names["map"])

    goals: list[tuple[float, np.ndarray]] = []
    if goal is None and names["goal"] in reader.topics:
        for m in reader.messages(topics=[names["goal"]]):
            msg = m.decode()
            goals.append((message_stamp_ns(msg, m.log_time_ns) * 1e-9,
                          np.array([msg.pose.position.x, msg.pose.position.y], dtype=float)))
    if goal is not None:
        summary.goal_source = "--goal"
        fixed_goal = np.asarray(goal, dtype=float)
    elif goals:
        summary.goal_source = names["goal"]
        fixed_goal = None
    else:
        last = odom[-1][2].pose.pose.position
        fixed_goal = np.array([last.x, last.y], dtype=float)
        summary.goal_source = "final odometry position"
        note(f"no --goal and no {names['goal']}: planning toward the robot's final logged position "
             f"({fixed_goal[0]:.2f}, {fixed_goal[1]:.2f})")
    if static_map is not None and static_map.occupied.any():
        for g in [fixed_goal] if fixed_goal is not None else [g for _, g in goals]:
            if float(static_map.distance(g[None])[0]) <= 0.0:
                raise DataError(f"goal ({g[0]:.2f}, {g[1]:.2f}) lies inside an obstacle of the static map")

    cfg = config
    if names["tracks"] in reader.topics:
        summary.pedestrian_source = names["tracks"]
        reader.require(names["tracks"], "mip_msgs/msg/TrackedPersonArray")
        if names["awareness"] not in reader.topics and cfg.idp.awareness == "given":
            note(f"the log has no {names['awareness']} (made by `mip gaze`): judging awareness from body heading")
            cfg = replace(cfg, idp=replace(cfg.idp, awareness="estimate"))
    elif names["pedestrians"] in reader.topics:
        summary.pedestrian_source = names["pedestrians"]
        note(f"the log has no {names['tracks']} (made by `mip detect` + `mip track`): using the simulator's "
             f"ground truth {names['pedestrians']}")
    else:
        summary.pedestrian_source = "none"
        note(f"the log has no pedestrians ({names['tracks']}, made by `mip detect` + `mip track`): "
             "planning toward the goal alone")

    planner = Planner(cfg, robot)
    odom_frame_ok = True
    clock = CycleClock(rate)
    counter = CycleClock(rate)
    cycles_due = sum(counter.due(t) for _, t, _ in odom)
    cycles_done = 0
    if on_cycle is not None:  # the total before the first cycle, which may take a while
        on_cycle(0, cycles_due)
    crowd_msg: tuple[float, Any] | None = None
    aware_msg: Any = None
    flow = None
    if names["flow"] in reader.topics:
        from mipcli.log.codecs.flow import prediction_from_msg

        summary.flow_source = names["flow"]
    else:
        summary.flow_source = "predicted in-process" if cfg.fdp.predict_flow and cfg.fdp.enabled else "none"
    goal_index = 0
    messages = reader.messages()
    for m in progress(messages) if progress is not None else messages:
        writer.copy(m)
        if m.topic == names["tracks"]:
            msg = m.decode()
            crowd_msg = (message_stamp_ns(msg, m.log_time_ns) * 1e-9, msg)
            continue
        if m.topic == names["awareness"]:
            aware_msg = m.decode()
            continue
        if m.topic == names["flow"]:
            flow = prediction_from_msg(m.decode())
            continue
        if m.topic == names["pedestrians"] and summary.pedestrian_source == names["pedestrians"]:
            msg = m.decode()
            crowd_msg = (message_stamp_ns(msg, m.log_time_ns) * 1e-9, msg)
            continue
        if m.topic != names["odom"]:
            continue
        msg = m.decode()
        t = message_stamp_ns(msg, m.log_time_ns) * 1e-9
        if not clock.due(t):
            continue
        cycles_done += 1
        if on_cycle is not None:
            on_cycle(cycles_done, cycles_due)
        world_pose = None
        child = str(msg.child_frame_id).lstrip("/")
        parent = str(msg.header.frame_id).lstrip("/")
        if parent != world and odom_frame_ok:
            if child and buffer.can_transform(world, child, t):
                tf = buffer.lookup(world, child, t)
                world_pose = (float(tf.translation[0]), float(tf.translation[1]), float(tf.yaw))
            else:
                odom_frame_ok = False
                note(f"no transform from {child or parent} to the world frame {world}: using odometry poses as given")
        state = _robot_state(msg, t, robot, world_pose)
        crowd = Crowd.empty()
        if crowd_msg is not None and t - crowd_msg[0] <= max_track_age:
            if summary.pedestrian_source == names["pedestrians"]:
                crowd = crowd_from_person_array(crowd_msg[1])
            else:
                crowd = crowd_from_msg(crowd_msg[1])
                if aware_msg is not None:
                    crowd = apply_awareness_msg(crowd, aware_msg)
            crowd = crowd.advanced(t - crowd_msg[0])
        if fixed_goal is not None:
            goal_xy = fixed_goal
        else:
            while goal_index + 1 < len(goals) and goals[goal_index + 1][0] <= t:
                goal_index += 1
            goal_xy = goals[goal_index][1]
        obs = Observation(time=t, robot=state, robot_model=robot, goal=goal_xy, crowd=crowd, static_map=static_map,
                          flow=flow)
        try:
            decision = planner.plan(obs)
        except DataError as exc:
            note(f"t={t:.2f}: cycle skipped: {exc.message}")
            continue
        summary.cycles += 1
        summary.fallbacks += int(decision.fallback)
        for phase, ms in decision.timings.items():
            summary.timings_ms.setdefault(phase, []).append(ms)
        if not record_timings:
            # Wall-clock timings are the only part of a cycle that differs between two runs of the
            # same input; zeroed, the output is a function of the input (the summary keeps them).
            decision = replace(decision, timings={phase: 0.0 for phase in decision.timings})
        for topic, msgtype, out in plan_codec.decision_messages(decision, time=t, frame_id=world, include_path=True,
                                                                topics={k: names[k] for k in ("path", "candidates", "markers")}):
            writer.write(topic, msgtype, out, m.log_time_ns)
    return summary


__all__ = ["run", "prepare_inputs", "PlanSummary", "TOPICS", "STAGES"]
