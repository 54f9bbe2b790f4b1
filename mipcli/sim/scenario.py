"""Scenarios: geometry, pedestrian flows and the robot's task, read from TOML data files.

A scenario file holds one geometry (obstacle polygons, bounds), its flows (sources, routes, rates)
and one or more robot *modes* (``[modes.DT]``, ``[modes.UT]``: start pose and goal). Each mode gives
a scenario ``NAME-MODE``; when the file has flows marked ``minor = true`` (a minor counterflow),
each mode also gives ``NAME-MODE-CF`` with those flows switched on (they are off otherwise). The
package ships the paper's geometries in ``mipcli/sim/scenarios/``; a user's file works the same way
(``path.toml`` selects its first mode, ``path.toml:UT-CF`` a named variant).

File layout (units: m, s, rad; coordinates in the world frame)::

    name = "NC"
    description = "..."
    bounds = [xmin, ymin, xmax, ymax]       # simulated area; pedestrians leaving it are removed
    time_limit = 60.0                       # s, episode time limit
    warmup = 30.0                           # s of crowd simulation before the robot starts
    distracted_fraction = 0.2               # share of distracted pedestrians (notice the robot late, at short range)
    goal_tolerance = 0.5                    # m
    obstacles = [[[x, y], ...], ...]        # polygons
    [[flows]]
    name = "main"
    rate = 1.2                              # pedestrians per second (Poisson arrivals)
    source = [[x0, y0], [x1, y1]]           # spawn segment
    route = [[x, y], [x, y, width], ...]    # waypoints; the last is the sink; width = lateral spread
    lane_width = 2.0                        # default width of a waypoint
    minor = false                           # a minor counterflow (only in -CF variants)
    rider_fraction = 0.0                    # share of arrivals that are riders (e-bikes)
    group_fraction = 0.0                    # share of arrivals that are groups of 2-3
    [modes.DT]
    start = [x, y, theta]
    goal = [x, y]
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from mipcli.config import build
from mipcli.errors import ConfigError, InputError
from mipcli.geometry import StaticMap


@dataclass(frozen=True, kw_only=True)
class Flow:
    """A stream of pedestrians from a source segment along a route to a sink (the last waypoint)."""

    name: str
    rate: float  # pedestrians per second
    source: tuple[tuple[float, float], tuple[float, float]]
    route: tuple[tuple[float, ...], ...]
    lane_width: float = 1.0  # m, default lateral spread of each waypoint
    minor: bool = False
    rider_fraction: float = 0.0
    group_fraction: float = 0.0
    group_size: tuple[int, int] = (2, 3)
    start_time: float = -1e9  # s; arrivals only within [start_time, end_time)
    end_time: float = 1e9


@dataclass(frozen=True, kw_only=True)
class RobotMode:
    start: tuple[float, float, float]  # x, y, theta
    goal: tuple[float, float]


@dataclass(frozen=True, kw_only=True)
class _ScenarioFile:
    """The schema of a scenario file (checked key by key by mipcli.config.build)."""

    name: str
    description: str = ""
    bounds: tuple[float, float, float, float]
    time_limit: float = 60.0
    warmup: float = 20.0
    distracted_fraction: float = 0.2
    goal_tolerance: float = 0.5
    wall_height: float = 2.5
    obstacles: tuple[tuple[tuple[float, float], ...], ...] = ()
    flows: tuple[Flow, ...] = ()
    modes: dict = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One runnable scenario: a geometry, its active flows and the robot's start and goal."""

    name: str  # e.g. "NC-UT-CF"
    family: str  # the file's name, e.g. "NC"
    mode: str  # e.g. "UT"
    counterflow: bool
    description: str
    bounds: tuple[float, float, float, float]
    obstacles: tuple[np.ndarray, ...]
    flows: tuple[Flow, ...]  # the active flows only
    robot_start: tuple[float, float, float]
    robot_goal: tuple[float, float]
    time_limit: float
    warmup: float
    distracted_fraction: float
    goal_tolerance: float
    wall_height: float
    source: str = ""  # where it was read from

    def static_map(self, resolution: float = 0.05) -> StaticMap:
        """The obstacles rasterised over the scenario's bounds."""
        return StaticMap.from_polygons(list(self.obstacles), bounds=self.bounds, resolution=resolution)

    def segments(self) -> np.ndarray:
        """Every obstacle edge, (s, 2, 2)."""
        segs = [np.stack([p, np.roll(p, -1, axis=0)], axis=1) for p in self.obstacles]
        return np.vstack(segs) if segs else np.empty((0, 2, 2))


