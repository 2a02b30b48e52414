"""f, h and B derived from the nozzle list (figure 3, eq. 31, 48), for FALCO-4 and other layouts."""
import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from falco_fsw import config
from falco_fsw.config import Nozzle
from falco_fsw.gnc.allocation import ThrustAllocator, falco4_B
from falco_fsw.gnc.design import design_report, roll_gain_eq48
from falco_fsw.gnc.rcs_geometry import nozzle_geometry, torque_matrix

CFG = config.load()
# What config/falco4.yaml stated a second time, under rcs.geometry, before it was
# derived: roll_arm_m 0.005 (f, figure 3), nozzle_arm_m 0.37403 (h, paper-notes), and
# ring_radius_m 0.0381 (r, figure 3; read by nothing). The loader checked every nozzle's
# arms against them within 1 %.
OLD_F, OLD_H = 0.005, 0.37403


def test_falco4_f_and_h_are_the_old_rcs_geometry_values():
    g = nozzle_geometry(CFG.rcs.nozzles)
    assert abs(g.f_m - OLD_F) <= 0.01 * OLD_F and abs(g.h_m - OLD_H) <= 0.01 * OLD_H   # the old check
    assert g.f_m == pytest.approx(OLD_F, rel=1e-15) and g.h_m == pytest.approx(OLD_H, rel=1e-15)  # in fact exact
    assert g.roll_arms_m == pytest.approx([OLD_F] * 4, rel=1e-15)
    assert g.pitch_yaw_arms_m == pytest.approx([OLD_H] * 4, rel=1e-15)
    # B is eq. (31), and it is the matrix the allocator uses
    np.testing.assert_array_equal(g.B, falco4_B(OLD_F, OLD_H))
    np.testing.assert_array_equal(ThrustAllocator.from_config(CFG).B, g.B)


def test_eq_48_max_roll_torque_and_eq_49_gain():
    g = nozzle_geometry(CFG.rcs.nozzles)
    assert g.max_roll_torque_per_n == pytest.approx(2 * g.f_m, rel=1e-12)        # max τx = 2 f R_max
    assert g.max_roll_torque_nm(0.36) == pytest.approx(2 * OLD_F * 0.36, rel=1e-12)
    assert roll_gain_eq48(CFG) == pytest.approx(0.002063, rel=2e-4)              # eq. (49)


def test_torque_matrix_columns_are_position_cross_direction():
    rng = np.random.default_rng(3)
    nozzles = []
    for k in range(5):
        d = rng.normal(size=3)
        nozzles.append(Nozzle(f"N{k}", tuple(rng.normal(size=3)), tuple(d / np.linalg.norm(d))))
    B = torque_matrix(nozzles)
    for j, nz in enumerate(nozzles):
        r, d = np.array(nz.position_m), np.array(nz.direction)
        # τ = r × F written out, not through np.cross
        np.testing.assert_allclose(B[:, j], [r[1] * d[2] - r[2] * d[1], r[2] * d[0] - r[0] * d[2],
                                             r[0] * d[1] - r[1] * d[0]], rtol=0, atol=1e-15)


def _rolled(nozzles, angle):
    """The same ring turned about the body x axis."""
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return [dataclasses.replace(nz, position_m=tuple(R @ nz.position_m), direction=tuple(R @ nz.direction))
            for nz in nozzles]


def test_arms_follow_the_nozzles_not_a_second_copy():
    # the ring moved aft to h = 0.30 m and its offsets doubled: f and h follow
    moved = [dataclasses.replace(nz, position_m=(0.30, 2 * nz.position_m[1] if abs(nz.position_m[1]) < 0.01
                                                 else nz.position_m[1],
                                                 2 * nz.position_m[2] if abs(nz.position_m[2]) < 0.01
                                                 else nz.position_m[2]))
             for nz in CFG.rcs.nozzles]
    g = nozzle_geometry(moved)
    assert g.f_m == pytest.approx(0.010, rel=1e-12) and g.h_m == pytest.approx(0.30, rel=1e-12)
    np.testing.assert_allclose(g.B, falco4_B(0.010, 0.30), atol=1e-15)
    # turning the whole ring about x changes B but not the arms (figure 3 is round)
    r = nozzle_geometry(_rolled(CFG.rcs.nozzles, math.radians(30)))
    assert r.f_m == pytest.approx(OLD_F, rel=1e-12) and r.h_m == pytest.approx(OLD_H, rel=1e-12)
    assert not np.allclose(r.B, falco4_B(OLD_F, OLD_H))
    assert r.max_roll_torque_per_n == pytest.approx(2 * OLD_F, rel=1e-9)


def test_a_layout_without_one_f_and_h_gets_none_and_the_lp_roll_torque():
    extra = (Nozzle("R5", (-0.3, 0.0, 0.0381), (0.0, 1.0, 0.0)), Nozzle("R6", (-0.3, 0.0, -0.0381), (0.0, -1.0, 0.0)))
    six = CFG.rcs.nozzles + extra
    g = nozzle_geometry(six)
    assert g.f_m is None and g.h_m is None
    assert g.roll_arms_m[4:] == pytest.approx([0.0381, 0.0381]) and g.pitch_yaw_arms_m[4:] == pytest.approx([0.3, 0.3])
    # eq. (48)'s max τx: the pure roll torque LP, here by HiGHS
    best = []
    for sense in (1.0, -1.0):
        res = linprog(np.r_[np.zeros(6), -1.0], A_eq=np.c_[g.B, [-sense, 0.0, 0.0]], b_eq=np.zeros(3),
                      bounds=[(0, 1)] * 6 + [(0, None)], method="highs")
        best.append(-res.fun)
    assert g.max_roll_torque_per_n == pytest.approx(min(best), rel=1e-9)
    # R5 and R6 both roll the vehicle the negative way: that sense gains, the other keeps
    # the ring's 2f, and eq. (48) gets the weaker one
    assert best[1] > 2 * OLD_F + 0.05 and best[0] == pytest.approx(2 * OLD_F, rel=1e-9)
    six_cfg = dataclasses.replace(CFG, rcs=dataclasses.replace(CFG.rcs, nozzles=six))
    rep = design_report(six_cfg)
    assert rep["roll_arm_f_m"] is None and rep["max_roll_torque_nm"] == pytest.approx(min(best) * 0.36, rel=1e-9)
    assert rep["roll_gain"] == pytest.approx(min(best) * 0.36 / math.radians(100), rel=1e-9)


def test_pure_and_refuses_nonsense():
    before = [dataclasses.astuple(nz) for nz in CFG.rcs.nozzles]
    a, b = nozzle_geometry(CFG.rcs.nozzles), nozzle_geometry(CFG.rcs.nozzles)
    np.testing.assert_array_equal(a.B, b.B)
    assert (a.f_m, a.h_m, a.max_roll_torque_per_n) == (b.f_m, b.h_m, b.max_roll_torque_per_n)
    assert [dataclasses.astuple(nz) for nz in CFG.rcs.nozzles] == before
    with pytest.raises(ValueError, match="no nozzles"):
        nozzle_geometry([])
    with pytest.raises(ValueError, match="nozzle 1"):
        torque_matrix([CFG.rcs.nozzles[0], Nozzle("bad", (0.3, math.nan, 0.0), (0.0, 1.0, 0.0))])
