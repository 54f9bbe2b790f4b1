"""Progress against a flow (issue #15; docs/method.md, "Progress against a flow: diagnosis"): the
three causes found in the closed-loop logs, each on a small deterministic scene."""

import numpy as np
import pytest

from mipcli.geometry import StaticMap
from mipcli.planning import candidates as cm
from mipcli.planning.config import CandidateConfig, ConsistencyConfig, PlannerConfig, SafetyConfig, planner_config
from mipcli.planning.planner import Planner, lost_progress
from mipcli.robot import UNICYCLE
from mipcli.types import Crowd, Observation, RobotState

GOAL = np.array([3.0, 1.5])
# The wall-lane, waiting and consistency tests were built when the no-contact preference looked 2 s
# ahead (the default is 1 s); their scenes' outcomes are partly that preference's doing.
PREFER_CLEAR_FOR_2S = PlannerConfig(safety=SafetyConfig(contact_horizon=2.0))


def _corridor():
    walls = [np.array([[-2, -0.5], [40, -0.5], [40, 0.0], [-2, 0.0]]),
             np.array([[-2, 3.0], [40, 3.0], [40, 3.5], [-2, 3.5]])]
    return StaticMap.from_polygons(walls, bounds=(-2, -1, 40, 4), resolution=0.1)


def _stream(first=17.0, lanes=(1.5, 2.3), gap=1.6, n=8, speed=1.2):
    """An aware stream walking +x at the robot (which heads -x, to GOAL) in two lanes away from the
    lower wall: the lane at that wall is free."""
    pos = np.array([[first - i * gap - 0.5 * j, y] for j, y in enumerate(lanes) for i in range(n)])
    return Crowd(ids=np.arange(len(pos)), positions=pos, velocities=np.tile([speed, 0.0], (len(pos), 1)),
                 aware=np.ones(len(pos), dtype=bool))


def _ends_by_weight(obs, weight, column, values, *, safety=None):
    """The chosen trajectory's end point for each value of the optional cost ``weight``; with the
    weight on, the chosen cost is the default terms plus weight x the candidates' ``column``."""
    ends = {}
    for w in values:
        d = Planner(planner_config({weight: w, **({"safety": safety} if safety else {})}), UNICYCLE).plan(obs)
        assert not d.fallback
        ends[w] = d.trajectory.xy[-1]
        if w:
            chosen = d.candidates[d.candidates.chosen].iloc[0]
            assert chosen.cost == pytest.approx(5 * chosen.idp + chosen.fdp + 2 * chosen.lost_progress
                                                + 0.05 * chosen.effort + w * chosen[column])
    return ends


def _obs(crowd, *, v, theta, x=20.0, y=1.5, static_map=None):
    return Observation(time=0.0, robot=RobotState(t=0.0, x=x, y=y, theta=theta, v=v), robot_model=UNICYCLE,
                       goal=GOAL.copy(), crowd=crowd, static_map=static_map)


def test_lost_progress_counts_a_retreat_again():
    d_end = np.array([10.0, 12.0, 5.2, 4.0])
    lost = lost_progress(10.0, d_end, reach=4.8, retreat_factor=2.0)
    # standing: the reach; 2 m back: the reach + 2 m, plus 2 x 2 m; ideal or better: 0
    np.testing.assert_allclose(lost, [4.8, 6.8 + 4.0, 0.0, 0.0])
    np.testing.assert_allclose(lost_progress(10.0, d_end, reach=4.8, retreat_factor=0.0), [4.8, 6.8, 0.0, 0.0])
    with pytest.raises(ValueError, match="retreat_factor"):
        PlannerConfig(retreat_factor=-1.0)


