"""The planner on small deterministic scenes: the issue's correctness tests and bad inputs."""

from dataclasses import replace

import numpy as np
import pytest

from mipcli.errors import DataError
from mipcli.geometry import StaticMap
from mipcli.planning.config import PlannerConfig, planner_config
from mipcli.planning.planner import Planner, score_trajectory
from mipcli.robot import HUNTER_SE, UNICYCLE
from mipcli.types import Crowd, Observation, RobotState, Trajectory

NO_FDP = planner_config({"w_fdp": 0.0, "fdp": {"enabled": False}})


def _obs(crowd=None, *, x=0.0, y=0.0, theta=0.0, v=0.6, goal=(14.0, 0.0), static_map=None, flow=None,
         robot=UNICYCLE, t=0.0):
    return Observation(time=t, robot=RobotState(t=t, x=x, y=y, theta=theta, v=v), robot_model=robot,
                       goal=np.asarray(goal, float), crowd=crowd if crowd is not None else Crowd.empty(),
                       static_map=static_map, flow=flow)


def _crowd(pos, vel, aware=None):
    pos = np.asarray(pos, float).reshape(-1, 2)
    return Crowd(ids=np.arange(len(pos)), positions=pos, velocities=np.asarray(vel, float).reshape(-1, 2), aware=aware)


def _straight(obs, speed=0.6, horizon=4.0):
    t = obs.time + np.arange(0.0, horizon + 1e-9, 0.1)
    xy = np.stack([obs.robot.x + speed * (t - obs.time), np.full(t.size, obs.robot.y)], 1)
    return Trajectory(t=t, xy=xy, theta=np.zeros(t.size), v=np.full(t.size, speed))


@pytest.mark.parametrize("form", ["exact", "argmax"])
def test_head_on_pedestrian_is_passed_on_one_side(form):
    # With the post-check against the TID argmax (an aware walker's path once they have stepped
    # aside), exact W1 chose a path 0.39 m from the walker's unreacting path (docs/method.md).
    crowd = _crowd([[8.5, 0.0]], [[-1.0, 0.0]], aware=[True])
    obs = _obs(crowd, v=1.0)
    cfg = replace(NO_FDP, idp=replace(NO_FDP.idp, wasserstein=form))
    decision = Planner(cfg, UNICYCLE).plan(obs)
    assert not decision.fallback
    chosen = decision.trajectory
    ped = np.array([8.5, 0.0]) + np.outer(chosen.t - obs.time, [-1.0, 0.0])
    gap = np.linalg.norm(chosen.xy - ped, axis=1)
    k = int(np.argmin(gap))
    assert gap[k] > UNICYCLE.collision_distance
    assert abs(chosen.xy[k, 1]) > 0.3  # beside them, not through
    assert chosen.xy[-1, 0] > 2.0  # and it made progress
    idp_straight, _ = score_trajectory(obs, _straight(obs, speed=1.2), cfg)
    idp_chosen, _ = score_trajectory(obs, chosen, cfg)
    assert idp_straight > idp_chosen + 0.05
    row = decision.candidates.iloc[decision.chosen]
    assert row.idp == pytest.approx(idp_chosen, abs=1e-9)


def test_coflow_lane_is_chosen_over_counterflow():
    from mipcli.planning.fdp.analytic import LaneFlow, SumFlow

    walls = [np.array([[-3, 3.5], [25, 3.5], [25, 4.5], [-3, 4.5]]),
             np.array([[-3, -3.5], [25, -3.5], [25, -4.5], [-3, -4.5]]),
             np.array([[3, -0.3], [18, -0.3], [18, 0.3], [3, 0.3]])]
    smap = StaticMap.from_polygons(walls, bounds=(-4, -5, 26, 5), resolution=0.1)
    results = {}
    for sign in (1.0, -1.0):  # mirror the scene: the choice must follow the flow, not a side
        flow = SumFlow(parts=(LaneFlow(point=(0, 1.9 * sign), direction=(1, 0), width=0.8, speed=1.0),
                              LaneFlow(point=(0, -1.9 * sign), direction=(-1, 0), width=0.8, speed=1.0)))
        obs = _obs(goal=(22.0, 0.0), static_map=smap, flow=flow, v=0.5)
        d = Planner(PlannerConfig(), UNICYCLE).plan(obs)
        assert not d.fallback
        results[sign] = d.trajectory.xy[-1, 1]
        table = d.candidates[d.candidates.dropped == ""]
        upper = table[table.end_y * sign > 1.0]
        lower = table[table.end_y * sign < -1.0]
        assert upper.fdp.min() < lower.fdp.min()
    assert results[1.0] > 1.0 and results[-1.0] < -1.0


