"""An episode log <-> the in-memory :class:`~mipcli.metrics.Episode` that scoring and reports read.

One streaming pass over the topics the metrics need (docs/topics.md): ``/odom`` (robot states),
``/sim/pedestrians`` (ground truth) or ``/mip/tracks`` (perceived people),
``/sim/counterfactual/pedestrians``, ``/sim/outcome``, ``/goal_pose``, ``/map``,
``/mip/plan/candidates`` and ``/mip/plan/path``. Whatever is missing or odd is written into the
episode's notes (the scores then say "partial"), never guessed. The people topics are read with
the raw-CDR readers of :mod:`mipcli.log.codecs.fast` when the log's schema allows.
:func:`write_episode_log` is the inverse (tests, benchmarks, converted trajectory data).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mipcli.errors import DataError
from mipcli.log.codecs.fast import fast_topics, is_little_endian, sim_people, tracked_people
from mipcli.log.codecs.sim import occupancy_grid_msg, outcome_from_msg
from mipcli.log.frames import message_stamp_ns, static_map_from_grid
from mipcli.log.messages import header, new, odometry, point, pose2d, pose_stamped, to_sec, vector3, yaw_from_quaternion
from mipcli.log.reader import LogReader, Message
from mipcli.metrics.episode import (
    OUTCOMES,
    Episode,
    OutcomeRecord,
    PedestrianStates,
    PlanRecord,
    robot_path_from_samples,
)
from mipcli.robot import PRESETS, UNICYCLE, RobotModel
from mipcli.timing import OrderGuard

TOPICS = {
    "odom": "/odom",
    "pedestrians": "/sim/pedestrians",
    "counterfactual": "/sim/counterfactual/pedestrians",
    "outcome": "/sim/outcome",
    "goal": "/goal_pose",
    "map": "/map",
    "tracks": "/mip/tracks",
    "candidates": "/mip/plan/candidates",
    "path": "/mip/plan/path",
}

EXPECTED_TYPES = {
    "odom": "nav_msgs/msg/Odometry",
    "pedestrians": "mip_msgs/msg/PersonArray",
    "counterfactual": "mip_msgs/msg/PersonArray",
    "outcome": "mip_msgs/msg/EpisodeOutcome",
    "goal": "geometry_msgs/msg/PoseStamped",
    "map": "nav_msgs/msg/OccupancyGrid",
    "tracks": "mip_msgs/msg/TrackedPersonArray",
    "candidates": "mip_msgs/msg/PlanCandidates",
    "path": "nav_msgs/msg/Path",
}


@dataclass
class _Frames:
    """Per-message arrays of one people topic, gathered as the log streams by."""

    times: list[float] = field(default_factory=list)
    ids: list[np.ndarray] = field(default_factory=list)
    positions: list[np.ndarray] = field(default_factory=list)
    velocities: list[np.ndarray] = field(default_factory=list)
    aware: list[np.ndarray] = field(default_factory=list)
    minor: list[np.ndarray] = field(default_factory=list)

    def add(self, t: float, people: list[Any], *, labelled: bool) -> None:
        """One message's people (Person or TrackedPerson: id, position, velocity; with
        ``labelled`` also the simulator's aware and minor_flow)."""
        n = len(people)
        self.times.append(t)
        self.ids.append(np.fromiter((p.id for p in people), dtype=np.int64, count=n))
        flat = np.fromiter((c for p in people for c in (p.position.x, p.position.y, p.velocity.x, p.velocity.y)),
                           dtype=float, count=4 * n).reshape(n, 4)
        self.positions.append(flat[:, :2])
        self.velocities.append(flat[:, 2:])
        if labelled:
            self.aware.append(np.fromiter((p.aware for p in people), dtype=bool, count=n))
            self.minor.append(np.fromiter((p.minor_flow for p in people), dtype=bool, count=n))

    def add_arrays(self, t: float, ids, positions, velocities, aware=None, minor=None) -> None:
        self.times.append(t)
        self.ids.append(ids)
        self.positions.append(positions)
        self.velocities.append(velocities)
        if aware is not None:
            self.aware.append(aware)
            self.minor.append(minor)

    def states(self, *, with_labels: bool) -> PedestrianStates | None:
        if not self.times:
            return None
        order = np.argsort(np.asarray(self.times), kind="stable")

        def pick(items):
            return [items[i] for i in order]

        return PedestrianStates.from_frames(
            times=np.asarray(self.times)[order],
            ids=pick(self.ids),
            positions=pick(self.positions),
            velocities=pick(self.velocities),
            aware=pick(self.aware) if with_labels else None,
            minor_flow=pick(self.minor) if with_labels else None,
        )


