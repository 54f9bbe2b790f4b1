"""Episode scores <-> ``mip_msgs/msg/EpisodeMetrics`` (topic ``/mip/metrics``, docs/topics.md).

One message per episode; its fields are the columns of :data:`mipcli.metrics.COLUMNS`, in that
order, so a score row survives the round trip exactly (NaN included).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from mipcli.log.messages import header, new, to_sec
from mipcli.metrics.score import COLUMNS, NUMERIC_COLUMNS
from mipcli.metrics.table import rows_to_frame

MSGTYPE = "mip_msgs/msg/EpisodeMetrics"
TOPIC = "/mip/metrics"
_STRINGS = ("episode", "scenario", "policy", "outcome", "outcome_source", "missing", "warnings")


def row_to_msg(row: pd.Series | dict[str, Any], *, time: float) -> Any:
    """One score row (a Series or dict with the :data:`COLUMNS`) as an EpisodeMetrics message
    stamped ``time`` (s)."""
    get = row.get
    seed = get("seed")
    fields: dict[str, Any] = {name: str(get(name) or "") for name in _STRINGS}
    fields["seed"] = -1 if seed is None or (isinstance(seed, float) and not np.isfinite(seed)) else int(seed)
    for name in NUMERIC_COLUMNS:
        value = get(name)
        fields[name] = float("nan") if value is None else float(value)
    fields["partial"] = bool(get("partial"))
    return new(MSGTYPE, header=header(float(time), ""), **fields)


def msg_to_row(msg: Any) -> dict[str, Any]:
    """An EpisodeMetrics message as a score row dict (seed NaN when -1), keys in COLUMNS order."""
    row: dict[str, Any] = {}
    for name in COLUMNS:
        # A message written before a column existed (an older schema, embedded in its log) lacks it.
        value = getattr(msg, name, float("nan") if name in NUMERIC_COLUMNS else "")
        if name == "seed":
            value = float("nan") if int(value) < 0 else int(value)
        elif name in NUMERIC_COLUMNS:
            value = float(value)
        elif name == "partial":
            value = bool(value)
        else:
            value = str(value)
        row[name] = value
    return row


def msg_time(msg: Any) -> float:
    """Header stamp, s."""
    return to_sec(msg.header)


__all__ = ["MSGTYPE", "TOPIC", "row_to_msg", "msg_to_row", "msg_time", "rows_to_frame"]
