"""`falco bench valve` / `sweep` against the MSP430 emulator: no valve opens without --arm
and the typed confirmation, and every way out shuts it. `falco check --sim`."""
from __future__ import annotations

import io
from pathlib import Path

import pytest
import yaml

from falco_fsw import config
from falco_fsw.cli import build_parser, main
from falco_fsw.commands import bench_valve

ROOT = Path(__file__).resolve().parents[2]
CFG = config.load()


def _args(*argv):
    return build_parser().parse_args(["bench", *argv])


class Recorder:
    """Wraps open_bench to keep the BenchLink (and its emulator) for inspection."""

    def __init__(self, monkeypatch, fail_on_open=False):
        self.links = []
        real = bench_valve.open_bench

        def opener(cfg, **kw):
            if fail_on_open:
                raise AssertionError("the link must not even be opened")
            bl = real(cfg, **kw)
            self.links.append(bl)
            return bl
        monkeypatch.setattr(bench_valve, "open_bench", opener)

    def applied(self):
        assert len(self.links) == 1
        return self.links[0].applied()


def _opened(changes):
    return [(t, d) for t, d in changes if any(d)]


def test_valve_without_arm_is_refused_before_anything_is_opened(monkeypatch, capsys):
    Recorder(monkeypatch, fail_on_open=True)
    code = bench_valve.valve(_args("valve", "1", "--thrust", "0.2", "--for", "1", "--sim"),
                             read=lambda p: "OPEN R1")
    assert code == 2 and "without --arm" in capsys.readouterr().err


@pytest.mark.parametrize("answer", ["", "open r1", "OPEN R2", "yes"])
def test_valve_without_the_typed_confirmation_sends_nothing(monkeypatch, capsys, answer):
    Recorder(monkeypatch, fail_on_open=True)
    code = bench_valve.valve(_args("valve", "1", "--thrust", "0.2", "--for", "1", "--arm", "--sim"),
                             read=lambda p: answer)
    assert code == 1 and "not confirmed" in capsys.readouterr().err


def test_valve_eof_at_the_prompt_is_no_confirmation(monkeypatch):
    Recorder(monkeypatch, fail_on_open=True)

    def eof(prompt):
        raise EOFError
    assert bench_valve.valve(_args("valve", "1", "--thrust", "0.2", "--for", "1", "--arm", "--sim"), read=eof) == 1


def test_valve_armed_and_confirmed_opens_that_valve_for_that_time_then_shuts(monkeypatch):
    rec = Recorder(monkeypatch)
    out = io.StringIO()
    prompts = []
    code = bench_valve.valve(_args("valve", "3", "--thrust", "0.25", "--for", "1.0", "--arm", "--sim"),
                             read=lambda p: prompts.append(p) or "OPEN R3", out=out)
    assert code == 0
    assert "PWM 520" in prompts[0] and "Type OPEN R3" in prompts[0]      # 0.25 N is PWM 520 on the curve
    changes = rec.applied()
    opened = _opened(changes)
    assert opened and all(d == (0, 0, 520, 0) for _, d in opened)     # only valve 3, at its duty
    t_on = opened[0][0]
    t_off = next(t for t, d in changes if t > t_on and not any(d))
    assert 1.0 <= t_off - t_on <= 1.0 + 2 * bench_valve.FEED_PERIOD_S
    assert changes[-1][1] == (0, 0, 0, 0)
    # the MSP430 only drove it after its buzzer warning
    assert t_on >= CFG.link.arm_warning_s
    assert "MSP430 applied PWM 520 on valve 3" in out.getvalue()
    assert rec.links[0].emulator.closed              # the port was closed at the end


@pytest.mark.parametrize("exc, code", [(KeyboardInterrupt, 130), (RuntimeError, 1)])
def test_valve_is_shut_on_ctrl_c_or_any_exception(monkeypatch, exc, code):
    rec = Recorder(monkeypatch)
    real_wait = bench_valve.BenchLink.wait
    state = {"open_waits": 0}

    def wait(self, dt, pace=False):
        real_wait(self, dt, pace)
        if self.emulator is not None and any(self.emulator.duties):
            state["open_waits"] += 1
            if state["open_waits"] == 10:            # 0.2 s into a 5 s test
                raise exc("boom")
    monkeypatch.setattr(bench_valve.BenchLink, "wait", wait)
    got = bench_valve.valve(_args("valve", "1", "--thrust", "0.36", "--for", "5", "--arm", "--sim"),
                            read=lambda p: "OPEN R1", out=io.StringIO())
    assert got == code
    changes = rec.applied()
    opened = _opened(changes)
    assert opened
    t_off = next(t for t, d in changes if t > opened[0][0] and not any(d))
    assert t_off - opened[0][0] < 0.5                 # shut at the exception, not after 5 s
    assert changes[-1][1] == (0, 0, 0, 0)


