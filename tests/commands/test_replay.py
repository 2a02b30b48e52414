"""`falco replay` of the 2015 imu_log.txt: runs to the end, no NaN, no spike at roll wraps."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from falco_fsw import cli, config
from falco_fsw.commands import replay

DATA = Path(__file__).resolve().parents[1] / "data" / "flyarocket-2015" / "imu_log.txt"   # copy, see its README


@pytest.fixture(scope="module")
def result():
    log = replay.load_flyarocket(DATA)
    res = replay.run_replay(config.load(), log)
    return log, res, replay.report(res)


def test_loader_reads_the_readme_facts(result):
    log, _res, _rep = result
    assert len(log.t_s) == 7373
    assert log.t_s[-1] == pytest.approx(148.7, abs=0.1)
    d = 180 / math.pi
    assert log.q_rec[:, 0].min() * d == pytest.approx(-372, abs=1)
    assert log.q_rec[:, 0].max() * d == pytest.approx(119, abs=1)
    assert np.mean(log.accel_rec[:200, 0]) == pytest.approx(-9.6, abs=0.2)


def test_runs_to_the_end_without_nan_or_fault(result):
    log, res, rep = result
    assert len(res.t_s) == len(log.t_s)
    assert np.all(np.isfinite(res.q_est)) and np.all(np.isfinite(res.thrust))
    assert rep["cycle_faults"] == 0 and not rep["nan_in_outputs"]
    assert np.all(res.thrust >= 0) and res.thrust.max() <= config.load().rcs.max_thrust_n + 1e-9


def test_no_allocation_spike_at_the_roll_wraps(result):
    log, res, rep = result
    wraps = replay.roll_wrap_indices(log)
    assert len(wraps) >= 2                         # the file does cross ±180°
    steps = np.abs(np.diff(res.thrust, axis=0)).max(axis=1)
    around = np.concatenate([steps[max(0, k - 3):k + 2] for k in wraps])
    assert around.max() < 0.1                      # N, against R_max = 0.36 N
    assert around.max() <= np.percentile(steps, 90)
    assert rep["max_thrust_step_at_roll_wraps_n"] == pytest.approx(around.max(), abs=0.02)
    # and the estimate follows the record through the wraps, roll taken on the circle
    err = replay.wrap(res.q_est[:, 0] - log.q_rec[:, 0])
    assert np.abs(err[np.concatenate([np.arange(k - 2, k + 3) for k in wraps])]).max() < math.radians(3)


def test_estimate_tracks_the_record(result):
    _log, _res, rep = result
    assert all(v < 1.0 for v in rep["estimate_minus_record_rms_deg"].values())


def test_cli_writes_report_and_plots(tmp_path, capsys):
    out = tmp_path / "r"
    assert cli.main(["replay", str(DATA), "--format", "flyarocket", "--out", str(out)]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["records"] == 7373
    assert not (out / "supply.png").exists()               # no gas supply in a recording
    for name in ("attitude.png", "thrusts.png", "deviation.png", "estimate_vs_record.png", "replay.npz"):
        assert (out / name).stat().st_size > 1000
    rows = (out / "telemetry.csv").read_text().splitlines()
    assert len(rows) == 7374 and rows[0].startswith("t_s,roll_deg,pitch_deg,yaw_deg")
    last = rows[-1].split(",")
    assert abs(float(last[1])) <= 180.0                    # roll on the circle
    assert "roll wraps" in capsys.readouterr().out


@pytest.mark.parametrize("content,match", [
    ("1 2 3\n", "3 columns, expected 20"),
    ("x" + " 0" * 19 + "\n" + "2" + " 0" * 19 + "\n", "not a number"),
    ("1" + " nan" * 19 + "\n" + "2" + " 0" * 19 + "\n", "NaN"),
    ("2" + " 0" * 19 + "\n" + "1" + " 0" * 19 + "\n", "time stamp"),
])
def test_bad_files_fail_with_the_line(tmp_path, capsys, content, match):
    f = tmp_path / "bad.txt"
    f.write_text(content)
    assert cli.main(["replay", str(f), "--out", str(tmp_path / "o")]) == 2      # bad input
    err = capsys.readouterr().err
    assert match in err and "bad.txt" in err


def test_short_record_intervals_do_not_spike_the_demand(result):
    _log, _res, rep = result
    # the 2015 log has a few sub-millisecond intervals; the derivative of eq. (45) is
    # taken over at least half a period there (gnc/control.py), so no spike follows them
    assert rep["records_after_short_dt"] >= 1
    assert rep["max_tau_demand_after_short_dt_nm"] <= rep["max_tau_demand_elsewhere_nm"]
    assert rep["record_dt_s"]["min"] < 0.002 and rep["record_dt_s"]["median"] == pytest.approx(0.02, abs=0.001)
