"""`falco fly --sim`: the whole mission in the SIL, its log, and fault injection.

The mission is the service's own code (flight/mission.py); the SIL gives it the
simulated clock, the IMU through its real driver on the fake I2C bus and the
valves through the MSP430 (the emulator when present, else its in-process model).
"""
from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from falco_fsw import config
from falco_fsw.cli import main
from falco_fsw.commands import log as logcmd
from falco_fsw.drivers import protocol as P
from falco_fsw.flight import flightlog
from falco_fsw.flight.service import Notifier
from falco_fsw.app.runlog import run_from_log
from falco_fsw.app.sil import SilFaults, build_sil
from falco_fsw.flight.state_machine import Mode

ROOT = Path(__file__).resolve().parents[2]
CFG = config.load()
DT = CFG.dt_s
ON, OFF = CFG.rcs.window.on_after_liftoff_s, CFG.rcs.window.off_after_liftoff_s
CHAIN = ["SAFE", "PAD", "BOOST", "COAST", "RCS", "DESCENT", "LANDED"]


def _transitions(events):
    return [e for e in events if e.get("kind") == "transition"]


def _chain(events):
    tr = _transitions(events)
    return [tr[0]["from_mode"]] + [e["to_mode"] for e in tr]


@pytest.fixture(scope="module")
def nominal(tmp_path_factory):
    d = tmp_path_factory.mktemp("nominal")
    assert main(["fly", "--sim", "--seed", "1", "--log-dir", str(d)]) == 0
    import gc
    assert gc.isenabled() and gc.get_freeze_count() == 0     # the loop's gc guard undone at the end
    logs = sorted(d.glob("*.flog"))
    assert len(logs) == 1                      # one file per flight
    return flightlog.read(logs[0])


def test_sil_flight_goes_through_every_mode(nominal):
    assert _chain(nominal.events) == CHAIN
    assert nominal.recovery.closed and nominal.recovery.dropped == []
    tr = {e["to_mode"]: e for e in _transitions(nominal.events)}
    lift = tr["BOOST"]["liftoff_s"]
    assert tr["RCS"]["t_s"] - lift == pytest.approx(ON, abs=DT + 1e-9) and tr["RCS"]["t_s"] - lift >= ON
    off = tr["DESCENT"]
    # the window closes at the parachute, or earlier on one of the configured limits
    if "window end" not in off["cause"]:
        assert "tilt" in off["cause"] and off["t_s"] - lift < OFF
        cyc = nominal.table("cycle")
        i = int(np.searchsorted(cyc["t_s"], off["t_s"]))
        assert math.degrees(cyc["tilt_rad"][i]) > CFG.flight.tilt_limit_deg
        assert nominal.table("truth")["deviation_deg"][i] > CFG.flight.tilt_limit_deg - 2.0
    else:
        assert off["t_s"] - lift == pytest.approx(OFF, abs=DT + 1e-9)
    # valves open only inside the window, and only while the MSP430 reports armed
    cyc = nominal.table("cycle")
    duties = np.column_stack([cyc[f"duty_cmd{i}_counts"] for i in range(1, 5)])
    # (the cycle that decides the end still commanded; the valves are shut in that same cycle)
    live = (cyc["t_s"] >= tr["RCS"]["t_s"]) & (cyc["t_s"] <= off["t_s"])
    assert duties[live].any() and not duties[~live].any()
    assert (cyc["hw_armed"][live & (cyc["t_s"] < off["t_s"])] == 1).all()
    assert cyc["hw_armed"][cyc["t_s"] >= off["t_s"]].max() == 0      # disarmed at the window's end
    applied = np.column_stack([cyc[f"duty_applied{i}_counts"] for i in range(1, 5)])
    assert np.nanmax(applied[cyc["t_s"] > off["t_s"] + 0.1]) == 0      # telemetry: really shut
    # the MSP430's echo of the applied duties follows the commands (one cycle behind); the
    # fourth valve is the firmware's software-PWM channel, which cannot make pulses under 32
    # counts nor gaps under 39 (falco_fw_config.h FALCO_FW_SOFT_*): the log shows what the pin did
    both = live & (cyc["t_s"] > tr["RCS"]["t_s"] + 0.1) & (cyc["t_s"] < off["t_s"])
    expect = duties[both][:-1].copy()
    soft = expect[:, 3]
    soft[(soft > 0) & (soft < 32)] = 32
    soft[soft > 984] = 1023
    np.testing.assert_array_equal(applied[both][1:], expect)
    # columns land where their names say: the estimate against the simulated truth
    truth = nominal.table("truth")
    flying = (cyc["t_s"] > lift) & (cyc["t_s"] < off["t_s"])
    assert np.max(np.abs(np.degrees(cyc["est_pitch_rad"][flying]) - truth["pitch_deg"][flying])) < 1.0
    assert np.max(np.abs(np.degrees(cyc["tilt_rad"][flying]) - truth["deviation_deg"][flying])) < 1.0


