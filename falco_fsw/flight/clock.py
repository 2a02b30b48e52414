"""The real clock of the flight loop: time.monotonic and absolute deadlines.

Sleeping to an absolute deadline (rather than for a period) keeps the loop's rate
exact on average: a late wake-up shortens the next sleep instead of shifting every
cycle after it.
"""
from __future__ import annotations

import time

__all__ = ["MonotonicClock"]


class MonotonicClock:
    def __init__(self, spin_s: float = 0.0) -> None:
        # spin_s: the last part of a wait is busy-polled, for sub-scheduler-tick jitter
        # on a loaded host (0 = plain sleep).
        self.spin_s = float(spin_s)

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t_s: float) -> None:
        while True:
            remaining = t_s - time.monotonic()
            if remaining <= 0.0:
                return
            if remaining > self.spin_s:
                time.sleep(remaining - self.spin_s)