def test_stop_brakes_where_it_is_instead_of_driving_back():
    # Moving at 1.1 m/s, the stop used to seek its start point: it turned round and drove back.
    state = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=1.1)
    c = cm.generate_candidates(state=state, robot=UNICYCLE, goal=np.array([10.0, 0.0]), config=CandidateConfig())
    k = int(np.flatnonzero(c.kind == cm.KIND_STOP)[0])
    assert (np.diff(c.xy[k, :, 0]) >= -1e-12).all()  # never back
    assert (np.diff(c.v[k]) <= 1e-12).all() and c.v[k, -1] == 0.0
    stop_dist = 1.1 ** 2 / (2 * UNICYCLE.max_decel)
    assert c.xy[k, -1, 0] == pytest.approx(stop_dist, abs=0.06)
    np.testing.assert_allclose(c.target[k], c.xy[k, -1])


def test_a_robot_carried_by_the_stream_can_still_stop():
    # Carried east by the stream at 0.75 m/s, a walker 1.8 m behind: braking is passively safe (the
    # old stop drove back into the walker and failed, leaving only driving on with the stream).
    crowd = Crowd(ids=[1], positions=[[18.2, 1.5]], velocities=[[1.2, 0.0]], aware=[True])
    d = Planner(PlannerConfig(), UNICYCLE).plan(_obs(crowd, v=0.75, theta=0.0, static_map=_corridor()))
    stop = d.candidates[d.candidates.kind == "stop"].iloc[0]
    assert stop.passive_safe and stop.dropped != "passive_safety"


def test_wall_lanes_only_where_there_is_a_wall():
    smap = _corridor()
    pts = cm.wall_lane_points(pos=np.array([20.0, 1.5]), base=np.pi, along=np.array([4.8, 1.44, 0.3]), reach=4.8,
                              static_map=smap, clearance=UNICYCLE.radius + 0.15, step=0.1)
    # at full reach there is no room across within reach: 1.44 and 0.3 m ahead, both walls
    assert len(pts) == 4
    np.testing.assert_allclose(np.sort(pts[:, 0]), [18.56, 18.56, 19.7, 19.7])
    d = smap.distance(pts)
    assert (d > UNICYCLE.radius + 0.15).all() and (d < UNICYCLE.radius + 0.15 + 0.15).all()  # at the wall
    open_hall = StaticMap.from_polygons([np.array([[30, 30], [31, 30], [31, 31], [30, 31]])], bounds=(-10, -10, 40, 40),
                                        resolution=0.1)
    assert len(cm.wall_lane_points(pos=np.zeros(2), base=0.0, along=np.array([4.8, 0.3]), reach=4.8,
                                   static_map=open_hall, clearance=0.5, step=0.1)) == 0


@pytest.mark.parametrize("v, theta", [(0.0, np.pi), (0.8, 0.0)], ids=["standing, facing the goal", "carried back"])
def test_oncoming_stream_with_a_free_wall_lane_goes_forward_along_the_wall(v, theta):
    # The robot stands (or is being carried back at 0.8 m/s) in the lane of an oncoming stream,
    # the first walker 3 m ahead; the lane at the lower wall is free. It must step into that lane
    # toward the goal, not hold the stream's lane nor run back with it.
    obs = _obs(_stream(), v=v, theta=theta, static_map=_corridor())
    d = Planner(PREFER_CLEAR_FOR_2S, UNICYCLE).plan(obs)
    assert not d.fallback
    end = d.trajectory.xy[-1]
    assert end[0] < 20.0  # toward the goal (-x), not back with the stream
    assert end[1] < 0.9  # in the lane at the wall
    walkers = obs.crowd.positions[None] + d.trajectory.t[:, None, None] * obs.crowd.velocities[None]
    assert np.linalg.norm(walkers - d.trajectory.xy[:, None], axis=2).min() > UNICYCLE.collision_distance


