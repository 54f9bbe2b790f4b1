"""Every parameter of the planner in one typed config, the ``[planner]`` TOML table.

Sub-tables: ``[planner.triangulation]``, ``[planner.candidates]``, ``[planner.nid]``,
``[planner.idp]``, ``[planner.fdp]`` (with ``[planner.fdp.options]`` and ``[planner.fdp.flow]``),
``[planner.safety]``, ``[planner.consistency]``, ``[planner.mpc]``. Defaults are the paper's where
it gives one (horizon 4 s, dt 0.1 s, v_max 1.2 m/s, w_idp / w_fdp = 5, MPC 20 x 0.1 s) and
otherwise chosen here (tuned in closed loop, docs/method.md, "Closed-loop tuning"); docs/method.md
states each one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from mipcli.config import build, to_table
from mipcli.flow.config import FlowConfig
from mipcli.planning.fdp.config import FDPConfig
from mipcli.planning.triangulation import TriangulationConfig

AwarenessSource = Literal["given", "estimate", "all"]
WassersteinMode = Literal["argmax", "exact", "mean"]
IDPAggregate = Literal["max", "sum", "max_sum"]
RobotTerm = Literal["graded", "indicator"]


@dataclass(frozen=True, kw_only=True)
class CandidateConfig:
    """Motion-primitive candidates (section "Sampling-based Trajectory Generation").

    ``horizon`` s and ``dt`` s give the time grid (40 steps by default); ``max_speed`` m/s, when
    set, caps the robot model's own limit further; unset (the default) the candidates drive up to
    ``robot.max_speed`` (the paper's v_max, 1.2 m/s on the default robot), so raising the robot's
    limit raises theirs (:meth:`speed_cap`). Targets: the centroid of every triangle face whose
    centroid lies within reach plus ``face_samples`` extra points inside it, and a polar grid of
    ``free_angles`` directions x ``free_radii`` (fractions of the reach) outside the pedestrians'
    hull, points on the same circles +-``lane_offsets`` m beside the line to the goal (lanes
    beside the straight line, which the 22.5 deg grid misses in a corridor), with ``wall_lanes``
    the lanes at the walls (at each radius's distance and ``wall_lane_near`` m ahead along the
    line to the goal, on each side the last point of offsets stepped by ``wall_lane_step`` m
    across that keeps ``wall_clearance`` m beyond the robot radius from every wall: where people
    walking against the robot leave room), each also
    reached by ``wall_lane_arrival`` x horizon and held (1 = no such candidates), with
    ``creep_speeds`` (m/s; 0.15, docs/method.md, "Waiting out of the stream") the points c x
    horizon ahead on the line to the goal and in the lanes at the walls at that distance, a creep
    at c for the whole horizon (empty: none), plus the point
    toward the goal and a full stop (braking where it is). ``heading_gain`` 1/s steers the primitive
    toward its target. Candidates whose end points lie within ``dedupe_distance`` m of another are
    dropped; at most ``max_candidates`` are kept (nearest-to-goal first among the extras).
    ``route_guide``: where the straight segment to the goal passes closer than the robot radius +
    ``route_clearance`` m to a wall, targets are added at the farthest point in sight on the
    static map's shortest free path (the complete-ratio metric's grid at ``route_resolution`` m,
    walls inflated by that clearance) within reach and +-``lane_offsets`` beside it, one more
    candidate drives there at full speed, and the planner measures progress as that path's length
    to the goal
    (:class:`mipcli.planning.candidates.RouteGuide`).
    """

    horizon: float = 4.0
    dt: float = 0.1
    max_speed: float | None = None
    face_samples: int = 2
    free_angles: int = 16
    free_radii: tuple[float, ...] = (1.0, 0.6, 0.3)
    lane_offsets: tuple[float, ...] = (0.4, 0.8)
    wall_lanes: bool = True
    wall_clearance: float = 0.15
    wall_lane_step: float = 0.1
    wall_lane_arrival: float = 0.5
    wall_lane_near: float = 0.3
    creep_speeds: tuple[float, ...] = (0.15,)
    include_goal: bool = True
    include_stop: bool = True
    heading_gain: float = 2.5
    dedupe_distance: float = 0.15
    max_candidates: int = 160
    route_guide: bool = True
    route_clearance: float = 0.1
    route_resolution: float = 0.1

    def speed_cap(self, robot_max_speed: float) -> float:
        """The candidates' top speed (m/s): the robot's, or ``max_speed`` where that is lower."""
        return robot_max_speed if self.max_speed is None else min(self.max_speed, robot_max_speed)


@dataclass(frozen=True, kw_only=True)
class NIDConfig:
    """No-Interference Distribution sampling (section "No-Interference Distribution").

    Each pedestrian gets ``m`` samples: sample 0 is the constant-velocity mean, the others add a
    Gaussian-process velocity perturbation (squared-exponential kernel of ``length_scale`` s) with
    standard deviations ``speed_std`` (along the heading) and ``lateral_std`` (across), m/s, plus
    ``speed_std_per_speed`` times the walking speed along the heading. Positions integrate the
    velocities, so the spread grows with time. ``history_window`` s of track history smooth the
    velocity when the track gives none. ``max_speed`` m/s caps every sample's speed.
    """

    m: int = 64
    speed_std: float = 0.15
    speed_std_per_speed: float = 0.15
    lateral_std: float = 0.3
    length_scale: float = 2.0
    history_window: float = 1.0
    max_speed: float = 2.0
    use_track_covariance: bool = True


@dataclass(frozen=True, kw_only=True)
class IDPConfig:
    """Individual disturbance: PID, TID by iterative best response, Wasserstein (notes, IDP).

    psi_ped(a, b) = c_ped * max_t gamma^t exp(-b (|a(t) - b(t)| - th_peer)), zero when the two
    trajectories never come within ``d_cut`` m. The obstacle indicator (``c_obs``) and the robot
    term are counted once per sample. Robot term (``robot_term``): ``"graded"``,
    c_robot * max_t gamma^t exp(-(|tau(t) - r(t)| - th_robot) / sigma) with sigma = ``robot_sigma``
    m for aware pedestrians and ``unaware_range`` * ``robot_sigma`` for unaware ones, dropped
    where below ``robot_floor``; or ``"indicator"``, the paper's c_robot 1[min_t |tau - r| <
    th_robot] for aware pedestrians only. ``unaware_notice``: ``"none"`` keeps a pedestrian's
    awareness of now over the whole horizon; ``"view"`` lets an unaware one take the aware range
    from the step at which the candidate brings the robot into their view (``awareness_range``,
    ``awareness_half_fov_deg`` of their walking direction on the constant-velocity path) on.
    ``awareness_memory`` s: someone judged aware at a plan cycle that recent still counts as aware
    in the robot term (a planner's memory over its cycles; 0: the awareness of now; the safety
    checks always use the awareness of now).
    th_robot is the robot model's collision distance plus ``robot_margin`` m. c_robot and robot_sigma are fitted on the simulator's reactions
    (docs/method.md, "Individual Disturbance"). IBR: each round re-derives every pedestrian's
    weights from its NID prior as the best response to the others' current weights, with
    ``damping`` (1 = none); a group stops when the largest total-variation change of a member's
    weights in a round is below ``tolerance``, when its J_c at the start is <= ``epsilon`` per
    linked pedestrian pair, or after ``max_rounds`` rounds. ``tid_solver``: ``"active"`` starts each
    candidate's TID from the PID and re-solves only the pedestrians whose weights the robot moves
    (an active set grown from the robot-touched ones until the change a neighbour would see is
    below ``active_tolerance`` in total variation; at or below ``tolerance`` it is the same fixed
    point up to the tolerance; the default, 1e-5, keeps the small disturbances further out that
    the validity benchmark's ranking needs, docs/method.md; a candidate whose set grows past
    ``active_fraction`` of its group is solved for the whole group from the PID by matrix products
    instead; 1 = never, the default: 0.5 was slower at 30 and 60 people); ``"full"``
    re-solves every member of a touched group from the NID. ``wasserstein`` is ``"argmax"`` (the
    paper's deterministic form), ``"exact"`` (discrete W1 by optimal transport) or ``"mean"``
    (mean over the horizon of the distance between the TID's and the PID's expected positions:
    W1's lower bound, by Jensen's inequality). ``aggregate``: a candidate's IDP is ``"max"`` over
    pedestrians of W_i (the paper's), their ``"sum"`` (the total disturbance) or ``"max_sum"``, the
    max plus ``sum_weight`` times the sum (the worst-off person first, the others' total next); with
    ``max_sum`` and ``exact_sum`` false the people whose W1 bound is below the running max count in
    the sum at their lower bound (the max's cost, exact max), with ``exact_sum`` every touched
    person's W1 is solved (about 9 times the Wasserstein cost at 30 people).
    ``awareness``:
    ``"given"`` uses the observation's flags, ``"estimate"`` the body-heading / gaze test of
    section "Cognition of Robotic Presence" (``awareness_*`` parameters), ``"all"`` treats everyone
    as aware. ``precision`` is the float type of the IBR products (float32 halves their cost; the
    weights it gives differ from float64 by about 1e-5 relative). ``use_numba`` compiles the
    pairwise kernel.
    """

    c_ped: float = 1.0
    b: float = 5.0
    th_peer: float = 0.6
    gamma: float = 0.95
    c_obs: float = 10.0
    robot_term: RobotTerm = "graded"
    c_robot: float = 30.0
    robot_sigma: float = 0.1
    unaware_range: float = 0.05
    unaware_notice: Literal["none", "view"] = "none"
    awareness_memory: float = 0.0
    robot_floor: float = 0.01
    robot_margin: float = 0.0
    d_cut: float = 3.0
    epsilon: float = 1e-3
    tolerance: float = 1e-3
    damping: float = 1.0
    max_rounds: int = 20
    tid_solver: Literal["active", "full"] = "active"
    active_tolerance: float = 1e-5
    active_fraction: float = 1.0
    wasserstein: WassersteinMode = "exact"
    aggregate: IDPAggregate = "max"
    sum_weight: float = 0.5
    exact_sum: bool = False
    tie_tolerance: float = 1e-9
    awareness: AwarenessSource = "given"
    awareness_range: float = 10.0
    awareness_half_fov_deg: float = 45.0
    awareness_gaze_half_angle_deg: float = 60.0
    use_numba: bool = True
    precision: Literal["float64", "float32"] = "float32"

    def __post_init__(self) -> None:
        if not 0.0 < self.damping <= 1.0:
            raise ValueError(f"damping must be in (0, 1], got {self.damping}")
        if self.awareness_memory < 0.0:
            raise ValueError(f"awareness_memory must be >= 0, got {self.awareness_memory}")
        for name in ("robot_sigma", "unaware_range", "robot_floor"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.max_rounds < 1:
            raise ValueError(f"max_rounds must be at least 1, got {self.max_rounds}")
        if not self.sum_weight >= 0.0:
            raise ValueError(f"sum_weight must be >= 0, got {self.sum_weight}")


@dataclass(frozen=True, kw_only=True)
class FDPSettings:
    """How the planner gets the flow disturbance. ``enabled``; ``options`` is the
    :class:`mipcli.planning.fdp.FDPConfig` table (``[planner.fdp.options]``, every field typed and
    printed by ``--show-config``); when the observation carries no flow map and ``predict_flow`` is
    set, the planner predicts one from the crowd itself (:func:`mipcli.flow.predict_flow` with the
    ``[planner.fdp.flow]`` table, a :class:`mipcli.flow.FlowConfig`) at most every ``flow_period``
    s and reuses it in between (the flow map's 1 Hz)."""

    enabled: bool = True
    predict_flow: bool = True
    flow_period: float = 1.0
    flow: FlowConfig = field(default_factory=FlowConfig)
    options: FDPConfig = field(default_factory=FDPConfig)


@dataclass(frozen=True, kw_only=True)
class SafetyConfig:
    """Passive safety and collision checks (section "Passive Safety Guarantee", "Collision Checking").

    The first ``safe_fraction`` of the horizon is the safe zone. From its end the robot brakes at
    its full deceleration along ``braking_branches`` steering/yaw-rate settings spread over the
    limits; a candidate is passively safe when at least one branch stops it clear of the walls and
    of every NID sample (``mode = "samples"``), of the constant-velocity means only (``"mean"``)
    or of every disc a pedestrian could reach at ``reach_speed`` m/s (``mode = "reachable"``);
    a contact counts while the robot moves, faster than ``aware_creep_speed`` m/s for pedestrians
    estimated aware of it (0: at rest for them) when the contact is at least ``aware_creep_after``
    s ahead (sooner, at rest: they have no time to step aside), and for everyone else faster than
    ``unaware_creep_speed`` m/s (0.2) when the contact is at least ``unaware_creep_after`` s (1)
    ahead: a creep the robot brakes from in a tenth of that time, so it is at rest when the
    contact comes (:func:`mipcli.planning.safety.creep_limits`; 0 = at rest for the unaware, the
    former rule). ``static_margin`` m beyond the robot radius is the
    clearance to walls over the whole horizon (pre-filter); ``post_check`` collision-checks the
    scored candidates over ``post_check_horizon`` s against the pedestrians' robot-absent paths
    (``post_check_reference = "absent"``: the PID's expected paths, with the same creep rule) or,
    the former check, their TID argmax trajectories (``"tid"``, PID argmax for the unaware; a TID
    path has already stepped out of the candidate's way, docs/method.md); with
    ``post_check_closing`` a contact counts only while the robot moves and closes in, as in the
    passive-safety test (without it a stop failed the post-check whenever someone walked past the
    standing robot, and the cycle fell back to braking: docs/method.md, "Closed-loop tuning").
    ``prefer_no_contact``: the winner is taken among the survivors that come within the
    collision distance of no TID argmax trajectory and no constant-velocity mean at all (the robot
    standing or not) within ``contact_horizon`` s when there are any, so the robot steps out of
    the way of someone walking at it rather than waiting (the means: a person estimated aware may
    be distracted); only candidates that end at most ``no_contact_retreat`` m behind the
    robot's position along the direction to the goal take part (a step aside, not a run) (against a flow, the only paths that touch nobody run
    away with it: docs/method.md, "Progress against a flow: diagnosis"). The horizon is 1 s: at
    2 s the preference took a slower candidate over the fastest survivor in most of the upstream
    cycles where the choice fell short of it; the price is that a walker heading at a standing
    robot is seen only 1 s before the contact, too late to step out of the way of a fast one
    (docs/benchmark.md, "The no-contact preference's horizon").
    Waiting exposure (:func:`mipcli.planning.safety.oncoming_exposure`, weighted by
    ``PlannerConfig.w_exposure``): the people walking against the robot's direction of travel
    faster than ``exposure_min_speed`` m/s whose constant-velocity paths pass a candidate's end
    point within ``exposure_window`` s, each counted 1 within the collision distance and falling
    to 0 at ``exposure_band`` m beyond it (where a robot that must wait would be walked into).
    Keeping to the wall against a stream (weighted by ``PlannerConfig.w_stream_wall``): when at
    least ``stream_min_people`` people within ``stream_radius`` m ahead walk against the robot's
    direction faster than ``exposure_min_speed`` m/s (:func:`mipcli.planning.safety.oncoming_stream`),
    a candidate costs its mean distance beyond the lane at the wall on one side (the wall lanes'
    distance, robot radius + ``candidates.wall_clearance``), saturated at ``stream_wall_reach`` m
    from the wall (:func:`mipcli.planning.safety.wall_offset`). The side is the nearest wall's
    when the stream is first seen within ``stream_wall_reach`` of a wall, kept until no stream has
    been seen for ``stream_memory`` s.
    ``creep_evidence`` says who counts as aware for those creep rules: ``"heading"`` (default:
    the planner's awareness flags, the body-heading test) or ``"reaction"``: only those flagged
    aware who have also been seen raising their minimal predicted distance to the robot by
    ``reaction_rise`` m (the mean over the newer half of the last ``reaction_window`` s against
    the older half's), for ``reaction_memory`` s after
    (:class:`mipcli.planning.reaction.ReactionMemory`; standing people keep their flag), so a
    walker who faces the robot but keeps a straight course at it meets it at rest.
    The safe zone is 1 s (``safe_fraction`` 0.25 of the 4 s horizon, not the notes' first half) and
    the post-check covers the same second (``post_check_horizon``): beyond it the braking branches
    answer for the candidate and the plan is remade every 0.1 s. Over the whole horizon, the
    post-check asked the robot never to meet an unreacting walker's path while moving in 4 s,
    which against a stream left no survivor faster than the creep (docs/method.md, "The
    post-check's horizon was the cap").
    The default is ``"mean"``, not the notes' ``"samples"``: with every sample, a robot among
    walkers 1 m away in a 3 m corridor has no passively safe candidate at all and never moves
    (docs/method.md, "Passive safety").
    """

    passive: bool = True
    mode: Literal["samples", "mean", "reachable"] = "mean"
    safe_fraction: float = 0.25
    braking_branches: int = 5
    reach_speed: float = 1.5
    aware_creep_speed: float = 0.4
    aware_creep_after: float = 0.5
    unaware_creep_speed: float = 0.2
    unaware_creep_after: float = 1.0
    creep_evidence: Literal["heading", "reaction"] = "heading"
    reaction_window: float = 2.0
    reaction_rise: float = 0.3
    reaction_memory: float = 3.0
    static_margin: float = 0.05
    post_check: bool = True
    post_check_horizon: float = 1.0
    post_check_reference: Literal["absent", "tid"] = "absent"
    post_check_closing: bool = True
    prefer_no_contact: bool = True
    contact_horizon: float = 1.0
    no_contact_retreat: float = 0.75
    exposure_band: float = 0.5
    exposure_window: float = 6.0
    exposure_min_speed: float = 0.3
    stream_radius: float = 6.0
    stream_min_people: int = 3
    stream_wall_reach: float = 2.0
    stream_memory: float = 3.0


@dataclass(frozen=True, kw_only=True)
class ConsistencyConfig:
    """Temporal consistency (section "Temporal Trajectory Consistency Mechanism", notes' rule).

    The kept previous choice's cost is multiplied by (1 - beta * lambda^count); once
    lambda^count < ``threshold`` it is no longer a candidate; switching resets count. A choice
    that moves less than ``min_speed`` m/s x horizon (standing, or braking to a stand) is not kept.
    """

    enabled: bool = True
    beta: float = 0.3
    decay: float = 0.8
    threshold: float = 0.2
    min_speed: float = 0.05


@dataclass(frozen=True, kw_only=True)
class MPCConfig:
    """MPC trajectory tracker: ``steps`` x ``dt`` s horizon, weights on position (1/m^2), heading
    (1/rad^2), speed ((s/m)^2), control effort and control change; ``iterations`` of damped
    Gauss-Newton, ``damping`` its initial Levenberg-Marquardt factor."""

    steps: int = 20
    dt: float = 0.1
    w_position: float = 10.0
    w_heading: float = 1.0
    w_speed: float = 0.5
    w_effort: float = 0.01
    w_rate: float = 0.5
    w_terminal: float = 2.0
    iterations: int = 8
    damping: float = 1e-3


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    """The planner: selection weights and the stages' sub-tables.

    cost_k = w_idp * IDP_k + w_fdp * FDP_k + w_progress * lost_progress_k + w_smooth * effort_k,
    every term non-negative (so the consistency discount is a true discount); a retreat (the
    distance by which the end lies farther from the goal than the robot now) counts ``1 + retreat_factor`` times in
    lost_progress (:func:`mipcli.planning.planner.lost_progress`). With ``w_exposure`` > 0 the
    cost adds w_exposure * exposure_k, the soft count of oncoming people whose unreacting paths
    sweep candidate k's end point (:func:`mipcli.planning.safety.oncoming_exposure`, the
    ``exposure_*`` fields of ``[planner.safety]``): where the robot has to wait, it waits out of
    the stream (docs/method.md, "Progress against a flow: diagnosis"). With ``w_stream_wall`` > 0
    and an oncoming stream ahead, it adds w_stream_wall * wall_offset_k (m), the candidate's mean
    distance beyond the lane at the wall (``stream_*`` fields of ``[planner.safety]``): against a
    stream the robot keeps to a wall, where people pass it on one side. ``rate`` Hz is the
    planning rate of ``mip plan``; ``seed`` seeds the NID sampling.
    """

    w_idp: float = 5.0
    w_fdp: float = 1.0
    w_progress: float = 2.0
    w_smooth: float = 0.05
    retreat_factor: float = 2.0
    w_exposure: float = 0.0
    w_stream_wall: float = 0.0
    goal_tolerance: float = 0.3
    rate: float = 10.0
    seed: int = 0
    blas_threads: int = 1
    triangulation: TriangulationConfig = field(default_factory=TriangulationConfig)
    candidates: CandidateConfig = field(default_factory=CandidateConfig)
    nid: NIDConfig = field(default_factory=NIDConfig)
    idp: IDPConfig = field(default_factory=IDPConfig)
    fdp: FDPSettings = field(default_factory=FDPSettings)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    consistency: ConsistencyConfig = field(default_factory=ConsistencyConfig)
    mpc: MPCConfig = field(default_factory=MPCConfig)

    def __post_init__(self) -> None:
        if self.retreat_factor < 0.0:
            raise ValueError(f"retreat_factor must not be negative, got {self.retreat_factor}")
        if self.w_exposure < 0.0:
            raise ValueError(f"w_exposure must not be negative, got {self.w_exposure}")
        if self.w_stream_wall < 0.0:
            raise ValueError(f"w_stream_wall must not be negative, got {self.w_stream_wall}")

    @property
    def steps(self) -> int:
        """Number of time steps in the horizon (40 by default)."""
        return int(round(self.candidates.horizon / self.candidates.dt))


def planner_config(table: dict[str, Any] | None = None) -> PlannerConfig:
    """The planner config from the ``[planner]`` table (None = defaults); raises ConfigError."""
    return build(PlannerConfig, table, where="planner")


def planner_config_table(config: PlannerConfig) -> dict[str, Any]:
    """The config as a TOML-ready table (``--show-config``, provenance)."""
    return to_table(config)


__all__ = [
    "PlannerConfig",
    "CandidateConfig",
    "NIDConfig",
    "IDPConfig",
    "FDPSettings",
    "SafetyConfig",
    "ConsistencyConfig",
    "MPCConfig",
    "planner_config",
    "planner_config_table",
]
