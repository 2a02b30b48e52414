"""A flight log read back as a FlightRun (sim/flightrun.py).

``run_from_log(data)`` turns a flight log (flight/flightlog.py) — a flight, or a
`falco sim` / `falco fly --sim` flight, which the same mission logs the same way —
into a FlightRun, so `falco log plot` draws it with sim/plots.py's own functions.
  With a truth stream (`falco fly --sim`) the series are the simulated truth on the
  world's time since ignition, as in `falco sim`; without (a real flight) they are the
  flight software's view: the estimate, the IMU's rates, the commanded thrusts and the
  thrusts the MSP430's reported duties give through the valve curve.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

from falco_fsw.flight import flightlog
from falco_fsw.flight.state_machine import Mode
from falco_fsw.sim.flightrun import FlightRun

if TYPE_CHECKING:
    from falco_fsw.config import Config

__all__ = ["run_from_log"]


def _events_rcs(events: Sequence[flightlog.JsonDict]) -> tuple[Optional[float], Optional[float]]:
    on = next((e["t_s"] for e in events if e.get("kind") == "transition" and e.get("to_mode") == "RCS"), None)
    off = next((e["t_s"] for e in events if e.get("kind") == "transition" and e.get("from_mode") == "RCS"), None)
    return on, off


def run_from_log(d: flightlog.FlightLogData, cfg: Optional[Config] = None) -> FlightRun:
    cyc = d.table("cycle")
    n = sum(1 for f in d.fields["cycle"] if f.startswith("thrust") and f.endswith("_n"))
    on, off = _events_rcs(d.events)
    truth = d.streams.get("truth")
    t_loop = cyc["t_s"]
    if truth is not None and len(truth) == len(t_loop) and len(truth):
        tr = {k: truth[:, i] for i, k in enumerate(d.fields["truth"])}
        keep = np.isfinite(tr.get("world_t_s", tr["t_s"]))
        if not keep.any():
            keep = np.ones(len(t_loop), bool)
        t = tr["world_t_s"][keep] if "world_t_s" in tr else tr["t_s"][keep]
        c = {k: v[keep] for k, v in cyc.items()}
        r = {k: v[keep] for k, v in tr.items()}
        shift = float(np.nanmin(r["t_s"] - t)) if "world_t_s" in tr else 0.0     # loop time of ignition
        series = {"t_s": t, "phi": np.radians(r["roll_deg"]), "theta": np.radians(r["pitch_deg"]),
                  "psi": np.radians(r["yaw_deg"]), "wx": np.radians(r["roll_rate_dps"]),
                  "wy": np.radians(r["pitch_rate_dps"]), "wz": np.radians(r["yaw_rate_dps"]),
                  "deviation": np.radians(r["deviation_deg"]), "altitude": r["altitude_m"],
                  "speed": r["speed_mps"], "airspeed": r["speed_mps"], "c1": r["c1_nm_per_rad"],
                  "c2": r["c2_nms_per_rad"], "pressure_pa": r["supply_pressure_pa"],
                  "gas_used_g": r.get("gas_used_g", np.full(len(t), math.nan)),
                  "thrust_applied": np.column_stack([r[f"thrust{i + 1}_n"] for i in range(min(n, 4))])}
        scenario = "paper-flight"
        i_apo = int(np.argmax(r["altitude_m"]))
        summary = {"apogee_time_s": float(t[i_apo]), "rcs_on_time_s": None if on is None else on - shift,
                   "cycles": int(len(t_loop))}
    else:
        c = cyc
        t = t_loop
        series = {"t_s": t, "phi": c["est_roll_rad"], "theta": c["est_pitch_rad"], "psi": c["est_yaw_rad"],
                  "wx": c["gyro_x_rps"], "wy": c["gyro_y_rps"], "wz": c["gyro_z_rps"],
                  "deviation": c["tilt_rad"], "pressure_pa": c["supply_pressure_pa"],
                  "gas_used_g": np.full(len(t), math.nan)}
        applied = np.column_stack([c[f"duty_applied{i + 1}_counts"] for i in range(n)])
        if cfg is not None:
            from falco_fsw.gnc.valve_curve import ValveCurve
            curve = ValveCurve.from_config(cfg.rcs.valve_curve)
            flat = np.nan_to_num(applied, nan=0.0).astype(np.int32).reshape(-1)
            th = np.asarray(curve.thrust_for_duty(flat), dtype=float).reshape(applied.shape)
            th[np.isnan(applied)] = math.nan
        else:
            th = np.full(applied.shape, math.nan)
        series["thrust_applied"] = th
        for k in ("altitude", "speed", "airspeed", "c1", "c2"):
            series[k] = np.full(len(t), math.nan)
        scenario = "flight-log"
        summary = {"apogee_time_s": None, "rcs_on_time_s": on, "cycles": int(len(t))}
    series.update({"est_phi": c["est_roll_rad"], "est_theta": c["est_pitch_rad"], "est_psi": c["est_yaw_rad"],
                   "tau_x": c["tau_x_nm"], "tau_y": c["tau_y_nm"], "tau_z": c["tau_z_nm"],
                   "thrust_commanded": np.column_stack([c[f"thrust{i + 1}_n"] for i in range(n)]),
                   "duty_counts": np.column_stack([c[f"duty_cmd{i + 1}_counts"] for i in range(n)]),
                   "rcs_enabled": c["mode"] == int(Mode.RCS), "flags": c["cycle_flags"], "imu_flags": c["imu_flags"]})
    meta = d.header.get("meta", {})
    return FlightRun(scenario=scenario, label="rcs", rcs=True, seed=int(meta.get("seed", 0) or 0), n_valves=n,
                     series=series, summary=summary)
