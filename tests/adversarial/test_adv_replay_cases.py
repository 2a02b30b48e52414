"""Issue 14, finding 6, `falco replay` input: a value no IMU records (1e300 rad) is refused
naming the line and the column, instead of a JSON report of inf and a traceback."""
from __future__ import annotations

import pytest

from adv_util import FLYAROCKET, assert_clean, run_cli, run_falco


def _replay_file(tmp_path, col: int, value: str, n=40):
    lines = FLYAROCKET.read_text().splitlines()[:n]
    parts = lines[10].split()
    parts[col] = value
    lines[10] = " ".join(parts)
    p = tmp_path / "imu.txt"
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("col", [2, 3, 8, 9])
def test_replay_of_an_absurd_value_names_the_line(tmp_path, col):
    p = _replay_file(tmp_path, col, "1e300")
    rc, out, err = run_cli(["replay", str(p), "--out", str(tmp_path / "o")], label=f"replay 1e300 col {col}")
    assert_clean(rc, out, err, ok=(), what="replay")
    assert "imu.txt:11:" in err and f"column {col}" in err


def test_replay_reads_a_bounded_amount_of_a_device_or_a_huge_file(tmp_path):
    huge = tmp_path / "huge.txt"
    with open(huge, "wb") as f:          # sparse: 64 MiB on paper, nothing on the disk
        f.truncate(64 << 20)
    for path in ("/dev/zero", str(huge)):
        res = run_falco(["replay", path, "--out", str(tmp_path / "o")], label=f"replay {path}")
        assert_clean(res.returncode, res.stdout, res.stderr, ok=(), what=path)
        assert "MiB" in res.stderr