def _builtin_dir():
    return resources.files("mipcli.sim") / "scenarios"


def _read_file(path: Path | str, text: str | None = None) -> _ScenarioFile:
    where = str(path)
    if text is None:
        p = Path(path)
        if not p.is_file():
            raise InputError(f"scenario file not found: {p}")
        try:
            text = p.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"scenario file {p} cannot be read: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"scenario file {where} is not valid TOML: {exc}") from None
    try:
        raw_flows = data.get("flows", [])
        if not isinstance(raw_flows, list):
            raise ConfigError("flows must be an array of tables ([[flows]])")
        data = dict(data)
        flows = tuple(build(Flow, f, where=f"flows[{k}]") for k, f in enumerate(raw_flows))
        data["flows"] = ()
        spec = build(_ScenarioFile, data, where="scenario")
        modes = {}
        raw_modes = data.get("modes", {})
        if not isinstance(raw_modes, dict):
            raise ConfigError("modes must be a table of [modes.NAME] tables")
        for mode_name, table in raw_modes.items():
            modes[mode_name] = build(RobotMode, table, where=f"modes.{mode_name}")
        spec = dataclasses.replace(spec, flows=flows, modes=modes)
    except ConfigError as exc:
        raise InputError(f"scenario file {where}: {exc.message}") from None
    problem = _validate(spec)
    if problem:
        raise InputError(f"scenario file {where}: {problem}")
    return spec


def _validate(spec: _ScenarioFile) -> str | None:
    xmin, ymin, xmax, ymax = spec.bounds
    if not (xmax > xmin and ymax > ymin):
        return "bounds must be [xmin, ymin, xmax, ymax] with xmax > xmin and ymax > ymin"
    if spec.time_limit <= 0:
        return "time_limit must be positive"
    if spec.warmup < 0:
        return "warmup must not be negative"
    if not 0.0 <= spec.distracted_fraction <= 1.0:
        return "distracted_fraction must be within [0, 1]"
    if spec.goal_tolerance <= 0:
        return "goal_tolerance must be positive"
    for k, poly in enumerate(spec.obstacles):
        if len(poly) < 3:
            return f"obstacles[{k}] needs at least 3 points"
    if not spec.modes:
        return "needs at least one robot mode ([modes.NAME] with start and goal)"
    names = set()
    for k, flow in enumerate(spec.flows):
        if flow.name in names:
            return f"flows[{k}]: duplicate flow name {flow.name!r}"
        names.add(flow.name)
        if not (flow.rate > 0 and math.isfinite(flow.rate)):
            return f"flows[{k}].rate must be a positive number of pedestrians per second"
        if not flow.route:
            return f"flows[{k}].route needs at least one waypoint"
        for w, point in enumerate(flow.route):
            if len(point) not in (2, 3):
                return f"flows[{k}].route[{w}] must be [x, y] or [x, y, width]"
            if len(point) == 3 and point[2] < 0:
                return f"flows[{k}].route[{w}] width must not be negative"
        if flow.lane_width < 0:
            return f"flows[{k}].lane_width must not be negative"
        for frac in ("rider_fraction", "group_fraction"):
            if not 0.0 <= getattr(flow, frac) <= 1.0:
                return f"flows[{k}].{frac} must be within [0, 1]"
        lo, hi = flow.group_size
        if not 2 <= lo <= hi:
            return f"flows[{k}].group_size must be [min, max] with 2 <= min <= max"
    obstacle_map = StaticMap.from_polygons([np.asarray(p) for p in spec.obstacles], bounds=spec.bounds, resolution=0.05)
    for k, flow in enumerate(spec.flows):
        for end, xy in zip(("start", "end"), flow.source):
            if not (xmin <= xy[0] <= xmax and ymin <= xy[1] <= ymax):
                return f"flows[{k}].source {end} {list(xy)} lies outside the bounds (its people would vanish at once)"
        a, b = np.asarray(flow.source, dtype=float)
        along = a[None, :] + np.linspace(0.0, 1.0, 11)[:, None] * (b - a)[None, :]
        if spec.obstacles and bool(obstacle_map.is_occupied(along).all()):
            return f"flows[{k}].source lies inside an obstacle"
    for mode_name, mode in spec.modes.items():
        for label, xy in (("start", mode.start[:2]), ("goal", mode.goal)):
            if not (xmin <= xy[0] <= xmax and ymin <= xy[1] <= ymax):
                return f"modes.{mode_name}.{label} {list(xy)} lies outside the bounds"
            if spec.obstacles and bool(obstacle_map.is_occupied(np.asarray(xy, float))):
                return f"modes.{mode_name}.{label} {list(xy)} lies inside an obstacle"
    return None


