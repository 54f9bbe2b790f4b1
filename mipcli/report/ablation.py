"""The ablation figures of the paper (Figs. 8-10) from a scores table with sweep variants.

``mip bench --sweep max_speed=1.0,1.5`` names each episode's method ``mip@robot.max_speed=1.5``
(:meth:`mipcli.bench.grid.EpisodeSpec.variant`). This module reads those names back, finds the
swept parameters and draws, for every swept parameter:

- :func:`rates_figure` (the paper's Fig. 8): success, timeout and collision rate (%) against the
  parameter's value, as lines with Wilson 95 % bands;
- :func:`execution_time_figure` (Fig. 9): the mean execution time (s) of the episodes that
  reached the goal, as bars with a Student-t 95 % interval;
- :func:`interactions_figure` (Fig. 10): freezing events and frontal interactions per episode,
  as paired bars with Student-t 95 % intervals (the paper gives totals over its 40 trials; per
  episode compares points with different episode counts fairly).

Episodes are pooled over the scenarios of a point (the paper pools "various scenarios"); the
scenarios are named in every panel's title and in the ``scenarios`` column of the numbers.

A *series* is one parameter varied with everything else fixed. A variant with two overrides
(``--sweep max_speed=1,1.5 --sweep horizon=2,4``, the product) belongs to two series: the first
parameter at each value of the second and the second at each value of the first, so a product
sweep gives one panel per value of the other parameter. A variant with more than two overrides
is refused (filter the table to a two-parameter slice first).

The unswept method of the same base (``mip`` beside ``mip@...``) is drawn as a hollow marker at
the parameter's default value (the dataclass default of :mod:`mipcli.planning.config`,
:mod:`mipcli.robot` or :class:`mipcli.sim.SimParams`) in series without other overrides, over the
scenarios of the sweep only; the scores cannot say which config a run used, so this assumes the
unswept rows ran at the default config (``baseline=False`` leaves them out).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from mipcli.errors import DataError
from mipcli.metrics.aggregate import mean_interval, wilson_interval

# The shorthands of `mip bench --sweep` (mipcli.bench.grid.SWEEP_ALIASES), repeated so that the
# report does not import the benchmark's runner; tests check they agree.
SWEEP_ALIASES = {
    "max_speed": "robot.max_speed",
    "horizon": "planner.candidates.horizon",
    "ratio": "planner.w_idp",
}
# Axis labels of the paper's parameters; any other key is labelled by itself.
PARAMETER_LABELS = {
    "robot.max_speed": "max speed (m/s)",
    "planner.candidates.max_speed": "planner max speed (m/s)",
    "planner.candidates.horizon": "partial-trajectory horizon (s)",
    "planner.w_idp": "IDP:FDP ratio (w_idp, w_fdp = 1)",
}
RATE_METRICS = (("success", "success"), ("timeout", "timeout"), ("collision", "collision"))
COUNT_METRICS = (("freezing_count", "freezing"), ("frontal_interactions", "frontal interactions"))
REQUIRED_COLUMNS = ("scenario", "policy", "success", "timeout", "collision", "execution_time_s", "freezing_count",
                    "frontal_interactions")
_COLOURS = {"success": "#55a868", "timeout": "#dd8452", "collision": "#c44e52", "execution_time_s": "#4c72b0",
            "freezing": "#8172b3", "frontal interactions": "#937860"}

_BAR_LABELS = {"execution_time_s": "mean over the episodes that reached the goal"}


class AblationError(DataError):
    """The scores cannot be read as an ablation (a missing column, a variant that does not parse,
    too many parameters in one variant)."""


def _number(text: str) -> object:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_variant(text: str) -> tuple[str, tuple[tuple[str, object], ...]]:
    """``mip@robot.max_speed=1.5`` -> ``("mip", (("robot.max_speed", 1.5),))``; a method without
    ``@`` has no overrides. Keys may be the sweep shorthands (``max_speed``, ``horizon``,
    ``ratio``: :data:`SWEEP_ALIASES`) or dotted ``section.key``; values are numbers where they
    parse (int, then float), else strings."""
    base, sep, rest = str(text).partition("@")
    base = base.strip()
    if not base:
        raise AblationError(f"method {text!r}: no policy before '@'")
    if not sep:
        return base, ()
    overrides = []
    for item in rest.split(","):
        key, eq, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not key or not value:
            raise AblationError(f"method {text!r}: {item!r} is not key=value (expected e.g. mip@robot.max_speed=1.5)")
        key = SWEEP_ALIASES.get(key, key)
        if "." not in key:
            raise AblationError(f"method {text!r}: key {key!r} must be section.key or one of "
                                f"{', '.join(SWEEP_ALIASES)}")
        overrides.append((key, _number(value)))
    keys = [k for k, _ in overrides]
    if len(set(keys)) != len(keys):
        raise AblationError(f"method {text!r}: a key appears twice")
    return base, tuple(overrides)


def has_sweeps(scores: pd.DataFrame) -> bool:
    """Whether any method of ``scores`` is a sweep variant (``policy@key=value``)."""
    return "policy" in scores.columns and scores["policy"].astype(str).str.contains("@", regex=False).any()


@dataclass(frozen=True)
class Series:
    """One parameter varied with the rest fixed: ``base`` policy, the swept ``parameter``
    (dotted key), the ``fixed`` other overrides, and per value (sorted) its method name."""

    base: str
    parameter: str
    fixed: tuple[tuple[str, object], ...]
    values: tuple[object, ...]
    variants: tuple[str, ...]

    @property
    def label(self) -> str:
        """``mip: robot.max_speed`` plus the fixed overrides, e.g. ``(planner.w_idp=5)``."""
        fixed = ", ".join(f"{k}={_text(v)}" for k, v in self.fixed)
        return f"{self.base}: {self.parameter}" + (f" ({fixed})" if fixed else "")


def _text(value: object) -> str:
    """A value as the variant names write it (``1.0`` stays ``1.0``)."""
    return str(value)


def _sort_key(value: object) -> tuple:
    return (0, float(value), "") if isinstance(value, (int, float)) else (1, 0.0, str(value))


def _same(a: object, b: object) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) == float(b)
    return a == b


def sweep_series(scores: pd.DataFrame) -> list[Series]:
    """Every series of the sweep variants in ``scores`` (see the module's docstring), in order of
    base policy, parameter (the paper's speed, horizon, ratio first) and fixed overrides; a
    parameter seen at a single value makes no series. Raises :class:`AblationError` for a table
    without the needed columns, a variant that does not parse or one with more than two
    overrides."""
    missing = [c for c in REQUIRED_COLUMNS if c not in scores.columns]
    if missing:
        raise AblationError(f"the scores have no column {', '.join(missing)}: an ablation needs "
                            f"{', '.join(REQUIRED_COLUMNS)} (a `mip bench` or `mip score` table)")
    groups: dict[tuple, dict[float | str, str]] = {}
    for name in sorted(set(scores["policy"].astype(str))):
        base, overrides = parse_variant(name)
        if len(overrides) > 2:
            raise AblationError(f"method {name!r} overrides {len(overrides)} parameters: the ablation figures take one "
                                "or two (a product sweep); filter the table to a two-parameter slice first")
        for i, (key, value) in enumerate(overrides):
            fixed = tuple(sorted(o for j, o in enumerate(overrides) if j != i))
            points = groups.setdefault((base, key, fixed), {})
            for known in points:
                if _same(known, value):
                    raise AblationError(f"methods {points[known]!r} and {name!r} are the same sweep point")
            points[value] = name
    out = []
    # The paper's order (speed, horizon, ratio), then any other key by name.
    order = {key: i for i, key in enumerate(SWEEP_ALIASES.values())}
    def rank(item):
        base, key, fixed = item[0]
        return base, order.get(key, len(order)), key, str(fixed)

    for (base, key, fixed), points in sorted(groups.items(), key=rank):
        if len(points) < 2:
            continue
        values = sorted(points, key=_sort_key)
        out.append(Series(base=base, parameter=key, fixed=fixed, values=tuple(values),
                          variants=tuple(points[v] for v in values)))
    return out


def default_value(parameter: str, base: str) -> object | None:
    """The default of a dotted config key for policy ``base``: ``robot.*`` from the default robot
    model, ``sim.*`` from SimParams, ``planner.*`` from the mip planner's PlannerConfig (mip
    policies only); None when unknown."""
    head, _, rest = parameter.partition(".")
    if head == "robot":
        from mipcli.robot import robot_from_config

        obj: object = robot_from_config({})
    elif head == "sim":
        from mipcli.sim import SimParams

        obj = SimParams()
    elif head == "planner" and base.startswith("mip"):
        from mipcli.planning.config import PlannerConfig

        obj = PlannerConfig()
    else:
        return None
    for part in rest.split("."):
        if not dataclasses.is_dataclass(obj) or not hasattr(obj, part):
            return None
        obj = getattr(obj, part)
    return obj if isinstance(obj, (int, float, str)) and not isinstance(obj, bool) else None


def _point_rows(part: pd.DataFrame, *, confidence: float) -> list[dict]:
    """The numbers of one point: rates (% with Wilson), execution time over the successful
    episodes (s, t interval), freezing and frontal interactions per episode (t interval, cut at 0)."""
    rows = []
    n = len(part)
    for column, name in RATE_METRICS:
        v = part[column].to_numpy(dtype=float)
        v = v[np.isfinite(v)]
        k = int(round(v.sum()))
        lo, hi = wilson_interval(successes=k, n=int(v.size), confidence=confidence)
        rows.append({"figure": "rates", "metric": name, "episodes": int(v.size), "count": k,
                     "mean": 100.0 * k / v.size if v.size else np.nan, "ci_low": 100.0 * lo, "ci_high": 100.0 * hi})
    ok = part["success"].to_numpy(dtype=float) == 1
    t = part["execution_time_s"].to_numpy(dtype=float)[ok]
    t = t[np.isfinite(t)]
    mean, lo, hi = mean_interval(values=t, confidence=confidence)
    rows.append({"figure": "execution_time", "metric": "execution_time_s", "episodes": int(t.size),
                 "count": int(t.size), "mean": mean, "ci_low": max(lo, 0.0) if np.isfinite(lo) else lo, "ci_high": hi})
    for column, name in COUNT_METRICS:
        v = part[column].to_numpy(dtype=float)
        v = v[np.isfinite(v)]
        mean, lo, hi = mean_interval(values=v, confidence=confidence)
        rows.append({"figure": "interactions", "metric": name, "episodes": int(v.size),
                     "count": int(round(v.sum())), "mean": mean,
                     "ci_low": max(lo, 0.0) if np.isfinite(lo) else lo, "ci_high": hi})
    for r in rows:
        r["rows"] = n
    return rows


def ablation_numbers(scores: pd.DataFrame, *, confidence: float = 0.95, baseline: bool = True) -> pd.DataFrame:
    """The numbers behind the figures, tidy: one row per series, point and metric.

    Columns: ``series`` (:attr:`Series.label`), ``base``, ``parameter``, ``fixed`` (the other
    overrides as text), ``value``, ``point`` ("sweep", or "baseline" for the unswept method at
    the default value), ``method``, ``scenarios`` (comma-separated, pooled), ``figure``
    ("rates", "execution_time", "interactions"), ``metric``, ``episodes`` (the values the mean
    is over: all episodes for rates and counts, the successful ones for execution time),
    ``count`` (successes / total count), ``mean``, ``ci_low``, ``ci_high`` (rates in %, Wilson;
    execution time s and counts per episode, Student t), ``rows`` (episodes of the point).
    Raises :class:`AblationError` when there is no series."""
    series = sweep_series(scores)
    if not series:
        raise AblationError("no swept parameter: the scores have no two sweep variants that differ in one parameter "
                            "(methods like mip@robot.max_speed=1.0 and mip@robot.max_speed=1.5)")
    policy = scores["policy"].astype(str)
    rows = []
    for s in series:
        sweep_scenarios = sorted(set(scores.loc[policy.isin(s.variants), "scenario"].astype(str)))
        points = [(v, name, "sweep") for v, name in zip(s.values, s.variants)]
        default = default_value(s.parameter, s.base) if baseline and not s.fixed else None
        if default is not None and (policy == s.base).any():
            points.append((default, s.base, "baseline"))
        for value, name, kind in points:
            part = scores[(policy == name) & scores["scenario"].astype(str).isin(sweep_scenarios)]
            if part.empty:
                continue
            scen = ",".join(sorted(set(part["scenario"].astype(str))))
            for r in _point_rows(part, confidence=confidence):
                rows.append({"series": s.label, "base": s.base, "parameter": s.parameter,
                             "fixed": ", ".join(f"{k}={_text(v)}" for k, v in s.fixed), "value": value,
                             "point": kind, "method": name, "scenarios": scen, **r})
    columns = ["series", "base", "parameter", "fixed", "value", "point", "method", "scenarios", "figure", "metric",
               "episodes", "count", "mean", "ci_low", "ci_high", "rows"]
    numbers = pd.DataFrame(rows, columns=columns)
    # Values as the variants name them (an int stays an int beside another series' floats).
    numbers["value"] = pd.Series([r["value"] for r in rows], index=numbers.index, dtype=object)
    return numbers


def _tick(value: object, parameter: str) -> str:
    text = _text(value)
    if parameter == "planner.candidates.horizon" and isinstance(value, (int, float)) and float(value) == 0.0:
        return text + "\n(FDP only)"
    return text


def _ticks_with_default(ticks: list[tuple[float, object]], default: object | None) -> list[tuple[float, object]]:
    """The swept (x, value) ticks plus the unswept default's (the hollow marker's), sorted by x;
    an integral default among integer sweep values is written like them (5, not 5.0)."""
    out = list(ticks)
    if default is not None and float(default) not in {float(t) for t, _ in ticks}:
        if float(default).is_integer() and all(isinstance(v, int) for _, v in ticks):
            default = int(default)
        out.append((float(default), default))
    return sorted(out, key=lambda tv: float(tv[0]))


def _positions(values: list[object]) -> tuple[np.ndarray, bool]:
    """x positions: the values themselves when all are numbers (lines keep the spacing), else
    0, 1, 2, ...; and whether they are numeric."""
    if all(isinstance(v, (int, float)) for v in values):
        return np.array([float(v) for v in values]), True
    return np.arange(len(values), dtype=float), False


def _panels(numbers: pd.DataFrame, figure: str, title: str) -> tuple[Figure, list[tuple[object, pd.DataFrame]]]:
    part = numbers[numbers["figure"] == figure]
    labels = list(dict.fromkeys(part["series"]))
    cols = min(len(labels), 2)
    rows = -(-len(labels) // cols)
    fig = Figure(figsize=(max(5.2 * cols, 6.4), 3.4 * rows + 0.9), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[len(labels):]:
        ax.set_visible(False)
    fig.suptitle(title)
    return fig, [(ax, part[part["series"] == label]) for ax, label in zip(axes, labels)]


def _legend(fig: Figure) -> None:
    """One legend under the panels (never over the data), with every panel's entries once."""
    entries: dict[str, object] = {}
    for ax in fig.axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    if entries:
        fig.legend(list(entries.values()), list(entries), loc="outside lower center", ncols=min(len(entries), 4),
                   fontsize=8, frameon=False)


