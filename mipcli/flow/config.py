"""Parameters of the flow stage: the ``[flow]`` table of the configuration (docs/flow.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from mipcli.errors import ConfigError


@dataclass(frozen=True, kw_only=True)
class FundamentalDiagram:
    """Weidmann (1993)'s speed-density relation, ``[flow.diagram]``:

    V(rho) = free_speed * (1 - exp(-gamma * (1/rho - 1/rho_max))) for rho < rho_max, else 0,
    with free_speed 1.34 m/s, gamma 1.913 1/m^2 and jam density rho_max 5.4 1/m^2 (Weidmann's
    fit to pedestrian data in plane facilities).
    """

    free_speed: float = 1.34  # m/s
    gamma: float = 1.913  # 1/m^2
    rho_max: float = 5.4  # 1/m^2

    def __post_init__(self) -> None:
        for name in ("free_speed", "gamma", "rho_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"[flow.diagram] {name} must be positive, not {value!r}")


@dataclass(frozen=True, kw_only=True)
class FlowConfig:
    """Fields, prediction and output of the flow stage; every length in m, time in s.

    Fields: kernel ``radius`` R of f(r) = exp(-|r|^2/R^2)/(pi R^2), evaluated within
    ``cutoff`` * R of each pedestrian (>= 3: within R lies only 63 % of a person's mass, within 3 R
    all but e^-9), on cells of ``resolution``.

    Prediction: on cells of ``prediction_resolution`` (coarser than the fields' when larger: the
    cost of the solver goes with the cube of 1/resolution), ``horizon`` (s) of stored frames every
    ``dt``. The solver transports the crowd's density estimated with the narrower kernel
    ``transport_radius`` (<= ``radius``), and each stored frame is the kernel estimate of that
    density with the rest of the kernel, sqrt(radius^2 - transport_radius^2), so that the frames
    are estimates with ``radius`` as the fields are (a field blurred before it is funnelled through
    a narrow exit is not the blur of the people who went through). The solver sub-steps at ``cfl``
    times its positivity limit with ``scheme``
    ``"muscl"`` (second order, Koren-limited MUSCL-Hancock through all faces at once),
    ``"split"`` (the same in alternating x and y sweeps: less smearing of diagonal flows) or
    ``"upwind"`` (first order, donor cell); ``momentum`` ``"semi-lagrangian"`` (velocities taken
    from where the flow comes from, bilinearly: stable at any step, so only the mass bounds it) or
    ``"upwind"`` (first-order upwind differences, the step also bounded by every cell's |u| + |v|).
    The momentum source relaxes v toward the desired velocity
    V_des(x, rho) e(x) in ``relaxation_time``; e(x) is the observed flow direction smoothed with
    kernel radius ``desired_radius`` (where it moves faster than ``min_speed``; elsewhere the
    nearest such direction), routed around walls it would meet within ``wall_lookahead`` (the
    shortest way to the open border the walkers head for), turned along walls within
    ``wall_distance``. ``desired_speed``
    ``"weidmann"``: V_des = V(rho) of the diagram; ``"calibrated"``: the diagram's shape scaled to the
    free speed that explains the observed speed at the observed density, per cell.

    Flux into a cell is scaled down from ``congestion_onset`` * rho_max of total density to 0 at
    rho_max (a supply limit that keeps colliding streams from piling up).

    Walkers are split into ``classes`` heading sectors plus a standing class (slower than
    ``min_speed``), each with its own continuity and momentum equations (coupled through the total
    density): one velocity per cell cannot carry two opposing streams. ``classes = 1`` is the
    paper's single-velocity model.

    Grid: ``grid`` ``"auto"`` covers the map when there is one, else the region from the robot to
    its goal (plus ``margin``), else the crowd's extent plus ``margin``; ``"robot"`` a ``window`` m
    square following the robot. ``max_cells`` guards against a grid too large to compute.

    Output (``mip flowmap``): fields are written at ``output_rate`` Hz.
    """

    radius: float = 0.7
    transport_radius: float = 0.5
    cutoff: float = 3.0
    resolution: float = 0.25
    prediction_resolution: float = 0.5
    horizon: float = 8.0
    dt: float = 0.5
    cfl: float = 1.0
    scheme: Literal["muscl", "split", "upwind"] = "split"
    momentum: Literal["semi-lagrangian", "upwind"] = "semi-lagrangian"
    relaxation_time: float = 1.0
    classes: int = 4
    congestion_onset: float = 0.5
    desired_speed: Literal["calibrated", "weidmann"] = "calibrated"
    desired_radius: float = 1.5
    min_speed: float = 0.1
    wall_distance: float = 0.5
    wall_lookahead: float = 4.0
    diagram: FundamentalDiagram = field(default_factory=FundamentalDiagram)
    grid: Literal["auto", "map", "route", "crowd", "robot"] = "auto"
    margin: float = 2.0
    window: float = 20.0
    max_cells: int = 1_000_000
    output_rate: float = 1.0

    def __post_init__(self) -> None:
        positive = ("radius", "transport_radius", "resolution", "prediction_resolution", "horizon", "dt",
                    "relaxation_time", "desired_radius", "window", "output_rate")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"[flow] {name} must be positive, not {value!r}")
        for name in ("min_speed", "wall_distance", "wall_lookahead", "margin"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"[flow] {name} must be >= 0, not {value!r}")
        if self.transport_radius > self.radius:
            raise ConfigError(
                f"[flow] transport_radius ({self.transport_radius}) must not exceed radius ({self.radius})"
            )
        if not (math.isfinite(self.cutoff) and self.cutoff >= 3.0):
            raise ConfigError(f"[flow] cutoff must be at least 3 (kernel radii), not {self.cutoff!r}")
        if not (0.0 < self.cfl <= 1.0):
            raise ConfigError(f"[flow] cfl must be in (0, 1], not {self.cfl!r}")
        if self.dt > self.horizon:
            raise ConfigError(f"[flow] dt ({self.dt}) must not exceed the horizon ({self.horizon})")
        if not (0.0 <= self.congestion_onset < 1.0):
            raise ConfigError(f"[flow] congestion_onset must be in [0, 1), not {self.congestion_onset!r}")
        if self.classes < 1:
            raise ConfigError(f"[flow] classes must be at least 1, not {self.classes!r}")
        if self.max_cells < 1:
            raise ConfigError(f"[flow] max_cells must be positive, not {self.max_cells!r}")
