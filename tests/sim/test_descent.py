"""The world flown on alone to touchdown at a coarser step (World.descend)."""
import dataclasses
import math

import numpy as np
import pytest

from falco_fsw.sim.vehicle import GustModel
from falco_fsw.sim.world import World


def _under_canopy(cfg, gusts: float) -> World:
    env = cfg.environment
    cfg = dataclasses.replace(cfg, environment=dataclasses.replace(
        env, wind=dataclasses.replace(env.wind, gust_std_mps=gusts)))
    w = World(cfg, 4)
    v = w.vehicle
    # 30 s after ignition (the motor long burnt out), 60 m up, falling, the parachute open
    v.t, v.steps = 30.0, 30000
    v.on_rail = False
    v.liftoff_t = 0.0
    v.s[0], v.s[3] = 60.0, -2.0
    v.chute_t = 20.0
    return w


def test_the_coarse_step_lands_where_the_fine_one_does(cfg):
    fine, coarse = _under_canopy(cfg, 0.0), _under_canopy(cfg, 0.0)
    t_fine = fine.descend(0.001)
    t_coarse = coarse.descend(0.05)
    # ≈ 5.5 m/s under 1.3 m² (mg = ½ρ C_D A V²)
    assert t_fine - 30.0 == pytest.approx(60.0 / 5.5, abs=1.0)
    assert t_coarse == pytest.approx(t_fine, abs=0.06)
    # drifting with the 3.5 m/s wind towards ŷ; the 50 ms step moves the touchdown by centimetres
    assert fine.vehicle.s[1] == pytest.approx(3.5 * (t_fine - 30.0), rel=0.1)
    assert math.hypot(coarse.vehicle.s[1] - fine.vehicle.s[1], coarse.vehicle.s[2] - fine.vehicle.s[2]) < 0.2
    assert coarse.vehicle.s[0] == 0.0 and coarse.vehicle.landed_t == t_coarse
    with pytest.raises(RuntimeError, match="descend"):
        coarse.advance_to(coarse.vehicle.t + 1.0)


def test_gusts_keep_their_statistics_at_the_new_step():
    g = GustModel(0.7, 1.0, 0.001, seed=2)
    g.set_step(0.05)
    x = np.array([g.step()[0] for _ in range(40000)])
    assert x.std() == pytest.approx(0.7, rel=0.05)
    r1 = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert r1 == pytest.approx(math.exp(-0.05 / 1.0), abs=0.01)     # exact discretisation at 50 ms
