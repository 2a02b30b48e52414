#!/usr/bin/env python3
"""Where one Monte Carlo flight's CPU time goes (docs/monte-carlo.md, "Speed").

    PYTHONPATH=. python3 tools/mc_flight_profile.py [--flights N] [--seed S]

Flies app/mc.fly_once on the undispersed FALCO-4 (RCS and no RCS, N seeds each) with
thread-CPU timers wrapped round the parts of the composition — the world's 1 ms
physics step, the simulated IMU (eq. 53 noise and the BNO055 register model behind
the fake SMBus), the flight software's control cycle (EKF, controllers, allocator,
valve curve, valve decision; its IMU driver included), the mission around it (link
poll, arming, state machine, valve reviews, observers) and the descent — and prints
each part's share (after one warm-up flight: a worker imports once). The wrappers cost a little themselves: the total is that of the
instrumented flight, a few per cent above an uninstrumented one.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from collections import defaultdict

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from falco_fsw import config  # noqa: E402
from falco_fsw.app import mc  # noqa: E402
from falco_fsw.flight.cycle import ControlCycle  # noqa: E402
from falco_fsw.flight.mission import FlightMission  # noqa: E402
from falco_fsw.sim.imu_chip import ChipModel  # noqa: E402
from falco_fsw.sim.world import World  # noqa: E402

SPENT: dict[str, float] = defaultdict(float)
_CHILD: list[float] = []           # per open timer: CPU spent in timers nested inside it
_OPEN: list[str] = []


def _timed(cls, name: str, part: str) -> None:
    """Wrap cls.name so that its CPU time, less that of the timed parts inside it (self
    time), counts to ``part``; a world step inside the descent counts to the descent."""
    inner = getattr(cls, name)

    def wrapper(*a, **kw):
        here = "world: descent to touchdown (50 ms steps)" if _OPEN and _OPEN[0].startswith("world: descent") \
            else part
        _OPEN.append(here)
        _CHILD.append(0.0)
        t0 = time.thread_time()
        try:
            return inner(*a, **kw)
        finally:
            dt = time.thread_time() - t0
            _OPEN.pop()
            child = _CHILD.pop()
            SPENT[here] += dt - child
            if _CHILD:
                _CHILD[-1] += dt
    setattr(cls, name, wrapper)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=3, help="seeds flown, each with and without RCS")
    ap.add_argument("--seed", type=int, default=1, help="first seed")
    args = ap.parse_args(argv)
    cfg = config.load()
    mc.fly_once(cfg, cfg, 0, rcs=True, end_s=10.0)       # warm: imports (filterpy, scipy) happen once per worker
    _timed(World, "step", "world: 1 ms physics (RK4, gas, stats)")
    _timed(World, "descend", "world: descent to touchdown (50 ms steps)")
    _timed(ChipModel, "_refresh", "simulated IMU: eq. (53) noise + chip model")
    _timed(ControlCycle, "step", "flight software: control cycle")
    _timed(FlightMission, "_before", "flight software: mission before the cycle")
    _timed(FlightMission, "_after", "flight software: mission after the cycle (+ observers)")
    total = 0.0
    n = 0
    for k in range(args.flights):
        for rcs in (True, False):
            t0 = time.thread_time()
            mc.fly_once(cfg, cfg, args.seed + k, rcs=rcs, end_s=10.0)
            total += time.thread_time() - t0
            n += 1
    print(f"{n} flights, {total / n * 1e3:.0f} ms CPU each (instrumented)")
    rest = total - sum(SPENT.values())
    for part, s in sorted(SPENT.items(), key=lambda kv: -kv[1]):
        print(f"  {part:<58} {s / n * 1e3:7.1f} ms  {100 * s / total:5.1f} %")
    print(f"  {'the rest (executive, clock, building the SIL)':<58} {rest / n * 1e3:7.1f} ms  {100 * rest / total:5.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
