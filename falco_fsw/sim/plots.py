"""The PNG plots of `falco sim` (matplotlib, Agg; imported only when plotting).

deviation.png      deviation from vertical, with and without RCS (figure 19)
attitude.png       Euler angles (truth and estimate) and body rates of the main flight
                   (figure 16); attitude_no_rcs.png the same for the uncontrolled one
thrusts.png        commanded and applied valve thrusts against R_max, torque demand
                   against what the nozzles can give, saturation shaded (figure 17);
                   not drawn when no RCS flight was flown (it would be all zeros)
altitude_speed.png altitude, speed and airspeed
aero.png           C1 and C2 along the flight, each on its own axis (figure 7)
supply.png         regulated supply pressure and gas used

Every time plot shades the flight modes (BOOST, COAST, RCS, DESCENT) from the run's
per-cycle "mode" series, when it has one (the mission's, or a log's cycle stream), and
every legend sits outside the axes so it hides no data. The capability lines come from
the configuration (sim/report.py rcs_capability), when the caller gives one.
"""
from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Mapping, Optional

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from falco_fsw.sim.flightrun import FlightRun

__all__ = ["write_plots", "MODE_COLOURS"]

# the modes shaded, and how; SAFE, PAD and LANDED stay white (nothing moves)
MODE_COLOURS = {"BOOST": "tab:red", "COAST": "tab:olive", "RCS": "tab:green", "DESCENT": "tab:purple"}
MODE_ALPHA = 0.10
# several valves often command the same thrust: each its own dash and width, so that
# a line under another still shows
VALVE_STYLES = [("-", 2.6), ("--", 1.9), ("-.", 1.4), (":", 1.1)]
LONG_RUN_S = 30.0             # a flight is ~10 s; the 2015 ground record is 150 s


def _plt() -> ModuleType:
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _legend(ax: Axes, **kw: Any) -> None:
    """The legend to the right of the axes: over the data it hid the data."""
    handles, labels = ax.get_legend_handles_labels()
    seen: dict[str, Any] = {}
    for h, lab in zip(handles, labels):
        seen.setdefault(lab, h)
    if seen:
        ax.legend(seen.values(), seen.keys(), loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7,
                  borderaxespad=0.0, **kw)


def flight_name(run: FlightRun) -> str:
    if run.scenario == "replay":
        return "replayed record"
    if run.summary.get("title"):
        return str(run.summary["title"])
    return "RCS flight" if run.label == "rcs" else "uncontrolled flight (no RCS)"