def _panel_title(ax, data: pd.DataFrame) -> None:
    first = data.iloc[0]
    sweep = data[data["point"] == "sweep"]
    n = sorted(set(sweep["rows"].astype(int)))
    per_point = f"{n[0]}" if len(n) == 1 else f"{n[0]}-{n[-1]}"
    ax.set_title(f"{first['series']}\n{first['scenarios']}, {per_point} episodes per point", fontsize=9)
    ax.set_xlabel(PARAMETER_LABELS.get(first["parameter"], first["parameter"]))
    ax.grid(alpha=0.3)
    ax._mip_data = True  # noqa: SLF001 - a mark for plots.save_figure's blank-plot check


def _sweep_values(data: pd.DataFrame) -> list[object]:
    return list(dict.fromkeys(data.loc[data["point"] == "sweep", "value"]))


def _baseline_note(data: pd.DataFrame) -> str:
    b = data[data["point"] == "baseline"]
    return f"{b['method'].iloc[0]} (unswept, default {_text(b['value'].iloc[0])})" if len(b) else ""


def rates_figure(numbers: pd.DataFrame) -> Figure:
    """Fig. 8: per series, success / timeout / collision rate (%) against the value, lines with
    Wilson bands; the unswept method as hollow markers at the default value."""
    fig, panels = _panels(numbers, "rates", "Success, timeout and collision rate (95 % Wilson bands)")
    for ax, data in panels:
        values = _sweep_values(data)
        x, numeric = _positions(values)
        for _, name in RATE_METRICS:
            m = data[(data["metric"] == name) & (data["point"] == "sweep")].set_index("value").loc[values]
            colour = _COLOURS[name]
            ax.plot(x, m["mean"], "o-", color=colour, label=name)
            ax.fill_between(x, m["ci_low"], m["ci_high"], color=colour, alpha=0.15, lw=0)
            b = data[(data["metric"] == name) & (data["point"] == "baseline")]
            if len(b) and numeric:
                ax.errorbar(float(b["value"].iloc[0]), b["mean"].iloc[0], yerr=_error(b.iloc[0]), fmt="D",
                            mfc="white", color=colour, capsize=3)
        if _baseline_note(data) and numeric:
            ax.plot([], [], "D", mfc="white", color="0.3", label=_baseline_note(data))
        base = data[data["point"] == "baseline"]
        default = base["value"].iloc[0] if len(base) and numeric else None
        ticks = _ticks_with_default(list(zip(x, values)), default)
        ax.set_xticks([t for t, _ in ticks], [_tick(v, data["parameter"].iloc[0]) for _, v in ticks])
        ax.set_ylim(-3, 103)
        ax.set_ylabel("rate (%)")
        _panel_title(ax, data)
    _legend(fig)
    return fig


