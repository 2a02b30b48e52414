"""Issue 14, findings 5 and 6, command arguments: out-of-range numbers are one line and
exit 2, not a 30 s computation, a numpy traceback or a silent exit 1."""
from __future__ import annotations

import pytest

from adv_util import assert_clean, run_cli


def test_design_refuses_an_absurd_coefficient_at_once():
    rc, out, err = run_cli(["design", "--C1", "1e308"], label="design --C1 1e308")
    assert_clean(rc, out, err, ok=(), what="design")
    assert "--C1" in err


def test_bench_imu_with_a_negative_duration_is_a_usage_error():
    rc, out, err = run_cli(["bench", "imu", "--sim", "--seconds", "-1"], label="bench imu --seconds -1")
    assert_clean(rc, out, err, ok=(), what="bench imu")
    assert "--seconds" in err


@pytest.mark.parametrize("argv", [["sim", "--seed", "-1"], ["fly", "--sim", "--seed", "-1"],
                                  ["sim", "--seed", str(2 ** 32)]])
def test_a_seed_outside_numpy_range_is_a_usage_error(tmp_path, argv):
    rc, out, err = run_cli(argv + ["--log-dir" if argv[0] == "fly" else "--out", str(tmp_path / "o")],
                           label=" ".join(argv))
    assert_clean(rc, out, err, ok=(), what=" ".join(argv))
    assert "--seed" in err and "4294967295" in err


def test_design_margins_refuse_a_frequency_response_that_is_not_finite():
    # NaN made every grid interval a crossing: 20000 bisections of 80 steps each
    from adv_util import case
    from falco_fsw.gnc.design import DesignError, frequency_margins
    with pytest.raises(DesignError, match="overflows"), case("margins of a NaN loop", seconds=10):
        frequency_margins(lambda w: (w * 1e305) ** 2 + 0j, 1e-4, 1e5)


def test_design_of_a_vehicle_whose_loop_overflows_is_one_line(tmp_path):
    from adv_util import VEHICLE_TEXT
    p = tmp_path / "v.yaml"
    p.write_text(VEHICLE_TEXT.replace("kd_nms_per_rad: 3.0", "kd_nms_per_rad: 1.0e+307", 1))
    rc, out, err = run_cli(["design", "--config", str(p)], label="design kd 1e307")
    assert_clean(rc, out, err, ok=(), what="design kd 1e307")
    assert "control.pitch_yaw" in err