def test_the_early_wall_lane_arrival_clears_the_oncoming_lane_in_time():
    # The same scene: reaching the wall lane only at the horizon's end (wall_lane_arrival = 1)
    # crosses the oncoming lane too slowly and comes within the collision distance of the first
    # walker's unreacting path (relying on them to make room); reached by half the horizon and
    # held, it keeps clear of everyone's straight walk.
    def min_gap(arrival):
        cfg = PlannerConfig(candidates=CandidateConfig(wall_lane_arrival=arrival), safety=PREFER_CLEAR_FOR_2S.safety)
        obs = _obs(_stream(), v=0.0, theta=np.pi, static_map=_corridor())
        d = Planner(cfg, UNICYCLE).plan(obs)
        walkers = obs.crowd.positions[None] + d.trajectory.t[:, None, None] * obs.crowd.velocities[None]
        return np.linalg.norm(walkers - d.trajectory.xy[:, None], axis=2).min()

    assert min_gap(1.0) < UNICYCLE.collision_distance < min_gap(0.5)


def test_creeping_toward_an_aware_walker_is_passively_safe_but_not_toward_an_unaware_one():
    # Someone walks at the robot from 2.5 m at 1.2 m/s. Creeping at 0.3 m/s, the robot is still
    # moving when they meet: not passively safe if they may not react (unaware), but an aware
    # walker steps round a creeping robot as round a standing one. Driving at 1.2 m/s is unsafe
    # either way, and aware_creep_speed = 0 restores "at rest for everyone".
    from mipcli.planning import safety
    from mipcli.planning.config import NIDConfig, SafetyConfig
    from mipcli.planning.nid import sample_nid

    crowd = Crowd(ids=[1], positions=[[2.5, 0.0]], velocities=[[-1.2, 0.0]])
    nid = sample_nid(crowd=crowd, times=0.1 * np.arange(1, 41), config=NIDConfig(m=4), rng=np.random.default_rng(0))
    state = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.3)
    c = cm.rollout_to_targets(state=state, robot=UNICYCLE, targets=np.array([[1.2, 0.0], [4.8, 0.0]]),
                              config=CandidateConfig())
    assert c.v[0].max() <= 0.31 and c.v[1].max() > 1.0

    def verdict(aware, creep=0.4):
        return safety.passive_safe(cands=c, robot=UNICYCLE, config=SafetyConfig(aware_creep_speed=creep, safe_fraction=0.5),
                                   nid=nid,
                                   static_map=None, aware=np.array([aware])).tolist()

    assert verdict(True) == [True, False]
    assert verdict(False) == [False, False]
    assert verdict(True, creep=0.0) == [False, False]


def test_a_stop_is_not_kept_by_temporal_consistency():
    # Boxed in by eight people standing 0.9 m around it (unaware), the robot stops. A kept stop
    # would get the consistency discount on the next cycles and hold the robot still against
    # cheaper forward candidates (NC-UT); with min_speed = 0 it is kept as before.
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    crowd = Crowd(ids=np.arange(8), positions=0.9 * np.column_stack([np.cos(ang), np.sin(ang)]),
                  velocities=np.zeros((8, 2)), aware=np.zeros(8, dtype=bool))
    for min_speed, kept in ((0.05, False), (0.0, True)):
        cfg = PlannerConfig(consistency=ConsistencyConfig(min_speed=min_speed), safety=PREFER_CLEAR_FOR_2S.safety)
        planner = Planner(cfg, UNICYCLE)
        obs = Observation(time=0.0, robot=RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.0), robot_model=UNICYCLE,
                          goal=np.array([10.0, 0.0]), crowd=crowd, static_map=None)
        first = planner.plan(obs)
        assert first.chosen >= 0 and np.abs(first.trajectory.v).max() < 0.05
        second = planner.plan(Observation(time=0.1, robot=RobotState(t=0.1, x=0.0, y=0.0, theta=0.0, v=0.0),
                                          robot_model=UNICYCLE, goal=np.array([10.0, 0.0]), crowd=crowd,
                                          static_map=None))
        assert (second.candidates.kind == "previous").any() == kept
    # braking from a creep (0.3 m/s: 2 cm) is standing too
    planner = Planner(PREFER_CLEAR_FOR_2S, UNICYCLE)
    obs = Observation(time=0.0, robot=RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.3), robot_model=UNICYCLE,
                      goal=np.array([10.0, 0.0]), crowd=crowd, static_map=None)
    first = planner.plan(obs)
    assert np.linalg.norm(first.trajectory.xy[-1] - first.trajectory.xy[0]) < 0.2
    assert planner.consistency.kept is None


