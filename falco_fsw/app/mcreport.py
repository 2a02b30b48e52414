"""What a Monte Carlo table says: quantiles with confidence intervals, the paired RCS
effect, the landing dispersion, sensitivities, faults. numpy only.

Quantiles: the sample quantile is the order statistic x_(⌈nq⌉) (the inverse of the
empirical distribution function). Its confidence interval is the distribution-free
order-statistic interval: ranks l < u with P(x_(l) ≤ ξ_q ≤ x_(u)) = P(l ≤ B ≤ u − 1)
≥ 1 − α for B ~ Binomial(n, q), the exact binomial probabilities computed in log
space; l is the largest rank with P(B ≤ l − 1) ≤ α/2 and u the smallest with
P(B ≤ u − 1) ≥ 1 − α/2. No assumption on the distribution; when u would be beyond
the sample (too few flights for that tail) the upper bound is None: "above the
largest flight", and the report says so rather than extrapolate.

Paired effect: each index is flown with and without RCS on the same draw and seed,
so the difference no_rcs − rcs per index carries no day-to-day scatter.

Sensitivity: Spearman's rank correlation of each dispersed parameter with the
deviation at apogee (Pearson's correlation of the ranks, ties given their average
rank); |ρ| above 1.96/√(n − 1) is marked as distinguishable from 0 at ≈ 95 %.

Landing: the mean touchdown point, the covariance, and the 95 % ellipse of a
bivariate normal fitted to it (semi-axes √(λ_i · χ²₂(0.95)), χ²₂(0.95) = −2 ln 0.05).
"""
from __future__ import annotations

import math
import re
from collections import Counter
from typing import Any, Iterable, Optional, Sequence

import numpy as np

from falco_fsw.messages import FloatArray

__all__ = ["quantile_ci", "spearman", "ellipse95", "trace_bands", "build_report", "summary_lines", "QUANTILES",
           "columns_by_run"]

QUANTILES = (0.50, 0.95, 0.99)
CHI2_2DOF_95 = -2.0 * math.log(0.05)


def _binom_cdf(n: int, q: float) -> FloatArray:
    """P(B ≤ k), k = 0..n, for B ~ Binomial(n, q), by the pmf's recurrence in log space."""
    if q <= 0.0:
        return np.ones(n + 1)
    if q >= 1.0:
        out = np.zeros(n + 1)
        out[-1] = 1.0
        return out
    k = np.arange(1, n + 1, dtype=float)
    step = np.log((n - k + 1.0) / k) + math.log(q / (1.0 - q))
    logpmf = np.concatenate([[n * math.log1p(-q)], n * math.log1p(-q) + np.cumsum(step)])
    pmf = np.exp(logpmf - logpmf.max())
    pmf /= pmf.sum()
    cdf: FloatArray = np.minimum(np.cumsum(pmf), 1.0)
    return cdf


def quantile_ci(values: Iterable[Optional[float]], q: float, conf: float = 0.95) -> dict[str, Any]:
    x = np.sort(np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float))
    n = int(x.size)
    if n == 0:
        return {"q": q, "n": 0, "estimate": None, "low": None, "high": None, "coverage": None}
    est = float(x[max(1, math.ceil(n * q)) - 1])
    cdf = _binom_cdf(n, q)                   # cdf[k] = P(B <= k)
    a = (1.0 - conf) / 2.0
    # l: the largest rank with P(B <= l-1) <= a (rank 0 = no lower bound)
    lows = np.nonzero(cdf <= a)[0]
    low_rank = int(lows[-1]) + 1 if lows.size else 0
    # u: the smallest rank with P(B <= u-1) >= 1 - a (rank n+1 = no upper bound)
    highs = np.nonzero(cdf >= 1.0 - a)[0]
    high_rank = int(highs[0]) + 1 if highs.size else n + 1
    p_lo = float(cdf[low_rank - 1]) if low_rank >= 1 else 0.0
    p_hi = float(cdf[high_rank - 1]) if high_rank <= n else 1.0
    return {"q": q, "n": n, "estimate": est,
            "low": float(x[low_rank - 1]) if low_rank >= 1 else None,
            "high": float(x[high_rank - 1]) if high_rank <= n else None,
            "coverage": p_hi - p_lo, "low_rank": low_rank, "high_rank": high_rank}


def _ranks(x: FloatArray) -> FloatArray:
    order = np.argsort(x, kind="mergesort")
    ranks = np.empty(x.size, dtype=float)
    ranks[order] = np.arange(1, x.size + 1, dtype=float)
    # ties: the average of their ranks
    _, inv, counts = np.unique(x, return_inverse=True, return_counts=True)
    if counts.max(initial=1) > 1:
        sums = np.bincount(inv, weights=ranks)
        ranks = sums[inv] / counts[inv]
    return ranks


