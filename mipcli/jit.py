"""Whether numba still has to compile a module's kernels (for a note before a long first run).

Every kernel is ``njit(cache=True)``: numba compiles it on first use (the planner's and the flow
solver's take tens of seconds together) and then loads it from its on-disk cache. A kernel is
*cold* when its cache index is missing, from another numba version, or older than its source
(numba's own test, :meth:`numba.core.caching.IndexDataCacheFile._load_index`), so the next call
compiles. A cache for another CPU is not detected: that case compiles without a note.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable

# The modules whose kernels the planner uses: NID samples, IDP, passive safety, the FDP flow likelihood,
# the flow prediction.
PLANNER_KERNELS = (
    "mipcli.planning.nid", "mipcli.planning.idp", "mipcli.planning.safety", "mipcli.planning.fdp.field", "mipcli.flow.solver",
)
# The simulator's: the crowd step and its perception (a few seconds on first use).
SIM_KERNELS = ("mipcli.sim._kernels",)


# Baselines with kernels of their own.
BASELINE_KERNELS = {"risk-rrt": ("mipcli.baselines._risk_rrt_kernels",)}


def episode_kernels(policies: Iterable[str]) -> tuple[str, ...]:
    """The kernel modules a simulated episode of any of ``policies`` runs: the simulator's, the
    planner's when a ``mip`` variant is among them, and those of the baselines that have any."""
    policies = list(policies)
    planner = PLANNER_KERNELS if any(p.startswith("mip") for p in policies) else ()
    baselines = tuple(m for p in dict.fromkeys(policies) for m in BASELINE_KERNELS.get(p, ()))
    return SIM_KERNELS + planner + baselines


def cold_kernels(modules: Iterable[str]) -> list[str]:
    """``module.function`` of every cached numba kernel in ``modules`` that would compile on its
    next call; empty when numba is absent or its cache cannot be inspected."""
    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:  # numba missing: the numpy fallbacks run, nothing compiles
        return []
    cold = []
    for name in modules:
        module = importlib.import_module(name)
        for attr, obj in sorted(vars(module).items()):
            if not isinstance(obj, CPUDispatcher) or getattr(obj, "__module__", name) != name:
                continue
            if obj.targetoptions.get("inline") == "always":  # compiled into its callers, never cached alone
                continue
            try:
                index = obj._cache._cache_file._load_index()  # numba's private cache API (0.59-0.68)
            except AttributeError:  # no on-disk cache (cache=False) or another numba layout
                continue
            except Exception:  # noqa: BLE001 - an unreadable index only means numba recompiles
                index = {}
            if not index:
                cold.append(f"{name}.{attr}")
    return cold
