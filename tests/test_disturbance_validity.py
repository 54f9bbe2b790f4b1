"""The disturbance-validity benchmark's parts: exact counterfactual forks of a running crowd, the
truth they give, the baseline predictors and the statistics on cases with a known answer."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mipcli.metrics.validity import (
    aggregate_forms,
    auc,
    cluster_bootstrap,
    fork_disturbance,
    instant_choice,
    inverse_min_distance,
    inverse_time_to_collision,
    spearman,
    within_instant,
)
from mipcli.sim import load_scenario, run_episode
from mipcli.sim.forks import robot_states_along, roll_fork


@pytest.fixture(scope="module")
def live_crowd():
    """The simulated crowd of NC-DT as the control loop sees it at t = 1 s."""
    grabbed = {}

    def grab(obs, crowd, decision):
        if abs(obs.time - 1.0) < 1e-6:
            grabbed["crowd"] = crowd.fork()

    run_episode(load_scenario("NC-DT"), policy="straight", seed=1, duration=1.5, on_control=grab)
    return grabbed["crowd"]


def test_forks_are_exact_and_leave_the_source_untouched(live_crowd):
    before = live_crowd.pos.copy()
    a = roll_fork(live_crowd, steps=40, robot_radius=0.39)
    b = roll_fork(live_crowd, steps=40, robot_radius=0.39)
    assert np.array_equal(a.xy, b.xy, equal_nan=True) and a.ids.size > 3
    assert np.array_equal(live_crowd.pos, before)
    assert np.allclose(a.t - a.t[0], 0.05 * np.arange(41))


def test_a_far_robot_disturbs_nobody_and_a_near_one_does(live_crowd):
    steps = 80
    absent = roll_fork(live_crowd, steps=steps, robot_radius=0.39)
    far = np.tile([[500.0, 500.0]], (steps + 1, 1))
    rolled = roll_fork(live_crowd, steps=steps, robot_radius=0.39, robot_xy=far, robot_velocity=np.zeros_like(far))
    truth = fork_disturbance(rolled.xy, absent.xy)
    assert np.all(truth[np.isfinite(truth)] == 0.0)
    # The robot standing 0.8 m ahead of the first pedestrian, in its way.
    p, v = live_crowd.pos[0], live_crowd.vel[0]
    ahead = p + 0.8 * v / np.linalg.norm(v)
    near = np.tile(ahead, (steps + 1, 1))
    rolled = roll_fork(live_crowd, steps=steps, robot_radius=0.39, robot_xy=near, robot_velocity=np.zeros_like(near))
    truth = fork_disturbance(rolled.xy, absent.xy)
    assert truth[0] > 0.1


def test_robot_states_along_a_path():
    xy, vel = robot_states_along(np.array([0.0, 1.0]), np.array([[0.0, 0.0], [2.0, 0.0]]), np.array([0.0, 0.5, 1.0, 2.0]))
    assert np.allclose(xy[:, 0], [0.0, 1.0, 2.0, 2.0])
    assert np.allclose(vel[:3, 0], 2.0) and vel[3, 0] == 0.0  # held at the end: standing


def test_fork_disturbance_means_over_the_steps_both_copies_hold():
    absent = np.zeros((4, 2, 2))
    moved = absent.copy()
    moved[1:, 0, 0] = [0.1, 0.2, 0.3]
    moved[3, 1] = np.nan  # the second person left at the last step
    moved[1:3, 1, 1] = 0.5
    assert np.allclose(fork_disturbance(moved, absent), [0.2, 0.5])


def test_baseline_predictors_on_known_geometry():
    times = 0.1 * np.arange(1, 51)
    robot = np.zeros((times.size, 2))
    standing = inverse_min_distance(np.array([[2.0, 0.0]]), np.zeros((1, 2)), robot, times)
    assert standing[0] == pytest.approx(0.5)
    # Walking at the standing robot from 5 m at 1 m/s: inside 1 m first at t = 4.1 s on this grid.
    ttc = inverse_time_to_collision(np.array([[5.0, 0.0], [5.0, 3.0]]), np.array([[-1.0, 0.0], [-1.0, 0.0]]), robot, times, 1.0)
    assert ttc[0] == pytest.approx(1 / 4.1) and ttc[1] == 0.0


def test_statistics_with_known_answers():
    rng = np.random.default_rng(0)
    truth = rng.random(50)
    assert spearman(truth, truth) == pytest.approx(1.0)
    assert spearman(-truth, truth) == pytest.approx(-1.0)
    assert auc(truth, truth > 0.5) == 1.0 and auc(-truth, truth > 0.5) == 0.0
    assert auc(np.zeros(50), truth > 0.5) == 0.5
    rho, best, regret = instant_choice(truth, truth)
    assert (rho, best, regret) == (pytest.approx(1.0), 1.0, 0.0)
    rho, best, regret = instant_choice(truth, -truth)
    assert best == 0.0 and regret == pytest.approx(truth.max() - truth.min())


def test_cluster_bootstrap_resamples_whole_clusters():
    # Ten episodes, each a constant: the pooled mean's interval reflects ten values, not 1000 rows.
    frame = pd.DataFrame({"episode": np.repeat(np.arange(10), 100), "x": np.repeat(np.arange(10.0), 100)})
    est, lo, hi = cluster_bootstrap(frame, lambda f: float(f["x"].mean()), cluster="episode", n=400)
    assert est == pytest.approx(4.5)
    assert lo < 3.6 and hi > 5.4  # the spread of a mean of 10 values (sd 2.9 / sqrt 10 = 0.9)
    noise = pd.DataFrame({"episode": np.arange(200) // 20, "a": rng_values(200, 1), "b": rng_values(200, 2)})
    _, lo, hi = cluster_bootstrap(noise, lambda f: spearman(f["a"], f["b"]), cluster="episode", n=300)
    assert lo < 0 < hi  # independent columns: zero inside the interval


def rng_values(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).random(n)


def test_within_instant_tables_one_row_per_instant_and_predictor():
    frame = pd.DataFrame({"instant": ["a"] * 4 + ["b"] * 4, "episode": ["e"] * 8,
                          "truth": [0.1, 0.2, 0.3, 0.4, 0.4, 0.3, 0.2, 0.1],
                          "good": [1, 2, 3, 4, 4, 3, 2, 1], "bad": [4, 3, 2, 1, 1, 2, 3, 4]})
    table = within_instant(frame, truth="truth", predictors=["good", "bad"])
    assert len(table) == 4
    good = table[table.predictor == "good"]
    assert (good["rho"] == 1.0).all() and (good["best"] == 1.0).all() and (good["regret_m"] == 0.0).all()
    bad = table[table.predictor == "bad"]
    assert np.allclose(bad["regret_m"], 0.3)


def _benchmark_module():
    from conftest import BENCHMARKS, load_script

    return load_script(BENCHMARKS / "disturbance_validity.py")


def test_benchmark_summarises_model_variants_beside_the_predictors():
    # A variant column that equals the truth ranks it perfectly, per pedestrian and per instant;
    # its paired difference to the distance rule is reported too.
    bench = _benchmark_module()
    assert bench.parse_variant("v planner.idp.awareness_memory=2.0 planner.nid.m=64") == (
        "v", ["planner.idp.awareness_memory=2.0", "planner.nid.m=64"])
    assert bench.planner_table(["planner.nid.m=64"]) == {"nid": {"m": 64}}
    rng = np.random.default_rng(0)
    n = 400
    truth = rng.exponential(0.1, n)
    peds = pd.DataFrame({"episode": np.repeat(["a", "b", "c", "d"], n // 4), "instant": np.repeat(np.arange(40), 10),
                         "truth": truth, "w_exact@v": truth,
                         **{p: rng.random(n) for p in bench.PREDICTORS}})
    rows = []
    for k in range(40):
        t = rng.exponential(0.1, 6)
        for c in range(6):
            rows.append({"episode": "abcd"[k % 4], "instant": k, "truth_max": t[c], "truth_sum": 2 * t[c],
                         "w_exact@v_max": t[c], "w_exact@v_sum": 2 * t[c],
                         "w_planner@f_max": t[c], "w_planner@f_sum": -t[c],
                         **{f"{p}_{a}": rng.random() for p in bench.PREDICTORS for a in ("max", "sum")}})
    summary = bench.summarise(peds, pd.DataFrame(rows), boot=20)
    v = summary[summary.predictor == "w_exact@v"].set_index(["unit", "figure"])["estimate"]
    assert v["pedestrian-instant", "spearman rho"] == pytest.approx(1.0)
    assert v["candidate (max)", "within-instant rho"] == pytest.approx(1.0)
    assert v["candidate (sum)", "regret (m)"] == pytest.approx(0.0)
    assert ("candidate (max)", "rho minus the distance predictor's") in v.index
    # The planner's own form and the distance rule are judged in every aggregate against both truths.
    cross = summary[summary.predictor == "w_exact.max+0.5sum"].set_index(["unit", "figure"])["estimate"]
    assert ("candidate (sum)", "regret minus the distance predictor's (m)") in cross.index
    assert "inv_distance.sum" in set(summary.predictor)
    # A variant's planner view is judged in every aggregate: its max ranks both truths perfectly,
    # its sum (here the negative truth) backwards, and max + 0.5 sum still in order.
    fast = summary.set_index(["predictor", "unit", "figure"])["estimate"]
    assert fast["w_planner@f.max", "candidate (sum)", "within-instant rho"] == pytest.approx(1.0)
    assert fast["w_planner@f.sum", "candidate (max)", "within-instant rho"] == pytest.approx(-1.0)
    assert fast["w_planner@f.max+0.5sum", "candidate (max)", "regret (m)"] == pytest.approx(0.0)


def test_aggregate_forms_rank_both_truths_by_one_aggregate():
    # One instant, two candidates: the first has the worse worst-off person (0.5 against 0.4),
    # the second the larger total (1.2 against 0.6). The max ranks the worst truth perfectly and
    # the total truth backwards; the sum the other way round; max + w sum turns from the max's
    # choice to the sum's at w = 1/6.
    cands = pd.DataFrame({"instant": [0, 0], "episode": ["a", "a"], "truth_max": [0.5, 0.4], "truth_sum": [0.6, 1.2],
                          "p_max": [0.5, 0.4], "p_sum": [0.6, 1.2]})
    forms = aggregate_forms(cands, "p", sum_weights=(0.1, 0.5))
    assert list(cands.columns) == ["instant", "episode", "truth_max", "truth_sum", "p_max", "p_sum"]
    np.testing.assert_allclose(forms["p.max+0.5sum_max"], [0.8, 1.0])
    assert (forms["p.max+0.5sum_max"] == forms["p.max+0.5sum_sum"]).all()
    worst = within_instant(forms, truth="truth_max", predictors=["p.max_max", "p.sum_max", "p.max+0.1sum_max",
                                                                  "p.max+0.5sum_max"]).set_index("predictor")
    assert worst.loc["p.max_max", "regret_m"] == 0.0
    assert worst.loc["p.sum_max", "regret_m"] == pytest.approx(0.1)
    assert worst.loc["p.max+0.1sum_max", "regret_m"] == 0.0  # 0.56 > 0.52: the second, as the max
    assert worst.loc["p.max+0.5sum_max", "regret_m"] == pytest.approx(0.1)  # 0.8 < 1.0: the first, as the sum
    total = within_instant(forms, truth="truth_sum", predictors=["p.max_sum", "p.sum_sum"]).set_index("predictor")
    assert total.loc["p.max_sum", "regret_m"] == pytest.approx(0.6)
    assert total.loc["p.sum_sum", "regret_m"] == 0.0
    with pytest.raises(ValueError, match="sum weight"):
        aggregate_forms(cands, "p", sum_weights=(-1.0,))


def test_a_max_sum_variant_carries_its_planners_view_beside_the_exact_w1():
    # Four people ahead of a robot driving at them: the planner view of a max_sum variant (no
    # exact sum) has the exact max and a sum no larger than the exact one, smaller for someone;
    # a variant with the exact sum skips nobody, so it has no planner view.
    from dataclasses import replace

    from mipcli.planning.config import planner_config
    from mipcli.robot import UNICYCLE
    from mipcli.types import Crowd, Observation, RobotState

    bench = _benchmark_module()
    pos = np.array([[4.0, 0.4], [4.5, -0.5], [6.0, 0.0], [5.0, 1.2]])
    vel = np.array([[-1.0, 0.0], [-1.0, 0.0], [-0.8, 0.0], [-1.0, -0.2]])
    crowd = Crowd(ids=np.arange(4), positions=pos, velocities=vel, aware=np.ones(4, bool))
    obs = Observation(time=0.0, robot=RobotState(t=0.0, x=0.0, y=0.0, theta=0.0, v=0.8), robot_model=UNICYCLE,
                      goal=np.array([14.0, 0.0]), crowd=crowd)
    t = np.arange(0.0, 4.0 + 1e-9, 0.1)
    paths = np.stack([np.stack([v * t, np.full(t.size, y)], 1) for v, y in ((0.8, 0.0), (0.5, 0.3), (0.2, -0.2))])
    cfg = planner_config({"idp": {"aggregate": "max_sum"}})
    forms = bench._variant_forms(obs, paths, cfg, "fast", None)
    exact, seen = forms["exact@fast"], forms["planner@fast"]
    assert exact.shape == seen.shape == (3, 4)
    np.testing.assert_allclose(seen.max(axis=1), exact.max(axis=1), atol=1e-12)
    assert (seen <= exact + 1e-9).all() and (seen.sum(axis=1) < exact.sum(axis=1) - 1e-6).any()
    assert set(bench._variant_forms(obs, paths, replace(cfg, idp=replace(cfg.idp, exact_sum=True)), "x", None)) == {"exact@x"}