def test_valve_bad_numbers_are_usage_errors(monkeypatch, capsys):
    Recorder(monkeypatch, fail_on_open=True)
    for argv, words in ((["valve", "5", "--thrust", "0.2", "--for", "1", "--arm"], "expected 1..4"),
                        (["valve", "1", "--thrust", "0.5", "--for", "1", "--arm"], "curve's maximum"),
                        (["valve", "1", "--thrust", "nan", "--for", "1", "--arm"], "--thrust nan"),
                        (["valve", "1", "--thrust", "0.2", "--for", "600", "--arm"], "--for 600")):
        assert bench_valve.valve(_args(*argv), read=lambda p: "OPEN R1") == 2
        assert words in capsys.readouterr().err


def test_sweep_needs_arm_and_confirmation(monkeypatch, capsys):
    Recorder(monkeypatch, fail_on_open=True)
    assert bench_valve.sweep(_args("sweep", "2", "--sim"), read=lambda p: "SWEEP R2") == 2
    assert bench_valve.sweep(_args("sweep", "2", "--sim", "--arm"), read=lambda p: "OPEN R2") == 1


def test_sweep_steps_the_curve_and_writes_a_curve_the_config_loads(monkeypatch, tmp_path):
    rec = Recorder(monkeypatch)
    out_file = tmp_path / "curve.yaml"
    readings = iter(["SWEEP R2", "0.0", "0.15", "0.24", "0.23", "0.31", "0.33", "0.35", "0.37"])
    prompts = []

    def read(p):
        prompts.append(p)
        return next(readings)
    code = bench_valve.sweep(_args("sweep", "2", "--sim", "--arm", "--out", str(out_file)), read=read,
                             out=io.StringIO())
    assert code == 0
    pwm = [int(p) for p in CFG.rcs.valve_curve.pwm_counts]
    assert [int(p.split("PWM ")[1].split(":")[0]) for p in prompts[1:]] == pwm
    # while each prompt was up the valve was open at that step's duty, and only that valve
    seen = sorted({d[1] for _, d in _opened(rec.applied())})
    assert seen == pwm and all(d[0] == d[2] == d[3] == 0 for _, d in _opened(rec.applied()))
    assert rec.applied()[-1][1] == (0, 0, 0, 0)
    block = yaml.safe_load(out_file.read_text())["valve_curve"]
    assert block["pwm_counts"] == pwm
    assert block["thrust_n"][3] == 0.24                 # the dip to 0.23 N raised (non-decreasing)
    assert "raised" in out_file.read_text()
    # the config accepts it
    data = yaml.safe_load((ROOT / "config" / "falco4.yaml").read_text())
    data["rcs"]["valve_curve"] = block
    cfg = config.load_text(yaml.safe_dump(data))
    assert list(cfg.rcs.valve_curve.thrust_n)[-1] == 0.37


def test_sweep_stopped_early_with_too_few_points_writes_nothing(monkeypatch, tmp_path):
    Recorder(monkeypatch)
    readings = iter(["SWEEP R1", "0.0", ""])
    out_file = tmp_path / "c.yaml"
    code = bench_valve.sweep(_args("sweep", "1", "--sim", "--arm", "--out", str(out_file)),
                             read=lambda p: next(readings), out=io.StringIO())
    assert code == 1 and not out_file.exists()


def test_check_sim_reports_every_check(tmp_path, capsys):
    data = yaml.safe_load((ROOT / "config" / "falco4.yaml").read_text())
    data["flight"]["log"]["directory"] = str(tmp_path / "flights")
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(data))
    code = main(["check", "--sim", "--config", str(p)])
    out = capsys.readouterr().out
    names = {ln.split()[1] for ln in out.splitlines() if ln.split() and ln.split()[0] in ("ok", "warn", "FAIL")}
    assert {"config", "imu", "link", "disk", "clock"} <= names
    assert code == 0 and "ready" in out and "FAIL" not in out
    assert (tmp_path / "flights").is_dir()

    # a disk that cannot hold a flight fails the check
    from falco_fsw.commands import check
    data["flight"]["log"]["min_free_bytes"] = 2 ** 62
    [(status, name, detail)] = check.check_disk(config.load_text(yaml.safe_dump(data)))
    assert (status, name) == ("FAIL", "disk") and "a flight needs" in detail
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    [(status, _, detail)] = check.check_disk(CFG, blocker / "flights")   # fails even for root
    assert status == "FAIL" and "cannot create the log directory" in detail


