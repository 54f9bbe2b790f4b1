"""Prediction accuracy against recorded crowds (docs/flow.md, "Accuracy")."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mipcli.flow import FlowConfig
from mipcli.flow.evaluation import prediction_errors, recording_grid, summarise
from mipcli.trajectories import frame_times, read_trajectories


def straight_walkers() -> pd.DataFrame:
    """Six people walking straight lines at 1.2 m/s through a 20 m corridor, 10 fps."""
    rows = []
    for pid in range(6):
        y = -2.0 + 0.8 * pid
        direction = 1.0 if pid % 2 == 0 else -1.0
        x0 = -8.0 if direction > 0 else 8.0
        for f in range(0, 120):
            rows.append((pid, f, f / 10.0, x0 + direction * 1.2 * f / 10.0, y))
    return pd.DataFrame(rows, columns=["id", "frame", "t_s", "x_m", "y_m"])


def test_straight_walkers_pde_beats_frozen_and_constant_velocity_is_exact():
    df = straight_walkers()
    cfg = FlowConfig(horizon=4.0)
    errors = prediction_errors(df, config=cfg, t0s=np.array([1.0, 2.0]), horizons=(1.0, 2.0, 4.0))
    assert set(errors["method"]) == {"pde", "frozen", "constant_velocity"}
    assert (errors["n0"] == 6).all()
    table = summarise(errors)["density_error"]
    for h in (1.0, 2.0, 4.0):
        assert table.loc[h, "constant_velocity"] < 0.02  # the people do walk at constant velocity
        assert table.loc[h, "pde"] < 0.5 * table.loc[h, "frozen"]
    assert table["frozen"].min() > 0.5


def test_recording_grid_covers_every_position():
    df = straight_walkers()
    g = recording_grid(df, resolution=0.25, margin=0.5)
    assert g.contains(df[["x_m", "y_m"]].to_numpy()).all()


@pytest.mark.shared_data
@pytest.mark.parametrize(
    "name, step",
    [("eth_ucy/crowds_zara01.txt", 24.0), ("juelich/corridor_uni_UNI_CORR_500_01.txt", 12.0)],
)
def test_real_recordings_pde_beats_the_frozen_field_at_every_horizon(shared_data, name, step):
    df = read_trajectories(shared_data / name)
    ts = frame_times(df)
    errors = prediction_errors(df, config=FlowConfig(), t0s=np.arange(ts[0] + 1.0, ts[-1] - 8.0, step))
    table = summarise(errors)["density_error"]
    for h in (1.0, 2.0, 4.0, 8.0):
        assert table.loc[h, "pde"] < 0.8 * table.loc[h, "frozen"], table


@pytest.mark.shared_data
def test_juelich_corner_with_its_walls_beats_both_baselines_up_to_4_s(shared_data):
    from mipcli.trajectories import read_jps_geometry

    df = read_trajectories(shared_data / "juelich" / "corner_traj_16fps.txt")
    smap = read_jps_geometry(shared_data / "juelich" / "corner_geo.xml", inside=df[["x_m", "y_m"]].to_numpy())
    ts = frame_times(df)
    errors = prediction_errors(df, config=FlowConfig(), t0s=np.arange(ts[0] + 1.0, ts[-1] - 8.0, 4.0),
                               horizons=(2.0, 4.0), static_map=smap)
    table = summarise(errors)["density_error"]
    for h in (2.0, 4.0):
        assert table.loc[h, "pde"] < table.loc[h, "constant_velocity"] < table.loc[h, "frozen"], table


@pytest.mark.shared_data
def test_juelich_bottleneck_with_its_barriers_pde_beats_the_frozen_field_at_every_horizon(shared_data):
    from mipcli.flow.evaluation import bottleneck_040_c_56_map

    # a packed queue draining through a 0.5 m exit: its fields are nearly stationary, so holding
    # them is hard to beat (measured: 0.076 / 0.113 / 0.182 / 0.274 against 0.079 / 0.126 / 0.207 /
    # 0.337; before the narrower transported density the PDE lost at 1-4 s)
    df = read_trajectories(shared_data / "juelich" / "bottleneck_040_c_56_h-.txt")
    ts = frame_times(df)
    errors = prediction_errors(df, config=FlowConfig(), t0s=np.arange(ts[0] + 1.0, ts[-1] - 8.0, 2.0),
                               static_map=bottleneck_040_c_56_map())
    table = summarise(errors)["density_error"]
    for h in (1.0, 2.0, 4.0, 8.0):
        assert table.loc[h, "pde"] < table.loc[h, "frozen"], table
    assert table.loc[8.0, "pde"] < 0.85 * table.loc[8.0, "frozen"]
