"""The harness of the adversarial suite.

Every case feeds hostile input to the real code path (the `falco` entry point, the
real loader, the real flight-log writer and reader) and checks the one contract all
commands keep towards their users: a clean result, or one line on stderr and exit 2;
never a traceback, never a hang, never unbounded memory. A case that does not finish
in time fails (SIGALRM in-process, a timeout on a subprocess); time is bounded by the
code's own limits, not asserted on.

Each case is counted, with its duration, under the test that ran it, so that the
suite can say how much it tried (conftest.py prints the counts; docs/threat-model.md).
"""
from __future__ import annotations

import contextlib
import io
import os
import re
import resource
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
VEHICLE = ROOT / "config" / "falco4.yaml"
VEHICLE_TEXT = VEHICLE.read_text(encoding="utf-8")
FLYAROCKET = ROOT / "tests" / "data" / "flyarocket-2015" / "imu_log.txt"

# A one-line message this long is still readable; the loader promises less.
MAX_LINE_CHARS = 1200
# Generous against the real cost of a case, tight against a hang or a quadratic scan.
CASE_SECONDS = 20
SUBPROCESS_SECONDS = 60
SUBPROCESS_MEMORY = 1 << 30          # address space of one `falco` run: 1 GiB

# test function -> {"cases": n, "slowest_s": t, "slowest": label}
CASES: dict = defaultdict(lambda: {"cases": 0, "slowest_s": 0.0, "slowest": ""})


def _current_test() -> str:
    name = os.environ.get("PYTEST_CURRENT_TEST", "?").rsplit(" ", 1)[0]     # "... (call)"
    return re.sub(r"\[.*\]$", "", name, flags=re.S)


def count(label: str, seconds: float) -> None:
    entry = CASES[_current_test()]
    entry["cases"] += 1
    if seconds >= entry["slowest_s"]:
        entry["slowest_s"], entry["slowest"] = seconds, label[:120]


class Hang(BaseException):
    """A case ran past its time limit. A BaseException, so that no `except Exception`
    in the code under test can swallow it."""


@contextlib.contextmanager
def hang_guard(seconds: float = CASE_SECONDS):
    def fire(signum, frame):
        raise Hang(f"no result within {seconds} s: a hang or an unbounded scan")
    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@contextlib.contextmanager
def case(label: str, seconds: float = CASE_SECONDS):
    """One case that calls the code directly (the loader, the reader): guarded and counted."""
    t0 = time.perf_counter()
    try:
        with hang_guard(seconds):
            yield
    finally:                    # an expected exception is the case's result: counted too
        count(label, time.perf_counter() - t0)


def run_cli(argv: list[str], label: str = "", seconds: float = CASE_SECONDS) -> tuple[int, str, str]:
    """cli.main in this process: (exit code, stdout, stderr). An exception escaping
    main (a traceback for the user) propagates and fails the test."""
    from falco_fsw import cli
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with hang_guard(seconds), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(argv)
        except SystemExit as exc:          # argparse's own exit on a bad argument
            rc = exc.code if isinstance(exc.code, int) else 2
    count(label or " ".join(argv)[:120], time.perf_counter() - t0)
    return rc, out.getvalue(), err.getvalue()


def _limits():
    resource.setrlimit(resource.RLIMIT_AS, (SUBPROCESS_MEMORY, SUBPROCESS_MEMORY))


def run_falco(argv: list[str], label: str = "", seconds: float = SUBPROCESS_SECONDS,
              cwd=None) -> subprocess.CompletedProcess:
    """The `falco` command of this tree in a child process, its address space capped:
    what a user runs, with a MemoryError or a kill showing as a failure."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    t0 = time.perf_counter()
    try:
        res = subprocess.run([sys.executable, "-m", "falco_fsw.cli", *argv], capture_output=True, text=True,
                             errors="replace", timeout=seconds, env=env, cwd=cwd, preexec_fn=_limits)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"falco {' '.join(argv)[:200]}: no result within {seconds} s") from None
    count(label or " ".join(argv)[:120], time.perf_counter() - t0)
    return res


def assert_clean(rc: int, out: str, err: str, ok=(0,), what: str = "") -> None:
    """A clean result (an exit code in ok), or one bounded line on stderr and exit 2."""
    assert "Traceback" not in err and "Traceback" not in out, f"{what}: traceback\n{err[-3000:]}"
    if rc in ok:
        return
    assert rc == 2, f"{what}: exit {rc}, expected {ok} or 2; stderr {err[-2000:]!r}"
    lines = err.splitlines()
    assert len(lines) == 1, f"{what}: {len(lines)} lines on stderr, expected one: {err[-2000:]!r}"
    assert len(lines[0]) <= MAX_LINE_CHARS, f"{what}: a {len(lines[0])}-character message"


# ------------------------------------------------------------------ flight logs

def log_header(obj) -> bytes:
    """A header exactly as the writer frames it (flightlog.py's layout), around any
    JSON value or raw bytes."""
    import json
    import zlib
    from falco_fsw.flight import flightlog
    blob = obj if isinstance(obj, bytes) else json.dumps(obj, separators=(",", ":")).encode()
    return flightlog.MAGIC + flightlog._U32.pack(len(blob)) + blob + flightlog._CRC.pack(zlib.crc32(blob))


def log_record(rtype: int, payload: bytes) -> bytes:
    """One record with a valid checksum, by the writer's own framing function."""
    from falco_fsw.flight import flightlog
    return flightlog._record(rtype, payload)


def real_log(path, rows: int = 20, close: bool = True, events=()):
    """A small flight log written by the real FlightLogWriter (cycle and truth streams)."""
    import numpy as np
    from falco_fsw import config
    from falco_fsw.flight import flightlog
    fields = flightlog.cycle_fields(4)
    truth = ["t_s", "world_t_s", "altitude_m", "speed_mps", "accel_mps2", "deviation_deg",
             "c1_nm_per_rad", "c2_nms_per_rad", "gas_used_g"]
    w = flightlog.FlightLogWriter(path, {"cycle": fields, "truth": truth}, config=config.load(),
                                  meta={"scenario": "adversarial"})
    row = np.zeros(len(fields))
    for i in range(rows):
        row[0], row[1] = 0.02 * i, i
        w.write(0, row)
        w.write(1, [0.02 * i, 0.02 * i + 1.0, float(i), 1.0, 9.8, 0.5, 1.0, 0.1, 0.0])
    w.event(0.1, "transition", from_mode="PAD", to_mode="BOOST", cause="liftoff", liftoff_s=0.1)
    for e in events:
        w.event(**e)
    if close:
        w.close()
    else:
        w.sync()
        w._stop = True
        w._wake.set()
        w._thread.join()
    return Path(path)