def _crosses_x(paths, x):
    return (paths[:, :, 0] > x).any(axis=1)


def test_gap_too_narrow_for_passive_safety_has_no_surviving_candidate():
    walls = [np.array([[1.9, 0.85], [2.1, 0.85], [2.1, 10], [1.9, 10]]),
             np.array([[1.9, -0.85], [2.1, -0.85], [2.1, -10], [1.9, -10]])]
    smap = StaticMap.from_polygons(walls, bounds=(-4, -11, 12, 11), resolution=0.05)
    obs_open = _obs(static_map=smap, goal=(8.0, 0.0), v=1.0)
    d_open = Planner(NO_FDP, UNICYCLE).plan(obs_open)
    ok = (d_open.candidates.dropped == "").to_numpy()
    assert _crosses_x(d_open.candidate_xy[ok], 2.2).any()  # the opening is passable when empty
    # Two people stand in the opening, 1.2 m apart (0.7 m between them, the robot is 0.78 m wide),
    # looking away (unaware: they will not make room). With a 2 s safe zone and the post-check over
    # the whole horizon, paths that reach them within the safe zone fail passive safety and slower
    # ones, reaching them later, fail the post-check.
    crowd = _crowd([[2.0, 0.6], [2.0, -0.6]], [[0.0, 0.0], [0.0, 0.0]], aware=[False, False])
    whole = replace(NO_FDP, safety=replace(NO_FDP.safety, safe_fraction=0.5, post_check_horizon=4.0))
    d = Planner(whole, UNICYCLE).plan(_obs(crowd, static_map=smap, goal=(8.0, 0.0), v=1.0))
    ok = (d.candidates.dropped == "").to_numpy()
    assert ok.any()
    assert not _crosses_x(d.candidate_xy[ok], 2.0).any()
    through = _crosses_x(d.candidate_xy, 2.2) & d.candidates.static_ok.to_numpy()
    assert through.any() and (d.candidates.dropped[through] == "passive_safety").any()
    assert d.candidates.dropped[through].isin(["passive_safety", "post_check"]).all()
    for mode in ("samples", "reachable"):  # the stricter modes drop them all before IDP
        strict = replace(whole, safety=replace(whole.safety, mode=mode))
        d = Planner(strict, UNICYCLE).plan(_obs(crowd, static_map=smap, goal=(8.0, 0.0), v=1.0))
        through = _crosses_x(d.candidate_xy, 2.2) & d.candidates.static_ok.to_numpy()
        assert (d.candidates.dropped[through] == "passive_safety").all()


def test_replanning_robot_stops_before_a_gap_too_narrow_and_never_enters_it():
    # The default checks cover the first second and the braking after it, so a path through the
    # gap above may survive one cycle; under replanning (the chosen plan followed for 0.1 s, then
    # planned again) the robot must still never come within the collision distance of the two
    # people while moving, and never enter the opening.
    walls = [np.array([[1.9, 0.85], [2.1, 0.85], [2.1, 10], [1.9, 10]]),
             np.array([[1.9, -0.85], [2.1, -0.85], [2.1, -10], [1.9, -10]])]
    smap = StaticMap.from_polygons(walls, bounds=(-4, -11, 12, 11), resolution=0.05)
    people = np.array([[2.0, 0.6], [2.0, -0.6]])
    crowd = _crowd(people, [[0.0, 0.0], [0.0, 0.0]], aware=[False, False])
    planner = Planner(NO_FDP, UNICYCLE)
    state = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=1.0)
    closest, furthest = np.inf, -np.inf
    for _ in range(60):
        d = planner.plan(Observation(time=state.t, robot=state, robot_model=UNICYCLE, goal=np.array([8.0, 0.0]),
                                     crowd=crowd, static_map=smap))
        traj = d.trajectory
        state = RobotState(t=float(traj.t[1]), x=float(traj.xy[1, 0]), y=float(traj.xy[1, 1]),
                           theta=float(traj.theta[1]), v=float(traj.v[1]))
        gap = float(np.linalg.norm(people - [state.x, state.y], axis=1).min())
        furthest = max(furthest, state.x)
        if abs(state.v) > 1e-3:
            closest = min(closest, gap)
    assert closest > UNICYCLE.collision_distance  # never moving inside the collision distance
    assert furthest < 1.9 - UNICYCLE.radius  # its centre stays in front of the wall line


