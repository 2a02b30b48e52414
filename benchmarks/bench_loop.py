"""Group 3: the real-time loop against the wall clock.

flight/executive.Executive on flight/clock.MonotonicClock (the flight service's
clock, default settings: plain sleep to the absolute deadline) running the full
ControlCycle with the RCS enabled: the IMU through its driver over the fake SMBus
from the simulated BNO055 (timed by the wall clock, world frozen on the pad: its
1 ms physics would otherwise run inside the period), EKF, controllers, allocator,
valve curve and the valve frame to a pseudo-terminal. After each cycle the pty's
master side is drained (the MSP430's job on the rocket; cheap, outside the cycle).

Wake-up lateness = clock.now() at the start of the cycle − its deadline, for
every cycle. Overrun = a cycle that ends after the next deadline (Executive's own
count). Then the rate search: 10 s at each rate going up until one overruns.
No SCHED_FIFO here (the benchmark runs unprivileged, next to other jobs): the
service asks for it on the rocket (flight/service.py), so these figures are a
pessimistic bound for a dedicated Pi.
"""
from __future__ import annotations

import time

from benchmarks.rig import build_sil_rig
from benchmarks.stats import gc_off, summary

__all__ = ["run", "run_at"]

RATES_HZ = [100, 200, 500, 1000, 2000, 5000]
TOLERATED = 0.001        # "sustained" also reported with at most 0.1 % of cycles overrunning


def run_at(rig, rate_hz: float, duration_s: float, spin_s: float = 0.0) -> dict:
    from falco_fsw.flight.clock import MonotonicClock
    from falco_fsw.flight.executive import Executive
    if True:
        clock = MonotonicClock(spin_s)
        cyc = rig.cycle
        rig.gate.open = True
        late = []
        busy = []
        mono = time.monotonic
        drain = getattr(rig.msp430, "drain", None) or (lambda t=0.0: rig.msp430.advance_to(mono()))
        state = {}

        def before(deadline):
            now = mono()
            late.append(now - deadline)
            state["t0"] = now

        def after(rec):
            busy.append(mono() - state["t0"])
            drain()

        ex = Executive(clock, 1.0 / rate_hz, cyc, before_cycle=before, after_cycle=after)
        with gc_off():
            t_end = clock.now() + duration_s
            ex.run(until_s=t_end)
        return {"late": late, "busy": busy, "overruns": ex.overruns, "missed": ex.missed_deadlines,
                "cycles": ex.cycles, "faults": cyc.faults, "link": rig.link_kind}


def run(quick: bool = False) -> dict:
    rig = build_sil_rig(1, realtime=True)
    try:
        return _run(rig, quick)
    finally:
        rig.close()


def _bare_sleep(period_s: float, n: int) -> list:
    """Lateness of plain time.sleep to absolute deadlines, no work: the machine's floor."""
    mono = time.monotonic
    late = []
    t0 = mono()
    for k in range(1, n + 1):
        d = t0 + k * period_s
        r = d - mono()
        if r > 0:
            time.sleep(r)
        late.append(mono() - d)
    return late


def _run(rig, quick: bool) -> dict:
    d50 = 1.0 if quick else 60.0
    d_search = 0.5 if quick else 10.0
    from falco_fsw.config import load
    spin = load().flight.wakeup_spin_s            # the service's clock, as configured
    r = run_at(rig, 50.0, d50, spin_s=spin)
    out = {
        "lateness_50hz": summary(r["late"], "us", 1e6, label=f"50 Hz, {d50:g} s: wake-up lateness",
                                 target={"p99_le": 200.0}),
        "cycle_busy_50hz": summary(r["busy"], "us", 1e6, label="50 Hz: cycle + its hooks, wall time"),
        "overruns_50hz": {"value": r["overruns"], "n": r["cycles"], "unit": "",
                          "label": f"50 Hz: overruns in {d50:g} s", "target": {"value_eq": 0}},
    }
    out["lateness_50hz"]["notes"] = [f"max {out['lateness_50hz']['max']:.0f} us"]
    search = []
    best = sustained = None
    for rate in RATES_HZ:
        rr = run_at(rig, float(rate), d_search, spin_s=spin)
        lt = summary(rr["late"], "us", 1e6)
        bz = summary(rr["busy"], "us", 1e6)
        search.append({"rate_hz": rate, "overruns": rr["overruns"], "missed": rr["missed"],
                       "cycles": rr["cycles"], "lateness_p50_us": lt["median"], "lateness_p99_us": lt["p99"],
                       "lateness_max_us": lt["max"], "busy_median_us": bz["median"], "busy_p99_us": bz["p99"]})
        frac = rr["overruns"] / max(1, rr["cycles"])
        if rr["overruns"] == 0:
            best = rate
        if frac <= TOLERATED:
            sustained = rate
        if frac > 0.01:              # clearly beyond what this machine sustains: stop
            break
    out["max_rate_no_overrun"] = {"value": best if best is not None else 0, "n": len(search), "unit": "Hz",
                                  "label": f"highest rate of {RATES_HZ} with no overrun in {d_search:g} s",
                                  "target": {"value_ge": 1000}}
    out["max_rate_tolerant"] = {"value": sustained if sustained is not None else 0, "n": len(search), "unit": "Hz",
                                "label": f"highest rate with <= {TOLERATED:.1%} cycles overrunning in {d_search:g} s"}
    out["max_rate_no_overrun"]["notes"] = [
        f"{s['rate_hz']} Hz: {s['overruns']} overruns/{s['cycles']} cycles, lateness p50/p99/max "
        f"{s['lateness_p50_us']:.0f}/{s['lateness_p99_us']:.0f}/{s['lateness_max_us']:.0f} us, "
        f"cycle median/p99 {s['busy_median_us']:.0f}/{s['busy_p99_us']:.0f} us" for s in search]
    # the floor: the same sleeps with no work, and the spinning variant of the clock
    fl = _bare_sleep(0.02, 50 if quick else 500)           # 10 s
    out["bare_sleep_lateness_50hz"] = summary(fl, "us", 1e6, label="baseline: bare time.sleep to deadlines, no work")
    out["bare_sleep_lateness_50hz"]["notes"] = [f"max {out['bare_sleep_lateness_50hz']['max']:.0f} us"]
    sp = run_at(rig, 50.0, 1.0 if quick else 10.0, spin_s=0.0)
    out["lateness_50hz_plain_sleep"] = summary(sp["late"], "us", 1e6,
                                               label="baseline: 50 Hz with MonotonicClock(spin_s=0), plain sleep")
    out["lateness_50hz_plain_sleep"]["notes"] = [f"max {out['lateness_50hz_plain_sleep']['max']:.0f} us, "
                                                 f"overruns {sp['overruns']}/{sp['cycles']}"]
    out["_meta"] = {"clock": f"flight.clock.MonotonicClock(spin_s={spin:g}) (flight.wakeup_spin_s)",
                    "valve_link": r["link"],
                    "search": search, "cycle_faults_50hz": r["faults"]}
    return out
