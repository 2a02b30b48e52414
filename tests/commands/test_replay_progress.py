"""`falco replay` takes seconds: a progress line on stderr when stderr is a terminal,
nothing there when it is not (a pipe, a log file); and its plots as a user sees them."""
from __future__ import annotations

import os
import pty
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LOG = ROOT / "tests" / "data" / "flyarocket-2015" / "imu_log.txt"


def _replay(tmp_path: Path, stderr) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "falco_fsw.cli", "replay", str(LOG), "--out", str(tmp_path)],
                          cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=stderr, timeout=300)


def test_progress_on_a_terminal_and_silence_in_a_pipe(tmp_path):
    master, slave = pty.openpty()
    try:
        proc = _replay(tmp_path / "tty", slave)
        os.close(slave)
        seen = b""
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:                    # EIO: the child's side is closed
                break
            if not chunk:
                break
            seen += chunk
    finally:
        os.close(master)
    assert proc.returncode == 0
    text = seen.decode()
    assert "falco replay: imu_log.txt:" in text
    assert "\r" in text and " %" in text
    piped = _replay(tmp_path / "pipe", subprocess.PIPE)
    assert piped.returncode == 0 and piped.stderr == b""
    assert b"replayed" in piped.stdout
    names = {p.name for p in (tmp_path / "pipe").glob("*.png")}
    assert {"attitude.png", "thrusts.png", "estimate_vs_record.png"} <= names
    assert "supply.png" not in names            # a record has no gas supply