def test_static_prefilter_drops_candidates_into_walls():
    wall = [np.array([[1.5, -10], [2.0, -10], [2.0, 10], [1.5, 10]])]
    smap = StaticMap.from_polygons(wall, bounds=(-4, -11, 8, 11), resolution=0.05)
    d = Planner(NO_FDP, UNICYCLE).plan(_obs(static_map=smap, goal=(6.0, 0.0)))
    ok = (d.candidates.dropped == "").to_numpy()
    assert ok.any()
    assert (smap.distance(d.candidate_xy[ok]) > UNICYCLE.radius).all()
    assert (d.candidates.dropped == "static").any()


def test_temporal_consistency_keeps_then_expires():
    cfg = replace(NO_FDP, consistency=replace(NO_FDP.consistency, beta=0.3, decay=0.5, threshold=0.2))
    planner = Planner(cfg, UNICYCLE)
    kinds = []
    state = dict(x=0.0, y=0.0, v=0.6)
    for cycle in range(6):
        t = 0.1 * cycle
        obs = _obs(goal=(30.0, 0.0), t=t, **state)
        d = planner.plan(obs)
        kinds.append(d.candidates.kind.iloc[d.chosen])
        has_prev = (d.candidates.kind == "previous").any()
        # kept on cycles 1..3 (0.5^3 = 0.125 < 0.2 expires it at count 3); cycle 4 chooses anew,
        # and that choice is the kept candidate of cycle 5
        assert has_prev == (cycle in (1, 2, 3, 5)), (cycle, kinds)
        state = dict(x=float(np.interp(t + 0.1, d.trajectory.t, d.trajectory.xy[:, 0])), y=0.0, v=0.6)
    assert kinds[1:4] == ["previous"] * 3
    assert kinds[4] != "previous" and kinds[5] == "previous"


def test_consistency_rule_on_costs():
    from mipcli.planning.config import ConsistencyConfig
    from mipcli.planning.consistency import (ConsistencyState, discount_factor, effective_costs,
                                             kept_is_candidate, update_state)

    cfg = ConsistencyConfig(beta=0.2, decay=0.5, threshold=0.2)
    kept_cost, count = 10.0, 1
    discounted = kept_cost * discount_factor(count, cfg)  # 10 * (1 - 0.2 * 0.5) = 9
    assert discounted == pytest.approx(9.0)
    costs = np.array([kept_cost, 9.5])  # new one above the discounted cost: loses
    assert int(np.argmin(effective_costs(costs, 0, count, cfg))) == 0
    costs = np.array([kept_cost, 8.5])  # below it: wins
    assert int(np.argmin(effective_costs(costs, 0, count, cfg))) == 1
    traj = Trajectory(t=np.zeros(1), xy=np.zeros((1, 2)), theta=np.zeros(1), v=np.zeros(1))
    st = ConsistencyState(kept=traj, count=2)
    assert kept_is_candidate(st, cfg)  # 0.25 >= 0.2
    st = update_state(st, chose_kept=True, chosen=traj)
    assert st.count == 3 and not kept_is_candidate(st, cfg)  # 0.125 < 0.2
    st = update_state(st, chose_kept=False, chosen=traj)
    assert st.count == 0 and kept_is_candidate(st, cfg)


def test_deterministic_with_seed():
    rng = np.random.default_rng(3)
    crowd = _crowd(rng.uniform([2, -3], [9, 3], (8, 2)), rng.normal(0, 0.6, (8, 2)))
    obs = _obs(crowd)
    a = Planner(NO_FDP, UNICYCLE).plan(obs).candidates
    b = Planner(NO_FDP, UNICYCLE).plan(obs).candidates
    c = Planner(replace(NO_FDP, seed=5), UNICYCLE).plan(obs).candidates
    cols = ["end_x", "end_y", "idp", "cost", "dropped"]
    assert a[cols].equals(b[cols])
    assert not a[["idp", "dropped"]].equals(c[["idp", "dropped"]])


def test_no_pedestrians_plans_toward_goal():
    d = Planner(NO_FDP, UNICYCLE).plan(_obs(goal=(3.0, 4.0), v=0.0))
    assert "no pedestrians" in " ".join(d.notes)
    end = d.trajectory.xy[-1]
    assert np.linalg.norm(end - [3.0, 4.0]) < 1.5
    assert (d.candidates.idp.dropna() == 0).all()


def test_pedestrian_on_the_robot_brakes_with_a_note():
    crowd = _crowd([[0.1, 0.0]], [[0.0, 0.0]])
    d = Planner(NO_FDP, UNICYCLE).plan(_obs(crowd, v=0.8))
    assert d.fallback and d.chosen == -1
    assert any("braking" in n for n in d.notes)
    assert d.trajectory.v[-1] == 0.0 and np.all(np.diff(d.trajectory.v) <= 1e-12)


