"""Group 2: allocation on the same random demands and roll angles, four ways.

The LP is eq. (52) with the remap of eq. (50) (errata 1, 2): min ΣR s.t.
B R = R_φᵀ τ, R ≥ 0, for the FALCO-4 layout of eq. (31) from the config. Solvers:
- ThrustAllocator.allocate (the flight path: warm start on the last basis),
- simplex.solve_lp cold (the same simplex with no warm start: every call pivots),
- closed_form_allocate (the four-nozzle reference, no LP),
- scipy.optimize.linprog(method="highs") (the baseline; scipy is not on the hot path).
Each call is timed on its own (perf_counter_ns, gc off); the demands are drawn once
(seeded) and handed to every solver in the same order. Disagreement: the largest
|objective − HiGHS objective| (N) and the largest per-nozzle |x − x_HiGHS| (N) —
the 4-nozzle optimum is unique, so x must agree too.
A second set with R_max (the flight's bounded allocator, saturated demands kept in
pitch/yaw direction) is compared with the closed form's implementation of the same
rule (linprog cannot express that three-stage rule in one call).
"""
from __future__ import annotations

import math

import numpy as np

from benchmarks.stats import gc_off, na, now_ns, summary

__all__ = ["run", "demands"]


def demands(n: int, cfg, seed: int = 2026):
    """n random (τ, roll): pitch/yaw up to 1.5× what the valves give (h·R_max), roll up
    to 1.5× 2fR_max, roll angle uniform on the circle."""
    from falco_fsw.gnc.rcs_geometry import nozzle_geometry
    rng = np.random.default_rng(seed)
    g = nozzle_geometry(cfg.rcs.nozzles)
    r = cfg.rcs.max_thrust_n
    t_py = 1.5 * g.h_m * r
    t_x = 1.5 * 2.0 * g.f_m * r
    tau = np.column_stack([rng.uniform(-t_x, t_x, n), rng.uniform(-t_py, t_py, n),
                           rng.uniform(-t_py, t_py, n)])
    roll = rng.uniform(-math.pi, math.pi, n)
    return [(tuple(float(v) for v in tau[k]), float(roll[k])) for k in range(n)]


def _time_calls(fn, probs):
    out, xs = [], []
    with gc_off():
        for tau, roll in probs:
            t0 = now_ns()
            x = fn(tau, roll)
            out.append(now_ns() - t0)
            xs.append(x)
    return out, xs