def test_cycle_diagnosis_categories():
    import pandas as pd

    from mipcli.planning.diagnosis import classify_cycle

    def table(rows):
        cols = ["kind", "end_x", "dropped", "chosen", "idp", "fdp", "lost_progress", "effort", "cost", "effective_cost"]
        frame = pd.DataFrame(rows, columns=cols)
        frame["end_y"] = 0.0
        return frame

    # robot at x = 10, goal at x = 0: ends below 9.7 are forward, above 10.3 retreats
    stop = ("stop", 10.0, "passive_safety", False, np.nan, np.nan, 4.8, 0.0, 9.6, 9.6)
    back = ("free", 12.0, "", True, 1.0, 0.0, 6.8, 0.0, 18.6, 18.6)
    ahead = lambda dropped, cost, chosen=False, idp=3.0: ("free", 8.0, dropped, chosen, idp, 1.0, 2.8, 0.0, cost, cost)  # noqa: E731
    where = dict(position=(10.0, 0.0), goal=(0.0, 0.0))
    r = classify_cycle(table([stop, back, ahead("passive_safety", 5.0), ahead("static", 5.0), ahead("passive_safety", 5.0)]), **where)
    assert (r["category"], r["reason"], r["retreat"], r["stop_unsafe"]) == ("every forward dropped", "passive_safety", True, True)
    assert r["advance"] == pytest.approx(-2.0)
    # The robot could have gained 2 m; what survived loses 2 m: the safety layer is the cap.
    assert (r["best_advance"], r["survivor_advance"]) == (pytest.approx(2.0), pytest.approx(-2.0))
    r = classify_cycle(table([stop, back, ahead("", 12.0)]), **where)
    assert r["category"] == "excluded by no-contact preference"
    r = classify_cycle(table([stop, back, ahead("", 26.0, idp=3.0)]), **where)
    assert (r["category"], r["term"]) == ("lost on cost", "idp")  # 5 x (3 - 1) outweighs the rest
    assert classify_cycle(table([stop, back[:3] + (False,) + back[4:], ahead("", 5.0, chosen=True)]),
                          **where)["category"] == "forward chosen"
    r = classify_cycle(table([stop[:3] + (False,) + stop[4:]]), **where)
    assert r["category"] == "fallback" and np.isnan(r["survivor_advance"]) and r["best_advance"] == pytest.approx(0.0)
    assert classify_cycle(table([stop, back]), **where)["category"] == "no forward candidate"
    # Which check removed the fast candidates (an advance of 2 m, above the 1.6 m default): none
    # passed passive safety; one passed it and the post-check removed it; one survived both; one
    # ran into a wall (not counted as fast).
    r = classify_cycle(table([stop, back, ahead("passive_safety", 5.0)]), **where)
    assert (r["fast_passive"], r["fast_survives"]) == (False, False)
    r = classify_cycle(table([stop, back, ahead("passive_safety", 5.0), ahead("post_check", 5.0)]), **where)
    assert (r["fast_passive"], r["fast_survives"]) == (True, False)
    r = classify_cycle(table([stop, back, ahead("post_check", 5.0), ahead("", 26.0)]), **where)
    assert (r["fast_passive"], r["fast_survives"]) == (True, True)
    r = classify_cycle(table([stop, back, ahead("static", 5.0)]), **where)
    assert (r["fast_passive"], r["fast_survives"]) == (False, False)
    assert classify_cycle(table([stop, back, ahead("", 26.0)]), **where, fast=2.5)["fast_survives"] is False
    # Why the fastest survivor lost when the choice is 0.5 m or more behind it: IDP, the
    # no-contact preference (a lower effective cost, not taken), or nothing to explain.
    assert classify_cycle(table([stop, back, ahead("", 26.0, idp=3.0)]), **where)["survivor_term"] == "idp"
    assert classify_cycle(table([stop, back, ahead("", 12.0)]), **where)["survivor_term"] == "no-contact preference"
    assert classify_cycle(table([stop, back[:3] + (False,) + back[4:], ahead("", 5.0, chosen=True)]),
                          **where)["survivor_term"] == ""