def test_check_a_configured_gpio_line_that_is_missing_fails(tmp_path):
    import dataclasses
    from falco_fsw.commands import check
    assert check.check_gpio(CFG) == []                 # none configured: nothing to check
    cfg = dataclasses.replace(CFG, flight=dataclasses.replace(
        CFG.flight, key_switch=dataclasses.replace(CFG.flight.key_switch, gpio_chip=str(tmp_path / "gpiochip7"))))
    [(status, name, detail)] = check.check_gpio(cfg)
    assert (status, name) == ("FAIL", "key") and "gpiochip7" in detail


# ------------------------------------------------------------------------------------------
# Killed while armed: the bench in its own process against the firmware's C core on the
# wall clock (the default build: the real 7 s warning), the way an operator's SSH session
# ends or systemd stops a unit.

def _spawn_bench_valve(port: str, seconds: float):
    import os
    import subprocess
    import sys
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "falco_fsw.cli", "bench", "valve", "1", "--thrust", "0.36",
                             "--for", str(seconds), "--arm", "--port", port],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env)
    proc.stdin.write("OPEN R1\n")
    proc.stdin.flush()
    return proc


class _CoreWatch:
    """Samples the C core's flags and duties every half millisecond, on the emulator's clock."""

    def __init__(self, emu):
        import threading
        self.emu = emu
        self.samples: list[tuple[float, int, tuple[int, ...]]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        import time
        while not self._stop.is_set():
            self.samples.append((self.emu.t_s, self.emu.flags, tuple(int(v) for v in self.emu.duties)))
            time.sleep(0.0005)

    def wait_for(self, pred, timeout_s: float, after_t: float = -1.0):
        import time
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            for t, flags, duties in reversed(self.samples[-50:]):
                if t > after_t and pred(flags, duties):
                    return t
            time.sleep(0.001)
        raise AssertionError("core never reached the expected state")

    def arming_span(self, after_t: float) -> tuple[float, float]:
        """(lower, upper) bound on the warning's length after ``after_t``: the ARMING phase
        began between the last sample before it and the first sample in it, and ended
        between the last ARMING sample and the first ARMED one (the sampler is a thread:
        on a loaded host its samples can be milliseconds apart)."""
        from falco_fsw.drivers.protocol import F_ARMED, F_ARMING
        s = [(t, f) for t, f, _ in self.samples if t > after_t]
        i = next(k for k, (t, f) in enumerate(s) if f & F_ARMING)
        j = next(k for k in range(i, len(s)) if s[k][1] & F_ARMED)
        start_lo, start_hi = s[i - 1][0] if i else s[i][0], s[i][0]
        end_lo, end_hi = s[j - 1][0], s[j][0]
        return end_lo - start_hi, end_hi - start_lo

    def stop(self):
        self._stop.set()
        self._thread.join()


def test_bench_valve_killed_by_sigterm_sighup_or_sigkill_never_leaves_an_arming_without_its_warning():
    """SIGTERM and SIGHUP mid-pulse: valve shut and the MSP430 disarmed within 100 ms.
    SIGKILL cannot be caught: the MSP430's failsafe shuts the valve and it stays armed;
    the next session disarms it first, so its buzzer sounds the whole 7 s again."""
    import signal
    import time
    from falco_fsw.drivers.protocol import F_ARMED, F_ARMING
    from falco_fsw.sim.msp430 import Msp430Emulator
    emu = Msp430Emulator(baud=CFG.link.baud)
    assert emu.arm_warning_s == CFG.link.arm_warning_s == 7.0
    emu.start_realtime()
    watch = _CoreWatch(emu)
    is_open = lambda f, d: d[0] > 0                              # noqa: E731
    disarmed_shut = lambda f, d: not (f & (F_ARMED | F_ARMING)) and not any(d)   # noqa: E731
    armed_shut = lambda f, d: (f & F_ARMED) and not any(d)      # noqa: E731
    try:
        t_last = -1.0
        for sig in (signal.SIGTERM, signal.SIGKILL, signal.SIGHUP):
            proc = _spawn_bench_valve(emu.port_name, 30.0)
            try:
                t_open = watch.wait_for(is_open, 20.0, after_t=t_last)
                # every session, the first and those after a kill, armed through the whole warning
                lo, hi = watch.arming_span(t_last)
                assert hi >= 7.0 - 0.002 and lo >= 6.9, (lo, hi)
                time.sleep(0.2)                                    # mid-pulse
                t_kill = emu.t_s
                proc.send_signal(sig)
                out = proc.communicate(timeout=10)[0]
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
            assert t_open < t_kill - 0.1
            if sig == signal.SIGKILL:
                t_safe = watch.wait_for(armed_shut, 2.0, after_t=t_kill)
                # the firmware's failsafe: 100 ms after the last frame it took off its UART, which
                # on a loaded host can reach it up to a feed period after this clock read t_kill
                assert t_safe - t_kill <= 0.1 + bench_valve.FEED_PERIOD_S + 0.03
                assert emu.armed                                    # nobody left to disarm it
            else:
                # shut within the failsafe's 100 ms whatever the host does; disarmed by the
                # bench's own DISARM a few ms after the signal on an idle host (the C core
                # answers in one tick) — a loaded CI host can delay the child's handler, so
                # the disarm is given 250 ms, still long before any valve could reopen
                t_shut = watch.wait_for(lambda f, d: not any(d), 2.0, after_t=t_kill)
                assert t_shut - t_kill <= 0.1 + 0.03, (sig, t_shut - t_kill, out)   # + the emulator thread's own lag
                t_safe = watch.wait_for(disarmed_shut, 2.0, after_t=t_kill)
                assert t_safe - t_kill <= 0.25, (sig, t_safe - t_kill, out)
                assert proc.returncode == 128 + sig, out
                assert "Traceback" not in out and f"{signal.Signals(sig).name}: shutting R1" in out
            t_last = t_safe
    finally:
        watch.stop()
        emu.close()


def test_bench_valve_refuses_an_msp430_that_arms_before_its_warning_could_sound(monkeypatch, capsys):
    """A firmware built with a shorter warning (or another MSP430 answering) arms early:
    the bench disarms it and opens nothing."""
    rec = Recorder(monkeypatch)
    import dataclasses
    cfg = dataclasses.replace(CFG, link=dataclasses.replace(CFG.link, arm_warning_s=9.0))
    monkeypatch.setattr(config, "load", lambda path=None: cfg)
    code = bench_valve.valve(_args("valve", "1", "--thrust", "0.2", "--for", "1", "--arm", "--sim"),
                             read=lambda p: "OPEN R1", out=io.StringIO())
    assert code == 1
    assert "before its 9 s warning" in capsys.readouterr().err
    assert not _opened(rec.applied())
    assert not rec.links[0].emulator.armed


def test_bench_valve_starts_from_a_disarmed_msp430(monkeypatch):
    """An MSP430 left armed by an earlier session: DISARM first, then the whole warning."""
    rec = Recorder(monkeypatch)
    inner = bench_valve.open_bench

    def left_armed(cfg, **kw):
        bl = inner(cfg, **kw)
        bl.link.arm()
        bl.link.shut()
        bl.clock.advance(7.5)                                  # armed, as a SIGKILLed session leaves it
        bl.link.poll()
        assert bl.emulator.armed
        return bl
    monkeypatch.setattr(bench_valve, "open_bench", left_armed)
    out = io.StringIO()
    code = bench_valve.valve(_args("valve", "2", "--thrust", "0.2", "--for", "0.5", "--arm", "--sim"),
                             read=lambda p: "OPEN R2", out=out)
    assert code == 0, out.getvalue()
    changes = rec.applied()
    t_open = _opened(changes)[0][0]
    assert t_open - 7.5 >= CFG.link.arm_warning_s           # the warning sounded again, whole
    assert "armed after 7." in out.getvalue()


def test_valve_with_a_wrong_key_says_so_and_opens_nothing(monkeypatch, tmp_path, capsys):
    text = config.default_path().read_text()
    line = f"arm_key: 0x{CFG.link.arm_key:08X}"
    assert line in text
    p = tmp_path / "cfg.yaml"
    p.write_text(text.replace(line, "arm_key: 0x12345678"))
    rec = Recorder(monkeypatch)
    code = bench_valve.valve(_args("valve", "1", "--thrust", "0.2", "--for", "1", "--arm", "--sim",
                                   "--config", str(p)), read=lambda q: "OPEN R1", out=io.StringIO())
    err = capsys.readouterr().err
    assert code == 1 and "wrong arm key (bad_key)" in err and "no valve opened" in err
    assert not _opened(rec.applied())
