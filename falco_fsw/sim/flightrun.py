"""A simulated (or recorded) flight as series and a summary: what report.py and
plots.py draw from, whoever flew it (app/scenarios.py, a flight log via app/runlog.py,
`falco replay`)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import NDArray

__all__ = ["FlightRun", "COLUMNS"]

# Columns of telemetry.csv: the headline ones first, then the rest.
COLUMNS = ["t_s", "roll_deg", "pitch_deg", "yaw_deg", "roll_rate_dps", "pitch_rate_dps",
           "yaw_rate_dps", "deviation_deg", "thrust1_n", "thrust2_n", "thrust3_n", "thrust4_n",
           "altitude_m", "speed_mps"]


@dataclass
class FlightRun:
    """One flight: per-cycle series (truth and the loop's view) and summary."""
    scenario: str
    label: str                       # "rcs" or "no_rcs"
    rcs: bool
    seed: int
    n_valves: int
    series: dict[str, NDArray[Any]] = field(default_factory=dict)   # per-cycle arrays (float, int, bool)
    summary: dict[str, Any] = field(default_factory=dict)           # numbers, None, lists: JSON

    def array(self, key: str) -> NDArray[Any]:
        return np.asarray(self.series[key])