@dataclass
class EpisodeLog:
    """What a log holds for scoring and reports: the :class:`Episode`, the chosen paths per
    planning cycle (``paths``: (t, (k, 2) xy)), and the log's last log time (ns)."""

    episode: Episode
    paths: list[tuple[float, np.ndarray]] = field(default_factory=list)
    end_log_time_ns: int = 0


def _check_types(reader: LogReader, topics: dict[str, str]) -> None:
    for role, topic in topics.items():
        info = reader.topics.get(topic)
        expected = EXPECTED_TYPES.get(role)
        if info is not None and expected is not None and info.msgtype != expected:
            raise DataError(f"{reader.display}: topic {topic} has type {info.msgtype}, expected {expected}")


def read_episode(
    reader: LogReader,
    *,
    topics: dict[str, str] | None = None,
    model: RobotModel | None = None,
    name: str | None = None,
    on_message: Callable[[Message], None] | None = None,
    plan_decoder: Callable[[Any], tuple[float, float, float]] | None = None,
) -> EpisodeLog:
    """One pass over ``reader``: the episode's arrays, with problems in ``episode.notes``.

    ``topics`` remaps roles (keys of :data:`TOPICS`); ``model`` is the robot model (default: the
    preset the simulator's outcome names, else the unicycle); ``on_message`` sees every message
    of the log in order (to copy a log while scoring it; then all topics are read);
    ``plan_decoder`` turns a /mip/plan/candidates message into (t, IDP, FDP) of the chosen
    candidate (default :func:`chosen_disturbance`).
    """
    names = dict(TOPICS)
    names.update(topics or {})
    _check_types(reader, names)
    role_of = {topic: role for role, topic in names.items()}
    guard = OrderGuard()
    notes: list[str] = []
    odom: list[tuple[float, float, float, float, float]] = []
    peds, counter, tracks = _Frames(), _Frames(), _Frames()
    goals: list[tuple[float, float]] = []
    outcome_msg = None
    grid = None
    paths: list[tuple[float, np.ndarray]] = []
    plan_rows: list[tuple[float, float, float]] = []
    plan_decoder = plan_decoder or chosen_disturbance
    end_ns = 0
    wanted = None if on_message is not None else [t for t in names.values() if t in reader.topics]
    fast = fast_topics(reader, [names[r] for r in ("pedestrians", "counterfactual", "tracks")])
    for m in reader.messages(topics=wanted):
        end_ns = max(end_ns, m.log_time_ns)
        if on_message is not None:
            on_message(m)
        role = role_of.get(m.topic)
        if role is None:
            continue
        if m.topic in fast and is_little_endian(m.data):
            if role == "tracks":
                stamp, *arrays = tracked_people(m.data)
            else:
                stamp, *arrays = sim_people(m.data)
            t = (stamp if stamp > 0 else m.log_time_ns) * 1e-9
            if guard.accept(m.topic, t):
                (tracks if role == "tracks" else peds if role == "pedestrians" else counter).add_arrays(t, *arrays)
            continue
        msg = m.decode()
        t = message_stamp_ns(msg, m.log_time_ns) * 1e-9
        if role not in ("map", "outcome", "goal") and not guard.accept(m.topic, t):
            continue
        if role == "odom":
            pose, twist = msg.pose.pose, msg.twist.twist
            odom.append((t, pose.position.x, pose.position.y, yaw_from_quaternion(pose.orientation), twist.linear.x))
        elif role == "pedestrians":
            peds.add(t, msg.persons, labelled=True)
        elif role == "counterfactual":
            counter.add(t, msg.persons, labelled=True)
        elif role == "tracks":
            tracks.add(t, msg.tracks, labelled=False)
        elif role == "goal":
            goals.append((msg.pose.position.x, msg.pose.position.y))
        elif role == "outcome":
            outcome_msg = msg
        elif role == "map":
            grid = msg
        elif role == "path":
            xy = np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses], dtype=float).reshape(-1, 2)
            paths.append((t, xy))
        elif role == "candidates":
            plan_rows.append(plan_decoder(msg))
    dropped = guard.summary()
    if dropped:
        notes.append(dropped)

    robot = robot_path_from_samples(odom, notes, names["odom"])
    outcome, start, goal_from_outcome, preset = _outcome(outcome_msg)
    if model is None:
        model = PRESETS.get(preset, UNICYCLE) if preset else UNICYCLE
    goal = None
    if goals:
        goal = np.asarray(goals[-1])
        if len({(round(x, 6), round(y, 6)) for x, y in goals}) > 1:
            notes.append(f"the goal changed {len(goals) - 1} time(s) on {names['goal']}: scored against the last one")
    elif goal_from_outcome is not None:
        goal = goal_from_outcome
    ground_truth = peds.states(with_labels=True)
    perceived = tracks.states(with_labels=False)
    episode = Episode(
        robot=robot,
        pedestrians=ground_truth if ground_truth is not None else perceived,
        counterfactual=counter.states(with_labels=True),
        tracks=perceived,
        goal=goal,
        start=start,
        static_map=static_map_from_grid(grid) if grid is not None else None,
        robot_model=model,
        outcome=outcome,
        plan=PlanRecord(t=[r[0] for r in plan_rows], idp=[r[1] for r in plan_rows], fdp=[r[2] for r in plan_rows])
        if plan_rows else None,
        name=name if name is not None else reader.display,
        notes=notes,
    )
    return EpisodeLog(episode=episode, paths=paths, end_log_time_ns=end_ns)


