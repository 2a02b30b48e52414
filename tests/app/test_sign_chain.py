"""End-to-end sign chain: the 6-DOF vehicle's truth -> controller (eq. 44-49) ->
allocator (eq. 50-52) -> valve curve -> duties -> the world's nozzle geometry -> the
vehicle's rigid-body rotation, at several roll angles. A flipped sign anywhere (the
controller, the roll re-mapping, the nozzle positions or directions, the valve
order) makes the error grow instead of shrink."""
import dataclasses
import math

import numpy as np
import pytest

from falco_fsw.gnc.allocation import ThrustAllocator
from falco_fsw.gnc.control import AttitudeController
from falco_fsw.gnc.model import W_eta
from falco_fsw.gnc.valve_curve import ValveCurve
from falco_fsw.messages import AttitudeEstimate
from falco_fsw.sim.world import World

ROLLS_DEG = (0.0, 30.0, 90.0, 180.0, -120.0)


def still_air(cfg):
    env = cfg.environment
    wind = dataclasses.replace(env.wind, speed_mps=0.0, gust_std_mps=0.0)
    return dataclasses.replace(cfg, environment=dataclasses.replace(env, wind=wind))


def one_cycle(cfg, q0, qdot0):
    """One control period from rest in the air (off the rail, full 6-DOF, no aero at
    this airspeed): truth as the estimate, the demand allocated and flown through the
    world's valves. Returns (demand, thrusts, Euler rates at the end)."""
    q0, qdot0 = np.asarray(q0, float), np.asarray(qdot0, float)
    world = World(cfg, 0, initial_euler=q0, initial_omega=W_eta(q0) @ qdot0, parachute=False)
    v = world.vehicle
    v.on_rail = False                      # a free rigid body high in the air: not on the
    v.liftoff_t = 0.0                      # launcher, not on the ground
    v.s[0] = 100.0
    est = AttitudeEstimate(t_s=0.0, q=np.array(v.euler()), qdot=qdot0, omega_body=np.array(v.omega_body))
    ctrl = AttitudeController.from_config(cfg)
    alloc = ThrustAllocator.from_config(cfg, r_max=cfg.rcs.max_thrust_n)
    tau = ctrl.update(est, cfg.dt_s)
    thrusts = alloc.allocate(tau, float(est.q[0]))
    world.apply_duties(ValveCurve.from_config(cfg.rcs.valve_curve).duty_for_thrust(thrusts))
    world.advance_to(cfg.dt_s)
    q1 = np.array(v.euler())
    qdot1 = np.linalg.solve(W_eta(q1), np.array(v.omega_body))
    dq = q1 - est.q
    dq[0] = math.remainder(dq[0], 2.0 * math.pi)
    return tau, thrusts, qdot1, dq


@pytest.mark.parametrize("roll_deg", ROLLS_DEG)
@pytest.mark.parametrize("axis, sign", [(1, 1.0), (1, -1.0), (2, 1.0), (2, -1.0)])
def test_a_tilt_is_pushed_back_at_every_roll_angle(cfg, roll_deg, axis, sign):
    cfg = still_air(cfg)
    q0 = [math.radians(roll_deg), 0.0, 0.0]
    q0[axis] = sign * math.radians(3.0)
    tau, thrusts, qdot1, dq = one_cycle(cfg, q0, [0.0, 0.0, 0.0])
    assert sign * tau[axis] < 0.0                       # a restoring demand ...
    assert sign * qdot1[axis] < -math.radians(0.3)      # ... that the world turns into motion back
    assert sign * dq[axis] < -0.5 * math.radians(0.3) * cfg.dt_s / 2   # the angle itself moves back
    other = 3 - axis
    for k in (other, 0):                                # and not into the other tilt axis, nor roll
        assert abs(qdot1[k]) < 0.02 * abs(qdot1[axis])
        assert abs(dq[k]) < 0.02 * abs(dq[axis])


@pytest.mark.parametrize("roll_deg", ROLLS_DEG)
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_roll_rate_is_slowed_at_every_roll_angle(cfg, roll_deg, sign):
    cfg = still_air(cfg)
    rate = sign * math.radians(20.0)
    tau, thrusts, qdot1, dq = one_cycle(cfg, [math.radians(roll_deg), 0.0, 0.0], [rate, 0.0, 0.0])
    assert sign * tau[0] < 0.0
    assert sign * (dq[0] - rate * cfg.dt_s) < 0.0      # the roll angle lags the free spin
    # eq. (46)-(49): ω̇x = K_r ωx / Jxx, over one period
    expected = rate * (1.0 - cfg.control.roll.kp_nms_per_rad / cfg.vehicle.inertia_kgm2[0][0] * cfg.dt_s)
    assert sign * qdot1[0] < abs(rate)
    assert qdot1[0] == pytest.approx(expected, rel=0.02)
    assert abs(qdot1[1]) < 1e-3 and abs(qdot1[2]) < 1e-3
    assert abs(dq[1]) < 1e-5 and abs(dq[2]) < 1e-5


