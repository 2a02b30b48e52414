"""`falco design [--config PATH] [--C1 X] [--C2 Y] [--json]`: eq. (40)-(49) from the config."""
from __future__ import annotations

import json
import sys

import numpy as np

from falco_fsw import config
from falco_fsw.gnc.design import DesignError, design_report


def _fmt(v) -> str:
    return "infinite" if v is None else f"{v:.6g}"


def _db(v) -> str:
    return "infinite" if v is None else f"{v:.4g} dB"


def main(args) -> int:
    # --C1 and --C2 are range-checked by cli.py; a vehicle the loader accepts can still
    # give a plant whose frequency response overflows (an inertia of 1e-20 kg·m²)
    cfg = config.load(args.config)
    try:
        with np.errstate(over="ignore", invalid="ignore"):     # an overflow is the DesignError below
            rep = design_report(cfg, args.C1, args.C2)
    except DesignError as exc:
        print(f"falco design: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rep, indent=2))
        return 0
    print(f"{cfg.vehicle.name}: linearised at the vertical, C1 = {rep['C1']:g} N·m/rad, "
          f"C2 = {rep['C2']:g} N·m·s/rad (eq. 40)")
    print(f"  roll:  phi''   = {rep['roll_b']:.6g} tau_x")
    print(f"  pitch: theta'' = -{rep['pitch_a0']:.6g} theta - {rep['pitch_a1']:.6g} theta' "
          f"+ {rep['pitch_b']:.6g} tau_y   (yaw the same)")
    print(f"PD on the torque (eq. 44, erratum 4): K = {rep['pitch_kp_nm_per_rad']:g} N·m/rad, "
          f"T_d = {rep['pitch_kd_nms_per_rad']:g} N·m·s/rad")
    print(f"  crossover {_fmt(rep['crossover_rad_s'])} rad/s, phase margin "
          f"{_fmt(rep['phase_margin_deg'])} deg, gain margin {_db(rep['gain_margin_db'])}")
    print(f"  discrete (eq. 45, T_s = {rep['sample_time_s']:g} s): u_k = "
          f"{rep['discrete_pd_b0_nm_per_rad']:.6g} e_k {rep['discrete_pd_b1_nm_per_rad']:+.6g} e_(k-1)")
    print(f"  sampled loop (eq. 45 on the zero-order-hold plant): crossover "
          f"{_fmt(rep['discrete_crossover_rad_s'])} rad/s, phase margin {_fmt(rep['discrete_phase_margin_deg'])} deg, "
          f"gain margin {_db(rep['discrete_gain_margin_db'])}")
    if rep["roll_arm_f_m"] is not None and rep["pitch_yaw_arm_h_m"] is not None:
        print(f"Nozzles (figure 3, eq. 31, from rcs.nozzles): roll arm f = {rep['roll_arm_f_m']:.6g} m, "
              f"pitch/yaw arm h = {rep['pitch_yaw_arm_h_m']:.6g} m")
    else:
        arms = ", ".join(f"{f:.4g}/{h:.4g}" for f, h in zip(rep["nozzle_roll_arms_m"], rep["nozzle_pitch_yaw_arms_m"]))
        print(f"Nozzles (from rcs.nozzles): no single f and h (not the figure-3 ring); roll/pitch-yaw arm "
              f"per nozzle, m: {arms}")
    print(f"  max roll torque (eq. 48) {rep['max_roll_torque_nm']:.6g} N·m at R_max = {rep['max_thrust_n']:g} N")
    print(f"Roll rate P (eq. 48): K_r = {rep['roll_gain']:.6g} N·m·s/rad "
          f"(configured {rep['roll_gain_config']:.6g}); crossover {_fmt(rep['roll_crossover_rad_s'])} rad/s, "
          f"phase margin {_fmt(rep['roll_phase_margin_deg'])} deg, gain margin "
          f"{_db(rep['roll_gain_margin_db'])}")
    return 0
