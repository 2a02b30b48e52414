"""Review findings on the mission's safety paths (issue 5), each pinned by a test.

SIL missions (flight/sil.py) with the real drivers and the MSP430 emulator: what the
valves and the MSP430's arm state really did is read from the emulator.
"""
from __future__ import annotations

from pathlib import Path

import yaml

from falco_fsw import config
from falco_fsw.flight.arming import ScriptedSwitch
from falco_fsw.app.sil import build_sil
from falco_fsw.flight.state_machine import Mode

ROOT = Path(__file__).resolve().parents[2]
CFG = config.load()
DT = CFG.dt_s


def _short_descent_cfg():
    data = yaml.safe_load((ROOT / "config" / "falco4.yaml").read_text())
    data["flight"].update(landed_min_s=12.0, landed_samples=25)
    return config.load_text(yaml.safe_dump(data))


def _run_until(m, mode, limit_s=60.0):
    end = m.clock.now() + limit_s
    while m.machine.mode is not mode and m.clock.now() < end:
        m.executive.run(max_cycles=10)
    assert m.machine.mode is mode


def test_an_arm_request_during_the_descent_is_refused_and_no_pad_follows_the_landing(tmp_path):
    """Accepted, it armed the MSP430 under the parachute, and the reset to SAFE after the
    landing went straight on to PAD: armed on the ground with no flight log open."""
    sil = build_sil(_short_descent_cfg(), log_dir=str(tmp_path), say=lambda s: None)
    m = sil.mission
    m.stop_when_landed = False
    _run_until(m, Mode.DESCENT)
    n_transitions = len([e for e in m.events if e["kind"] == "transition"])
    m.sources.append(ScriptedSwitch([(m.clock.now() + 0.1, "arm")]))
    m.executive.run(max_cycles=int(40.0 / DT))          # the landing, and long after it
    m.shutdown("test over")
    refused = [e for e in m.events if e["kind"] == "arming" and not e["accepted"]
               and not e["cause"].startswith("disarmed")]
    assert refused and "flight in progress (DESCENT)" in refused[0]["cause"]
    later = [e["to_mode"] for e in m.events if e["kind"] == "transition"][n_transitions:]
    assert "PAD" not in later and not sil.emulator.armed


# ---------------------------------------------------------------- the flight log on a full disk

class _FillingDisk:
    """The log file as write(2) sees a disk that fills: short writes (``chunk`` bytes at
    most per call), and ENOSPC once ``budget`` bytes are used."""

    def __init__(self, f, chunk: int, budget: int):
        self.f, self.chunk, self.budget = f, chunk, budget

    def write(self, b) -> int:
        n = min(len(b), self.chunk, self.budget)
        if len(b) and n == 0:
            raise OSError(28, "No space left on device")
        self.f.write(bytes(b[:n]))
        self.budget -= n
        return n

    def fileno(self) -> int:
        return self.f.fileno()

    def close(self) -> None:
        self.f.close()


def _fill_log(tmp_path, chunk, budget, rows=120):
    from falco_fsw.flight import flightlog
    w = flightlog.FlightLogWriter(tmp_path / "f.flog", {"cycle": ["t", "a", "b", "c"]})
    w._f = _FillingDisk(w._f, chunk, budget)
    for i in range(rows):
        w.write(0, [float(i), 1.0, 2.0, 3.0])
        if i % 40 == 0:
            w.event(float(i), "transition", cause=f"step {i}")
    stats = w.close(reason="test")
    return stats, flightlog.read(tmp_path / "f.flog")


def test_short_writes_lose_no_record(tmp_path):
    stats, d = _fill_log(tmp_path, chunk=100, budget=1 << 30)
    assert len(d.streams["cycle"]) == 120 and len(d.events) == 3
    assert d.recovery.closed and d.recovery.dropped == []
    assert stats["rows"] == 120


def test_a_full_disk_mid_flight_is_counted_record_by_record(tmp_path):
    """What the closing statistics say was written is what the file holds: the records
    the disk refused are counted as lost, not as written."""
    stats, d = _fill_log(tmp_path, chunk=1 << 20, budget=3000)
    kept = len(d.streams["cycle"])
    assert 0 < kept < 120
    assert stats["rows"] == kept
    assert stats["lost_records"] == 120 + 3 - kept - len(d.events)
    assert stats["write_errors"] >= 1