def spearman(x: Sequence[float], y: Sequence[float]) -> Optional[float]:
    a, b = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    if a.size < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return None
    ra, rb = _ranks(a), _ranks(b)
    ra -= ra.mean()
    rb -= rb.mean()
    return float((ra * rb).sum() / math.sqrt((ra * ra).sum() * (rb * rb).sum()))


def ellipse95(y: Sequence[float], z: Sequence[float]) -> Optional[dict[str, Any]]:
    p = np.column_stack([np.asarray(y, dtype=float), np.asarray(z, dtype=float)])
    p = p[np.all(np.isfinite(p), axis=1)]
    if p.shape[0] < 3:
        return None
    mean = p.mean(axis=0)
    cov = np.cov(p.T)
    lam, vec = np.linalg.eigh(cov)
    major = vec[:, 1]
    return {"n": int(p.shape[0]), "mean_y_m": float(mean[0]), "mean_z_m": float(mean[1]), "cov_m2": cov.tolist(),
            "semi_major_m": math.sqrt(max(lam[1], 0.0) * CHI2_2DOF_95),
            "semi_minor_m": math.sqrt(max(lam[0], 0.0) * CHI2_2DOF_95),
            # azimuth of the major axis from ŷ towards ẑ (the frame's azimuth convention)
            "major_azimuth_deg": math.degrees(math.atan2(major[1], major[0])) % 180.0}


def trace_bands(t: FloatArray, dev: FloatArray, qs: Sequence[float] = (0.05, 0.5, 0.95)) -> dict[str, list[float]]:
    """Per trace instant, the quantiles of the deviation over the flights: (flights × k)."""
    out: dict[str, list[float]] = {"t_s": t.tolist()}
    for q in qs:
        out[f"p{round(q * 100):02d}"] = np.quantile(dev, q, axis=0, method="inverted_cdf").tolist()
    return out


def columns_by_run(table: Any) -> dict[str, dict[str, list[Any]]]:
    """The Arrow table as {run: {column: values}} in index order."""
    data = table.to_pydict()
    runs: dict[str, dict[str, list[Any]]] = {}
    for i, run in enumerate(data["run"]):
        cols = runs.setdefault(run, {k: [] for k in data})
        for k, v in data.items():
            cols[k].append(v[i])
    return runs


def _quantiles(values: Sequence[Optional[float]], qs: Sequence[float] = QUANTILES) -> dict[str, Any]:
    return {f"p{round(q * 100)}": quantile_ci(values, q) for q in qs}


def _category(cause: Optional[str]) -> str:
    return "none" if cause is None else re.sub(r"-?\d+(\.\d+)?", "#", cause)


def build_report(table: Any, traces: Any, *, parameters: Sequence[str], runs: Sequence[str]) -> dict[str, Any]:
    by_run = columns_by_run(table)
    rep: dict[str, Any] = {"flights": {r: len(by_run.get(r, {}).get("index", [])) for r in runs},
                           "quantile_method": "order statistic x_(ceil(n q)); 95 % distribution-free "
                                              "order-statistic (binomial) interval"}
    q: dict[str, dict[str, Any]] = {}
    for col in ("deviation_at_apogee_deg", "deviation_at_rcs_off_deg", "apogee_m", "gas_used_g",
                "saturation_time_s", "landing_distance_m"):
        q[col] = {r: _quantiles(by_run[r][col]) for r in runs if r in by_run}
    rep["quantiles"] = q
    if "rcs" in by_run and "no_rcs" in by_run:
        a, b = by_run["rcs"], by_run["no_rcs"]
        assert a["index"] == b["index"], "paired runs must hold the same indices"
        diff = [nb - na for na, nb in zip(a["deviation_at_apogee_deg"], b["deviation_at_apogee_deg"])
                if na is not None and nb is not None]
        rep["paired"] = {"deviation_at_apogee_reduction_deg": {
            "meaning": "no_rcs − rcs per flight index (same draw, same seed)",
            "mean": float(np.mean(diff)) if diff else None,
            "std": float(np.std(diff, ddof=1)) if len(diff) > 1 else None,
            "fraction_rcs_lower": float(np.mean([d > 0 for d in diff])) if diff else None,
            **_quantiles(diff, (0.05, 0.50, 0.95))}}
    rep["landing"] = {r: ellipse95(by_run[r]["landing_y_m"], by_run[r]["landing_z_m"]) for r in runs if r in by_run}
    n = len(by_run.get(runs[0], {}).get("index", []))
    rep["sensitivity"] = {
        "method": "Spearman rank correlation with deviation_at_apogee_deg",
        "threshold_95": 1.96 / math.sqrt(n - 1) if n > 1 else None,
        **{r: sorted(({"parameter": p, "rho": spearman(by_run[r][p], by_run[r]["deviation_at_apogee_deg"])}
                      for p in parameters), key=lambda d: -abs(d["rho"] or 0.0))
           for r in runs if r in by_run}}
    rep["faults"] = {r: {
        "flights_with_cycle_faults": int(sum(1 for v in by_run[r]["cycle_faults"] if v)),
        "flights_with_glue_faults": int(sum(1 for v in by_run[r]["glue_faults"] if v)),
        "flights_with_overruns": int(sum(1 for v in by_run[r]["loop_overruns"] if v)),
        "flights_with_duty_faults": int(sum(1 for v in by_run[r]["duty_faults"] if v)),
        "cartridge_empty": int(sum(1 for v in by_run[r]["cartridge_empty"] if v)),
        "final_modes": dict(Counter(by_run[r]["final_mode"])),
        "rcs_off_causes": dict(Counter(_category(c) for c in by_run[r]["rcs_off_cause"])),
        "landing_not_reached": int(sum(1 for v in by_run[r]["landing_time_s"] if v is None)),
    } for r in runs if r in by_run}
    if traces is not None and traces.num_rows:
        rep["deviation_bands"] = _bands(traces, runs)
    return rep