def _error(r: pd.Series) -> list[list[float]] | None:
    """matplotlib's yerr of one row (None without an interval)."""
    if not np.isfinite(r["ci_low"]):
        return None
    return [[r["mean"] - r["ci_low"]], [r["ci_high"] - r["mean"]]]


def _bars(ax, data: pd.DataFrame, metrics: list[str], *, empty_text: str, counts: bool = False) -> None:
    """Grouped bars, one group per value (sorted) and one bar per metric; the unswept method
    hatched, at its own value or, when that value is swept too, as a narrow bar beside it;
    ``counts`` writes each bar's number of episodes (n) at its foot."""
    values = sorted(dict.fromkeys(data["value"]), key=_sort_key)
    at = {i: data["value"].map(lambda u, v=v: _same(u, v)) for i, v in enumerate(values)}
    only_baseline = [(data.loc[at[i], "point"] == "baseline").all() for i in range(len(values))]
    labels = [_tick(v, data["parameter"].iloc[0]) + ("\nunswept" if only_baseline[i] else "")
              for i, v in enumerate(values)]
    width = 0.8 / len(metrics)
    for j, name in enumerate(metrics):
        colour = _COLOURS[name]
        for i in range(len(values)):
            rows = data[at[i] & (data["metric"] == name)]
            shared = set(rows["point"]) == {"sweep", "baseline"}
            for kind in ("sweep", "baseline"):
                r = rows[rows["point"] == kind]
                if r.empty:
                    continue
                r = r.iloc[0]
                w = width / 2 if shared else width
                pos = i - 0.4 + width * j + (w / 2 if not shared or kind == "sweep" else 1.5 * w)
                if not np.isfinite(r["mean"]):
                    ax.text(pos, 0, empty_text, rotation=90, ha="center", va="bottom", fontsize=7, color="0.4")
                    continue
                hollow = kind == "baseline"
                ax.bar(pos, r["mean"], width=w, color="white" if hollow else colour, edgecolor=colour,
                       hatch="//" if hollow else None, yerr=_error(r), capsize=3,
                       label=_BAR_LABELS.get(name, name) if kind == "sweep" and i == 0 else None)
                if counts:
                    ax.text(pos, 0, f"n={int(r['episodes'])}", ha="center", va="bottom", fontsize=8,
                            color="0.2" if hollow else "white")
    if _baseline_note(data):
        ax.add_patch(Rectangle((0, 0), 0, 0, facecolor="white", edgecolor="0.3", hatch="//",
                               label=_baseline_note(data)))  # a legend entry, no area
    ax.set_xticks(np.arange(len(values)), labels)
    ax.set_xlim(-0.6, len(values) - 0.4)