def test_bad_inputs():
    with pytest.raises(DataError, match="robot state"):
        Planner(NO_FDP, UNICYCLE).plan(_obs(x=np.nan))
    with pytest.raises(DataError, match="goal"):
        Planner(NO_FDP, UNICYCLE).plan(_obs(goal=(np.nan, 0.0)))
    crowd = _crowd([[5.0, 0.0], [np.nan, 1.0]], [[0, 0], [0, 0]])
    d = Planner(NO_FDP, UNICYCLE).plan(_obs(crowd))
    assert any("non-finite" in n for n in d.notes)
    box = [np.array([[4, -1], [6, -1], [6, 1], [4, 1]])]
    d = Planner(NO_FDP, UNICYCLE).plan(_obs(goal=(5.0, 0.0), static_map=StaticMap.from_polygons(box)))
    assert any("inside an obstacle" in n for n in d.notes)


def test_goal_reached_stops():
    d = Planner(NO_FDP, UNICYCLE).plan(_obs(goal=(0.1, 0.0), v=0.3))
    assert d.reached_goal and d.trajectory.v[-1] == 0.0


def test_ackermann_candidates_respect_steering_limit():
    d = Planner(NO_FDP, HUNTER_SE).plan(_obs(robot=HUNTER_SE, goal=(0.0, 10.0), v=0.5))
    xy = d.candidate_xy
    heading = np.unwrap(np.arctan2(np.diff(xy[..., 1], axis=1), np.diff(xy[..., 0], axis=1)), axis=1)
    step = np.linalg.norm(np.diff(xy, axis=1), axis=-1)
    moving = step[:, 1:] > 0.02
    curvature = np.abs(np.diff(heading, axis=1)) / np.maximum(step[:, 1:], 1e-9)
    assert (curvature[moving] <= 1.0 / HUNTER_SE.min_turning_radius * 1.05 + 0.05).all()
    assert len(d.candidates) >= 20


def test_policies_plan_and_expose_decision():
    from mipcli.policies import make_policy

    obs = _obs(_crowd([[6.0, 0.5]], [[-0.8, 0.0]]))
    for name in ("mip", "mip-idp-only", "mip-fdp-only", "mip-no-safety", "mip-no-consistency",
                 "mip-no-awareness", "mip-true-awareness"):
        policy = make_policy(name, {"planner": {"nid": {"m": 8}}})
        policy.reset(robot=UNICYCLE, seed=1)
        traj = policy.act(obs)
        assert isinstance(traj, Trajectory) and len(traj) == 41
        assert policy.last_decision is not None and policy.last_decision.trajectory is traj
    assert make_policy("mip-fdp-only").config.w_idp == 0.0
    assert make_policy("mip-no-awareness").config.idp.awareness == "all"


def test_planner_predicts_the_flow_itself_when_none_is_given():
    rng = np.random.default_rng(0)
    crowd = _crowd(rng.uniform([3, -2], [10, 2], (12, 2)), np.tile([[-1.0, 0.0]], (12, 1)))
    planner = Planner(PlannerConfig(), UNICYCLE)
    d = planner.plan(_obs(crowd, goal=(14.0, 0.0), v=0.8))
    assert planner._flow is not None and planner._flow[0] == 0.0
    assert (d.candidates.fdp.dropna() > 0).any()  # a counterflow in front costs something
    first = planner._flow[1]
    planner.plan(_obs(crowd, goal=(14.0, 0.0), v=0.8, t=0.5))
    assert planner._flow[1] is first  # reused within flow_period
    planner.plan(_obs(crowd, goal=(14.0, 0.0), v=0.8, t=1.2))
    assert planner._flow[1] is not first


def test_fdp_flow_and_triangulation_settings_are_typed_tables():
    from mipcli.errors import ConfigError
    from mipcli.planning.config import planner_config_table

    cfg = planner_config({"fdp": {"options": {"qc": 0.7}, "flow": {"horizon": 5.0}},
                          "triangulation": {"obstacle_spacing": 0.5}})
    planner = Planner(cfg, UNICYCLE)
    assert planner._fdp.engine.config.qc == 0.7
    assert cfg.fdp.flow.horizon == 5.0 and cfg.triangulation.obstacle_spacing == 0.5
    table = planner_config_table(PlannerConfig())
    assert table["fdp"]["options"]["sigma_flow"] == 0.1  # every default printed by --show-config
    assert "radius" in table["fdp"]["flow"] and table["triangulation"]["boundary_spacing"] == 2.0
    with pytest.raises(ConfigError, match="planner.fdp.options"):
        planner_config({"fdp": {"options": {"bogus": 1}}})


