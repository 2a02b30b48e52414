"""`falco size`: the smallest valve thrust (gains re-designed with it) that holds the
deviation at apogee to a target at a quantile of the dispersion.

    falco size --target-deg 10 [--quantile 0.95] [--criterion estimate|upper]
               [--config VEHICLE] [--dispersion FILE]
               [--flights-per-step N] [--min-scale A] [--max-scale B] [--steps K]
               [--cartridge-g G] [--seed S] [--workers N | --scheduler ADDR]
               [--out DIR] [--write FILE] [--no-plots] [--no-progress]

app/sizing.py has the design rule and the search; each step is a `falco mc` batch of
RCS flights in DIR/scale-<s>/ (resumable like any run), and DIR/no-rcs/ holds the
same indices flown without RCS, for reference. Writes DIR/size.json, DIR/size.png and,
with --write, the vehicle file at the answer (which `falco mc --config FILE` confirms).
Exit 0 with an answer, 1 when the target is not met anywhere in the range (the
numbers say by how much), 2 for bad usage.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from falco_fsw.commands.mc import EXIT_FAILED, EXIT_OK, EXIT_USAGE, common_checks, load_inputs, run_failure


def main(args) -> int:
    prog = "falco size"
    code = common_checks(args, prog)
    if code is not None:
        return code
    problems = []
    if not (math.isfinite(args.target_deg) and args.target_deg > 0):
        problems.append(f"--target-deg must be > 0 (got {args.target_deg})")
    if not 0.0 < args.quantile < 1.0:
        problems.append(f"--quantile must be in (0, 1) (got {args.quantile})")
    if args.flights_per_step < 2:
        problems.append(f"--flights-per-step must be >= 2 (got {args.flights_per_step})")
    if not (0 < args.min_scale < args.max_scale):
        problems.append(f"need 0 < --min-scale < --max-scale (got {args.min_scale}, {args.max_scale})")
    if args.steps < 0:
        problems.append(f"--steps must be >= 0 (got {args.steps})")
    if args.cartridge_g is not None and not args.cartridge_g > 0:
        problems.append(f"--cartridge-g must be > 0 (got {args.cartridge_g})")
    if problems:
        print(f"{prog}: " + "; ".join(problems), file=sys.stderr)
        return EXIT_USAGE
    inputs, code = load_inputs(args, prog)
    if code is not None:
        return code
    base, disp = inputs
    from falco_fsw.app.mc import McJob, code_fingerprint
    from falco_fsw.app.mcreport import quantile_ci
    from falco_fsw.app.mcrun import Cluster, McRunError, run_flights, write_json
    from falco_fsw.app.mcstore import StoreMismatch
    from falco_fsw.app.sizing import (MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, design_gains, rcs_costs,
                                      size_search, sized_vehicle, vehicle_yaml, with_cartridge)

    if args.cartridge_g is not None:
        base = with_cartridge(base, args.cartridge_g)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    code_fp = code_fingerprint()
    n = args.flights_per_step
    q = args.quantile

    def column(table, name):
        return table.column(name).to_pylist()

    with Cluster(args.workers, args.scheduler) as cluster:
        def batch(vehicle, runs, where: str, label: str):
            job = McJob(vehicle=vehicle, dispersion=disp, master_seed=args.seed, runs=runs, landing=False,
                        code=code_fp)
            return run_flights(job, out / where, n, cluster=cluster, label=label, quiet=args.no_progress)

        def evaluate(scale: float) -> dict[str, Any]:
            gains = design_gains(base, scale)
            outcome = batch(sized_vehicle(base, gains), ("rcs",), f"scale-{scale:.6g}", f"{prog} ×{scale:.4g}")
            table, _ = outcome.store.read()
            dev = column(table, "deviation_at_apogee_deg")
            gas = column(table, "gas_used_g")
            empty = column(table, "cartridge_empty")
            rec = {"quantile": quantile_ci(dev, q), "median_deg": quantile_ci(dev, 0.5)["estimate"],
                   "gains": gains.as_dict(),
                   "gas_used_g": {"p50": quantile_ci(gas, 0.5), "p95": quantile_ci(gas, 0.95)},
                   "cartridge_empty_fraction": sum(1 for e in empty if e) / len(empty),
                   "run_dir": str(out / f"scale-{scale:.6g}"), "wall_s": outcome.wall_s}
            est = rec["quantile"]["estimate"]
            print(f"  ×{scale:<7.4g} K = {gains.kp_nm_per_rad:6.3g} N·m/rad, T_d = {gains.kd_nms_per_rad:6.3g} "
                  f"N·m·s/rad ({gains.limited_by}): p{round(q * 100)} {est:6.2f}° "
                  f"[{_f(rec['quantile']['low'])}, {_f(rec['quantile']['high'])}], median "
                  f"{rec['median_deg']:.2f}°, gas p50 {rec['gas_used_g']['p50']['estimate']:.1f} g, cartridge "
                  f"empty in {100 * rec['cartridge_empty_fraction']:.0f} %", flush=True)
            return rec

        try:
            print(f"{prog}: {base.vehicle.name}, {disp.name}, p{round(q * 100)} of the deviation at apogee ≤ "
                  f"{args.target_deg:g}°, {n} flights per step (seed {args.seed}), cartridge "
                  f"{base.rcs.cartridge.co2_mass_g:g} g")
            nr = batch(base, ("no_rcs",), "no-rcs", f"{prog} no RCS")
            t_nr, _ = nr.store.read()
            no_rcs = quantile_ci(column(t_nr, "deviation_at_apogee_deg"), q)
            print(f"  no RCS:  p{round(q * 100)} {no_rcs['estimate']:.2f}° [{_f(no_rcs['low'])}, {_f(no_rcs['high'])}]")
            search = size_search(evaluate, target_deg=args.target_deg, min_scale=args.min_scale,
                                 max_scale=args.max_scale, steps=args.steps, criterion=args.criterion)
        except (StoreMismatch, McRunError) as exc:
            return run_failure(prog, out, exc)

    rep: dict[str, Any] = {"vehicle": base.vehicle.name, "vehicle_file": args.config, "dispersion": disp.as_data(),
                           "criterion": args.criterion,
                           "dispersion_file": disp.source, "master_seed": args.seed, "flights_per_step": n,
                           "quantile": q, "cartridge_g": base.rcs.cartridge.co2_mass_g,
                           "design_rule": {"min_phase_margin_deg": MIN_PHASE_MARGIN_DEG,
                                           "min_gain_margin_db": MIN_GAIN_MARGIN_DB},
                           "no_rcs": no_rcs, **search}
    steps = {s["thrust_scale"]: s for s in search["steps"]}
    files = ["size.json"]
    if search["reachable"]:
        s = search["answer_scale"]
        st = steps[s]
        gains = design_gains(base, s)
        qd = st["quantile"]
        confident = qd["high"] is not None and qd["high"] <= args.target_deg
        rep["answer"] = {
            "thrust_scale": s, "max_thrust_per_valve_n": base.rcs.max_thrust_n * s, "gains": gains.as_dict(),
            "quantile_deg": qd, "met_with_95_confidence": confident,
            "costs": rcs_costs(base, s, st["gas_used_g"], st["cartridge_empty_fraction"])}
        if args.write:
            header = (f"{base.vehicle.name} sized by `falco size --target-deg {args.target_deg:g} --quantile {q:g}`\n"
                      f"from {args.config or 'the default FALCO-4 vehicle'} over {disp.name} "
                      f"({disp.source}), seed {args.seed}, {n} flights per step, criterion {args.criterion}.\n"
                      f"Valve thrust × {s:.6g} (valve curve, R_max and c_d·A together); pitch/yaw K = "
                      f"{gains.kp_nm_per_rad:.6g} N·m/rad, T_d = {gains.kd_nms_per_rad:.6g} N·m·s/rad ({gains.limited_by});\n"
                      f"roll K_r = {gains.roll_kp_nms_per_rad:.6g} N·m·s/rad (eq. 48). Sampled loop at C1 = 0.5: "
                      f"phase margin {gains.margins['phase_margin_deg']:.1f} deg, gain margin "
                      f"{_db(gains.margins['gain_margin_db'])}.\n"
                      f"p{round(q * 100)} deviation at apogee {qd['estimate']:.2f} deg "
                      f"[{_f(qd['low'])}, {_f(qd['high'])}] over those flights; confirm with an independent\n"
                      f"`falco mc --config THIS_FILE --seed <another>`.\n"
                      f"link.arm_key is left out (the software never writes it): set it if this vehicle's\n"
                      f"MSP430 has another key than the default.")
            Path(args.write).write_text(vehicle_yaml(sized_vehicle(base, gains), header), encoding="utf-8")
            rep["written"] = args.write
    if not args.no_plots:
        try:
            from falco_fsw.commands.mc_plots import size_plot
        except ImportError as exc:
            print(f"{prog}: no plot ({exc}); pip install 'falco-fsw[plot]'", file=sys.stderr)
        else:
            files += size_plot(out, search["steps"], args.target_deg, q)
    rep["files"] = files
    write_json(out / "size.json", rep)
    print(f"{prog}: {search['reason']}")
    if search["reachable"]:
        a = rep["answer"]
        g, c = a["gains"], a["costs"]
        print(f"  answer: valve thrust ×{a['thrust_scale']:.4g} (R_max {a['max_thrust_per_valve_n']:.3g} N per valve, "
              f"{c['max_pitch_yaw_torque_nm']:.3g} N·m pitch/yaw), K = {g['kp_nm_per_rad']:.4g} N·m/rad, "
              f"T_d = {g['kd_nms_per_rad']:.4g} N·m·s/rad, K_r = {g['roll_kp_nms_per_rad']:.4g} N·m·s/rad")
        print(f"  sampled loop at C1 = 0.5: phase margin {g['margins']['phase_margin_deg']:.1f}°, gain margin "
              f"{_db(g['margins']['gain_margin_db'])}; at RCS on (C1 = 16): "
              f"{g['margins_rcs_on']['phase_margin_deg']:.1f}°, {_db(g['margins_rcs_on']['gain_margin_db'])}")
        qd = a["quantile_deg"]
        print(f"  p{round(q * 100)} deviation at apogee {qd['estimate']:.2f}° [{_f(qd['low'])}, {_f(qd['high'])}]: "
              + ("met with 95 % confidence" if a["met_with_95_confidence"] else
                 "met at the estimate; the 95 % interval reaches above the target: fly more flights per step"))
        print(f"  costs: gas p50 {c['gas_used_g']['p50']['estimate']:.1f} g, p95 "
              f"{c['gas_used_g']['p95']['estimate']:.1f} g of the {c['cartridge_g']:g} g cartridge (empty in "
              f"{100 * c['flights_cartridge_empty_fraction']:.0f} % of flights; {c['cartridge_seconds_all_valves_full']:.2f} s "
              f"with every valve full); as 2015 valves: {c['valves_2015_equivalent']['per_nozzle']} per nozzle, "
              f"{c['valves_2015_equivalent']['total']} in all; a longer arm alone gives at most "
              f"×{c['moment_arm']['arm_alone_reaches_scale']:.2f} (nose at {c['moment_arm']['longest_arm_m']:.2f} m "
              f"from the centre of mass, h = {c['moment_arm']['h_m']:.3f} m)")
        if args.write:
            print(f"  wrote {args.write}")
    print(f"wrote {out}/" + ", ".join(files))
    return EXIT_OK if search["reachable"] else EXIT_FAILED


def _f(v) -> str:
    return "—" if v is None else f"{v:.2f}"


def _db(v) -> str:
    return "infinite" if v is None else f"{v:.1f} dB"