def _emulator_cfg():
    import dataclasses
    return dataclasses.replace(CFG, link=dataclasses.replace(CFG.link, sim_valves="emulator"))


def test_falco_sim_and_fly_sim_fly_the_same_mission_to_the_same_figures(nominal, tmp_path):
    """Same seed, same MSP430 path (the emulator): `falco sim`'s flight and `falco fly
    --sim`'s are one flight of one mission code — their logs agree row for row, to the
    bit, for as long as `falco sim` flies — and so do the headline figures."""
    from falco_fsw.app.scenarios import fly
    ref = fly(_emulator_cfg(), "paper-flight", seed=1, rcs=True, log_dir=str(tmp_path), log_name="s.flog").summary
    sim_log = flightlog.read(tmp_path / "s.flog")
    for stream in ("cycle", "truth"):
        a, b = sim_log.streams[stream], nominal.streams[stream]
        n = len(a) - 1                    # the last row of a stopped run is its stop
        assert n > 400 and np.array_equal(a[:n], b[:n], equal_nan=True), stream
    got, mine = logcmd.figures(nominal), logcmd.figures(sim_log)
    for key in ("apogee_m", "apogee_time_s", "deviation_at_apogee_deg", "rcs_on_time_s", "max_speed_mps"):
        assert got[key] == mine[key], key
    # the world's own figures (1 ms steps) against the log's (50 Hz rows)
    assert got["apogee_m"] == pytest.approx(ref["apogee_m"], rel=1e-3)
    assert got["deviation_at_apogee_deg"] == pytest.approx(ref["deviation_at_apogee_deg"], abs=0.5)
    assert got["max_speed_mps"] == pytest.approx(ref["max_speed_mps"], abs=0.05)
    assert got["apogee_time_s"] == pytest.approx(ref["apogee_time_s"], abs=DT)
    assert got["rcs_on_time_s"] == pytest.approx(ref["rcs_on_time_s"], abs=1e-9)
    tr = {e["to_mode"]: e for e in _transitions(nominal.events)}
    assert tr["RCS"]["t_s"] - tr["BOOST"]["liftoff_s"] == pytest.approx(ref["rcs_on_after_liftoff_s"], abs=1e-9)
    assert ref["modes"] == _chain(nominal.events)[1:6]          # SAFE -> ... -> DESCENT, as flown
    assert got["loop_overruns"] == 0


def test_the_in_process_msp430_flies_the_emulators_flight_within_its_wire_time():
    """link.sim_valves: in-process (falco sim's default, the Monte Carlo's path) against the
    firmware's C core on a pty: the same mission, the same events to the cycle, figures
    within what 1-2 ms of wire time moves."""
    from falco_fsw.app.scenarios import fly
    fast = fly(CFG, "paper-flight", seed=1, rcs=True).summary
    real = fly(_emulator_cfg(), "paper-flight", seed=1, rcs=True).summary
    assert fast["modes"] == real["modes"]
    assert fast["rcs_on_time_s"] == pytest.approx(real["rcs_on_time_s"], abs=1e-9)
    assert fast["rcs_off_time_s"] == pytest.approx(real["rcs_off_time_s"], abs=DT + 1e-9)
    assert fast["apogee_m"] == pytest.approx(real["apogee_m"], rel=1e-3)
    assert fast["deviation_at_apogee_deg"] == pytest.approx(real["deviation_at_apogee_deg"], abs=0.5)
    assert fast["gas_used_g"] == pytest.approx(real["gas_used_g"], rel=0.05)


def _calm_cfg():
    text = (ROOT / "config" / "falco4.yaml").read_text()
    import yaml
    data = yaml.safe_load(text)
    data["environment"]["wind"].update(speed_mps=0.0, gust_std_mps=0.0)
    data["environment"]["launch"]["rail_tilt_deg"] = 0.0
    return config.load_text(yaml.safe_dump(data))


def test_calm_day_flies_the_whole_configured_window(tmp_path):
    sil = _fly_with(tmp_path, SilFaults(), until_after_liftoff=OFF + 0.5, cfg=_calm_cfg())
    m = sil.mission
    assert m.machine.mode is Mode.DESCENT
    d = flightlog.read(m.logs[0])
    tr = {e["to_mode"]: e for e in _transitions(d.events)}
    lift = tr["BOOST"]["liftoff_s"]
    assert "window end" in tr["DESCENT"]["cause"]
    assert tr["RCS"]["t_s"] - lift == pytest.approx(ON, abs=DT + 1e-9)
    assert tr["DESCENT"]["t_s"] - lift == pytest.approx(OFF, abs=DT + 1e-9)
    # liftoff seen within the configured samples of the world's ignition
    assert 0.0 <= lift - sil.hold.ignition_t <= (CFG.flight.liftoff_samples + 1) * DT