def run(quick: bool = False) -> dict:
    from falco_fsw.config import load
    from falco_fsw.gnc.allocation import ThrustAllocator, closed_form_allocate
    from falco_fsw.gnc.rcs_geometry import nozzle_geometry
    from falco_fsw.gnc.simplex import solve_lp
    cfg = load()
    n = 300 if quick else 10_000
    probs = demands(n, cfg)
    g = nozzle_geometry(cfg.rcs.nozzles)          # the closed form needs eq. (31)'s f and h
    f, h = g.f_m, g.h_m
    alloc = ThrustAllocator.from_config(cfg, r_max=None)     # unbounded: eq. (52) as linprog gets it
    B = alloc.B
    Bl = B.tolist()
    ones = [1.0] * B.shape[1]

    def body(tau, roll):
        c, s = math.cos(roll), math.sin(roll)
        return [tau[0], c * tau[1] + s * tau[2], -s * tau[1] + c * tau[2]]

    def ours_cold(tau, roll):
        return solve_lp(ones, Bl, body(tau, roll)).x

    def closed(tau, roll):
        return closed_form_allocate(tau, roll, f, h)

    # warm the code paths (imports, first-call caches) outside the timed loops
    for tau, roll in probs[:50]:
        alloc.allocate(tau, roll), ours_cold(tau, roll), closed(tau, roll)
    alloc = ThrustAllocator.from_config(cfg, r_max=None)

    t_ours, x_ours = _time_calls(alloc.allocate, probs)
    t_cold, x_cold = _time_calls(ours_cold, probs)
    t_cf, x_cf = _time_calls(closed, probs)
    out = {}
    try:
        from scipy.optimize import linprog
    except ImportError as exc:
        linprog = None
        out["linprog"] = na(f"scipy not installed ({exc})", label="scipy linprog (HiGHS)")
    if linprog is not None:
        def hi(tau, roll):
            r = linprog(ones, A_eq=B, b_eq=body(tau, roll), bounds=(0, None), method="highs")
            return r.x if r.status == 0 else None
        for tau, roll in probs[:20]:
            hi(tau, roll)
        t_hi, x_hi = _time_calls(hi, probs)
        out["linprog"] = summary(t_hi, "us", 1e-3, label="scipy.optimize.linprog(method='highs')")
    out["ours"] = summary(t_ours, "us", 1e-3, label="ThrustAllocator.allocate (our simplex, warm start)")
    out["ours_cold"] = summary(t_cold, "us", 1e-3, label="simplex.solve_lp, cold (no warm start)")
    out["closed_form"] = summary(t_cf, "us", 1e-3, label="closed_form_allocate (reference)")
    med = {k: out[k]["median"] for k in ("ours", "ours_cold", "closed_form")}
    if linprog is not None:
        mh = out["linprog"]["median"]
        out["speedup_vs_linprog"] = {"value": mh / med["ours"], "n": n, "unit": "x",
                                     "label": "linprog / ours (median time per call)",
                                     "target": {"value_ge": 50.0}}
        out["speedup_cold_vs_linprog"] = {"value": mh / med["ours_cold"], "n": n, "unit": "x",
                                          "label": "linprog / ours cold"}
        dobj = dx = 0.0
        fails = 0
        for xo, xc, xh in zip(x_ours, x_cold, x_hi):
            if xh is None or xo is None or xc is None:
                fails += 1
                continue
            xh = np.asarray(xh)
            for xv in (np.asarray(xo), np.asarray(xc)):
                dobj = max(dobj, abs(float(xv.sum()) - float(xh.sum())))
                dx = max(dx, float(np.max(np.abs(xv - xh))))
        out["max_objective_diff_vs_linprog"] = {"value": dobj, "n": n - fails, "unit": "N",
                                                "label": "largest |ΣR ours − ΣR HiGHS| (warm and cold)",
                                                "target": {"value_le": 1e-9}}
        out["max_x_diff_vs_linprog"] = {"value": dx, "n": n - fails, "unit": "N",
                                        "label": "largest per-nozzle |R ours − R HiGHS|"}
    dcf = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) for a, b in zip(x_ours, x_cf))
    out["max_x_diff_vs_closed_form"] = {"value": dcf, "n": n, "unit": "N",
                                        "label": "largest per-nozzle |R ours − R closed form|"}
    out["ratio_vs_closed_form"] = {"value": med["ours"] / med["closed_form"], "n": n, "unit": "x",
                                   "label": "ours / closed form (median time per call)",
                                   "target": {"value_le": 5.0}}

    # bounded: the flight's allocator against the closed form's saturation rule
    rmax = cfg.rcs.max_thrust_n
    ab = ThrustAllocator.from_config(cfg)                     # bounded by cfg.rcs.max_thrust_n
    t_b, x_b = _time_calls(ab.allocate, probs)
    t_bcf, x_bcf = _time_calls(lambda tau, roll: closed_form_allocate(tau, roll, f, h, r_max=rmax), probs)
    sat = sum(1 for tau, roll in probs if _saturates(tau, roll, f, h, rmax))
    out["ours_bounded"] = summary(t_b, "us", 1e-3, label=f"allocate with R_max = {rmax} N ({sat}/{n} saturated)")
    out["closed_form_bounded"] = summary(t_bcf, "us", 1e-3, label="closed form with R_max")
    db = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) for a, b in zip(x_b, x_bcf))
    out["max_x_diff_bounded_vs_closed_form"] = {"value": db, "n": n, "unit": "N",
                                                "label": "bounded: largest |R ours − R closed form|"}
    out["ratio_bounded_vs_closed_form"] = {"value": out["ours_bounded"]["median"] /
                                           out["closed_form_bounded"]["median"], "n": n, "unit": "x",
                                           "label": "bounded: ours / closed form (median)"}
    out["_meta"] = {"problems": n, "seed": 2026, "f_m": f, "h_m": h,
                    "warm_start_hits_misses": [alloc._warm_min.hits, alloc._warm_min.misses]}
    return out


def _saturates(tau, roll, f, h, r):
    c, s = math.cos(roll), math.sin(roll)
    a = abs((c * tau[1] + s * tau[2]) / h)
    b = abs((-s * tau[1] + c * tau[2]) / h)
    return a > r or b > r or abs(tau[0] / f) > 2 * r - a - b
