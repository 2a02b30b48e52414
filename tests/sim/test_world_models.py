"""Valves through the nozzle geometry, IMU noise of eq. (53), gusts."""
import math

import numpy as np
import pytest

from falco_fsw.gnc.allocation import falco4_B
from falco_fsw.gnc.valve_curve import ValveCurve
from falco_fsw.sim.imu_noise import ImuNoiseModel, ImuTruth, SimImuPort, tustin_biquad
from falco_fsw.sim.vehicle import AttitudeOnly, GustModel, Vehicle
from falco_fsw.sim.world import World, nozzle_matrices


def test_nozzle_geometry_is_eq_31(cfg):
    _, B = nozzle_matrices(cfg.rcs.nozzles)
    # f = 5 mm (figure 3), h = 0.37403 m (paper-notes): the layout the nozzle list describes
    assert np.allclose(B, falco4_B(0.005, 0.37403), atol=1e-12)


def test_duties_become_force_and_torque_scaled_by_the_supply(cfg):
    w = World(cfg, 0, attitude_only=AttitudeOnly(0.0, 0.0, 4.0))
    duties = np.array([1020, 0, 620, 400], dtype=np.int32)
    w.apply_duties(duties)
    thrust = ValveCurve.from_config(cfg.rcs.valve_curve).thrust_for_duty(duties)
    D, B = nozzle_matrices(cfg.rcs.nozzles)
    assert np.allclose(w.vehicle.rcs_tau, B @ thrust)
    assert np.allclose(w.vehicle.rcs_f, D @ thrust)
    # 2.5 s later the cartridge has lost pressure (1 s full, then exponential)
    w.advance_to(2.5)
    ratio = w.supply.thrust_ratio(w.t)
    assert 0.0 < ratio < 1.0
    assert np.allclose(w.vehicle.rcs_tau, ratio * (B @ thrust), rtol=2e-3)   # held over the last 1 ms step
    assert np.allclose(w.applied_thrusts, ratio * thrust, rtol=1e-6)


def test_bad_duty_frames_shut_the_valves(cfg):
    w = World(cfg, 0, attitude_only=AttitudeOnly(0.0, 0.0, 4.0))
    w.apply_duties([1020, 1020, 1020, 1020])
    w.apply_duties([np.nan, 0, 0, 0])
    assert not w.duties.any() and w.duty_faults == 1
    w.apply_duties([5000, -3, 0, 0])                 # clipped to the PWM range
    assert list(w.duties) == [cfg.rcs.valve_curve.pwm_max_counts, 0, 0, 0]


def test_eq_53_filter_gain_and_variance(cfg):
    n = cfg.imu.noise
    fs = cfg.control.rate_hz
    b0, b1, b2, a1, a2 = tustin_biquad(n.k_imu, n.omega1_rad_s, n.zeta, n.xi_rad_s, fs)
    assert (b0 + b1 + b2) / (1 + a1 + a2) == pytest.approx(n.k_imu)          # H(0) = K_IMU
    # impulse response -> stationary variance under unit white input
    h, e1, e2, y1, y2 = [], 1.0, 0.0, 0.0, 0.0
    y = b0
    h.append(y); y2, y1 = y1, y
    for k in range(1, 4000):
        x0, x1, x2 = 0.0, (1.0 if k == 1 else 0.0), (1.0 if k == 2 else 0.0)
        y = b0 * x0 + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
        h.append(y); y2, y1 = y1, y
    std_theory = math.sqrt(sum(v * v for v in h))
    model = ImuNoiseModel.from_config(cfg, seed=5)
    samples = np.array([model.angle_noise(k / fs).copy() for k in range(20000)])
    assert samples.std(axis=0) == pytest.approx([std_theory] * 3, rel=0.05)
    # the noise is a held sample between ticks, and seeded
    again = ImuNoiseModel.from_config(cfg, seed=5)
    assert np.array_equal(again.angle_noise(0.0), samples[0])
    assert np.array_equal(again.angle_noise(0.5 / fs), samples[0])


def test_imu_port_reads_noisy_truth_and_wraps_roll(cfg):
    v = Vehicle(cfg, attitude_only=AttitudeOnly(0.0, 0.0, 4.0), initial_euler=(math.pi - 1e-5, 0.1, -0.2))
    port = SimImuPort(v, ImuNoiseModel.from_config(cfg, seed=1))
    s = port.read(0.0)
    truth = v.imu_truth()
    assert -math.pi <= s.euler_rad[0] <= math.pi
    assert np.allclose(s.euler_rad[1:], truth.euler_rad[1:], atol=0.01)
    assert not np.array_equal(s.gyro_rps, truth.omega_body_rps)
    assert np.linalg.norm(s.accel_mps2) == pytest.approx(cfg.environment.gravity_mps2, abs=0.5)
    assert s.flags == 0 and isinstance(truth, ImuTruth)


def test_gusts_have_the_configured_std_and_correlation():
    g = GustModel(0.7, 1.0, 0.01, seed=4)
    ys = np.array([g.step()[0] for _ in range(200000)])
    assert ys.std() == pytest.approx(0.7, rel=0.08)
    lag = 100                                             # 1 s = τ
    r = np.corrcoef(ys[:-lag], ys[lag:])[0, 1]
    assert r == pytest.approx(math.exp(-1.0), abs=0.08)
