"""Score tables: one row per episode (:data:`mipcli.metrics.COLUMNS`) as CSV or Parquet files.

Written through a temporary file renamed on success (:mod:`mipcli.scratch`), so a failed run
leaves no half table; read back with the string columns as strings and the numeric ones as floats.
Parquet needs pyarrow (the ``parquet`` extra).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, Iterable

import pandas as pd

from mipcli.errors import InputError, OutputError
from mipcli.metrics.score import COLUMNS, NUMERIC_COLUMNS
from mipcli.scratch import output_temp_prefix, umask

TABLE_SUFFIXES = (".csv", ".parquet")


def rows_to_frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Score rows as a DataFrame with the numeric columns as floats."""
    frame = pd.DataFrame(rows, columns=COLUMNS)
    frame[NUMERIC_COLUMNS] = frame[NUMERIC_COLUMNS].astype(float)
    return frame


def is_table(path: str) -> bool:
    """Whether ``path`` names a score table (.csv / .parquet) rather than a log."""
    return Path(path).suffix.lower() in TABLE_SUFFIXES


def check_table_output(path: str, *, inputs: Iterable[str] = ()) -> Any:
    """The Path of a score-table output, or an OutputError saying why it cannot be written
    (checked before any scoring, so a long run does not fail at its end)."""
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in TABLE_SUFFIXES:
        raise OutputError(f"-o {path}: a score table must end in .csv or .parquet (or .mcap for a log)")
    for item in inputs:
        if item != "-" and Path(item).exists() and target.exists() and os.path.samefile(item, target):
            raise OutputError(f"-o {path}: the output would overwrite an input; choose another name")
    parent = target.parent
    if not parent.is_dir():
        raise OutputError(f"-o {path}: output folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"-o {path}: output folder {parent} is not writable")
    if suffix == ".parquet":
        try:
            import pyarrow  # noqa: F401, PLC0415 - optional
        except ImportError:
            raise OutputError(f"-o {path}: writing Parquet needs pyarrow (pip install 'mipcli[parquet]'); "
                              "or write .csv") from None
    return target


def write_table(frame: Any, path: str, *, inputs: Iterable[str] = ()) -> None:
    """Write scores as CSV or Parquet (by the suffix) through a temporary file renamed on success.

    Parquet needs pyarrow (the ``parquet`` extra); without it an OutputError says so.
    """
    target = check_table_output(path, inputs=inputs)
    suffix = target.suffix.lower()
    parent = target.parent
    fd, tmp = tempfile.mkstemp(prefix=output_temp_prefix(target.name), suffix=".tmp", dir=parent)
    os.close(fd)
    try:
        if suffix == ".csv":
            frame.to_csv(tmp, index=False, float_format="%.10g")
        else:
            frame.to_parquet(tmp, index=False)
        os.chmod(tmp, 0o666 & ~umask())  # mkstemp makes 0600; an output gets the user's umask like every other
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_table(path: str) -> Any:
    """A score table written by :func:`write_table` (CSV or Parquet) as a DataFrame."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{path}: no such file")
    try:
        frame = pd.read_parquet(p) if p.suffix.lower() == ".parquet" else pd.read_csv(p, keep_default_na=True)
    except ImportError:
        raise InputError(f"{path}: reading Parquet needs pyarrow (pip install 'mipcli[parquet]')") from None
    except Exception as exc:  # noqa: BLE001 - pandas raises many parser errors
        raise InputError(f"{path}: not a readable score table: {exc}") from None
    missing = [c for c in ("episode", "scenario", "policy", "outcome") if c not in frame.columns]
    if missing:
        raise InputError(f"{path}: not a score table of mip score (no column {', '.join(missing)})")
    for c in ("scenario", "policy", "episode", "outcome", "outcome_source", "missing", "warnings"):
        if c in frame.columns:
            frame[c] = frame[c].astype(object).where(frame[c].notna(), "").astype(str)
    extra = [c for c in frame.columns if c not in COLUMNS]
    return pd.concat([rows_to_frame(frame.reindex(columns=COLUMNS).to_dict("records")), frame[extra]], axis=1)


__all__ = ["TABLE_SUFFIXES", "rows_to_frame", "is_table", "check_table_output", "write_table", "read_table"]