def write_plots(out_dir: str | Path, runs: dict[str, FlightRun], report: dict[str, Any], *,
                mode_names: Optional[Mapping[int, str]] = None,
                capability: Optional[Mapping[str, float]] = None) -> list[str]:
    """mode_names: int -> name of the flight modes in the runs' "mode" series (the flight
    package's Mode; sim does not import it). capability: sim/report.rcs_capability()."""
    plt = _plt()
    out = Path(out_dir)
    files: list[str] = []
    main = runs.get("rcs") or runs["no_rcs"]
    flight = main.scenario == "paper-flight"
    cap = dict(capability or {})

    def save(fig: Figure, name: str) -> None:
        fig.savefig(out / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
        files.append(name)

    def modes(ax: Axes, run: FlightRun) -> None:
        s = run.series
        if mode_names is None or "mode" not in s:
            return
        t, m = np.asarray(s["t_s"], dtype=float), np.asarray(s["mode"])
        if not len(t):
            return
        edges = np.nonzero(np.diff(m) != 0)[0] + 1
        starts = np.concatenate([[0], edges])
        ends = np.concatenate([edges, [len(t) - 1]])
        for a, b in zip(starts, ends):
            name = mode_names.get(int(m[a]), "")
            if name in MODE_COLOURS and np.isfinite(t[a]) and np.isfinite(t[b]):
                ax.axvspan(t[a], t[b], color=MODE_COLOURS[name], alpha=MODE_ALPHA, lw=0, label=name, zorder=0)

    def marks(ax: Axes, run: FlightRun) -> None:
        modes(ax, run)
        s = run.summary
        if s.get("apogee_time_s") is not None:
            ax.axvline(s["apogee_time_s"], ls="--", c="k", lw=0.8, label="apogee")
        if s.get("rcs_on_time_s") is not None and mode_names is None:     # the shading says it otherwise
            ax.axvline(s["rcs_on_time_s"], ls=":", c="g", lw=0.8, label="RCS on")

    # figure 19
    fig, ax = plt.subplots(figsize=(9, 4.5))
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
    _legend(ax)
    save(fig, "deviation.png")

    # figure 16, for each flight flown
    for label, run in runs.items():
        s = run.series
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for i, (k, lab) in enumerate((("phi", "φ roll"), ("theta", "θ pitch"), ("psi", "ψ yaw"))):
            a1.plot(s["t_s"], np.degrees(s[k]), color=f"C{i}", lw=2.4, alpha=0.45, label=f"{lab}, truth")
            # the estimate drawn over the truth, thin and dashed: where they agree both show
            a1.plot(s["t_s"], np.degrees(s["est_" + k]), color=f"C{i}", ls="--", lw=0.9, zorder=3,
                    label=f"{lab}, estimate")
        a1.set_ylabel("angle, deg")
        for i, (k, lab) in enumerate((("wx", "ω_x roll rate"), ("wy", "ω_y pitch rate"), ("wz", "ω_z yaw rate"))):
            a2.plot(s["t_s"], np.degrees(s[k]), color=f"C{i}", lw=1.0, label=lab)
        a2.set_ylabel("body rate, deg/s")
        a2.set_xlabel("time, s")
        for a in (a1, a2):
            marks(a, run)
            a.grid(True, alpha=0.3)
            _legend(a)
        truth = "record" if run.scenario == "replay" else "truth"
        a1.set_title(f"Attitude ({truth} and estimate) and rates, {flight_name(run)} (cf. paper figure 16)")
        if run.scenario == "replay":
            for line in a1.get_lines():
                line.set_label(line.get_label().replace("truth", "record"))
            _legend(a1)
        save(fig, "attitude.png" if run is main else f"attitude_{label}.png")

    # figure 17: only with an RCS flight (without, every thrust and demand is zero)
    if "rcs" in runs:
        r = runs["rcs"]
        s = r.series
        fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        n = r.n_valves
        t = np.asarray(s["t_s"], dtype=float)
        span = float(np.nanmax(t) - np.nanmin(t)) if len(t) else 0.0
        # a long record of bang-bang valves is a solid block of colour at 50 Hz: over
        # LONG_RUN_S each valve is drawn as its 1 s mean (the axis label says so)
        window = int(round(len(t) / span)) if span > LONG_RUN_S else 1
        for i in range(n):
            ls, lw = VALVE_STYLES[i % len(VALVE_STYLES)]
            for a, key in ((a1, "thrust_commanded"), (a2, "thrust_applied")):
                y = np.asarray(s[key][:, i], dtype=float)
                if window > 1:
                    y = np.convolve(np.nan_to_num(y), np.ones(window) / window, mode="same")
                a.plot(t, y, ls=ls, lw=lw, color=f"C{i}", label=f"R{i + 1}")
        mean = ", 1 s mean" if window > 1 else ""
        a1.set_ylabel(f"commanded, N{mean}")
        a2.set_ylabel(f"applied, N{mean}")
        r_max = cap.get("max_thrust_n")
        if r_max is not None:
            for a in (a1, a2):
                # wide and pale, under the valves: a valve held at R_max still shows on it
                a.axhline(r_max, color="0.3", lw=4.0, alpha=0.3, zorder=1, label=f"R_max {r_max:g} N (valve limit)")
        tq = cap.get("max_pitch_yaw_torque_nm")
        for k, lab, c in (("tau_x", "τx roll", "C0"), ("tau_y", "τy pitch", "C1"), ("tau_z", "τz yaw", "C2")):
            a3.plot(s["t_s"], s[k], color=c, lw=1.0 * (0.7 if r.scenario == "replay" else 1.0), label=lab)
        a3.set_ylabel("torque demand, N·m")
        a3.set_xlabel("time, s")
        if tq is not None:
            # the demand can be 100 times what the nozzles give: a log scale beyond the
            # capability keeps both the demand and the capability readable
            a3.set_yscale("symlog", linthresh=tq)
            for sign in (1, -1):
                a3.axhline(sign * tq, color="k", ls="--", lw=0.9,
                           label=f"±{tq:.3g} N·m: largest pitch/yaw moment (h·R_max)")
            with np.errstate(invalid="ignore"):
                sat = (np.abs(s["tau_y"]) > tq) | (np.abs(s["tau_z"]) > tq)
            if sat.any():
                a3.fill_between(s["t_s"], 0, 1, where=sat, transform=a3.get_xaxis_transform(), color="0.5",
                                alpha=0.25, lw=0, label="demand beyond the RCS (saturated)")
                peak = float(np.nanmax(np.abs(np.column_stack([s["tau_y"], s["tau_z"]]))))
                a3.text(0.01, 0.04, f"pitch/yaw demand up to {peak:.3g} N·m against {tq:.3g} N·m available "
                        f"(×{peak / tq:.0f})", transform=a3.transAxes, fontsize=7)
        for a in (a1, a2, a3):
            marks(a, r)
            a.grid(True, alpha=0.3)
            _legend(a)
        a1.set_title(f"RCS thrusts by the allocator and as the valves gave them, {flight_name(r)} "
                     "(cf. paper figure 17)")
        save(fig, "thrusts.png")

    s = main.series
    if flight:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for label, style in (("no_rcs", "r-"), ("rcs", "b-")):
            if label in runs:
                r = runs[label]
                name = "with RCS" if label == "rcs" else "without RCS"
                a1.plot(r.series["t_s"], r.series["altitude"], style, label=name)
                a2.plot(r.series["t_s"], r.series["speed"], style, label=f"speed, {name}")
                air = np.asarray(r.series["airspeed"], dtype=float)
                # a log's truth has no separate airspeed (it equals the speed there): no line, no entry
                if np.isfinite(air).any() and not np.allclose(air, r.series["speed"], equal_nan=True):
                    a2.plot(r.series["t_s"], air, style, lw=0.7, alpha=0.6, label=f"airspeed, {name}")
        a1.set_ylabel("altitude above the pad, m")
        a2.set_ylabel("speed, m/s")
        a2.set_xlabel("time, s")
        for a in (a1, a2):
            marks(a, main)
            a.grid(True, alpha=0.3)
            _legend(a)
        a1.set_title(f"Altitude and speed, {flight_name(main)}" if len(runs) == 1 else "Altitude and speed")
        save(fig, "altitude_speed.png")

        fig, ax = plt.subplots(figsize=(9, 4.5))
        ax.plot(s["t_s"], s["c1"], "C0", label="C1 (left axis)")
        ax2 = ax.twinx()
        ax2.plot(s["t_s"], s["c2"], "C3", label="C2 (right axis)")
        t_on = main.summary.get("rcs_on_time_s")
        if t_on is not None:
            ax.plot([t_on], [16], "o", color="C0", mfc="none", label="paper at 4 s: C1 = 16")
            ax2.plot([t_on], [0.75], "s", color="C3", mfc="none", label="paper at 4 s: C2 = 0.75")
        marks(ax, main)
        late = s["t_s"] > 1.0
        if late.any() and np.isfinite(s["c1"][late]).any():
            top = max(20.0, float(np.nanmax(s["c1"][late])) * 1.1)
            ax.set_ylim(0, top)
            ax2.set_ylim(0, top * 0.75 / 16)          # the paper's two points at one height
        ax.set_xlabel("time, s")
        ax.set_ylabel("C1, restoring coefficient, N·m/rad", color="C0")
        ax2.set_ylabel("C2, damping coefficient, N·m·s/rad", color="C3")
        ax.set_title(f"Aerodynamic coefficients, eq. (33)-(34), {flight_name(main)} (cf. paper figure 7)")
        ax.grid(True, alpha=0.3)
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="upper left", bbox_to_anchor=(1.12, 1.0), fontsize=7, borderaxespad=0.0)
        save(fig, "aero.png")

    p_bar = np.asarray(s["pressure_pa"], dtype=float) / 1e5
    gas = np.asarray(s["gas_used_g"], dtype=float)
    if np.isfinite(p_bar).any():
        fig, ax = plt.subplots(figsize=(9, 4))
        few = np.isfinite(p_bar).sum() < 3      # one sample is a point, not a curve
        ax.plot(s["t_s"], p_bar, "C0", marker="o" if few else None, label="regulated pressure (left axis)")
        ax2 = ax.twinx()
        if np.isfinite(gas).any():
            ax2.plot(s["t_s"], gas, "C2", lw=1.2, marker="o" if np.isfinite(gas).sum() < 3 else None,
                     label="CO₂ used (right axis)")
        marks(ax, main)
        ax.set_xlabel("time, s")
        ax.set_ylabel("regulated supply pressure, bar", color="C0")
        ax2.set_ylabel("CO₂ used, g", color="C2")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"RCS supply (CO₂ cartridge and regulator), {flight_name(main)}")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="upper left", bbox_to_anchor=(1.1, 1.0), fontsize=7, borderaxespad=0.0)
        save(fig, "supply.png")
    return files