def _fly_with(tmp_path, faults, until_after_liftoff=7.0, cfg=CFG, **kw):
    sil = build_sil(cfg, log_dir=str(tmp_path), faults=faults, say=lambda s: None, pad_s=0.5, **kw)
    m = sil.mission
    # up to liftoff, then a few seconds of flight
    end = m.clock.now() + 60.0
    while m.clock.now() < end:
        m.executive.run(max_cycles=25)
        lift = m.machine.state.liftoff_s
        if math.isfinite(lift) and m.clock.now() > lift + until_after_liftoff:
            break
    m.shutdown("test over")
    return sil


def _fault_checks(sil, fault_t, cause_words, max_shut_s=0.100):
    """SAFE with the reason; every valve shut within max_shut_s of the fault; the log whole."""
    m = sil.mission
    safe = [e for e in _transitions(m.events) if e["to_mode"] == "SAFE"]
    assert safe and cause_words in safe[0]["cause"] and safe[0]["from_mode"] == "RCS"
    shut = sil.probe.shut_time_after(fault_t)
    assert shut is not None and shut - fault_t <= max_shut_s + 1e-9, (shut, fault_t)
    assert sil.probe.open_after(shut) == []               # and nothing opens again
    assert not sil.emulator.armed or sil.emulator.cut            # disarmed (unless it cannot hear us)
    d = flightlog.read(m.logs[0])
    assert d.recovery.dropped == [] and d.recovery.closed
    assert "SAFE" in [e["to_mode"] for e in _transitions(d.events)]
    return d


def _fault_time(sil, name):
    m = sil.mission
    t = sil.faults.times[name]
    assert t - m.machine.state.liftoff_s == pytest.approx(getattr(sil.faults, name), abs=DT + 1e-9)
    return t


# The MSP430 counts its failsafe from the last valve frame it received: a frame the loop
# wrote just before the fault is on the wire for 16 bytes at 115200 8N1 (1.4 ms), and the
# firmware ticks at 1 ms.
FRAME_S = (P.OVERHEAD + P.PAYLOAD_LEN[P.T_VALVE]) * 10 / CFG.link.baud


def _failsafe_fired(sil, t_fault):
    """The MSP430 itself shut the valves, its failsafe time after the last command it got."""
    fired = [t for t in sil.probe.failsafe_times if t > t_fault]
    assert fired and fired[0] - t_fault <= CFG.link.failsafe_s + FRAME_S + 1e-3 + 1e-9, fired
    return fired[0]


def test_imu_loss_mid_rcs_shuts_the_valves_and_goes_safe(tmp_path):
    sil = _fly_with(tmp_path, SilFaults(imu_loss_at=5.0))
    m = sil.mission
    assert "imu" in sil.faults.log
    t_fault = _fault_time(sil, "imu_loss_at")
    opened = [t for t, d in sil.probe.changes if any(d) and t < t_fault]
    assert opened                                   # the valves were working before
    # shut at the first failed read (one cycle), not when the IMU is declared degraded
    _fault_checks(sil, t_fault, "IMU degraded", max_shut_s=DT + FRAME_S + 1e-3)


def test_link_loss_mid_rcs_the_msp430_failsafe_shuts_the_valves(tmp_path):
    sil = _fly_with(tmp_path, SilFaults(link_loss_at=5.0))
    m = sil.mission
    t_fault = _fault_time(sil, "link_loss_at")
    _failsafe_fired(sil, t_fault)                     # shut by the MSP430 itself: nothing got through
    _fault_checks(sil, t_fault, "valve link down")


def test_frozen_loop_the_msp430_failsafe_shuts_the_valves_and_the_watchdog_stops(tmp_path):
    sock_path = str(tmp_path / "notify")
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind(sock_path)
    s.setblocking(False)
    pings = []
    notifier = Notifier({"NOTIFY_SOCKET": sock_path, "WATCHDOG_USEC": "1000000"})
    inner = notifier.watchdog

    def watchdog(now):
        sent = inner(now)
        while True:                      # what systemd would read
            try:
                msg = s.recv(64)
            except BlockingIOError:
                break
            if msg == b"WATCHDOG=1":
                pings.append(now)
        return sent
    notifier.watchdog = watchdog
    try:
        sil = _fly_with(tmp_path, SilFaults(freeze_at=5.0, freeze_s=1.5), notifier=notifier)
        m = sil.mission
    finally:
        s.close()
    t_fault = _fault_time(sil, "freeze_at")
    fired = _failsafe_fired(sil, t_fault)
    d = _fault_checks(sil, t_fault, "overruns", max_shut_s=fired - t_fault)
    over = [e for e in d.events if e["kind"] == "overrun"]
    assert len(over) == 1 and over[0]["missed_deadlines"] >= int(1.5 / DT) - 1     # the stall, logged
    # no WATCHDOG=1 while frozen: a gap longer than WatchdogSec, so systemd restarts us
    gaps = np.diff(pings)
    assert gaps.max() >= 1.5 and gaps.max() > notifier.watchdog_interval_s
    assert np.median(gaps) == pytest.approx(0.5, abs=DT + 1e-9)