# ---------------------------------------------------------------- transitions the mission makes

def _transitions(m):
    return [e for e in m.events if e["kind"] == "transition"]


def test_a_failing_report_at_the_descent_still_disarms_and_no_pad_follows(tmp_path):
    """The operator's output failing (stdout a broken pipe) as DESCENT is entered skipped
    the disarm that follows it: the MSP430 stayed armed, the software arming too, and the
    reset to SAFE after the landing went on to PAD without a new arming."""
    sil = build_sil(_short_descent_cfg(), log_dir=str(tmp_path), say=lambda s: None)
    m = sil.mission
    m.stop_when_landed = False

    def say(text):
        if "-> DESCENT" in text:
            raise BrokenPipeError(32, "Broken pipe")
    m.say = say
    _run_until(m, Mode.DESCENT)
    m.executive.run(max_cycles=5)
    assert not m.arming.sw_armed and not sil.emulator.armed
    n = len(_transitions(m))
    m.executive.run(max_cycles=int(30.0 / DT))          # the landing, and long after it
    m.shutdown("test over")
    assert "PAD" not in [e["to_mode"] for e in _transitions(m)[n:]]


def test_a_glue_fault_on_the_pad_ends_the_flight_and_its_log(tmp_path):
    """Like the machine's own PAD -> SAFE: valves shut, disarmed, the log closed (it
    stayed open, and the next arming would have written into it)."""
    sil = build_sil(CFG, log_dir=str(tmp_path), say=lambda s: None, pad_s=5.0)
    m = sil.mission
    _run_until(m, Mode.PAD, limit_s=20.0)
    real = m.link.supply_pressure_pa
    calls = []

    def broken_once():
        calls.append(1)
        if len(calls) == 1:
            raise ZeroDivisionError("a bug")
        return real()
    m.link.supply_pressure_pa = broken_once
    m.executive.run(max_cycles=10)
    assert m.machine.mode is Mode.SAFE and not m.arming.sw_armed and not sil.emulator.armed
    assert m.log is None                                 # the flight is over: its log closed
    from falco_fsw.flight import flightlog
    d = flightlog.read(m.logs[0])
    assert d.recovery.closed
    assert any(e.get("to_mode") == "SAFE" and "flight software fault" in e["cause"] for e in d.events)
    m.shutdown("test over")


def test_the_reset_to_safe_after_a_flight_is_a_logged_transition(tmp_path):
    sil = build_sil(_short_descent_cfg(), log_dir=str(tmp_path), say=lambda s: None)
    m = sil.mission
    m.stop_when_landed = False
    _run_until(m, Mode.LANDED)
    m.executive.run(max_cycles=int(2.0 / DT))
    m.shutdown("test over")
    last = _transitions(m)[-1]
    assert (last["from_mode"], last["to_mode"]) == ("LANDED", "SAFE") and "flight over" in last["cause"]


# ---------------------------------------------------------------- bench valve: Ctrl-C twice

def test_bench_valve_a_second_ctrl_c_during_the_shut_still_disarms(monkeypatch):
    """An operator presses Ctrl-C twice: the second one landed in the shut of the safe end
    and skipped the disarm (the MSP430 stayed armed) and the port's close."""
    import io
    from falco_fsw.cli import build_parser
    from falco_fsw.commands import bench_valve
    links = []
    real_open = bench_valve.open_bench
    monkeypatch.setattr(bench_valve, "open_bench", lambda cfg, **kw: links.append(real_open(cfg, **kw)) or links[-1])
    real_wait, real_shut = bench_valve.BenchLink.wait, bench_valve.BenchLink.shut
    state = {"waits": 0, "interrupted": False, "second": False}

    def wait(self, dt, pace=False):
        real_wait(self, dt, pace)
        if any(self.emulator.duties) and not state["interrupted"]:
            state["waits"] += 1
            if state["waits"] == 10:
                state["interrupted"] = True
                raise KeyboardInterrupt

    def shut(self):
        if state["interrupted"] and not state["second"]:
            state["second"] = True
            raise KeyboardInterrupt
        real_shut(self)
    monkeypatch.setattr(bench_valve.BenchLink, "wait", wait)
    monkeypatch.setattr(bench_valve.BenchLink, "shut", shut)
    args = build_parser().parse_args(["bench", "valve", "1", "--thrust", "0.36", "--for", "5", "--arm", "--sim"])
    code = bench_valve.valve(args, read=lambda p: "OPEN R1", out=io.StringIO())
    assert code == 130 and state["second"]
    emu = links[0].emulator
    assert not emu.armed and emu.closed
    assert links[0].applied()[-1][1] == (0, 0, 0, 0)


