"""Service glue (sd_notify, SCHED_FIFO, gc, signals) and the systemd unit (verify, security)."""
from __future__ import annotations

import gc
import os
import re
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from falco_fsw import config
from falco_fsw.flight.service import GcGuard, Notifier, StopSignals

ROOT = Path(__file__).resolve().parents[2]
UNIT = ROOT / "systemd" / "falco-fsw.service"


@pytest.fixture
def notify_socket(tmp_path):
    path = str(tmp_path / "notify")
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind(path)
    s.settimeout(2.0)
    yield path, s
    s.close()


def test_notifier_sends_ready_status_watchdog(notify_socket):
    path, s = notify_socket
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "1000000", "WATCHDOG_PID": str(os.getpid())})
    assert n.enabled and n.watchdog_interval_s == 1.0
    assert n.ready("flying")
    assert s.recv(256) == b"READY=1\nSTATUS=flying"
    assert n.watchdog(10.0)
    assert s.recv(256) == b"WATCHDOG=1"
    assert not n.watchdog(10.4)          # rate-limited to half the interval
    assert n.watchdog(10.5)
    assert s.recv(256) == b"WATCHDOG=1"
    n.status("RCS")
    assert s.recv(256) == b"STATUS=RCS"
    n.stopping()
    assert s.recv(256) == b"STOPPING=1"
    n.close()


def test_notifier_abstract_socket():
    name = f"falco-test-{os.getpid()}"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind("\0" + name)
    s.settimeout(2.0)
    try:
        assert Notifier({"NOTIFY_SOCKET": "@" + name}).ready()
        assert s.recv(64) == b"READY=1"
    finally:
        s.close()


def test_notifier_without_systemd_is_a_no_op_and_a_dead_socket_is_survived(tmp_path):
    n = Notifier({})
    assert not n.enabled and not n.ready() and not n.watchdog(0.0)
    assert n.watchdog_interval_s is None
    dead = Notifier({"NOTIFY_SOCKET": str(tmp_path / "nobody")})
    assert dead.ready() is False and dead.errors == 1


def test_watchdog_for_another_pid_is_ignored(notify_socket):
    path, _ = notify_socket
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "500000", "WATCHDOG_PID": "1"})
    assert n.watchdog_interval_s is None and not n.watchdog(0.0)


_RT_CHILD = """
import os, sys
sys.path.insert(0, sys.argv[1])
from falco_fsw.flight.service import set_realtime
ok, msg = set_realtime(int(sys.argv[2]))
print(ok, os.sched_getscheduler(0) == os.SCHED_FIFO, msg)
"""


@pytest.mark.parametrize("prio", [0, 10])
def test_set_realtime_reports_what_the_kernel_gave(prio):
    out = subprocess.run([sys.executable, "-c", _RT_CHILD, str(ROOT), str(prio)], capture_output=True,
                         text=True, check=True).stdout.split(" ", 2)
    ok, fifo, msg = out[0] == "True", out[1] == "True", out[2]
    assert ok == fifo                       # the message never claims what we do not have
    if prio == 0:
        assert not ok and "not requested" in msg
    else:
        assert ("SCHED_FIFO priority 10" in msg) if ok else ("not permitted" in msg)


def test_gc_guard_keeps_collection_out_of_the_cycle():
    g = GcGuard(threshold=50)
    g.enter()
    try:
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        for _ in range(200):          # cyclic garbage the automatic collector would catch
            a = []
            a.append(a)
        assert gc.get_count()[0] >= 50
        assert g.idle() and g.collections == 1
        assert gc.get_count()[0] < 50 and not g.idle()
    finally:
        g.exit()
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_stop_signals_ask_to_stop():
    seen = []
    st = StopSignals(on_stop=seen.append).install()
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        assert st.stop_requested and st.received == signal.SIGTERM and seen == [signal.SIGTERM]
        os.kill(os.getpid(), signal.SIGINT)        # a second signal does not raise KeyboardInterrupt
        assert st.received == signal.SIGTERM and seen == [signal.SIGTERM, signal.SIGINT]
        os.kill(os.getpid(), signal.SIGHUP)        # an SSH session dropping: a stop, not a death
        assert seen[-1] == signal.SIGHUP
    finally:
        st.restore()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGHUP) is signal.SIG_DFL


# ----------------------------------------------------------------- the unit file

def _unit_items() -> list[tuple[str, str]]:
    out = []
    for line in UNIT.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith(("#", "[")) and "=" in line:
            k, v = line.split("=", 1)
            out.append((k, v))
    return out