def _variants(spec: _ScenarioFile) -> list[tuple[str, str, bool]]:
    """(variant suffix, mode, counterflow) of every scenario the file defines."""
    has_minor = any(f.minor for f in spec.flows)
    out = []
    for mode in spec.modes:
        out.append((mode, mode, False))
        if has_minor:
            out.append((f"{mode}-CF", mode, True))
    return out


def _make(spec: _ScenarioFile, mode: str, counterflow: bool, source: str) -> Scenario:
    m = spec.modes[mode]
    suffix = f"{mode}-CF" if counterflow else mode
    return Scenario(
        name=f"{spec.name}-{suffix}",
        family=spec.name,
        mode=mode,
        counterflow=counterflow,
        description=spec.description,
        bounds=spec.bounds,
        obstacles=tuple(np.asarray(p, dtype=float) for p in spec.obstacles),
        flows=tuple(f for f in spec.flows if counterflow or not f.minor),
        robot_start=tuple(map(float, m.start)),
        robot_goal=tuple(map(float, m.goal)),
        time_limit=spec.time_limit,
        warmup=spec.warmup,
        distracted_fraction=spec.distracted_fraction,
        goal_tolerance=spec.goal_tolerance,
        wall_height=spec.wall_height,
        source=source,
    )


def _builtin_specs() -> list[tuple[str, _ScenarioFile]]:
    out = []
    for entry in sorted(_builtin_dir().iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            out.append((entry.name, _read_file(f"<builtin>/{entry.name}", entry.read_text())))
    return out


_MODE_TEXT = {"DT": "robot downstream (with the main flow)", "UT": "robot upstream (against the main flow)"}


def list_scenarios() -> pd.DataFrame:
    """Every built-in scenario: name, family, mode, counterflow, flows, robot (its task in words),
    time limit, description, file."""
    rows = []
    for fname, spec in _builtin_specs():
        for suffix, mode, cf in _variants(spec):
            flows = [f.name for f in spec.flows if cf or not f.minor]
            rows.append(
                {
                    "name": f"{spec.name}-{suffix}",
                    "family": spec.name,
                    "mode": mode,
                    "counterflow": cf,
                    "flows": ", ".join(flows),
                    "robot": _MODE_TEXT.get(mode, f"robot mode {mode}") + (", with the minor counterflow" if cf else ""),
                    "time_limit": spec.time_limit,
                    "description": spec.description,
                    "file": fname,
                }
            )
    return pd.DataFrame(rows)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name (``NC-UT-CF``) or a file (``my.toml`` or ``my.toml:UT-CF``)."""
    text = str(name_or_path)
    path_part, variant = text, None
    if ":" in text and text.rsplit(":", 1)[0].endswith(".toml"):
        path_part, variant = text.rsplit(":", 1)
    if path_part.endswith(".toml") or Path(path_part).is_file():
        spec = _read_file(path_part)
        variants = _variants(spec)
        if variant is None:
            suffix, mode, cf = variants[0]
        else:
            match = [v for v in variants if v[0] == variant]
            if not match:
                raise InputError(
                    f"scenario file {path_part} has no variant {variant!r}; it has: {', '.join(v[0] for v in variants)}"
                )
            suffix, mode, cf = match[0]
        return _make(spec, mode, cf, source=str(path_part))
    for fname, spec in _builtin_specs():
        for suffix, mode, cf in _variants(spec):
            if f"{spec.name}-{suffix}".lower() == text.lower():
                return _make(spec, mode, cf, source=f"builtin:{fname}")
    known = list_scenarios()["name"].tolist()
    raise InputError(f"unknown scenario {text!r}: not a file and not one of {', '.join(known)}")