def execution_time_figure(numbers: pd.DataFrame) -> Figure:
    """Fig. 9: per series, the mean execution time (s) of the episodes that reached the goal, bars
    with a Student-t 95 % interval ("no goal" where none did; no interval from one episode); the
    unswept method as a hatched bar."""
    fig, panels = _panels(numbers, "execution_time",
                          "Execution time of the episodes that reached the goal (mean, 95 % t interval)")
    for ax, data in panels:
        _bars(ax, data, ["execution_time_s"], empty_text="no goal", counts=True)
        ax.set_ylabel("execution time (s)")
        _panel_title(ax, data)
    _legend(fig)
    return fig


def interactions_figure(numbers: pd.DataFrame) -> Figure:
    """Fig. 10: per series, freezing events and frontal interactions per episode, paired bars with
    Student-t 95 % intervals; the unswept method hatched."""
    fig, panels = _panels(numbers, "interactions",
                          "Freezing and frontal interactions per episode (mean, 95 % t interval)")
    for ax, data in panels:
        _bars(ax, data, [name for _, name in COUNT_METRICS], empty_text="-")
        ax.set_ylabel("per episode")
        _panel_title(ax, data)
    _legend(fig)
    return fig


def numbers_table(numbers: pd.DataFrame) -> pd.DataFrame:
    """The numbers as a readable table: one row per series and point, the rates as ``% [low,
    high] (k/n)``, the execution time and counts as ``mean [low, high]``."""
    def cell(r: pd.Series) -> str:
        if not np.isfinite(r["mean"]):
            return "-"
        ci = f" [{r['ci_low']:.1f}, {r['ci_high']:.1f}]" if np.isfinite(r["ci_low"]) else ""
        if r["figure"] == "rates":
            return f"{r['mean']:.0f}{ci} ({r['count']}/{r['episodes']})"
        if r["figure"] == "execution_time":
            return f"{r['mean']:.1f}{ci} (n={r['episodes']})"
        return f"{r['mean']:.2f}{ci}"

    titles = {"success": "Success (%)", "timeout": "Timeout (%)", "collision": "Collision (%)",
              "execution_time_s": "Execution time, goals (s)", "freezing": "Freezing / ep",
              "frontal interactions": "Frontal / ep"}
    out = []
    for (label, method, point), part in numbers.groupby(["series", "method", "point"], sort=False):
        first = part.iloc[0]
        row = {"Series": label, "Value": _text(first["value"]) + (" (unswept)" if point == "baseline" else ""),
               "Method": method, "Scenarios": first["scenarios"], "Episodes": str(int(first["rows"]))}
        for _, r in part.iterrows():
            row[titles[r["metric"]]] = cell(r)
        out.append(row)
    return pd.DataFrame(out)


