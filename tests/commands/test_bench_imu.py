"""`falco bench imu`: streams from the simulated chip; fails clearly without one."""
from __future__ import annotations

import argparse
import io

from falco_fsw import cli
from falco_fsw.commands import bench


def ns(**kw):
    base = dict(config=None, sim=True, seconds=0.35)
    base.update(kw)
    return argparse.Namespace(**base)


def test_streams_at_10_hz_from_the_simulated_bno055(capsys):
    out = io.StringIO()
    assert bench.imu(ns(out=out)) == 0
    lines = out.getvalue().splitlines()
    data = [ln for ln in lines if not ln.startswith("#")]
    assert lines[0].startswith("# BNO055 IMU on I2C bus 1 at 0x28")
    assert len(data) == 4                      # 0.0, 0.1, 0.2, 0.3 s
    assert all(ln.split("m0")[1].split()[0] == "OK" for ln in data)     # EULER≠GRAVITY absent
    thetas = [float(ln.split("θ")[1].split()[0]) for ln in data]
    assert all(abs(th - 2.0) < 0.3 for th in thetas)          # the simulated pad tilt
    g_thetas = [float(ln.split("g: θ")[1].split()[0]) for ln in data]
    assert all(abs(th - 2.0) < 0.6 for th in g_thetas)        # the accelerometer agrees
    assert "cal s3 g3 a3 m0" in data[0]
    assert "4 reads, 4 good, 0 I2C errors" in lines[-1]


def test_through_the_cli_entry_point(capsys):
    assert cli.main(["bench", "imu", "--sim", "--seconds", "0.15"]) == 0
    assert "0x28" in capsys.readouterr().out


def test_wrong_chip_id_exits_non_zero_naming_bus_address_ids(capsys):
    assert bench.imu(ns(sim_chip_id=0x31)) == 1
    err = capsys.readouterr().err
    assert "bus 1" in err and "0x28" in err and "expected 0xa0" in err and "found 0x31" in err


def test_absent_chip_exits_non_zero(capsys):
    assert bench.imu(ns(sim_absent=True)) == 1
    err = capsys.readouterr().err
    assert "no answer" in err and "0x28" in err


def test_a_wrong_euler_sign_shows_on_the_bench(monkeypatch):
    """The bench check of docs/imu.md: chip angles against the accelerometer's tilt."""
    from falco_fsw.drivers import bno055
    monkeypatch.setattr(bno055, "EUL_ROLL_SIGN", -1.0)
    monkeypatch.setattr(bno055, "EUL_PITCH_SIGN", -1.0)
    out = io.StringIO()
    bench.imu(ns(out=out, seconds=0.15))
    data = [ln for ln in out.getvalue().splitlines() if not ln.startswith("#")]
    assert data and all("EULER≠GRAVITY" in ln for ln in data)