def _verify_copy(tmp_path, text: str) -> subprocess.CompletedProcess:
    """systemd-analyze verify needs ExecStart's binary: point a copy at a stub that exists."""
    stub = tmp_path / "bin" / "falco"
    stub.parent.mkdir(exist_ok=True)
    stub.write_text("#!/bin/sh\nexit 0\n")
    stub.chmod(0o755)
    assert "ExecStart=/usr/local/bin/falco " in text
    copy = tmp_path / "falco-fsw.service"
    copy.write_text(text.replace("ExecStart=/usr/local/bin/falco ", f"ExecStart={stub} "))
    return subprocess.run(["systemd-analyze", "verify", str(copy)], capture_output=True, text=True)


def test_unit_passes_systemd_analyze_verify(tmp_path):
    r = _verify_copy(tmp_path, UNIT.read_text())
    assert r.returncode == 0 and r.stdout.strip() == "" and r.stderr.strip() == "", r.stdout + r.stderr


def test_verify_would_catch_a_typo(tmp_path):
    r = _verify_copy(tmp_path, UNIT.read_text().replace("ProtectSystem=strict", "ProtectSytem=strict"))
    assert "ProtectSytem" in r.stdout + r.stderr


def test_unit_security_exposure_at_most_2():
    r = subprocess.run(["systemd-analyze", "security", "--offline=yes", str(UNIT)], capture_output=True,
                       text=True)
    m = re.search(r"Overall exposure level for \S+: (\d+\.\d+)", r.stdout + r.stderr)
    assert m, r.stdout + r.stderr
    assert float(m.group(1)) <= 2.0


def test_unit_has_the_issue_lines():
    items = _unit_items()
    d = {}
    for k, v in items:
        d.setdefault(k, []).append(v)
    assert d["Type"] == ["notify"] and d["Restart"] == ["on-failure"]
    assert "WatchdogSec" in d and d["CPUSchedulingPolicy"] == ["fifo"]
    assert set(d["SupplementaryGroups"][0].split()) >= {"i2c", "dialout"}
    assert d["User"] == ["falco"]
    assert d["ProtectSystem"] == ["strict"] and d["NoNewPrivileges"] == ["yes"]
    assert d["PrivateNetwork"] == ["yes"] and d["RestrictAddressFamilies"] == ["AF_UNIX"]
    assert sorted(v.split()[0] for v in d["DeviceAllow"]) == ["/dev/i2c-1", "/dev/serial0"]
    assert d["DevicePolicy"] == ["closed"]
    # the only writable place is the log's; the config's log directory lies inside it
    assert d["ReadWritePaths"] == ["/var/lib/falco"]
    cfg = config.load()
    assert Path(cfg.flight.log.directory).is_relative_to("/var/lib/falco")
    assert Path(cfg.flight.control_socket).is_relative_to("/run/" + d["RuntimeDirectory"][0])
    # the FIFO priority the unit asks for is the one the config asks for
    assert int(d["CPUSchedulingPriority"][0]) == cfg.flight.sched_priority <= int(d["LimitRTPRIO"][0])


def _without_ipc_lock():
    """In the child, as the unit's user is: no CAP_IPC_LOCK (root's would lift the limit;
    dropped from the bounding set, exec then leaves it out; a user without it cannot drop
    it and need not) and a memlock limit far below the process's size."""
    import ctypes
    import resource
    PR_CAPBSET_DROP, CAP_IPC_LOCK = 24, 14
    ctypes.CDLL(None, use_errno=True).prctl(PR_CAPBSET_DROP, CAP_IPC_LOCK, 0, 0, 0)
    resource.setrlimit(resource.RLIMIT_MEMLOCK, (64 << 10, resource.getrlimit(resource.RLIMIT_MEMLOCK)[1]))


def test_lock_memory_refused_under_a_memlock_limit_names_the_unit_setting():
    code = "from falco_fsw.flight.service import lock_memory; ok, msg = lock_memory(); print(ok, msg)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])},
                       preexec_fn=_without_ipc_lock)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("False") and "LimitMEMLOCK" in r.stdout, r.stdout


def test_the_unit_lets_the_service_lock_its_memory():
    """lock_memory's mlockall needs CAP_IPC_LOCK or a memlock limit above the process's
    size (about 150 MiB); the unit keeps no capability, so it lifts the limit."""
    d = {}
    for k, v in _unit_items():
        d.setdefault(k, []).append(v)
    assert d["CapabilityBoundingSet"] == [""] and d["LimitMEMLOCK"] == ["infinity"]
    # and the other issue-14 lines: a user namespace (the groups still open the devices,
    # docs/service.md), files not world-readable
    assert d["PrivateUsers"] == ["yes"] and d["UMask"] == ["0027"]