def test_oncoming_exposure_counts_the_people_who_would_walk_into_a_standing_robot():
    # The robot heads -x; exposure of an end point at the origin, collision distance 0.74 m, band 0.5 m.
    from mipcli.planning.safety import oncoming_exposure

    def exposure(p, v, window=6.0):
        return oncoming_exposure(ends=np.zeros((1, 2)), positions=np.array([p], dtype=float),
                                 velocities=np.array([v], dtype=float), travel=np.array([-1.0, 0.0]),
                                 radius=0.74, band=0.5, window=window, min_speed=0.3)[0]

    assert exposure([-3.0, 0.0], [1.2, 0.0]) == pytest.approx(1.0)  # straight at it
    assert exposure([-3.0, 0.5], [1.2, 0.0]) == pytest.approx(1.0)  # passes inside the collision distance
    assert exposure([-3.0, 0.99], [1.2, 0.0]) == pytest.approx(0.5)  # 0.25 m beyond it: half
    assert exposure([-3.0, 1.3], [1.2, 0.0]) == 0.0  # passes beyond the band
    assert exposure([3.0, 0.0], [1.2, 0.0]) == 0.0  # already past, walking away
    assert exposure([3.0, 0.0], [-1.2, 0.0]) == 0.0  # walking the robot's way (co-flow)
    assert exposure([0.0, -3.0], [0.0, 1.2]) == 0.0  # crossing, no component against the robot
    assert exposure([-9.0, 0.0], [1.2, 0.0]) == 0.0  # still 9 m away: not within the 6 s window
    assert exposure([-9.0, 0.0], [1.2, 0.0], window=8.0) == pytest.approx(1.0)
    # a closest approach beyond the window counts where the walker is at the window's end
    assert exposure([-8.2, 0.0], [1.2, 0.0]) == pytest.approx((0.74 + 0.5 - 1.0) / 0.5)  # 1 m short at 6 s


def test_where_it_waits_the_robot_stands_beside_the_stream_not_in_it():
    # Two aware lanes of walkers come at the robot (y = 1.5 and 2.3, first 2 m ahead); the lane at
    # the lower wall (y < 0.9) is free. Without the exposure term the cheapest survivor ends at
    # y = 1.9, between the two lanes, where ten walkers' unreacting paths sweep it; with it the
    # robot waits in the lane at the wall, nearer the wall (y = 0) than the stream's centre (1.9 m).
    from mipcli.planning.safety import oncoming_exposure

    crowd = _stream(first=18.0)
    obs = _obs(crowd, v=0.0, theta=np.pi, static_map=_corridor())
    ends = _ends_by_weight(obs, "w_exposure", "exposure", (0.0, 1.0), safety={"contact_horizon": 2.0})
    centre = crowd.positions[:, 1].mean()
    assert abs(ends[0.0][1] - centre) < 0.5  # in the stream
    assert ends[1.0][1] < 0.9 and ends[1.0][1] < abs(ends[1.0][1] - centre)  # beside it, at the wall
    swept = [oncoming_exposure(ends=e[None], positions=crowd.positions, velocities=crowd.velocities,
                               travel=np.array([-1.0, 0.0]), radius=UNICYCLE.collision_distance, band=0.5,
                               window=6.0, min_speed=0.3)[0] for e in (ends[0.0], ends[1.0])]
    assert swept[0] > 9.0 and swept[1] < 3.0
    # off by default (w_exposure = 0): the cost is the four terms, the exposure column zero
    assert (Planner(PlannerConfig(), UNICYCLE).plan(obs).candidates.exposure == 0.0).all()
    with pytest.raises(ValueError, match="w_exposure"):
        PlannerConfig(w_exposure=-1.0)