# ---------------------------------------------------------------- a stall inside the cycle

def test_a_cycle_that_stalls_in_its_imu_read_does_not_reopen_the_valves_after_the_failsafe(tmp_path):
    """The I2C read hangs 300 ms mid-RCS: the MSP430's failsafe shuts the valves after
    100 ms; the stalled cycle then commanded them open again (one more cycle of full
    duty) before the next cycle saw the stall and went SAFE."""
    sil = build_sil(CFG, log_dir=str(tmp_path), say=lambda s: None, pad_s=0.5)
    m = sil.mission
    _run_until(m, Mode.RCS, limit_s=40.0)
    m.executive.run(max_cycles=10)
    real = m.tap.port.read
    hang = {}

    def read(t):
        if not hang:
            hang["t"] = m.clock.now()
            m.clock.advance(0.3)
        return real(t)
    m.tap.port.read = read
    m.executive.run(max_cycles=10)
    m.shutdown("test over")
    assert m.machine.mode is Mode.SAFE and "overruns" in m.machine.state.reason
    fired = [t for t in sil.probe.failsafe_times if t > hang["t"]]
    assert fired and sil.probe.open_after(fired[0]) == []


def test_the_log_writer_survives_an_unexpected_error_and_keeps_writing(tmp_path):
    """Any exception in the writer thread killed it: nothing queued after it reached the
    disk, not even at close, and nothing said so."""
    import time
    from falco_fsw.flight import flightlog

    class OnceBroken(_FillingDisk):
        def write(self, b):
            if not getattr(self, "failed", False):
                self.failed = True
                raise ValueError("I/O operation on closed file")     # not an OSError
            return super().write(b)
    w = flightlog.FlightLogWriter(tmp_path / "f.flog", {"cycle": ["t"]})
    w._f = OnceBroken(w._f, 1 << 20, 1 << 30)
    w.write(0, [0.0])
    w.sync()
    end = time.monotonic() + 5.0
    while not getattr(w._f, "failed", False) and time.monotonic() < end:
        time.sleep(0.01)
    time.sleep(0.05)
    for i in range(1, 50):
        w.write(0, [float(i)])
    w.event(1.0, "transition", cause="after the error")
    stats = w.close(reason="test")
    d = flightlog.read(tmp_path / "f.flog")
    assert d.recovery.closed
    assert list(d.streams["cycle"][:, 0]) == [float(i) for i in range(1, 50)]
    assert d.events[-1]["cause"] == "after the error"
    assert stats["lost_records"] == 1 and stats["write_errors"] >= 1


# ---------------------------------------------------------------- an MSP430 armed behind our back

def test_an_msp430_armed_without_the_services_arming_is_disarmed(tmp_path):
    """The start-up DISARM lost (a predecessor killed mid-frame, line noise), or another
    process on the UART arming it: the MSP430 stayed armed, its buzzer warning spent,
    while the service showed SAFE and disarmed."""
    sil = build_sil(CFG, log_dir=str(tmp_path), say=lambda s: None)
    m = sil.mission
    m.sources = []                                   # nobody arms the flight software
    m.executive.run(max_cycles=5)
    m.link.arm()                                     # someone else arms the MSP430
    warning = int((CFG.link.arm_warning_s + 1.0) / DT)
    m.executive.run(max_cycles=warning)
    assert not sil.emulator.armed and m.machine.mode is Mode.SAFE and not m.arming.sw_armed
    noted = [e for e in m.events if e["kind"] == "arming" and "without an arming" in e["cause"]]
    assert len(noted) == 1
    m.shutdown("test over")