def _outcome(msg: Any) -> tuple[OutcomeRecord | None, np.ndarray | None, np.ndarray | None, str]:
    if msg is None:
        return None, None, None, ""
    o = outcome_from_msg(msg)
    status = str(o["outcome"])
    if status not in OUTCOMES:
        raise DataError(f"/sim/outcome says {status!r}; expected one of {', '.join(OUTCOMES)}")
    record = OutcomeRecord(status=status, time=to_sec(msg.header), time_limit=float(o["time_limit"]),
                           scenario=str(o["scenario"]), policy=str(o["policy"]), seed=int(o["seed"]))
    return record, np.asarray(o["start"], dtype=float), np.asarray(o["goal"], dtype=float), str(o["robot"])


def chosen_disturbance(msg: Any) -> tuple[float, float, float]:
    """(cycle time s, IDP, FDP) of the chosen candidate of a ``PlanCandidates`` message (fields as
    in docs/topics.md, "Planning"); NaN IDP/FDP for a braking fallback (no candidate chosen)."""
    t = to_sec(msg.header)
    for c in msg.candidates:
        if c.chosen:
            return t, float(c.idp), float(c.fdp)
    return t, float("nan"), float("nan")


def read_episodes(readers: Iterable[LogReader], **kwargs) -> list[EpisodeLog]:
    """:func:`read_episode` for each reader."""
    return [read_episode(r, **kwargs) for r in readers]




# -- writing -------------------------------------------------------------------------------------------
def _person_msgs(states: PedestrianStates, rows: np.ndarray, *, tracked: bool) -> list[Any]:
    out = []
    for r in rows:
        position = point(float(states.xy[r, 0]), float(states.xy[r, 1]))
        velocity = vector3(float(states.velocity[r, 0]), float(states.velocity[r, 1]))
        if tracked:
            out.append(new("mip_msgs/msg/TrackedPerson", id=int(states.ids[r]), position=position, velocity=velocity))
        else:
            out.append(new("mip_msgs/msg/Person", id=int(states.ids[r]), position=position, velocity=velocity,
                           aware=bool(states.aware[r]) if states.aware is not None else False,
                           minor_flow=bool(states.minor_flow[r]) if states.minor_flow is not None else False,
                           kind="pedestrian", group=-1))
    return out


