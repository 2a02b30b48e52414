"""The PNG plots of `falco sim` (matplotlib, Agg; imported only when plotting).

deviation.png      deviation from vertical, with and without RCS (figure 19)
attitude.png       Euler angles and body rates of the RCS flight (figure 16)
thrusts.png        commanded and applied valve thrusts, torque demand (figure 17)
altitude_speed.png altitude, speed and airspeed
aero.png           C1 and C2 along the flight (figure 7)
supply.png         regulated supply pressure and gas used
"""
from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from falco_fsw.sim.flightrun import FlightRun

__all__ = ["write_plots"]


def _plt() -> ModuleType:
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def write_plots(out_dir: str | Path, runs: dict[str, FlightRun], report: dict[str, Any]) -> list[str]:
    plt = _plt()
    out = Path(out_dir)
    files: list[str] = []
    main = runs.get("rcs") or runs["no_rcs"]
    flight = main.scenario == "paper-flight"

    def save(fig: Figure, name: str) -> None:
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        files.append(name)

    def marks(ax: Axes, run: FlightRun) -> None:
        s = run.summary
        if s.get("apogee_time_s") is not None:
            ax.axvline(s["apogee_time_s"], ls="--", c="k", lw=0.8, label="apogee")
        if s.get("rcs_on_time_s") is not None:
            ax.axvline(s["rcs_on_time_s"], ls=":", c="g", lw=0.8, label="RCS on")

    # figure 19
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for label, style in (("no_rcs", "r-"), ("rcs", "b-")):
        if label in runs:
            r = runs[label]
            ax.plot(r.series["t_s"], np.degrees(r.series["deviation"]), style,
                    label="with RCS" if label == "rcs" else "without RCS")
    marks(ax, main)
    t_apo = main.summary.get("apogee_time_s")
    if flight and t_apo is not None:
        ax.plot([t_apo] * 2, [90, 30], "ko", mfc="none", label="paper at apogee (≈90°, ≈30°)")
    ax.set_xlabel("time, s")
    ax.set_ylabel("deviation from vertical, deg")
    ax.set_title("Deviation of the body axis from the vertical (cf. paper figure 19)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, "deviation.png")

    # figure 16
    s = main.series
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k, lab in (("phi", "φ roll"), ("theta", "θ pitch"), ("psi", "ψ yaw")):
        a1.plot(s["t_s"], np.degrees(s[k]), label=lab)
    for k, lab in (("est_theta", "θ estimate"), ("est_psi", "ψ estimate")):
        a1.plot(s["t_s"], np.degrees(s[k]), ":", lw=0.8, label=lab)
    a1.set_ylabel("angle, deg")
    a1.legend(fontsize=7, ncol=2)
    for k, lab in (("wx", "ω_x"), ("wy", "ω_y"), ("wz", "ω_z")):
        a2.plot(s["t_s"], np.degrees(s[k]), label=lab)
    a2.set_ylabel("body rate, deg/s")
    a2.set_xlabel("time, s")
    a2.legend(fontsize=7)
    for a in (a1, a2):
        marks(a, main)
        a.grid(True, alpha=0.3)
    a1.set_title(f"Attitude and rates, {main.label} flight (cf. paper figure 16)")
    save(fig, "attitude.png")

    # figure 17
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    n = main.n_valves
    for i in range(n):
        a1.plot(s["t_s"], s["thrust_commanded"][:, i], label=f"R{i + 1}")
        a2.plot(s["t_s"], s["thrust_applied"][:, i], label=f"R{i + 1}")
    a1.set_ylabel("commanded, N")
    a2.set_ylabel("applied, N")
    for k, lab in (("tau_x", "τx"), ("tau_y", "τy"), ("tau_z", "τz")):
        a3.plot(s["t_s"], s[k], label=lab)
    a3.set_ylabel("demand, N·m")
    a3.set_xlabel("time, s")
    for a in (a1, a2, a3):
        a.legend(fontsize=7, ncol=4)
        a.grid(True, alpha=0.3)
    a1.set_title("RCS thrusts by the allocator and as the valves gave them (cf. paper figure 17)")
    save(fig, "thrusts.png")

    if flight:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for label, style in (("no_rcs", "r-"), ("rcs", "b-")):
            if label in runs:
                r = runs[label]
                a1.plot(r.series["t_s"], r.series["altitude"], style, label=label)
                a2.plot(r.series["t_s"], r.series["speed"], style, label=f"speed, {label}")
                a2.plot(r.series["t_s"], r.series["airspeed"], style, lw=0.7, alpha=0.6,
                        label=f"airspeed, {label}")
        a1.set_ylabel("altitude, m")
        a2.set_ylabel("m/s")
        a2.set_xlabel("time, s")
        for a in (a1, a2):
            marks(a, main)
            a.grid(True, alpha=0.3)
            a.legend(fontsize=7)
        a1.set_title("Altitude and speed")
        save(fig, "altitude_speed.png")

        fig, ax = plt.subplots(figsize=(8, 4.5))
        ax.plot(s["t_s"], s["c1"], label="C1, N·m/rad")
        ax.plot(s["t_s"], s["c2"] * 10, label="C2 × 10, N·m·s/rad")
        t_on = main.summary.get("rcs_on_time_s")
        if t_on is not None:
            ax.plot([t_on] * 2, [16, 7.5], "ko", mfc="none", label="paper at 4 s (16, 0.75)")
        marks(ax, main)
        ax.set_ylim(0, max(20.0, float(np.nanmax(s["c1"][s["t_s"] > 1.0])) * 1.1) if (s["t_s"] > 1.0).any() else None)
        ax.set_xlabel("time, s")
        ax.set_title("Aerodynamic coefficients, eq. (33)-(34) (cf. paper figure 7)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, "aero.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(s["t_s"], s["pressure_pa"] / 1e5, label="regulated pressure, bar")
    ax2 = ax.twinx()
    ax2.plot(s["t_s"], s["gas_used_g"], "k--", lw=0.8, label="CO₂ used, g")
    ax.set_xlabel("time, s")
    ax.set_ylabel("bar")
    ax2.set_ylabel("g")
    ax.grid(True, alpha=0.3)
    ax.set_title("RCS supply (CO₂ cartridge and regulator)")
    ax.legend(loc="upper right", fontsize=8)
    ax2.legend(loc="lower left", fontsize=8)
    save(fig, "supply.png")
    return files