def _bands(traces: Any, runs: Sequence[str]) -> dict[str, Any]:
    d = traces.to_pydict()
    out = {}
    for r in runs:
        sel = [i for i, rr in enumerate(d["run"]) if rr == r]
        if not sel:
            continue
        idx = np.asarray([d["index"][i] for i in sel])
        t = np.asarray([d["t_s"][i] for i in sel])
        dev = np.asarray([d["deviation_deg"][i] for i in sel])
        grid = np.unique(t)
        flights = np.unique(idx)
        m = np.full((flights.size, grid.size), np.nan)
        m[np.searchsorted(flights, idx), np.searchsorted(grid, t)] = dev
        keep = ~np.any(np.isnan(m), axis=1)
        out[r] = trace_bands(grid, m[keep], (0.05, 0.5, 0.95))
    return out


def _fmt(v: Optional[float], unit: str = "") -> str:
    return "  —  " if v is None else f"{v:.2f}{unit}"


def _qline(name: str, qd: dict[str, Any], unit: str) -> str:
    parts = []
    for k, v in qd.items():
        hi = "above the largest flight" if v["high"] is None else f"{v['high']:.2f}"
        lo = "below the smallest" if v["low"] is None else f"{v['low']:.2f}"
        parts.append(f"{k} {_fmt(v['estimate'])} [{lo}, {hi}]")
    return f"  {name:<8} " + "; ".join(parts) + f" {unit}"


def summary_lines(rep: dict[str, Any]) -> list[str]:
    out = []
    head = ", ".join(f"{n} {r}" for r, n in rep["flights"].items())
    out.append(f"flights: {head}  (quantile [95 % interval])")
    for col, unit in (("deviation_at_apogee_deg", "deg"), ("deviation_at_rcs_off_deg", "deg"), ("apogee_m", "m"),
                      ("gas_used_g", "g"), ("saturation_time_s", "s"), ("landing_distance_m", "m")):
        out.append(f"{col}:")
        for r, qd in rep["quantiles"][col].items():
            if col in ("gas_used_g", "saturation_time_s") and r == "no_rcs":
                continue
            out.append(_qline(r, qd, unit))
    p = rep.get("paired", {}).get("deviation_at_apogee_reduction_deg")
    if p:
        out.append(f"RCS effect (no_rcs − rcs, paired): mean {_fmt(p['mean'])} deg, median {_fmt(p['p50']['estimate'])}"
                   f" deg, 5-95 % {_fmt(p['p5']['estimate'])} .. {_fmt(p['p95']['estimate'])} deg; RCS lower in "
                   f"{100 * (p['fraction_rcs_lower'] or 0):.1f} % of flights")
    for r, e in rep["landing"].items():
        if e:
            out.append(f"landing ({r}): mean ({e['mean_y_m']:.1f}, {e['mean_z_m']:.1f}) m, 95 % ellipse "
                       f"{e['semi_major_m']:.1f} x {e['semi_minor_m']:.1f} m (major axis at {e['major_azimuth_deg']:.0f} deg)")
    s = rep["sensitivity"]
    for r in rep["flights"]:
        if r in s:
            top = [d for d in s[r][:5] if d["rho"] is not None]
            out.append(f"sensitivity ({r}, Spearman, |rho| > {s['threshold_95'] or float('nan'):.2f} is real): "
                       + ", ".join(f"{d['parameter']} {d['rho']:+.2f}" for d in top))
    for r, f in rep["faults"].items():
        modes = ", ".join(f"{k} {v}" for k, v in f["final_modes"].items())
        causes = "; ".join(f"{k}: {v}" for k, v in f["rcs_off_causes"].items())
        out.append(f"faults ({r}): {f['flights_with_cycle_faults']} flights with cycle faults, "
                   f"{f['flights_with_glue_faults']} glue, {f['flights_with_overruns']} overruns, "
                   f"{f['cartridge_empty']} empty cartridges; final mode {modes}; RCS off: {causes}")
    return out