def test_ibr_diagnostics_reach_the_candidates_message():
    from mipcli.log.codecs.planning import candidates_from_msg, candidates_to_msg, pid_groups_from_msg

    rng = np.random.default_rng(4)
    pos = np.column_stack([rng.uniform(2.0, 9.0, 8), rng.uniform(-1.2, 1.2, 8)])
    vel = np.column_stack([np.where(pos[:, 1] > 0, -1.1, 1.1), np.zeros(8)])
    decision = Planner(NO_FDP, UNICYCLE).plan(_obs(_crowd(pos, vel, aware=[True] * 8)))
    table = decision.candidates
    scored = table.idp.notna().to_numpy()
    assert scored.any()
    m = NO_FDP.nid.m
    assert ((table.ess_min[scored] >= 1.0 - 1e-9) & (table.ess_min[scored] <= table.ess_median[scored] + 1e-12)
            & (table.ess_median[scored] <= m + 1e-9)).all()
    assert (table.ibr_rounds[scored] <= NO_FDP.idp.max_rounds).all() and table.ibr_rounds[scored].max() > 0
    assert table.ess_min[~scored].isna().all()
    groups = decision.pid_groups
    assert groups["size"].sum() == 8 and groups["converged"].all()
    back, _ = candidates_from_msg(candidates_to_msg(decision, time=0.0, frame_id="map"))
    for col in ("ibr_rounds", "ibr_converged", "ess_min", "ess_median"):
        np.testing.assert_array_equal(back[col].to_numpy(), table[col].to_numpy())
    frame = pid_groups_from_msg(candidates_to_msg(decision, time=0.0, frame_id="map"))
    np.testing.assert_array_equal(frame["rounds"].to_numpy(), groups["rounds"])
    np.testing.assert_allclose(frame["ess_median"].to_numpy(), groups["ess_median"])


def test_max_sum_aggregate_is_the_worst_plus_a_share_of_the_total():
    # Three walkers ahead: every candidate's IDP is the max of its W plus sum_weight times their
    # sum, in the planner's table and in score_trajectory alike.
    crowd = _crowd([[4.0, 0.4], [4.5, -0.5], [6.0, 0.0]], [[-1.0, 0.0], [-1.0, 0.0], [-0.8, 0.0]], aware=[True] * 3)
    obs = _obs(crowd, v=0.8)
    cfg = replace(NO_FDP, idp=replace(NO_FDP.idp, aggregate="max_sum", sum_weight=0.5))
    decision = Planner(cfg, UNICYCLE).plan(obs)
    W = decision.per_pedestrian_w
    scored = decision.candidates.idp.notna().to_numpy()
    expected = W.max(axis=1) + 0.5 * W.sum(axis=1)
    np.testing.assert_allclose(decision.candidates.idp.to_numpy()[scored], expected[scored], atol=1e-12)
    assert (W[scored] > 0).sum(axis=1).max() >= 2  # some candidate disturbs more than one walker
    chosen_idp, _ = score_trajectory(obs, decision.trajectory, cfg)
    assert decision.candidates.iloc[decision.chosen].idp == pytest.approx(chosen_idp, abs=1e-9)


def test_max_sum_counts_the_people_the_max_skips_at_their_lower_bound_unless_exact_sum():
    crowd = _crowd([[4.0, 0.4], [4.5, -0.5], [6.0, 0.0], [5.0, 1.2]], [[-1.0, 0.0], [-1.0, 0.0], [-0.8, 0.0], [-1.0, -0.2]],
                   aware=[True] * 4)
    obs = _obs(crowd, v=0.8)
    base = replace(NO_FDP.idp, aggregate="max_sum", sum_weight=0.5)
    fast = Planner(replace(NO_FDP, idp=base), UNICYCLE).plan(obs)
    exact = Planner(replace(NO_FDP, idp=replace(base, exact_sum=True)), UNICYCLE).plan(obs)
    scored = fast.candidates.idp.notna().to_numpy()
    # The max is exact either way; the fast sum is a lower bound of the exact one.
    np.testing.assert_allclose(fast.per_pedestrian_w.max(axis=1)[scored], exact.per_pedestrian_w.max(axis=1)[scored],
                               atol=1e-12)
    assert (fast.per_pedestrian_w[scored] <= exact.per_pedestrian_w[scored] + 1e-9).all()
    assert (fast.per_pedestrian_w[scored] < exact.per_pedestrian_w[scored] - 1e-6).any()
