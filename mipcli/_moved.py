"""Old import paths kept for one release after a module moved (issue 17): importing the old
module warns once, and each name looked up on it warns and comes from its new home."""

from __future__ import annotations

import importlib
import warnings
from typing import Any, Callable


def moved(old: str, *homes: str) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for the deprecated module ``old``, whose names now live in
    ``homes`` (searched in order). Also warns that ``old`` itself is deprecated."""
    warnings.warn(f"{old} is deprecated and will be removed in the next release; import from "
                  f"{' or '.join(homes)} instead", DeprecationWarning, stacklevel=3)

    def __getattr__(name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        for home in homes:
            module = importlib.import_module(home)
            if hasattr(module, name):
                warnings.warn(f"{old}.{name} is deprecated; use {home}.{name}", DeprecationWarning, stacklevel=2)
                return getattr(module, name)
        raise AttributeError(f"module {old!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        names: set[str] = set()
        for home in homes:
            names.update(n for n in dir(importlib.import_module(home)) if not n.startswith("__"))
        return sorted(names)

    return __getattr__, __dir__