def test_creeping_toward_an_unaware_walker_only_when_it_can_be_at_rest_before_the_contact():
    # An unaware walker 2.5 m ahead comes at 1.2 m/s: the robot creeping at 0.3 m/s meets them at
    # about 1.7 s. With unaware_creep_speed = 0.35 m/s and unaware_creep_after = 1 s the creep is
    # passively safe (the replanning robot brakes from 0.3 m/s in 0.15 s, long before); the same
    # walker 1.2 m ahead (contact at 0.6 s, inside the window) must be met at rest, and driving at
    # 1.2 m/s is unsafe either way. unaware_creep_speed = 0 is at rest for the unaware, the former rule.
    from mipcli.planning import safety
    from mipcli.planning.config import NIDConfig, SafetyConfig
    from mipcli.planning.nid import sample_nid

    state = RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.3)
    c = cm.rollout_to_targets(state=state, robot=UNICYCLE, targets=np.array([[1.2, 0.0], [4.8, 0.0]]),
                              config=CandidateConfig())
    assert c.v[0].max() <= 0.31 and c.v[1].max() > 1.0

    def verdict(x0, creep):
        crowd = Crowd(ids=[1], positions=[[x0, 0.0]], velocities=[[-1.2, 0.0]])
        nid = sample_nid(crowd=crowd, times=0.1 * np.arange(1, 41), config=NIDConfig(m=4),
                         rng=np.random.default_rng(0))
        cfg = SafetyConfig(unaware_creep_speed=creep, unaware_creep_after=1.0, safe_fraction=0.5)
        return safety.passive_safe(cands=c, robot=UNICYCLE, config=cfg, nid=nid, static_map=None,
                                   aware=np.array([False])).tolist()

    assert verdict(2.5, 0.35) == [True, False]
    assert verdict(2.5, 0.2) == [False, False]  # 0.3 m/s is faster than the allowed creep
    assert verdict(2.5, 0.0) == [False, False]
    assert verdict(1.2 + 0.74, 0.35) == [False, False]
    np.testing.assert_allclose(safety.creep_limits(np.array([0.5, 0.9, 1.0, 3.0]),
                                                   SafetyConfig(unaware_creep_speed=0.2), aware=False),
                               [1e-3, 1e-3, 0.2, 0.2])


def test_creep_candidates_hold_their_speed_along_the_line_and_the_wall():
    # creep_speeds = (0.15,), the default: a target 0.6 m ahead on the line to the goal and in the lanes at both
    # walls; each primitive holds about 0.15 m/s for the whole horizon (the slowest otherwise: 0.36).
    smap = _corridor()
    cfg = CandidateConfig(creep_speeds=(0.15,))
    # in the middle: the line and both walls' lanes; at the lower wall the line to the goal is that
    # wall's lane, and the upper wall's lane is 1.9 m across
    for y, lanes in ((1.5, 3), (0.6, 2)):
        state = RobotState(t=0.0, x=20.0, y=y, theta=np.pi, v=0.15)
        pts = cm._creep_targets(state=state, robot=UNICYCLE, goal=np.array([3.0, y]), config=cfg, static_map=smap)
        assert len(pts) == lanes
        np.testing.assert_allclose(pts[:, 0], 19.4, atol=1e-9)
        c = cm.generate_candidates(state=state, robot=UNICYCLE, goal=np.array([3.0, y]), config=cfg, static_map=smap)
        k = int(np.flatnonzero(np.linalg.norm(c.xy[:, -1] - [19.4, y], axis=1) < 0.05)[0])
        np.testing.assert_allclose(c.v[k, 1:-1], 0.15, atol=0.02)
        plain = cm.generate_candidates(state=state, robot=UNICYCLE, goal=np.array([3.0, y]),
                                       config=CandidateConfig(creep_speeds=()), static_map=smap)
        holds = (np.abs(plain.v[:, 1:-1] - 0.15) < 0.05).all(axis=1)
        assert not holds.any()  # no such creep without them


