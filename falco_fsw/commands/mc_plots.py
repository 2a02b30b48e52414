"""The PNG plots of `falco mc` and `falco size` (matplotlib, Agg; the [plot] extra).

deviation_at_apogee.png  distribution of the deviation at apogee, RCS against none
deviation_bands.png      deviation from vertical along the flight: median and 5-95 % band
landing.png              touchdown points and their 95 % ellipse
sensitivity.png          Spearman ρ of each dispersed parameter with the deviation at apogee
size.png                 (falco size) the quantile deviation against the valve thrust scale
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["mc_plots", "size_plot"]

_COLOURS = {"rcs": "tab:blue", "no_rcs": "tab:red"}
_LABELS = {"rcs": "RCS", "no_rcs": "no RCS"}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def mc_plots(out_dir, by_run: dict[str, dict[str, list]], report: dict[str, Any]) -> list[str]:
    plt = _plt()
    out = Path(out_dir)
    files: list[str] = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        files.append(name)

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    vals = {r: np.asarray([v for v in c["deviation_at_apogee_deg"] if v is not None]) for r, c in by_run.items()}
    lo = min((v.min() for v in vals.values() if v.size), default=0.0)
    hi = max((v.max() for v in vals.values() if v.size), default=90.0)
    bins = np.linspace(math.floor(lo), math.ceil(hi) + 1e-9, 40)
    for r, v in vals.items():
        ax.hist(v, bins=bins, alpha=0.5, color=_COLOURS.get(r), label=f"{_LABELS.get(r, r)} (n = {v.size})")
        xs = np.sort(v)
        ax2.step(xs, np.arange(1, xs.size + 1) / xs.size, where="post", color=_COLOURS.get(r), label=_LABELS.get(r, r))
        p95 = report["quantiles"]["deviation_at_apogee_deg"][r]["p95"]
        if p95["estimate"] is not None:
            ax2.axvline(p95["estimate"], color=_COLOURS.get(r), ls=":", lw=1)
    ax2.axhline(0.95, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("deviation from vertical at apogee (deg)")
    ax.set_ylabel("flights")
    ax.legend()
    ax2.set_xlabel("deviation from vertical at apogee (deg)")
    ax2.set_ylabel("fraction of flights ≤ x (dotted: p95)")
    ax2.legend()
    save(fig, "deviation_at_apogee.png")

    bands = report.get("deviation_bands") or {}
    if bands:
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for r, b in bands.items():
            t = np.asarray(b["t_s"])
            ax.fill_between(t, b["p05"], b["p95"], color=_COLOURS.get(r), alpha=0.2)
            ax.plot(t, b["p50"], color=_COLOURS.get(r), label=f"{_LABELS.get(r, r)}: median, 5-95 %")
        ax.set_xlabel("time from ignition (s)")
        ax.set_ylabel("deviation from vertical (deg)")
        ax.legend()
        ax.grid(alpha=0.3)
        save(fig, "deviation_bands.png")

    land = {r: e for r, e in report.get("landing", {}).items() if e}
    if land:
        fig, ax = plt.subplots(figsize=(6.5, 6))
        t = np.linspace(0, 2 * math.pi, 200)
        for r, e in land.items():
            c = by_run[r]
            pts = np.asarray([(y, z) for y, z in zip(c["landing_y_m"], c["landing_z_m"]) if y is not None])
            ax.scatter(pts[:, 1], pts[:, 0], s=4, alpha=0.4, color=_COLOURS.get(r), label=_LABELS.get(r, r))
            lam, vec = np.linalg.eigh(np.asarray(e["cov_m2"]))
            k = math.sqrt(-2.0 * math.log(0.05))
            circ = np.stack([np.cos(t), np.sin(t)])
            ell = (vec @ (np.sqrt(np.maximum(lam, 0))[:, None] * circ)) * k
            ax.plot(e["mean_z_m"] + ell[1], e["mean_y_m"] + ell[0], color=_COLOURS.get(r), lw=1.5)
        ax.plot([0], [0], "k^", label="pad")
        ax.set_xlabel("ẑ, towards azimuth 90° (m)")
        ax.set_ylabel("ŷ, towards azimuth 0° (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend()
        ax.grid(alpha=0.3)
        ax.set_title("touchdown points and their 95 % ellipses")
        save(fig, "landing.png")

    sens = report.get("sensitivity", {})
    runs = [r for r in by_run if r in sens]
    if runs:
        params = [d["parameter"] for d in sens[runs[0]]]
        fig, ax = plt.subplots(figsize=(8, 0.35 * len(params) + 1.5))
        y = np.arange(len(params))
        h = 0.8 / len(runs)
        for j, r in enumerate(runs):
            rho = {d["parameter"]: d["rho"] for d in sens[r]}
            ax.barh(y + j * h, [rho[p] or 0.0 for p in params], height=h, color=_COLOURS.get(r),
                    label=_LABELS.get(r, r))
        thr = sens.get("threshold_95")
        if thr:
            for s in (-thr, thr):
                ax.axvline(s, color="grey", ls=":", lw=1)
        ax.set_yticks(y + h * (len(runs) - 1) / 2)
        ax.set_yticklabels(params)
        ax.invert_yaxis()
        ax.set_xlabel("Spearman ρ with the deviation at apogee (dotted: ≈ 95 % noise level)")
        ax.legend()
        save(fig, "sensitivity.png")
    return files


def size_plot(out_dir, steps: list[dict[str, Any]], target_deg: float, quantile: float) -> list[str]:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    steps = sorted(steps, key=lambda s: s["thrust_scale"])
    x = [s["thrust_scale"] for s in steps]
    est = [s["quantile"]["estimate"] for s in steps]
    lo = [s["quantile"]["estimate"] - (s["quantile"]["low"] if s["quantile"]["low"] is not None else s["quantile"]["estimate"])
          for s in steps]
    hi = [(s["quantile"]["high"] if s["quantile"]["high"] is not None else s["quantile"]["estimate"]) - s["quantile"]["estimate"]
          for s in steps]
    ax.errorbar(x, est, yerr=[lo, hi], fmt="o-", capsize=3, label=f"p{round(quantile * 100)} deviation at apogee "
                                                                   "(95 % interval)")
    ax.axhline(target_deg, color="tab:green", ls="--", label=f"target {target_deg:g}°")
    ax.set_xscale("log", base=2)
    ax.set_xlabel("valve thrust scale (× the 2015 valves' curve and R_max)")
    ax.set_ylabel("deviation from vertical at apogee (deg)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    fig.savefig(Path(out_dir) / "size.png", dpi=110)
    plt.close(fig)
    return ["size.png"]
