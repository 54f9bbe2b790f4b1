"""Writing a simulated :class:`mipcli.sim.Episode` to a log (``mip simulate``).

Topics (docs/topics.md, "Simulation"): ``/tf_static`` (map -> odom identity, base_link -> sensors),
``/map``, ``/goal_pose`` once at t = 0; per simulation step ``/tf`` (odom -> base_link), ``/odom``,
``/sim/pedestrians`` and (with the counterfactual) ``/sim/counterfactual/pedestrians``; per control
cycle ``/cmd_vel`` and, when the policy returned a trajectory, ``/mip/plan/path``; the chosen
sensors at their rates (``/lidar/points``, ``/scan``, ``/camera/camera_info`` + ``/camera/detections``);
``/sim/outcome`` at the end. Log time = header stamp = episode time (t = 0 at the robot's start).

Policies that expose ``last_decision`` get it written through the planner's codec when it provides
``mipcli.log.codecs.planning.decision_messages(decision, *, time, frame_id)`` returning
``[(topic, msgtype, message), ...]`` (the hook is looked up once per episode; absent = skipped).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from mipcli.log.codecs import sim as codec
from mipcli.log.messages import new, odometry, pose_stamped, tf_message, transform_stamped
from mipcli.log.writer import LogWriter

WORLD_FRAME = "map"
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"

TOPICS = {
    "tf": "/tf",
    "tf_static": "/tf_static",
    "map": "/map",
    "goal": "/goal_pose",
    "odom": "/odom",
    "pedestrians": "/sim/pedestrians",
    "counterfactual": "/sim/counterfactual/pedestrians",
    "outcome": "/sim/outcome",
    "cmd_vel": "/cmd_vel",
    "plan": "/mip/plan/path",
    "lidar": "/lidar/points",
    "scan": "/scan",
    "camera_info": "/camera/camera_info",
    "detections": "/camera/detections",
}


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def _quaternion(x: float, y: float, z: float, w: float) -> Any:
    return new("geometry_msgs/msg/Quaternion", x=x, y=y, z=z, w=w)


def _mount_transform(parent: str, child: str, mount: tuple[float, float, float, float], *, optical: bool) -> Any:
    mx, my, mz, myaw = mount
    tr = transform_stamped(0.0, parent, child, mx, my, myaw, z=mz)
    if optical:
        # base (x forward, y left, z up) -> optical (z forward, x right, y down), then the mount yaw.
        cy, sy = math.cos(myaw / 2), math.sin(myaw / 2)
        qy = (0.0, 0.0, sy, cy)
        qo = (-0.5, 0.5, -0.5, 0.5)
        x1, y1, z1, w1 = qy
        x2, y2, z2, w2 = qo
        q = (
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        )
        tr.transform.rotation = _quaternion(*q)
    return tr


def _decision_encoder() -> Callable[..., Any] | None:
    try:
        from mipcli.log.codecs import planning  # type: ignore[attr-defined]
    except ImportError:
        return None
    return getattr(planning, "decision_messages", None)


def write_episode(
    episode: Any,
    writer: LogWriter,
    *,
    sensors: tuple[str, ...] | None = None,
    topics: dict[str, str] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> None:
    """Write every topic of ``episode`` (sensors: ``episode.sensors`` unless given) to ``writer``."""
    names = dict(TOPICS, **(topics or {}))
    chosen = episode.sensors if sensors is None else tuple(sensors)
    sp = episode.params.sensors
    flow_names, flow_minor = episode.flow_names, episode.flow_minor
    radius = episode.robot_model.pedestrian_radius

    statics = [transform_stamped(0.0, WORLD_FRAME, ODOM_FRAME, 0.0, 0.0, 0.0)]
    if "lidar" in chosen:
        statics.append(_mount_transform(BASE_FRAME, sp.lidar.frame_id, sp.lidar.mount, optical=False))
    if "scan" in chosen:
        statics.append(_mount_transform(BASE_FRAME, sp.scan.frame_id, sp.scan.mount, optical=False))
    if "camera" in chosen:
        statics.append(_mount_transform(BASE_FRAME, sp.camera.frame_id, sp.camera.mount, optical=True))
    writer.write(names["tf_static"], "tf2_msgs/msg/TFMessage", tf_message(statics), 0)
    writer.write(
        names["map"], codec.OCCUPANCY_GRID, codec.occupancy_grid_msg(episode.scenario.static_map(), t=0.0, frame_id=WORLD_FRAME), 0
    )
    gx, gy = episode.scenario.robot_goal
    writer.write(names["goal"], "geometry_msgs/msg/PoseStamped", pose_stamped(0.0, WORLD_FRAME, gx, gy, 0.0), 0)

    encode_decision = _decision_encoder()
    frames = episode.sensor_frames(chosen)
    pending = next(frames, None)
    controls = iter(episode.controls)
    control = next(controls, None)
    n = len(episode.robot)
    for k, (state, crowd) in enumerate(zip(episode.robot, episode.crowd)):
        t = state.t
        ns = _ns(t)
        writer.write(
            names["tf"], "tf2_msgs/msg/TFMessage",
            tf_message([transform_stamped(t, ODOM_FRAME, BASE_FRAME, state.x, state.y, state.theta)]), ns,
        )
        odom = odometry(t, ODOM_FRAME, BASE_FRAME, state.x, state.y, state.theta, state.v, state.omega)
        writer.write(names["odom"], "nav_msgs/msg/Odometry", odom, ns)
        writer.write(
            names["pedestrians"], codec.PERSON_ARRAY,
            codec.person_array_msg(crowd, frame_id=WORLD_FRAME, flow_names=flow_names, flow_minor=flow_minor, radius=radius), ns,
        )
        if episode.counterfactual is not None:
            writer.write(
                names["counterfactual"], codec.PERSON_ARRAY,
                codec.person_array_msg(
                    episode.counterfactual[k], frame_id=WORLD_FRAME, flow_names=flow_names, flow_minor=flow_minor, radius=radius
                ),
                ns,
            )
        while control is not None and control.t <= t + 1e-9:
            cns = _ns(control.t)
            writer.write(names["cmd_vel"], "geometry_msgs/msg/Twist", codec.command_msg(control.command), cns)
            if control.plan is not None:
                writer.write(names["plan"], "nav_msgs/msg/Path", codec.plan_path_msg(control.plan, t=control.t, frame_id=WORLD_FRAME), cns)
            if control.decision is not None and encode_decision is not None:
                for topic, msgtype, msg in encode_decision(control.decision, time=control.t, frame_id=WORLD_FRAME):
                    writer.write(topic, msgtype, msg, cns)
            control = next(controls, None)
        while pending is not None and pending[1].t <= t + 1e-9:
            name, frame = pending
            fns = _ns(frame.t)
            if name == "lidar":
                writer.write(names["lidar"], codec.POINTCLOUD2, codec.pointcloud_msg(frame), fns)
            elif name == "scan":
                writer.write(names["scan"], codec.LASER_SCAN, codec.laser_scan_msg(frame), fns)
            else:
                writer.write(names["camera_info"], codec.CAMERA_INFO, codec.camera_info_msg(sp.camera, t=frame.t), fns)
                writer.write(names["detections"], codec.IMAGE_DETECTIONS, codec.image_detections_msg(frame), fns)
            pending = next(frames, None)
        if on_progress is not None:
            on_progress(k + 1, n)
    writer.write(names["outcome"], codec.OUTCOME, codec.outcome_msg(episode, frame_id=WORLD_FRAME), _ns(episode.outcome.time))


__all__ = ["write_episode", "TOPICS", "WORLD_FRAME", "ODOM_FRAME", "BASE_FRAME"]