def test_wall_offset_is_the_mean_distance_beyond_the_lane_at_the_wall_saturated_in_the_open():
    from mipcli.planning.safety import wall_offset

    corridor = _corridor()  # walls at y <= 0 and y >= 3
    xs = np.linspace(10.0, 14.0, 9)
    paths = np.stack([np.column_stack([xs, np.full(9, y)]) for y in (1.5, 0.54, 0.3, 1.0)])
    off = wall_offset(paths, corridor, lane=0.54, reach=2.0)
    np.testing.assert_allclose(off, [0.96, 0.0, 0.0, 0.46], atol=0.06)  # the map's 0.1 m cells
    hall = StaticMap.from_polygons([np.array([[-2, -0.5], [40, -0.5], [40, 0.0], [-2, 0.0]])],
                                   bounds=(-2, -1, 40, 12), resolution=0.1)
    far = np.stack([np.column_stack([xs, np.full(9, y)]) for y in (3.0, 6.0, 9.0)])
    np.testing.assert_allclose(wall_offset(far, hall, lane=0.54, reach=2.0), 1.46)  # all alike
    assert (wall_offset(paths, None, lane=0.54, reach=2.0) == 0.0).all()
    # One side only: heading -x, the lower wall (y = 0) is on the left (+1); a path in the upper
    # half has its nearest wall on the other side and costs the saturation.
    west = np.array([-1.0, 0.0])
    one_sided = np.stack([np.column_stack([xs, np.full(9, y)]) for y in (0.54, 1.2, 2.46)])
    np.testing.assert_allclose(wall_offset(one_sided, corridor, lane=0.54, reach=2.0, side=1.0, travel=west),
                               [0.0, 0.66, 1.46], atol=0.06)
    np.testing.assert_allclose(wall_offset(one_sided, corridor, lane=0.54, reach=2.0, side=-1.0, travel=west),
                               [1.46, 1.46, 0.0], atol=0.06)
    with pytest.raises(ValueError, match="direction of travel"):
        wall_offset(one_sided, corridor, lane=0.54, reach=2.0, side=1.0)


def test_wall_side_says_where_the_nearest_wall_lies_across_the_travel():
    from mipcli.planning.safety import wall_side

    pts = np.array([[10.0, 0.5], [10.0, 2.5], [10.0, 1.2], [10.0, 1.8]])
    np.testing.assert_array_equal(wall_side(pts, _corridor(), travel=np.array([-1.0, 0.0])), [1, -1, 1, -1])
    np.testing.assert_array_equal(wall_side(pts, _corridor(), travel=np.array([1.0, 0.0])), [-1, 1, -1, 1])
    # Travelling across the corridor, neither wall is to a side (the gradient has nothing across).
    assert (wall_side(pts, _corridor(), travel=np.array([0.0, 1.0])) == 0.0).all()
    assert (wall_side(pts, None, travel=np.array([1.0, 0.0])) == 0.0).all()


def test_a_stream_is_people_ahead_walking_at_the_robot():
    from mipcli.planning.safety import oncoming_stream

    ahead = np.array([[2.0, 0.0], [3.0, 0.5], [4.0, -0.5]])
    at_robot = np.tile([-1.0, 0.0], (3, 1))
    kw = dict(position=np.zeros(2), travel=np.array([1.0, 0.0]), radius=6.0, min_speed=0.3, min_people=3)
    assert oncoming_stream(positions=ahead, velocities=at_robot, **kw)
    assert not oncoming_stream(positions=ahead, velocities=-at_robot, **kw)  # walking with it
    assert not oncoming_stream(positions=-ahead, velocities=at_robot, **kw)  # behind it
    assert not oncoming_stream(positions=ahead[:2], velocities=at_robot[:2], **kw)  # two are not a stream
    assert not oncoming_stream(positions=ahead * 3, velocities=at_robot, **kw)  # beyond the radius