@dataclass
class AblationSection:
    """What the report shows: the three figures, the table of the numbers, the tidy numbers and a
    note (the pooling, the interval kinds, the baseline rule), or only a ``note`` saying why
    there is no figure (an :class:`AblationError`'s message)."""

    figures: list = field(default_factory=list)
    table: object | None = None
    numbers: pd.DataFrame | None = None
    note: str = ""


def ablation_section(scores: pd.DataFrame, *, folder, confidence: float = 0.95) -> AblationSection:
    """The report's Ablation section: ``ablation_rates``, ``ablation_execution_time`` and
    ``ablation_interactions`` (PNG + SVG in ``folder``), ``ablation.csv`` (the tidy numbers) and
    the table; a table that cannot be read as an ablation gives the reason as the note instead
    of failing the whole report."""
    from mipcli.report.plots import save_figure
    from mipcli.report.tables import Table

    try:
        numbers = ablation_numbers(scores, confidence=confidence)
    except AblationError as exc:
        return AblationSection(note=f"No ablation figures: {exc.message}")
    numbers.to_csv(folder / "ablation.csv", index=False, float_format="%.10g")
    figures = [
        save_figure(rates_figure(numbers), folder=folder, name="ablation_rates",
                    caption="Ablation (the paper's Fig. 8): success, timeout and collision rate against each swept "
                            "parameter, Wilson 95 % bands"),
        save_figure(execution_time_figure(numbers), folder=folder, name="ablation_execution_time",
                    caption="Ablation (Fig. 9): mean execution time of the episodes that reached the goal, "
                            "Student-t 95 % interval"),
        save_figure(interactions_figure(numbers), folder=folder, name="ablation_interactions",
                    caption="Ablation (Fig. 10): freezing events and frontal interactions per episode, "
                            "Student-t 95 % interval"),
    ]
    cells = numbers_table(numbers)
    table = Table(cells=cells, best=pd.DataFrame(False, index=cells.index, columns=cells.columns), data=numbers)
    note = ("Each point pools the episodes of the named scenarios; rates in % with the Wilson interval "
            "(successes/episodes in parentheses), execution time over the episodes that reached the goal, "
            "freezing and frontal interactions per episode, with Student-t intervals. A method without '@' of "
            "the same policy is drawn hollow at the parameter's default value, assuming it ran at the default "
            "config. The numbers: ablation.csv.")
    return AblationSection(figures=figures, table=table, numbers=numbers, note=note)


__all__ = [
    "AblationError",
    "AblationSection",
    "ablation_section",
    "PARAMETER_LABELS",
    "SWEEP_ALIASES",
    "Series",
    "ablation_numbers",
    "default_value",
    "execution_time_figure",
    "has_sweeps",
    "interactions_figure",
    "numbers_table",
    "parse_variant",
    "rates_figure",
    "sweep_series",
]