def _write_people(writer: Any, topic: str, states: PedestrianStates, *, tracked: bool, frame: str) -> None:
    by_frame = np.argsort(states.frame, kind="stable")
    bounds = np.searchsorted(states.frame[by_frame], np.arange(states.t.size + 1))
    for f, t in enumerate(states.t):
        rows = by_frame[bounds[f]: bounds[f + 1]]
        people = _person_msgs(states, rows, tracked=tracked)
        if tracked:
            msg = new("mip_msgs/msg/TrackedPersonArray", header=header(float(t), frame), ego_motion=True, tracks=people)
            writer.write(topic, "mip_msgs/msg/TrackedPersonArray", msg, int(round(t * 1e9)))
        else:
            msg = new("mip_msgs/msg/PersonArray", header=header(float(t), frame), persons=people)
            writer.write(topic, "mip_msgs/msg/PersonArray", msg, int(round(t * 1e9)))


def write_episode_log(
    writer: Any,
    episode: Episode,
    *,
    people_as_tracks: bool = False,
    frame: str = "map",
    topics: dict[str, str] | None = None,
) -> None:
    """Write ``episode`` as the topics :func:`read_episode` reads (the inverse, for tests,
    benchmarks and converting trajectory data): /odom, the people (ground truth, or tracks with
    ``people_as_tracks``), the counterfactual, /goal_pose, /map and /sim/outcome when present.
    Messages go in time order per topic; ``writer`` is an open :class:`mipcli.log.LogWriter`."""
    names = dict(TOPICS)
    names.update(topics or {})
    t0 = float(episode.robot.t[0]) if len(episode.robot) else 0.0
    if episode.static_map is not None:
        grid = occupancy_grid_msg(episode.static_map, t=t0, frame_id=frame)
        writer.write(names["map"], "nav_msgs/msg/OccupancyGrid", grid, int(round(t0 * 1e9)))
    if episode.goal is not None:
        goal = pose_stamped(t0, frame, float(episode.goal[0]), float(episode.goal[1]))
        writer.write(names["goal"], "geometry_msgs/msg/PoseStamped", goal, int(round(t0 * 1e9)))
    r = episode.robot
    for i in range(len(r)):
        v = float(r.v[i]) if np.isfinite(r.v[i]) else 0.0
        msg = odometry(float(r.t[i]), frame, "base_link", float(r.x[i]), float(r.y[i]), float(r.theta[i]), v=v)
        writer.write(names["odom"], "nav_msgs/msg/Odometry", msg, int(round(r.t[i] * 1e9)))
    if episode.pedestrians is not None:
        key = "tracks" if people_as_tracks else "pedestrians"
        _write_people(writer, names[key], episode.pedestrians, tracked=people_as_tracks, frame=frame)
    if episode.counterfactual is not None:
        _write_people(writer, names["counterfactual"], episode.counterfactual, tracked=False, frame=frame)
    if episode.outcome is not None:
        o = episode.outcome
        t_end = o.time if np.isfinite(o.time) else (float(r.t[-1]) if len(r) else t0)
        start = episode.start if episode.start is not None else (r.xy[0] if len(r) else np.zeros(2))
        goal = episode.goal if episode.goal is not None else np.zeros(2)
        msg = new("mip_msgs/msg/EpisodeOutcome", header=header(t_end, frame), outcome=o.status,
                  duration=float(t_end - t0), time_limit=float(o.time_limit), scenario=o.scenario, policy=o.policy,
                  seed=int(o.seed or 0), robot=episode.robot_model.name,
                  start=pose2d(float(start[0]), float(start[1])),
                  goal=new("geometry_msgs/msg/Point", x=float(goal[0]), y=float(goal[1]), z=0.0),
                  counterfactual=episode.counterfactual is not None, collision_person_id=-1)
        writer.write(names["outcome"], "mip_msgs/msg/EpisodeOutcome", msg, int(round(t_end * 1e9)))

def has_episode(reader: LogReader, *, topics: dict[str, str] | None = None) -> bool:
    """Whether the log holds an episode to draw (robot odometry or pedestrians), not only scores."""
    names = dict(TOPICS)
    names.update(topics or {})
    return any(names[r] in reader.topics for r in ("odom", "pedestrians", "tracks"))


__all__ = ["TOPICS", "EXPECTED_TYPES", "EpisodeLog", "read_episode", "read_episodes", "chosen_disturbance",
           "write_episode_log", "has_episode"]