def _wide_stream(first=36.0, lanes=(0.6, 1.4, 2.4), gap=2.5, n=6, speed=1.2):
    """A stream over the corridor's whole width walking +x at the robot: no lane is free."""
    pos = np.array([[first - i * gap - 0.7 * j, y] for j, y in enumerate(lanes) for i in range(n)])
    return Crowd(ids=np.arange(len(pos)), positions=pos, velocities=np.tile([speed, 0.0], (len(pos), 1)),
                 aware=np.ones(len(pos), dtype=bool))


def test_against_a_stream_over_the_whole_width_the_robot_keeps_to_a_wall():
    # The stream fills the 3 m corridor in three lanes, the first walkers 4.6-6 m ahead of the
    # robot in its middle: without the term the cheapest survivor ends 1.1 m from the wall,
    # where people pass on both sides; with it the robot ends in the lane at the wall (0.7 m).
    # With the same people walking its way the term is off.

    crowd = _wide_stream()
    obs = _obs(crowd, v=0.0, theta=np.pi, x=30.0, static_map=_corridor())
    ends = _ends_by_weight(obs, "w_stream_wall", "wall_offset", (0.0, 2.0))
    to_wall = {w: min(e[1], 3.0 - e[1]) for w, e in ends.items()}
    assert to_wall[0.0] > 1.0  # the middle metre
    assert to_wall[2.0] < 0.8  # the lane at a wall
    assert ends[2.0][0] < 30.0  # still toward the goal
    along = Crowd(ids=crowd.ids, positions=crowd.positions - [12.0, 0.0], velocities=-crowd.velocities,
                  aware=crowd.aware)
    d = Planner(planner_config({"w_stream_wall": 2.0}), UNICYCLE).plan(_obs(along, v=0.0, theta=np.pi, x=30.0,
                                                                             static_map=_corridor()))
    assert (d.candidates.wall_offset == 0.0).all()
    with pytest.raises(ValueError, match="w_stream_wall"):
        PlannerConfig(w_stream_wall=-1.0)


def test_the_wall_taken_against_a_stream_is_kept_until_the_stream_has_gone():
    # First seen 0.2 m below the corridor's middle, the stream makes the lower wall the robot's
    # side; a cycle later, 0.2 m above the middle, it still is (costing both walls alike, the
    # robot took one side, then the other, and stayed in the middle). After 3 s without a stream
    # the side is dropped, and the next stream seen from above the middle takes the upper wall.
    planner = Planner(planner_config({"w_stream_wall": 2.0}), UNICYCLE)
    stream = _wide_stream()
    along = Crowd(ids=stream.ids, positions=stream.positions - [12.0, 0.0], velocities=-stream.velocities,
                  aware=stream.aware)

    def offsets(crowd, *, t, y):
        obs = _obs(crowd, v=0.0, theta=np.pi, x=30.0, y=y, static_map=_corridor())
        obs = Observation(time=t, robot=RobotState(t=t, x=30.0, y=y, theta=np.pi, v=0.0), robot_model=UNICYCLE,
                          goal=obs.goal, crowd=crowd, static_map=obs.static_map)
        c = planner.plan(obs).candidates
        c = c[c.static_ok]
        low = c.loc[c.end_y.idxmin()]
        high = c.loc[c.end_y.idxmax()]
        return float(low.wall_offset), float(high.wall_offset)

    low, high = offsets(stream, t=0.0, y=1.3)
    assert low < 0.6 < 1.0 < high  # the lower wall
    low, high = offsets(stream, t=0.1, y=1.7)
    assert low < 1.0 < high  # still the lower wall from above the middle
    low, high = offsets(along, t=1.0, y=1.7)
    assert low < 1.0 < high  # a gap in the stream keeps the side
    assert offsets(along, t=4.5, y=1.7) == (0.0, 0.0)  # 3 s without a stream drop it
    low, high = offsets(stream, t=4.6, y=1.7)
    assert high < 1.0 < low  # the upper wall now