def _spawn_fly(log_dir, *extra):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "falco_fsw.cli", "fly", "--sim", "--log-dir", str(log_dir),
                             *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)


def _wait_line(proc, words):
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if words in line:
            return lines
    raise AssertionError("child ended before " + words + ":\n" + "".join(lines))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_sigint_mid_flight_shut_flush_exit_0(tmp_path, sig):
    proc = _spawn_fly(tmp_path)
    try:
        _wait_line(proc, "PAD -> BOOST")          # in flight, valves armed
        proc.send_signal(sig)
        rest = proc.communicate(timeout=60)[0]
    finally:
        proc.kill()
    assert proc.returncode == 0, rest
    d = flightlog.read(next(tmp_path.glob("*.flog")))
    assert d.recovery.closed and d.recovery.dropped == []
    assert d.end["reason"] == f"shutdown: signal {signal.Signals(sig).name}"
    kinds = [(e["kind"], e.get("cause", "")) for e in d.events]
    assert ("arming", f"disarmed: shutdown: signal {signal.Signals(sig).name}") in kinds


def _short_warning_firmware(tmp_path) -> Path:
    """The firmware's host core built with a 0.3 s buzzer warning (FALCO_FW_ARM_WARNING_MS is
    a build-time constant): the same code, so that a real-time test reaches the RCS window
    in seconds."""
    from falco_fsw.sim.msp430 import FW_DIR
    lib = tmp_path / "libfalco_fw_fastwarn.so"
    subprocess.run(["cc", "-O2", "-std=c11", "-fPIC", "-shared", "-Iinclude",
                    "-DFALCO_FW_ARM_WARNING_MS=300u", f"-DFALCO_FW_ARM_KEY={CFG.link.arm_key:#x}ul",
                    "-o", str(lib), "src/falco_fw.c", "src/falco_proto.c", "host/hal_host.c"],
                   cwd=FW_DIR, check=True, capture_output=True)
    return lib


def test_sigkill_mid_rcs_the_msp430_failsafe_shuts_and_the_log_is_recovered(tmp_path):
    """The flight software in its own process, the MSP430 (emulated C core, on the wall
    clock) in this one: kill -9 the flight mid-RCS; the MSP430 shuts the valves by itself."""
    from falco_fsw.sim.msp430 import Msp430Emulator
    emu = Msp430Emulator(baud=CFG.link.baud, lib_path=_short_warning_firmware(tmp_path))
    seen = []

    def sink(d):
        seen.append((emu.t_s, tuple(int(v) for v in d), bool(emu.flags & 0x04)))
    emu.sink = sink
    emu.start_realtime()
    base = time.monotonic() - emu.t_s           # the emulator's clock is the wall clock from here
    # The flight runs on the wall clock against an emulator thread of this process: on a
    # loaded host the MSP430's answers can come later than flight.link_timeout_s before
    # arming, and the mission then refuses the arming, as it must ("valve link down"). A
    # real operator would press arm again; here the flight is started again (at most 3 times).
    for attempt in range(3):
        proc = _spawn_fly(tmp_path, "--pace", "arm", "--valve-port", emu.port_name)
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if "COAST -> RCS" in line or "arm REFUSED" in line:
                break
        if lines and "COAST -> RCS" in lines[-1]:
            break
        proc.kill()
        proc.wait(timeout=30)
        for f in tmp_path.glob("*.flog"):
            f.unlink()
    else:
        raise AssertionError("no flight reached RCS in 3 attempts:\n" + "".join(lines))
    try:
        time.sleep(0.5)                                # mid-window
        assert any(any(d) for _, d, _ in seen)         # the MSP430 drives valves for the flight
        t_kill = time.monotonic() - base         # (not emu.t_s: its thread may lag on a busy host)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        time.sleep(0.3)
    finally:
        proc.kill()
        emu.close()
    # the valves: shut by the MSP430's own failsafe, 100 ms after the last command it got
    # (10 ms allowed for the emulator's start-time estimate and its 1 ms tick)
    shut = [(t, fs) for t, d, fs in seen if t >= t_kill - 0.02 and not any(d)]
    assert shut and shut[0][1], seen[-5:]
    print(f"valves shut by the MSP430 failsafe {1e3 * (shut[0][0] - t_kill):.1f} ms after the kill")
    assert shut[0][0] - t_kill <= CFG.link.failsafe_s + FRAME_S + 0.010
    assert not any(any(d) for t, d, _ in seen if t > shut[0][0])
    # the log: whole up to its last sync (0.25 s), the RCS transition synced when it happened
    d = flightlog.read(next(tmp_path.glob("*.flog")))
    assert not d.recovery.closed
    assert [x for x in d.recovery.dropped if x[2] != "torn tail"] == []
    assert _chain(d.events)[:5] == CHAIN[:5]
    cyc = d.table("cycle")
    assert np.array_equal(np.diff(cyc["cycle"]), np.ones(len(cyc["cycle"]) - 1))   # no row lost
    rcs_t = [e["t_s"] for e in _transitions(d.events) if e["to_mode"] == "RCS"][0]
    assert cyc["t_s"][-1] >= rcs_t and cyc["mode"][-1] == int(Mode.RCS)


