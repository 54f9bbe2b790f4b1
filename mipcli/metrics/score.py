"""Score an episode: every metric, one row, missing values with their reason.

:func:`score_episode` is the one entry point the CLI and the benchmark use; it calls the metric
functions of this package and never invents a value: a metric whose input the episode lacks is
NaN and its reason goes into the ``missing`` column; data problems (gaps, a single message,
people seen in one frame only) go into ``warnings`` and set ``partial``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from mipcli.metrics import crowd, disturbance, intrusiveness, motion, progress, safety
from mipcli.metrics.config import MetricsConfig
from mipcli.metrics.episode import Episode, PedestrianStates
from mipcli.metrics.timebase import MetricUnavailable, gaps, robot_pose_at

META_COLUMNS = ["episode", "scenario", "policy", "seed", "outcome", "outcome_source"]
PAPER_COLUMNS = [
    "complete_ratio_pct",
    "success",
    "timeout",
    "collision",
    "collisions_at_fault",
    "collisions_not_at_fault",
    "left_area",
    "freezing_count",
    "jerk_m_per_s3",
    "frontal_interactions",
    "cumulative_density_s_per_m2",
    "execution_time_s",
]
EXTRA_COLUMNS = [
    "time_to_goal_s",
    "pedestrians_met",
    "minor_flow_pedestrians_met",
    "min_distance_m",
    "min_body_gap_m",
    "path_length_m",
    "path_irregularity_rad_per_m",
]
INTRUSIVENESS_COLUMNS = [
    "idp_predicted_mean",
    "idp_predicted_max",
    "fdp_predicted_mean",
    "fdp_predicted_max",
    "idp_realised_mean",
    "idp_realised_max",
    "fdp_realised_mean",
    "fdp_realised_max",
]
DISTURBANCE_COLUMNS = [
    "deviation_mean_m",
    "deviation_max_m",
    "extra_distance_total_m",
    "time_lost_total_s",
    "disturbed_pedestrians",
]
STATUS_COLUMNS = ["partial", "missing", "warnings"]
COLUMNS = META_COLUMNS + PAPER_COLUMNS + EXTRA_COLUMNS + INTRUSIVENESS_COLUMNS + DISTURBANCE_COLUMNS + STATUS_COLUMNS
NUMERIC_COLUMNS = PAPER_COLUMNS + EXTRA_COLUMNS + INTRUSIVENESS_COLUMNS + DISTURBANCE_COLUMNS


@dataclass
class _Row:
    values: dict[str, Any] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    partial: bool = False

    def lack(self, columns: list[str], reason: str) -> None:
        for c in columns:
            self.values[c] = float("nan")
        self.missing.append(f"{', '.join(columns)}: {reason}")

    def warn(self, message: str, *, partial: bool = True) -> None:
        self.warnings.append(message)
        self.partial = self.partial or partial


@dataclass
class EpisodeScore:
    """The one-row score and the per-event tables behind it (for reports)."""

    row: pd.DataFrame
    freezing: pd.DataFrame | None = None
    frontal: pd.DataFrame | None = None
    density: pd.DataFrame | None = None
    realised: pd.DataFrame | None = None
    deviation: pd.DataFrame | None = None


def _clip_states(states: PedestrianStates | None, t_end: float) -> PedestrianStates | None:
    if states is None or not np.isfinite(t_end):
        return states
    keep_frames = states.t <= t_end + 1e-9
    if keep_frames.all():
        return states
    n = int(keep_frames.sum())
    rows = states.frame < n
    return PedestrianStates(t=states.t[:n], frame=states.frame[rows], ids=states.ids[rows], xy=states.xy[rows],
                            velocity=states.velocity[rows],
                            aware=None if states.aware is None else states.aware[rows],
                            minor_flow=None if states.minor_flow is None else states.minor_flow[rows])


def score_episode_detailed(
    *,
    episode: Episode,
    config: MetricsConfig = MetricsConfig(),
    planner_config: Any = None,
    scorer: intrusiveness.TrajectoryScorer | None = None,
    flow: Any = True,
) -> EpisodeScore:
    """Every metric of one episode, with the event tables; see :func:`score_episode`."""
    cfg = config
    out = _Row()
    out.values.update(episode=episode.name, scenario=episode.scenario, policy=episode.policy,
                      seed=np.nan if episode.seed is None else int(episode.seed))
    for note in episode.notes:
        out.warn(note)
    detail = EpisodeScore(row=pd.DataFrame())
    model = episode.robot_model
    robot = episode.robot
    peds = episode.pedestrians
    has_robot = len(robot) > 0

    # -- outcome and the episode's end ---------------------------------------------------------
    collision = None
    if has_robot:
        collision = safety.first_collision(robot=robot, model=model, pedestrians=peds,
                                           static_map=episode.static_map, max_gap=cfg.max_gap,
                                           fault_speed=cfg.collision_fault_speed)
    if has_robot or episode.outcome is not None:
        outcome = safety.classify_outcome(robot=robot, goal=episode.goal, collision=collision, logged=episode.outcome,
                                          goal_tolerance=cfg.goal_tolerance)
    else:
        outcome = safety.Outcome(status=None, t_end=float("nan"), source="derived", note="no robot odometry")
    if outcome.source == "log" and collision is not None and outcome.status != "collision":
        out.warn(f"the log's outcome is {outcome.status!r} but a {collision.kind} contact is found at "
                 f"t={collision.time:.2f} s", partial=False)
    out.values.update(outcome=outcome.status or "", outcome_source=outcome.source)
    if has_robot and np.isfinite(outcome.t_end):
        robot = robot.truncated(outcome.t_end + 1e-9)
        has_robot = len(robot) > 0
    peds = _clip_states(peds, outcome.t_end)

    time_limit = cfg.time_limit
    if episode.outcome is not None and episode.outcome.time_limit > 0:
        time_limit = episode.outcome.time_limit
    fault_cols = ["collisions_at_fault", "collisions_not_at_fault"]
    if outcome.status is None:
        if has_robot:  # without a goal only a collision can be told, and none happened
            out.values.update(collision=0.0, collisions_at_fault=0.0, collisions_not_at_fault=0.0)
            out.lack(["success", "timeout", "left_area"], outcome.note or "outcome unknown")
        else:
            out.lack(["success", "timeout", "collision", "left_area"] + fault_cols, outcome.note or "outcome unknown")
    else:
        for name, status in (("success", "goal"), ("timeout", "timeout"), ("collision", "collision"),
                             ("left_area", "left_area")):
            out.values[name] = float(outcome.status == status)
        _collision_fault(out, outcome, collision)
        if outcome.source == "derived":
            out.warn(f"outcome derived from the data ({outcome.status}"
                     + (f": {outcome.note})" if outcome.note else ")"), partial=False)

    if not has_robot:
        robot_cols = ["complete_ratio_pct", "freezing_count", "jerk_m_per_s3", "frontal_interactions",
                      "cumulative_density_s_per_m2", "execution_time_s", "time_to_goal_s", "pedestrians_met",
                      "minor_flow_pedestrians_met", "min_distance_m", "min_body_gap_m", "path_length_m",
                      "path_irregularity_rad_per_m", "idp_realised_mean", "idp_realised_max", "fdp_realised_mean", "fdp_realised_max"]
        out.lack(robot_cols, "no robot odometry in the log")
        out.warn("no robot odometry: only the outcome, the planner's predictions and the counterfactual are scored")
    else:
        _score_robot(out, detail, episode, robot, peds, outcome, time_limit, cfg, planner_config, scorer, flow)

    # -- predicted disturbance (the planner's own log) -----------------------------------------------
    if episode.plan is not None and episode.plan.t.size:
        out.values.update({k: v for k, v in intrusiveness.predicted_disturbance(plan=episode.plan).items()
                           if k in INTRUSIVENESS_COLUMNS})
        for name in ("idp", "fdp"):
            if not np.isfinite(getattr(episode.plan, name)).any():
                out.lack([f"{name}_predicted_mean", f"{name}_predicted_max"],
                         f"no planning cycle logged an {name.upper()} for its choice (braking fallback)")
    else:
        out.lack(["idp_predicted_mean", "idp_predicted_max", "fdp_predicted_mean", "fdp_predicted_max"],
                 "the log has no /mip/plan/candidates")

    # -- ground truth disturbance ------------------------------------------------------------------------
    if episode.counterfactual is None:
        out.lack(DISTURBANCE_COLUMNS, "the log has no /sim/counterfactual/pedestrians")
    elif episode.pedestrians is None:
        out.lack(DISTURBANCE_COLUMNS, "the log has no /sim/pedestrians to compare with the counterfactual")
    else:
        per = disturbance.counterfactual_deviation(actual=episode.pedestrians, counterfactual=episode.counterfactual)
        detail.deviation = per
        summary = disturbance.disturbance_summary(per_person=per, disturbed_threshold=cfg.disturbed_threshold)
        if per.empty:
            out.lack(DISTURBANCE_COLUMNS, "no pedestrian is in both runs at common times")
        else:
            out.values.update({k: summary[k] for k in DISTURBANCE_COLUMNS})
            unfinished = int(summary["counterfactual_pedestrians"] - summary["counterfactual_finished"])
            if unfinished:
                out.warn(f"{unfinished} pedestrian(s) still walking at the end of a run: left out of extra distance "
                         "and time lost", partial=False)

    row = {c: out.values.get(c, float("nan")) for c in COLUMNS if c not in STATUS_COLUMNS}
    row.update(partial=bool(out.partial), missing="; ".join(out.missing), warnings="; ".join(out.warnings))
    frame = pd.DataFrame([row], columns=COLUMNS)
    frame[NUMERIC_COLUMNS] = frame[NUMERIC_COLUMNS].astype(float)
    detail.row = frame
    return detail


def _collision_fault(out: _Row, outcome, collision) -> None:
    """``collisions_at_fault`` / ``collisions_not_at_fault`` (0/1) of an episode whose outcome is
    known: split of ``collision`` by :func:`mipcli.metrics.safety.collision_fault`."""
    if outcome.status != "collision":
        out.values.update(collisions_at_fault=0.0, collisions_not_at_fault=0.0)
    elif collision is None or (outcome.source == "log" and collision.time > outcome.t_end + 0.5):
        out.lack(["collisions_at_fault", "collisions_not_at_fault"],
                 "the outcome is a collision but no contact near its time is found in the data")
    else:
        out.values.update(collisions_at_fault=float(collision.at_fault),
                          collisions_not_at_fault=float(not collision.at_fault))


def _score_robot(out: _Row, detail: EpisodeScore, episode: Episode, robot, peds, outcome, time_limit, cfg,
                 planner_config, scorer, flow) -> None:
    model = episode.robot_model
    found = gaps(t=robot.t, max_gap=cfg.max_gap)
    if found:
        longest = max(b - a for a, b in found)
        out.warn(f"robot track has {len(found)} gap(s) longer than {cfg.max_gap:g} s (longest {longest:.2f} s): "
                 "nothing is interpolated across them")
    if len(robot) == 1:
        out.warn("robot track has a single sample")
    t_start = float(robot.t[0])
    t_end = float(outcome.t_end) if np.isfinite(outcome.t_end) else float(robot.t[-1])

    # -- times ------------------------------------------------------------------------------------
    if outcome.status is None:
        out.lack(["execution_time_s", "time_to_goal_s"], outcome.note or "outcome unknown")
    else:
        out.values["execution_time_s"] = motion.execution_time(t_start=t_start, t_end=t_end, status=outcome.status,
                                                               time_limit=time_limit)
        if outcome.status == "timeout" and time_limit <= 0:
            out.warn("timeout without a known time limit: execution time is the logged duration", partial=False)
        if outcome.status == "goal":
            out.values["time_to_goal_s"] = t_end - t_start
        else:
            out.lack(["time_to_goal_s"], "the episode did not reach the goal")

    # -- progress -------------------------------------------------------------------------------
    if episode.goal is None:
        out.lack(["complete_ratio_pct", "path_irregularity_rad_per_m"], "no goal in the log")
    else:
        start = episode.start if episode.start is not None else robot.xy[0]
        distance = None
        if episode.route is None and episode.static_map is not None:
            geo = progress.GeodesicDistance(static_map=episode.static_map, goal=episode.goal)
            if np.isfinite(geo(np.stack([start, robot.xy[-1]]))).all():
                distance = geo
            else:
                out.warn("no free path to the goal on the map: complete ratio uses the straight line", partial=False)
        out.values["complete_ratio_pct"] = progress.complete_ratio(
            start=start, end=robot.xy[-1], goal=episode.goal, route=episode.route, distance_to_goal=distance,
            reached=outcome.status == "goal")
        try:
            out.values["path_irregularity_rad_per_m"] = motion.path_irregularity(xy=robot.xy, theta=robot.theta,
                                                                                 goal=episode.goal)
        except MetricUnavailable as exc:
            out.lack(["path_irregularity_rad_per_m"], exc.reason)

    # -- motion ---------------------------------------------------------------------------------
    if len(robot) < 2:
        out.lack(["freezing_count", "path_length_m"], "a single robot sample")
    else:
        out.values["path_length_m"] = motion.path_length(xy=robot.xy)
        speed = robot.speed()
        if cfg.freezing_window > 0:
            # Slow by either reading: standing still (raw), or moving without net progress (stop-go
            # pulses, back and forth); the low-passed speed alone would shorten real stops by W.
            speed = np.minimum(np.abs(speed), motion.low_pass_speed(t=robot.t, xy=robot.xy, window=cfg.freezing_window,
                                                                    max_gap=cfg.max_gap))
        freezing = motion.freezing_events(t=robot.t, speed=speed, speed_threshold=cfg.freezing_speed,
                                          min_duration=cfg.freezing_duration, max_gap=cfg.max_gap)
        detail.freezing = freezing
        out.values["freezing_count"] = float(len(freezing))
    try:
        out.values["jerk_m_per_s3"] = motion.mean_jerk(t=robot.t, xy=robot.xy, rate=cfg.jerk_rate, max_gap=cfg.max_gap)
    except MetricUnavailable as exc:
        out.lack(["jerk_m_per_s3"], exc.reason)

    # -- people -------------------------------------------------------------------------------------
    crowd_cols = ["frontal_interactions", "cumulative_density_s_per_m2", "pedestrians_met",
                  "minor_flow_pedestrians_met", "min_distance_m", "min_body_gap_m"]
    overlap = peds is not None and robot_pose_at(robot=robot, times=peds.t, max_gap=cfg.max_gap)[2].any()
    if peds is None:
        out.lack(crowd_cols, "the log has no pedestrians (/sim/pedestrians or /mip/tracks)")
    elif not overlap:
        out.lack(crowd_cols, "no pedestrian frame falls where the robot pose is known")
        out.warn("the pedestrian frames and the robot track do not overlap in time")
    else:
        single = peds.frames_per_person() == 1
        if single.any():
            no_velocity = single & ~np.isfinite(peds.velocity[peds.person_starts()[:-1]]).all(axis=1)
            message = f"{int(single.sum())} pedestrian(s) seen in a single frame"
            if no_velocity.any():
                out.warn(message + f"; {int(no_velocity.sum())} without a velocity are left out of the frontal and "
                         "flow-direction tests")
            else:
                out.warn(message, partial=False)
        if peds.t.size == 1:
            out.warn("a single pedestrian frame")
        frontal = crowd.frontal_interactions(robot=robot, pedestrians=peds, distance=cfg.frontal_distance,
                                             cone_deg=cfg.frontal_cone_deg, heading_deg=cfg.frontal_heading_deg,
                                             min_speed=cfg.frontal_min_speed, rearm=cfg.frontal_rearm,
                                             max_gap=cfg.max_gap)
        detail.frontal = frontal
        out.values["frontal_interactions"] = float(len(frontal))
        density = crowd.density_in_front(robot=robot, pedestrians=peds, model=model, radius=cfg.density_radius,
                                         max_gap=cfg.max_gap, method=cfg.density_method,
                                         kernel_radius=cfg.density_kernel_radius)
        detail.density = density
        if peds.t.size == 1:
            out.lack(["cumulative_density_s_per_m2"], "a single pedestrian frame covers no time")
        else:
            out.values["cumulative_density_s_per_m2"] = crowd.cumulative_density(density=density)
        met = crowd.pedestrians_met(robot=robot, pedestrians=peds, distance=cfg.met_distance, max_gap=cfg.max_gap)
        out.values["pedestrians_met"] = float(met.size)
        if peds.minor_flow is not None:  # the simulator says who walks in a minor counterflow
            minor = np.intersect1d(met, np.unique(peds.ids[peds.minor_flow]))
        else:  # else by direction against the whole episode's crowd, not only the people met
            minor = crowd.minor_flow_pedestrians(pedestrians=episode.pedestrians, ids=met,
                                                 angle_deg=cfg.minor_flow_angle_deg,
                                                 min_speed=cfg.minor_flow_min_speed)
        out.values["minor_flow_pedestrians_met"] = float(minor.size)
        d_min = safety.min_pedestrian_distance(robot=robot, pedestrians=peds, max_gap=cfg.max_gap)
        if np.isfinite(d_min):
            out.values["min_distance_m"] = d_min
        else:
            out.lack(["min_distance_m"], "no pedestrian seen while the robot pose was known")
        gap = safety.footprint_gaps(robot=robot, pedestrians=peds, model=model, max_gap=cfg.max_gap)
        if np.isfinite(gap).any():
            out.values["min_body_gap_m"] = float(np.nanmin(gap))
        else:
            out.lack(["min_body_gap_m"], "no pedestrian seen while the robot pose was known")

    # -- realised IDP / FDP -------------------------------------------------------------------------------
    realised_cols = ["idp_realised_mean", "idp_realised_max", "fdp_realised_mean", "fdp_realised_max"]
    if cfg.realised_rate <= 0:
        out.lack(realised_cols, "realised scoring turned off (metrics.realised_rate = 0)")
        return
    try:
        clipped = Episode(robot=robot, pedestrians=peds, tracks=episode.tracks, goal=episode.goal,
                          static_map=episode.static_map, robot_model=model)
        realised = intrusiveness.realised_disturbance(episode=clipped, rate=cfg.realised_rate,
                                                      horizon=cfg.realised_horizon, dt=cfg.realised_dt,
                                                      history=cfg.history_duration, max_gap=cfg.max_gap,
                                                      planner_config=planner_config, scorer=scorer, flow=flow)
    except MetricUnavailable as exc:
        out.lack(realised_cols, exc.reason)
        return
    detail.realised = realised
    summary = intrusiveness.summarise_realised(realised=realised)
    out.values.update({k: summary[k] for k in realised_cols})
    if not np.isfinite(realised["fdp"].to_numpy(dtype=float)).any():
        out.lack(["fdp_realised_mean", "fdp_realised_max"], "no flow prediction (flow stage not available)")


def score_episode(
    *,
    episode: Episode,
    config: MetricsConfig = MetricsConfig(),
    planner_config: Any = None,
    scorer: intrusiveness.TrajectoryScorer | None = None,
    flow: Any = True,
) -> pd.DataFrame:
    """One row of every metric for ``episode`` (columns :data:`COLUMNS`, units in their names).

    Outcome columns ``success``, ``timeout``, ``collision``, ``left_area`` are 0/1 so that their
    mean over episodes times 100 is the paper's rate; ``collisions_at_fault`` and
    ``collisions_not_at_fault`` split ``collision`` by who moved into whom. ``missing`` lists "columns: reason" for every NaN;
    ``warnings`` lists data problems; ``partial`` is True when a problem may have changed a value.
    ``scorer`` overrides the planner's ``score_trajectory`` (default: imported from
    mipcli.planning when available); ``flow`` is the flow predictor handed to it (see
    :func:`mipcli.metrics.intrusiveness.realised_disturbance`).
    """
    return score_episode_detailed(episode=episode, config=config, planner_config=planner_config, scorer=scorer,
                                  flow=flow).row


def score_episodes(*, episodes: list[Episode], config: MetricsConfig = MetricsConfig(), **kwargs) -> pd.DataFrame:
    """:func:`score_episode` for each episode, concatenated (one row per episode, input order)."""
    frames = [score_episode(episode=e, config=config, **kwargs) for e in episodes]
    if not frames:
        return pd.DataFrame(columns=COLUMNS)
    return pd.concat(frames, ignore_index=True)


__all__ = [
    "score_episode",
    "score_episode_detailed",
    "score_episodes",
    "EpisodeScore",
    "COLUMNS",
    "META_COLUMNS",
    "PAPER_COLUMNS",
    "EXTRA_COLUMNS",
    "INTRUSIVENESS_COLUMNS",
    "DISTURBANCE_COLUMNS",
    "NUMERIC_COLUMNS",
]