def test_roll_moves_pitch_authority_to_the_other_nozzle_pair_in_the_right_sense(cfg):
    """Eq. (31): R1/R3 (forces along ∓ẑ_B) pitch the body, R2/R4 (along ∓ŷ_B) yaw it.
    A positive pitch at φ = 0 is corrected by R1 > R3; rolled by +90° the body ŷ has
    turned to where ẑ was, and the same correction must come from R4 > R2; at 180° from
    R3 > R1, at −90° from R2 > R4."""
    cfg = still_air(cfg)
    expect = {0.0: (0, 2), 90.0: (3, 1), 180.0: (2, 0), -90.0: (1, 3)}   # (stronger, weaker)
    for roll_deg, (hi, lo) in expect.items():
        _, R, qdot1, dq = one_cycle(cfg, [math.radians(roll_deg), math.radians(3.0), 0.0], [0.0, 0.0, 0.0])
        assert R[hi] - R[lo] > 0.3, (roll_deg, R)
        others = [j for j in range(4) if j not in (hi, lo)]
        assert abs(R[others[0]] - R[others[1]]) < 1e-9, (roll_deg, R)   # the other pair only trims roll
        assert qdot1[1] < 0.0 and dq[1] < 0.0


def test_vehicle_truth_euler_survives_the_chips_and_drivers(cfg):
    """Eq. (11) end to end: the 6-DOF vehicle's attitude (quaternion -> Euler), the
    simulated BNO055's encoding through the configured mounting, the driver's decoding
    back to body axes, and the MPU-6050's specific force through the pad alignment —
    all the same rotation, at rolls all round the circle and tilts up to near 90°."""
    from falco_fsw.drivers.bno055 import BNO055
    from falco_fsw.drivers.imu import Mounting, paper_rotation
    from falco_fsw.drivers.mpu6050 import MPU6050
    from falco_fsw.gnc.alignment import tilt_from_gravity
    from falco_fsw.sim.bno055_chip import BNO055Chip
    from falco_fsw.sim.fake_smbus import FakeSMBus
    from falco_fsw.sim.imu_chip import StepClock
    from falco_fsw.sim.imu_noise import ImuTruth
    from falco_fsw.sim.mpu6050_chip import MPU6050Chip
    from falco_fsw.sim.vehicle import Vehicle, quat_from_euler

    clock = StepClock()
    state = {}

    def source():
        return ImuTruth(clock.now(), state["e"].copy(), state["w"].copy(), state["f"].copy())

    mount = Mounting(cfg.imu.mounting)
    state.update(e=np.zeros(3), w=np.zeros(3), f=np.array([9.80665, 0.0, 0.0]))
    drivers = []
    for chip_cls, drv_cls, addr in ((BNO055Chip, BNO055, 0x28), (MPU6050Chip, MPU6050, 0x68)):
        bus = FakeSMBus(1)
        bus.attach(addr, chip_cls(source, clock, mount))
        drv = drv_cls(bus, addr, mounting=mount, sleep=clock.sleep)
        drv.begin()
        drivers.append(drv)
    bno, mpu = drivers
    v = Vehicle(cfg)
    rng = np.random.default_rng(11)
    cases = [np.radians(c) for c in ([0, 5, 0], [0, 0, 5], [90, 5, 0], [180, 5, 3], [-120, -4, 7],
                                     [30, 80, 10], [170, -85, -170], [0, 89.5, 0])]
    cases += [rng.uniform([-math.pi, -1.5, -math.pi], [math.pi, 1.5, math.pi]) for _ in range(100)]
    lsb = 1.0 / 900.0                                      # BNO055 angle and rate resolution
    for e in cases:
        v.s[6:10] = list(quat_from_euler(*e))
        truth = v.imu_truth()                              # at rest on the pad: +g up, body axes
        np.testing.assert_allclose(paper_rotation(truth.euler_rad), paper_rotation(e), atol=1e-12)
        w = rng.normal(size=3)
        state.update(e=truth.euler_rad, w=w, f=truth.specific_force_mps2)
        clock.sleep(0.02)
        s = bno.read(clock.now())
        assert np.abs(paper_rotation(s.euler_rad) - paper_rotation(e)).max() < 3 * lsb
        np.testing.assert_allclose(s.gyro_rps, w, atol=lsb)
        s2 = mpu.read(clock.now())
        np.testing.assert_allclose(s2.gyro_rps, w, atol=2e-3)
        if abs(e[1]) < 1.4 and abs(e[2]) < 1.4:
            theta, psi = tilt_from_gravity(s2.accel_mps2, roll_rad=e[0])
            assert abs(theta - e[1]) < 5e-3 and abs(psi - e[2]) < 5e-3