def test_log_plot_draws_the_falco_sim_plots_from_a_flight_log(nominal, tmp_path, capsys):
    assert main(["log", "plot", str(nominal.path), "--out", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == sorted(["deviation.png", "attitude.png", "thrusts.png", "altitude_speed.png", "aero.png",
                            "supply.png"])
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    from falco_fsw.app.runlog import run_from_log
    run = run_from_log(nominal, logcmd.config_of(nominal))
    assert run.scenario == "paper-flight"
    # the plotted series are the truth on the world's time, like `falco sim`'s
    assert run.summary["apogee_time_s"] == pytest.approx(logcmd.figures(nominal)["apogee_time_s"])
    assert run.summary["rcs_on_time_s"] == pytest.approx(logcmd.figures(nominal)["rcs_on_time_s"], abs=DT)


def test_a_falco_sim_flight_is_logged_by_the_mission_and_reads_with_the_same_tools(tmp_path, capsys):
    from falco_fsw.app.scenarios import fly
    run = fly(CFG, "paper-flight", seed=2, rcs=True, log_dir=str(tmp_path), log_name="sim.flog")
    path = str(tmp_path / "sim.flog")
    d = flightlog.read(path)
    assert d.recovery.closed
    got = logcmd.figures(d)
    assert got["apogee_m"] == pytest.approx(run.summary["apogee_m"], rel=1e-3)
    assert got["rcs_on_time_s"] == pytest.approx(run.summary["rcs_on_time_s"], abs=1e-9)
    assert got["deviation_at_apogee_deg"] == pytest.approx(run.summary["deviation_at_apogee_deg"], abs=0.5)
    assert main(["log", "info", path]) == 0
    assert "source=falco sim" in capsys.readouterr().out
    back = run_from_log(d, CFG)                # what `falco log plot` hands sim/plots.py
    flying = back.series["t_s"] >= 0.0
    n = len(run.series["t_s"])
    np.testing.assert_allclose(np.degrees(back.series["deviation"][flying][:n]),
                               np.degrees(run.series["deviation"]), atol=1e-9)
    np.testing.assert_allclose(back.series["thrust_commanded"][flying][:n], run.series["thrust_commanded"],
                               atol=1e-12)


def _cfg_file(tmp_path, **edits):
    import yaml
    data = yaml.safe_load((ROOT / "config" / "falco4.yaml").read_text())
    for dotted, value in edits.items():
        node = data
        *path, last = dotted.split(".")
        for k in path:
            node = node.setdefault(k, {})
        node[last] = value
    p = tmp_path / "cfg.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_fly_on_hardware_without_the_imu_bus_fails_clearly(tmp_path, capsys):
    cfg = _cfg_file(tmp_path, **{"imu.bus": 97, "flight.log.directory": str(tmp_path / "logs"),
                                 "flight.control_socket": str(tmp_path / "control.sock"),
                                 "flight.sched_priority": 0})      # never make the test process FIFO
    assert main(["fly", "--config", str(cfg)]) == 1
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
    err = capsys.readouterr().err
    assert "IMU" in err and "97" in err
    assert not (tmp_path / "logs").exists()          # nothing flown, no log


def test_arm_without_a_running_service_says_so(tmp_path, capsys):
    assert main(["arm", "--socket", str(tmp_path / "none.sock")]) == 1
    assert "no flight service listening" in capsys.readouterr().err


def test_arm_and_disarm_reach_a_running_service_through_its_socket(tmp_path, capsys):
    from falco_fsw.flight.arming import ControlSocket
    cs = ControlSocket(str(tmp_path / "c.sock"))
    try:
        assert main(["arm", "--socket", cs.path]) == 0
        assert [cs.poll(0.0), cs.poll(0.0)] == ["arm", None]
        assert main(["disarm", "--socket", cs.path]) == 0
        assert [cs.poll(0.0), cs.poll(0.0)] == ["disarm", None]
    finally:
        cs.close()


_SERVICE_CHILD = r"""
import sys
sys.path.insert(0, sys.argv[1])
from falco_fsw.app import hardware
real_open_imu = hardware.open_imu
hardware.open_imu = lambda cfg, sim, **kw: real_open_imu(cfg, True)   # the simulated chip at rest on the pad
from falco_fsw.cli import main
sys.exit(main(["fly", "--config", sys.argv[2]]))
"""


def test_the_service_entry_point_on_the_real_clock(tmp_path):
    """`falco fly` as systemd runs it (MonotonicClock, NOTIFY_SOCKET, the control socket),
    against an MSP430 emulator on the wall clock and the simulated chip at rest: READY,
    WATCHDOG=1 pings, arming by `falco arm`, SIGTERM -> shut, flushed, exit 0."""
    from falco_fsw.sim.msp430 import Msp430Emulator
    emu = Msp430Emulator(baud=CFG.link.baud, lib_path=_short_warning_firmware(tmp_path))
    emu.start_realtime()
    sock_path = str(tmp_path / "control.sock")
    cfg = _cfg_file(tmp_path, **{"link.port": emu.port_name, "flight.control_socket": sock_path,
                                 "flight.log.directory": str(tmp_path / "logs"), "flight.sched_priority": 0})
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    notify.bind(str(tmp_path / "notify"))
    # READY is awaited as long as the unit lets systemd wait for it (TimeoutStartSec): what
    # is checked is the unit's own promise, so a loaded CI host does not fail a start that
    # systemd would have accepted, and a start systemd would have killed still fails here
    unit = (ROOT / "systemd" / "falco-fsw.service").read_text()
    start_s = float(next(ln.split("=", 1)[1] for ln in unit.splitlines()
                         if ln.startswith("TimeoutStartSec=")).rstrip("s"))
    notify.settimeout(1.0)
    env = {**os.environ, "NOTIFY_SOCKET": str(tmp_path / "notify"), "WATCHDOG_USEC": "1000000",
           "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-c", _SERVICE_CHILD, str(ROOT), str(cfg)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    msgs = []
    t_ready_by = time.monotonic() + start_s
    try:
        while not any(m.startswith(b"READY=1") for m in msgs):
            assert proc.poll() is None, "the service ended before READY=1"
            assert time.monotonic() < t_ready_by, f"no READY=1 within TimeoutStartSec={start_s:g} s"
            try:
                msgs.append(notify.recv(256))
            except socket.timeout:
                continue
        notify.settimeout(10.0)
        assert main(["arm", "--socket", sock_path]) == 0
        _wait_line(proc, "SAFE -> PAD")
        assert emu.armed
        pings = []
        while len(pings) < 3:
            m = notify.recv(256)
            if m == b"WATCHDOG=1":
                pings.append(time.monotonic())
        proc.send_signal(signal.SIGTERM)
        rest = proc.communicate(timeout=30)[0]
        time.sleep(0.2)
        armed_after = emu.armed
    finally:
        proc.kill()
        emu.close()
        notify.close()
    assert proc.returncode == 0, rest
    assert len(pings) == 3 and all(np.diff(pings) > 0)     # the loop keeps the watchdog fed
    assert not armed_after and not any(emu.duties)       # disarmed and shut on the way out
    d = flightlog.read(next((tmp_path / "logs").glob("*.flog")))
    assert d.recovery.closed and d.end["reason"] == "shutdown: signal SIGTERM"
    assert _chain(d.events) == ["SAFE", "PAD"]
    assert d.events[-2]["kind"] == "arming" and d.events[-2]["cause"] == "disarmed: shutdown: signal SIGTERM"
    late, compute = d.column("cycle", "late_s"), d.column("cycle", "compute_s")
    assert np.all(late >= 0) and np.all(compute > 0)         # the real clock's lateness and cost logged


def test_the_service_stays_up_after_a_flight_and_the_next_arming_opens_a_new_log(tmp_path):
    import yaml
    data = yaml.safe_load((ROOT / "config" / "falco4.yaml").read_text())
    data["flight"].update(landed_min_s=12.0, landed_samples=25)        # a short descent for the test
    cfg = config.load_text(yaml.safe_dump(data))
    sil = build_sil(cfg, log_dir=str(tmp_path), say=lambda s: None)
    m = sil.mission
    m.stop_when_landed = False
    from falco_fsw.flight.arming import ScriptedSwitch
    end = m.clock.now() + 200.0
    while m.clock.now() < end and not (m.machine.mode is Mode.SAFE and m.logs and m.log is None):
        m.executive.run(max_cycles=50)
    assert m.machine.mode is Mode.SAFE and "flight over" in m.machine.state.reason
    first = flightlog.read(m.logs[0])
    assert first.recovery.closed and _chain(first.events) == CHAIN
    m.sources.append(ScriptedSwitch([(m.clock.now() + 0.1, "arm")]))
    m.executive.run(max_cycles=20)
    m.shutdown("test over")
    assert [Path(p).name for p in m.logs] == ["flight-0001.flog", "flight-0002.flog"]
    second = flightlog.read(m.logs[1])
    assert second.events[0]["kind"] == "arming" and second.events[0]["accepted"]


@pytest.mark.parametrize("fault, words", [
    ("disk", "flight log: log disk nearly full"),
    ("imu", "IMU unhealthy"),
    ("link", "valve link down"),
])
def test_the_mission_refuses_to_arm_with_the_reason(tmp_path, fault, words):
    import yaml
    data = yaml.safe_load((ROOT / "config" / "falco4.yaml").read_text())
    if fault == "disk":
        data["flight"]["log"]["min_free_bytes"] = 2 ** 62
    cfg = config.load_text(yaml.safe_dump(data))
    sil = build_sil(cfg, log_dir=str(tmp_path / "logs"), say=lambda s: None)
    m = sil.mission
    if fault == "imu":
        sil.rig.bus.vanish(sil.rig.address)
    elif fault == "link":
        sil.emulator.cut = True
    m.executive.run(max_cycles=int(3.0 / DT))
    m.shutdown("test over")
    refusals = [e for e in m.events if e["kind"] == "arming" and not e["accepted"]]
    assert refusals and words in refusals[0]["cause"]
    assert m.machine.mode is Mode.SAFE and not m.arming.sw_armed
    assert sil.probe.open_after(0.0) == [] and not sil.emulator.armed
    assert m.logs == []                                  # a refused arming flies no log


def test_an_exception_in_the_flight_glue_shuts_the_valves_and_goes_safe(tmp_path):
    sil = build_sil(CFG, log_dir=str(tmp_path), say=lambda s: None, pad_s=0.5)
    m = sil.mission
    end = m.clock.now() + 40.0
    while m.machine.mode is not Mode.RCS and m.clock.now() < end:
        m.executive.run(max_cycles=5)
    assert m.machine.mode is Mode.RCS
    m.executive.run(max_cycles=10)
    assert any(any(d) for _, d in sil.probe.changes)

    def broken():
        raise ZeroDivisionError("a bug")
    m.link.supply_pressure_pa = broken
    t_bug = m.clock.now()
    m.executive.run(max_cycles=10)                     # never raises out of the loop
    m.shutdown("test over")
    assert m.glue_faults >= 1 and "ZeroDivisionError" in m.last_glue_error
    safe = [e for e in m.events if e["kind"] == "transition" and e["to_mode"] == "SAFE"]
    assert safe and "flight software fault" in safe[0]["cause"]
    shut = sil.probe.shut_time_after(t_bug)
    assert shut is not None and shut - t_bug <= DT + FRAME_S + 1e-3 and sil.probe.open_after(shut) == []
    d = flightlog.read(m.logs[0])
    assert any(e.get("to_mode") == "SAFE" and "flight software fault" in e["cause"] for e in d.events)


def test_arming_is_withdrawn_when_health_is_lost_during_the_buzzer_warning(tmp_path):
    sil = build_sil(CFG, log_dir=str(tmp_path), say=lambda s: None)
    m = sil.mission
    while not m.arming.sw_armed:
        m.executive.run(max_cycles=5)
    m.executive.run(max_cycles=25)                       # half a second into the 7 s warning
    sil.rig.bus.vanish(sil.rig.address)
    m.executive.run(max_cycles=int(9.0 / DT))            # past the warning
    m.shutdown("test over")
    assert not m.arming.sw_armed and m.machine.mode is Mode.SAFE
    withdrawn = [e for e in m.events if e["kind"] == "arming" and "no longer healthy" in e["cause"]]
    assert withdrawn and "IMU unhealthy" in withdrawn[0]["cause"]
    assert not sil.emulator.armed and sil.probe.open_after(0.0) == []


def test_an_msp430_reset_mid_rcs_is_seen_and_the_mission_goes_safe(tmp_path):
    """The MSP430's watchdog resets it mid-window: it boots disarmed with its valves shut,
    and the flight software, seeing it no longer armed, goes SAFE and stays there."""
    sil = build_sil(CFG, log_dir=str(tmp_path), say=lambda s: None, pad_s=0.5)
    m = sil.mission
    end = m.clock.now() + 40.0
    while m.machine.mode is not Mode.RCS and m.clock.now() < end:
        m.executive.run(max_cycles=5)
    m.executive.run(max_cycles=25)
    assert any(any(d) for _, d in sil.probe.changes)
    t_reset = m.clock.now()
    sil.emulator.lib.falco_fw_init()                      # what the hardware watchdog's reset does
    sil.emulator.lib.falco_fw_note_watchdog_reset()
    m.executive.run(max_cycles=50)
    m.shutdown("test over")
    safe = [e for e in m.events if e["kind"] == "transition" and e["to_mode"] == "SAFE"]
    assert safe and "MSP430 no longer armed" in safe[0]["cause"]
    assert safe[0]["t_s"] - t_reset <= 3 * DT                 # seen from its next STATUS
    shut = sil.probe.shut_time_after(t_reset)
    assert shut is not None and shut - t_reset <= DT + FRAME_S + 1e-3
    assert sil.probe.open_after(shut) == [] and not sil.emulator.armed


def test_a_missing_umbilical_line_stops_a_service_that_needs_it(tmp_path):
    from falco_fsw.sim.msp430 import Msp430Emulator
    emu = Msp430Emulator(baud=CFG.link.baud)
    try:
        cfg = _cfg_file(tmp_path, **{"link.port": emu.port_name, "flight.sched_priority": 0,
                                     "flight.control_socket": str(tmp_path / "c.sock"),
                                     "flight.log.directory": str(tmp_path / "logs"),
                                     "flight.liftoff_source": "umbilical",
                                     "flight.umbilical.gpio_chip": str(tmp_path / "gpiochip3")})
        out = subprocess.run([sys.executable, "-c", _SERVICE_CHILD, str(ROOT), str(cfg)], capture_output=True,
                             text=True, timeout=60)
    finally:
        emu.close()
    assert out.returncode == 1
    assert "umbilical" in out.stderr and "gpiochip3" in out.stderr


# ---------------------------------------------------------------- the log disk filling up

def _fly_on_a_small_disk(tmp_path, size: str):
    """`falco fly --sim` with its log on a tmpfs of ``size`` (a mount namespace of its own,
    so nothing is mounted outside the test), then `falco log info` on what it left."""
    import shlex
    cfg = _cfg_file(tmp_path, **{"flight.log.min_free_bytes": 0})
    d = tmp_path / "disk"
    d.mkdir()
    py = shlex.quote(sys.executable)
    script = (f"mount -t tmpfs -o size={size} tmpfs {d} || exit 97\n"
              f"{py} -m falco_fsw.cli fly --sim --config {cfg} --log-dir {d}; echo FLY_RC=$?\n"
              f"for f in {d}/*.flog; do [ -e \"$f\" ] && {py} -m falco_fsw.cli log info \"$f\"; done\n"
              f"echo FILES: $(ls -A {d})\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    out = subprocess.run(["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True, env=env,
                         timeout=300)
    assert out.returncode == 0 and "FLY_RC=" in out.stdout, out.stderr[-2000:]
    return out


def test_a_log_disk_that_fills_in_flight_is_said_counted_and_closed(tmp_path):
    """100 KiB: the header and the closing reserve fit, the flight's rows do not. It was
    exit 0, 'glue faults 0', no closing record and a reader calling it a crash."""
    out = _fly_on_a_small_disk(tmp_path, "100k")
    assert "FLY_RC=1" in out.stdout                                 # the flight lost its record: not a success
    assert "records are being lost" in out.stderr and "No space left on device" in out.stderr
    assert "-> LANDED" in out.stdout                                 # the flight itself went on
    info = out.stdout.split("FLY_RC=1", 1)[1]
    assert "LOG INCOMPLETE" in info and "records lost" in info and "NO CLOSING RECORD" not in info
    lost = int(info.split("LOG INCOMPLETE", 1)[1].split("records lost")[0].split(";")[-1])
    assert lost > 1000
    assert ".reserve" not in out.stdout.split("FILES:", 1)[1]        # the reserve gave its room back


def test_a_log_disk_too_small_for_the_header_refuses_the_arming(tmp_path):
    """4 KiB: the header's short write went unchecked, the flight armed and flew, and the
    whole log was unreadable."""
    out = _fly_on_a_small_disk(tmp_path, "4k")
    assert "FLY_RC=1" in out.stdout
    assert "arm REFUSED: flight log" in out.stdout and "header" in out.stdout
    assert "SAFE -> PAD" not in out.stdout                           # never armed, nothing flown
    assert out.stdout.split("FILES:", 1)[1].strip() == ""            # no torn log, no reserve left
