"""`falco design`: eq. (40) from the config, margins of the PD loop, roll gain (eq. 48)."""
import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from falco_fsw import config
from falco_fsw.gnc import model
from falco_fsw.gnc.design import design_report, linearize, loop_margins
from falco_fsw.gnc.rcs_geometry import nozzle_geometry

ROOT = Path(__file__).resolve().parents[2]
CFG = config.load()


def run_cli(*args):
    out = subprocess.run([sys.executable, "-m", "falco_fsw.cli", "design", *args], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_cli_json_reproduces_the_paper():
    rep = json.loads(run_cli("--json"))
    for key in ("roll_b", "pitch_a0", "pitch_a1", "pitch_b", "crossover_rad_s", "phase_margin_deg",
                "gain_margin_db", "roll_gain"):
        assert key in rep
    assert rep["roll_b"] == pytest.approx(337.8378, rel=5e-3)      # eq. (40)
    assert rep["pitch_a0"] == pytest.approx(1.3901, rel=5e-3)
    assert rep["pitch_a1"] == pytest.approx(0.2780, rel=5e-3)
    assert rep["pitch_b"] == pytest.approx(2.7802, rel=5e-3)
    assert rep["phase_margin_deg"] == pytest.approx(81.0, abs=1.0)  # section 3.3.2
    assert rep["crossover_rad_s"] == pytest.approx(8.65, rel=5e-3)  # erratum 4
    assert rep["gain_margin_db"] is None                             # "infinite gain margin"
    assert rep["roll_gain"] == pytest.approx(0.002063, rel=5e-3)    # eq. (49)
    assert rep["roll_phase_margin_deg"] == pytest.approx(90.0, abs=1e-6)
    assert rep["discrete_pd_b0_nm_per_rad"] == pytest.approx(5 + 3 / 0.02)   # eq. (45)
    assert rep["discrete_pd_b1_nm_per_rad"] == pytest.approx(-3 / 0.02)


def test_cli_other_coefficients_and_text():
    rep = json.loads(run_cli("--C1", "16", "--C2", "0.75", "--json"))
    assert rep["pitch_a0"] == pytest.approx(16 / 0.359686, rel=1e-6)
    assert rep["pitch_a1"] == pytest.approx(0.75 / 0.359686, rel=1e-6)
    text = run_cli()
    assert "phase margin 80.9" in text and "gain margin infinite" in text


def test_config_roll_gain_is_eq_48():
    assert CFG.control.roll.kp_nms_per_rad == pytest.approx(design_report(CFG)["roll_gain"], rel=1e-4)


def test_flight_code_gains_of_erratum_4():
    h = nozzle_geometry(CFG.rcs.nozzles).h_m          # F = τ/h of eq. (51)
    py = dataclasses.replace(CFG.control.pitch_yaw, kp_nm_per_rad=5 * h, kd_nms_per_rad=3 * h)
    cfg = dataclasses.replace(CFG, control=dataclasses.replace(CFG.control, pitch_yaw=py))
    rep = design_report(cfg)
    assert rep["phase_margin_deg"] == pytest.approx(70.8, abs=0.1)
    assert rep["crossover_rad_s"] == pytest.approx(3.77, abs=0.01)


def test_analytic_linearisation_matches_numeric_jacobian():
    rng = np.random.default_rng(1)
    for _ in range(5):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        J = Q @ np.diag(rng.uniform(0.2, 0.5, 3)) @ Q.T
        cfg = dataclasses.replace(CFG, vehicle=dataclasses.replace(CFG.vehicle, inertia_kgm2=tuple(map(tuple, J))))
        C1, C2 = rng.uniform(0, 17), rng.uniform(0, 0.75)
        lin = linearize(cfg, C1, C2)
        eps = 1e-6
        f = lambda q, qd, u: model.attitude_qddot(q, qd, u, J, C1, C2)
        z = np.zeros(3)
        for name, which in (("d_qddot_d_q", 0), ("d_qddot_d_qdot", 1), ("d_qddot_d_tau", 2)):
            num = np.empty((3, 3))
            for k in range(3):
                args_p = [z.copy(), z.copy(), z.copy()]
                args_m = [z.copy(), z.copy(), z.copy()]
                args_p[which][k] = eps
                args_m[which][k] = -eps
                num[:, k] = (f(*args_p) - f(*args_m)) / (2 * eps)
            np.testing.assert_allclose(lin[name], num, rtol=1e-6, atol=1e-6)


def test_loop_margins_known_third_order_loop():
    # L = K / (s (s+1) (s+2)): phase −180° at √2 rad/s where |L| = K/6.
    m = loop_margins([1.0], [1.0, 3.0, 2.0, 0.0])
    assert m["phase_crossover_rad_s"] == pytest.approx(math.sqrt(2), rel=1e-9)
    assert m["gain_margin_db"] == pytest.approx(20 * math.log10(6.0), rel=1e-9)
    # crossover of 1/(s(s+1)(s+2)): ω² (ω² + 1)(ω² + 4) = 1
    wc = m["crossover_rad_s"]
    assert wc ** 2 * (wc ** 2 + 1) * (wc ** 2 + 4) == pytest.approx(1.0, rel=1e-9)
    expected_pm = 180 - 90 - math.degrees(math.atan(wc) + math.atan(wc / 2))
    assert m["phase_margin_deg"] == pytest.approx(expected_pm, abs=1e-6)


def test_cli_refuses_negative_coefficients():
    out = subprocess.run([sys.executable, "-m", "falco_fsw.cli", "design", "--C1", "-1"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "C1" in out.stdout + out.stderr


def test_zoh_discretisation_matches_scipy():
    from scipy.signal import cont2discrete
    from falco_fsw.gnc.design import zoh_second_order
    a0, a1, b, Ts = 1.3901, 0.27802, 2.7802, 0.02
    A = np.array([[0, 1], [-a0, -a1]])
    Ad, Bd, *_ = cont2discrete((A, np.array([[0], [b]]), np.eye(2), np.zeros((2, 1))), Ts, method="zoh")
    Phi, Gam = zoh_second_order(a0, a1, b, Ts)
    np.testing.assert_allclose(Phi, Ad, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Gam, Bd[:, 0], rtol=1e-12, atol=1e-15)


def test_sampled_loop_margins_against_scipy_and_the_continuous_limit():
    from scipy.signal import cont2discrete, dlti
    from falco_fsw.gnc.design import discrete_pd_margins
    a0, a1, b, K, Td, Ts = 1.3901, 0.27802, 2.7802, 5.0, 3.0, 0.02
    m = discrete_pd_margins(a0, a1, b, K, Td, Ts)
    # independent: scipy's ZOH transfer function times the backward-Euler PD, on a dense grid
    num, den, _ = cont2discrete(([b], [1, a1, a0]), Ts, method="zoh")
    w = np.linspace(0.01, np.pi / Ts * 0.999, 400001)
    _, G = dlti(np.trim_zeros(num[0], "f"), den, dt=Ts).freqresp(w=w * Ts)
    z = np.exp(1j * w * Ts)
    L = (K + Td * (1 - 1 / z) / Ts) * G
    k = np.argmin(np.abs(np.abs(L) - 1))
    assert m["crossover_rad_s"] == pytest.approx(w[k], rel=1e-3)
    assert m["phase_margin_deg"] == pytest.approx(180 + np.degrees(np.angle(L[k])), abs=0.05)
    assert 60 < m["phase_margin_deg"] < 80.97          # sampling costs phase
    assert m["gain_margin_db"] == pytest.approx(-20 * np.log10(np.abs(L[np.argmin(np.abs(np.angle(-L)))])), abs=0.05)
    fine = discrete_pd_margins(a0, a1, b, K, Td, 1e-4)
    assert fine["phase_margin_deg"] == pytest.approx(80.97, abs=0.1)


def test_cli_prints_f_and_h_derived_from_the_nozzles():
    rep = json.loads(run_cli("--json"))
    assert rep["roll_arm_f_m"] == pytest.approx(0.005, rel=1e-12)       # figure 3
    assert rep["pitch_yaw_arm_h_m"] == pytest.approx(0.37403, rel=1e-12)  # paper-notes
    assert rep["nozzle_roll_arms_m"] == pytest.approx([0.005] * 4)
    assert rep["max_roll_torque_nm"] == pytest.approx(2 * 0.005 * 0.36, rel=1e-12)   # eq. (48)
    text = run_cli()
    assert "roll arm f = 0.005 m" in text and "pitch/yaw arm h = 0.37403 m" in text
