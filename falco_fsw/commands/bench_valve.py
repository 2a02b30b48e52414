"""`falco bench valve N --thrust --for --arm` and `falco bench sweep N --arm`.

A valve on the bench is CO₂ at 6 bar pointed at someone's hand: it opens only with
``--arm`` *and* a typed confirmation naming the valve, and it is shut and the MSP430
disarmed on every way out — the time is up, Ctrl-C, SIGTERM, SIGHUP (an SSH session
dropping), an exception, a link that stops answering — by a ``finally`` that sends the
shut and the disarm (and behind that, the MSP430 shuts it 100 ms after the last
command anyway). While a valve is open its command is repeated every 20 ms, so the
firmware's failsafe never fires during a test, and fires if this process dies.

Every arming starts from an MSP430 that has answered a DISARM (a session killed by
SIGKILL, or whose port vanished, can leave it armed): the firmware then sounds its
whole buzzer warning, and an MSP430 that reports itself armed before that warning can
have run its course is disarmed and the test refused.

With ``--sim`` the MSP430 is the emulator of the firmware's C core behind a pty, on a
simulated clock (a test takes milliseconds, the MSP430's 7 s warning included), and
the report says what the core really applied.

Output and exit codes as the other bench commands (cli.py): 0 done, 1 refused or
failed, 2 bad usage, 130 interrupted by Ctrl-C, 128 + N stopped by signal N (143
SIGTERM, 129 SIGHUP).
"""
from __future__ import annotations

import contextlib
import math
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
FEED_PERIOD_S = 0.02          # re-send the command at the loop's rate: the failsafe stays fed
MAX_OPEN_S = 60.0             # a bench test, not a flight: refuse longer
DISARM_CONFIRM_S = 0.5        # the MSP430 answers a frame within a few ms; 0.5 s is a dead link
LINK_SILENT_S = 0.3           # no frame for this long while armed: the link is lost (telemetry is 10 Hz)
WARNING_SLACK_S = 0.05        # armed this much before the warning's end is a warning cut short
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)

__all__ = ["valve", "sweep", "BenchLink", "open_bench"]


def _err(cmd: str, text: str) -> None:
    _say(f"falco bench {cmd}: {text}", sys.stderr)


def _say(text: str, out, flush: bool = False) -> None:
    """Print that cannot fail: after SIGHUP the terminal is gone (EIO, EPIPE), and a
    failed message must not stand between an armed MSP430 and its disarm."""
    try:
        print(text, file=out, flush=flush)
    except (OSError, ValueError):
        pass


class Stopped(BaseException):
    """SIGTERM or SIGHUP during an armed session: unwinds, like Ctrl-C, into the safe end.
    A BaseException so that no ``except Exception`` on the way swallows it."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class LinkLost(Exception):
    pass


class _SessionSignals:
    """SIGTERM and SIGHUP during an armed session: while it runs they raise ``Stopped``
    (so the ``finally`` shuts and disarms); once it is ending they are only recorded, so a
    second one (systemd's SIGTERM then SIGKILL timeout, a dropping SSH session's SIGHUP
    after SIGTERM) cannot cut the disarm short. Only the main thread may set handlers:
    elsewhere (a caller's worker thread) the session runs without them."""

    def __init__(self) -> None:
        self.ending = False
        self.held: list[int] = []
        self._old: dict = {}

    def _handle(self, signum, frame) -> None:
        if self.ending:
            self.held.append(signum)
        else:
            raise Stopped(signum)

    def __enter__(self) -> "_SessionSignals":
        if threading.current_thread() is threading.main_thread():
            self._old = {sig: signal.signal(sig, self._handle) for sig in STOP_SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for sig, h in self._old.items():
            signal.signal(sig, h)


class BenchLink:
    """The link for a bench test: ValveLink on the config's port, or on the emulator with a
    simulated clock. ``wait(dt)`` lets dt pass (sleeps, or advances the simulated time)."""

    def __init__(self, link, label: str, *, clock=None, emulator=None, close: Callable[[], None]):
        self.link, self.label = link, label
        self.clock, self.emulator = clock, emulator
        self._close = close
        self._lock = threading.Lock()
        self.watch_link = False           # while armed: a silent link ends the session

    def now(self) -> float:
        return self.clock.now() if self.clock is not None else time.monotonic()

    def wait(self, dt: float, pace: bool = False) -> None:
        """``pace``: in simulation, also let dt of real time pass (a person is waiting)."""
        if self.clock is not None:
            self.clock.advance(dt)
            if pace:
                time.sleep(dt)
        else:
            time.sleep(dt)
        with self._lock:
            self.link.poll()
        if self.watch_link and not self.link.link_up(LINK_SILENT_S):
            raise LinkLost(f"no frame from the MSP430 for {LINK_SILENT_S:g} s"
                           + (f" ({self.link.link_error})" if self.link.link_error else ""))

    def pump(self) -> None:
        """Let 1 ms pass on the simulated clock (None on the wall clock: see ``pump_fn``)."""
        self.clock.advance(0.001)

    @property
    def pump_fn(self) -> Optional[Callable[[], None]]:
        return self.pump if self.clock is not None else None

    def send(self, duties) -> None:
        with self._lock:
            self.link.command(duties)

    def shut(self) -> None:
        with self._lock:
            self.link.shut()

    def close(self) -> None:
        self._close()

    def applied(self) -> list[tuple[float, tuple[int, ...]]]:
        """Sim only: every change of the duties the C core applied."""
        return list(self.emulator.duty_log) if self.emulator is not None else []


def open_bench(cfg, *, sim: bool, port: Optional[str] = None) -> BenchLink:
    from falco_fsw.app.link import emulated_link, open_link
    if sim:
        em = emulated_link(cfg.link, record=True)
        return BenchLink(em.link, f"MSP430 emulator on {em.emulator.port_name} (simulated time)", clock=em.clock,
                         emulator=em.emulator, close=em.close)
    url = port or cfg.link.port
    link = open_link(cfg.link, url)
    return BenchLink(link, f"{url} at {cfg.link.baud} baud", close=link.close)


def _arm(bl: BenchLink, cfg, out, cmd: str) -> bool:
    """From a confirmed disarmed MSP430: ARM with the key, then wait through its whole
    buzzer warning for its confirmation."""
    with bl._lock:
        st = bl.link.disarm_wait(DISARM_CONFIRM_S, pump=bl.pump_fn)
    if st is None:
        _err(cmd, f"the MSP430 did not answer DISARM within {DISARM_CONFIRM_S:g} s (link, port or baud "
                  "wrong?): not arming")
        return False
    if bl.link.armed or bl.link.arming:
        _err(cmd, "the MSP430 still reports itself armed after DISARM: not arming")
        return False
    warning = cfg.link.arm_warning_s
    bl.link.arm()
    budget = warning + 2.0
    t0 = bl.now()
    _say(f"arming: the MSP430 sounds its buzzer for {warning:g} s — stand clear", out, flush=True)
    while bl.now() - t0 < budget:
        bl.shut()                  # keep the link alive; duties zero until armed
        bl.wait(FEED_PERIOD_S)
        if bl.link.armed:
            took = bl.now() - t0
            if took < warning - WARNING_SLACK_S:
                _err(cmd, f"the MSP430 armed after {took:.1f} s, before its {warning:g} s warning could have "
                          "sounded (firmware built with another warning, or not the MSP430 that answered "
                          "DISARM): refusing")
                return False
            _say(f"armed after {took:.1f} s", out, flush=True)
            bl.watch_link = True
            return True
        if bl.link.arm_refusal:
            break
    _err(cmd, f"the MSP430 did not arm ({bl.link.arm_refusal or 'no confirmation: key or link wrong?'}): "
              "no valve opened")
    return False


def _confirm(word: str, prompt: str, read: Callable[[str], str]) -> bool:
    try:
        answer = read(prompt)
    except EOFError:
        return False
    return answer.strip() == word


def _safe_end(bl: BenchLink, out) -> Optional[int]:
    """Shut and disarm; every step tried even if one fails, or a second Ctrl-C lands in it
    (an operator presses it twice). Returns EXIT_INTERRUPTED when one did, else None.
    Runs with SIGTERM/SIGHUP held (``_SessionSignals.ending``)."""
    bl.watch_link = False
    code: Optional[int] = None

    def disarm() -> None:
        with bl._lock:
            if bl.link.disarm_wait(DISARM_CONFIRM_S, pump=bl.pump_fn) is None:
                _say("warning: the MSP430 did not confirm DISARM (the next arming disarms it first; its "
                     "failsafe shuts the valves 100 ms after the last command)", out)
    for step in (bl.shut, disarm):
        try:
            step()
        except KeyboardInterrupt:
            code = EXIT_INTERRUPTED
        except Exception as exc:
            _say(f"warning: {getattr(step, '__name__', step)} failed: {exc!r} (the MSP430 failsafe shuts "
                 "the valves 100 ms after the last command)", out)
    return code


def _hold_open(bl: BenchLink, duties: np.ndarray, seconds: Optional[float],
               until: Optional[threading.Event] = None) -> None:
    """Command ``duties`` every 20 ms for ``seconds`` (or, at the pace of the person at the
    prompt, until the event is set)."""
    t0 = bl.now()
    while True:
        if seconds is not None and bl.now() - t0 >= seconds:
            return
        if until is not None and until.is_set():
            return
        bl.send(duties)
        bl.wait(FEED_PERIOD_S, pace=until is not None)


def _report_applied(bl: BenchLink, valve_index: int, out) -> None:
    changes = bl.applied()
    if not changes:
        return
    opened = [(t, d) for t, d in changes if d[valve_index]]
    final = changes[-1][1]
    if opened:
        t_on = opened[0][0]
        t_off = next((t for t, d in changes if t > t_on and not any(d)), None)
        dur = "still open" if t_off is None else f"{(t_off - t_on) * 1e3:.0f} ms"
        print(f"MSP430 applied PWM {max(d[valve_index] for _, d in opened)} on valve {valve_index + 1} "
              f"for {dur}; other valves {'shut' if all(not any(d[:valve_index] + d[valve_index + 1:]) for _, d in changes) else 'OPENED'}; "
              f"final duties {list(final)}", file=out)
    else:
        print(f"MSP430 applied no duty (final duties {list(final)})", file=out)


def _validate(cfg, args, cmd: str) -> Optional[int]:
    n = len(cfg.rcs.nozzles)
    if not 1 <= args.valve <= n:
        _err(cmd, f"valve {args.valve}: expected 1..{n} ({', '.join(nz.name for nz in cfg.rcs.nozzles)})")
        return EXIT_USAGE
    if not args.arm:
        _err(cmd, "refusing to open a valve without --arm (and the typed confirmation it then asks for)")
        return EXIT_USAGE
    return None


def _armed_session(cfg, args, cmd: str, i: int, out, body: Callable[[BenchLink], None]) -> int:
    """Open the link, arm the MSP430, run ``body``; whatever happens, shut and disarm."""
    name = cfg.rcs.nozzles[i].name
    with _SessionSignals() as signals:
        try:
            bl = open_bench(cfg, sim=getattr(args, "sim", False), port=getattr(args, "port", None))
        except Stopped as stop:
            return 128 + stop.signum
        except Exception as exc:
            _err(cmd, f"cannot open the link: {exc}")
            return EXIT_FAILED
        code = EXIT_OK
        try:
            _say(f"link: {bl.label}", out)
            if not _arm(bl, cfg, out, cmd):
                code = EXIT_FAILED
            else:
                body(bl)
        except (KeyboardInterrupt, EOFError):
            _say(f"interrupted: shutting {name}", out)
            code = EXIT_INTERRUPTED
        except Stopped as stop:
            _say(f"{stop}: shutting {name}", out)
            code = 128 + stop.signum
        except LinkLost as exc:
            _err(cmd, f"{exc}: shutting {name} (the MSP430's failsafe shuts it 100 ms after the last command)")
            code = EXIT_FAILED
        except Exception as exc:
            _err(cmd, f"{exc!r}: shutting {name}")
            code = EXIT_FAILED
        finally:
            signals.ending = True
            interrupted = _safe_end(bl, out)
            if interrupted is not None:
                code = interrupted
            bl.close()
            with contextlib.suppress(OSError, ValueError):
                _report_applied(bl, i, out)
            if signals.held and code == EXIT_OK:
                code = 128 + signals.held[0]
    return code


def valve(args, *, read: Callable[[str], str] = input, out=None) -> int:
    """Open valve N at a thrust for a time, then shut it."""
    from falco_fsw import config
    from falco_fsw.gnc.valve_curve import ValveCurve
    out = out or sys.stdout
    cfg = config.load(getattr(args, "config", None))
    bad = _validate(cfg, args, "valve")
    if bad is not None:
        return bad
    table_max = max(cfg.rcs.valve_curve.thrust_n)
    if not (math.isfinite(args.thrust) and 0 < args.thrust <= table_max):
        _err("valve", f"--thrust {args.thrust}: expected 0 < N <= {table_max} (the valve curve's maximum)")
        return EXIT_USAGE
    if not (math.isfinite(args.seconds) and 0 < args.seconds <= MAX_OPEN_S):
        _err("valve", f"--for {args.seconds}: expected 0 < s <= {MAX_OPEN_S:g}")
        return EXIT_USAGE
    i = args.valve - 1
    name = cfg.rcs.nozzles[i].name
    duty = int(ValveCurve.from_config(cfg.rcs.valve_curve).duty_for_thrust(np.array([args.thrust]))[0])
    word = f"OPEN {name}"
    if not _confirm(word, f"valve {args.valve} ({name}) at {args.thrust:g} N (PWM {duty}) for {args.seconds:g} s. "
                    f"Type {word} to go on: ", read):
        _err("valve", "not confirmed: nothing sent")
        return EXIT_FAILED
    def body(bl):
        duties = np.zeros(len(cfg.rcs.nozzles), dtype=np.int32)
        duties[i] = duty
        print(f"OPEN {name} PWM {duty} for {args.seconds:g} s", file=out, flush=True)
        _hold_open(bl, duties, args.seconds)
        print(f"SHUT {name}", file=out)
    return _armed_session(cfg, args, "valve", i, out, body)


def sweep(args, *, read: Callable[[str], str] = input, out=None) -> int:
    """Step valve N through the valve curve's PWM points, ask the thrust at each, write a curve."""
    from falco_fsw import config
    out = out or sys.stdout
    cfg = config.load(getattr(args, "config", None))
    bad = _validate(cfg, args, "sweep")
    if bad is not None:
        return bad
    i = args.valve - 1
    name = cfg.rcs.nozzles[i].name
    steps = [int(p) for p in cfg.rcs.valve_curve.pwm_counts]
    word = f"SWEEP {name}"
    if not _confirm(word, f"valve {args.valve} ({name}) will open at PWM {steps}, one step at a time, while you "
                    f"read the scale. Type {word} to go on: ", read):
        _err("sweep", "not confirmed: nothing sent")
        return EXIT_FAILED
    measured: list[tuple[int, float]] = []

    def body(bl):
        for pwm in steps:
            duties = np.zeros(len(cfg.rcs.nozzles), dtype=np.int32)
            duties[i] = pwm
            stop = threading.Event()
            lost: list[LinkLost] = []

            def feed() -> None:
                try:
                    _hold_open(bl, duties, None, stop)
                except LinkLost as exc:     # the MSP430's failsafe has shut the valve by now
                    lost.append(exc)
                    _say(f"link lost ({exc}): the valve is shut; press Enter", out, flush=True)
            feeder = threading.Thread(target=feed, daemon=True)
            feeder.start()
            try:
                text = read(f"{name} open at PWM {pwm}: thrust on the scale in N (blank to stop): ")
            finally:
                stop.set()
                feeder.join()
                bl.shut()
            if lost:
                raise lost[0]
            if not text.strip():
                return
            try:
                f = float(text)
            except ValueError:
                f = math.nan
            if not (math.isfinite(f) and f >= 0):
                _err("sweep", f"{text.strip()!r} is not a thrust in N: step skipped")
                continue
            measured.append((pwm, f))
    code = _armed_session(cfg, args, "sweep", i, out, body)
    if len(measured) >= 2:
        path = write_curve(args.out, measured, cfg.rcs.valve_curve.pwm_max_counts, name, out)
        print(f"wrote {path} ({len(measured)} points)", file=out)
    elif code == EXIT_OK:
        _err("sweep", "fewer than 2 points measured: no curve written")
        code = EXIT_FAILED
    return code


def curve_text(points: list[tuple[int, float]], pwm_max: int, valve_name: str) -> tuple[str, list[str]]:
    """The ``rcs.valve_curve`` block for the config, and notes on what was adjusted: the
    loader wants PWM increasing and thrust non-decreasing (a scale's noise can dip)."""
    pts = sorted(points)
    notes, pwm, thrust = [], [], []
    for p, f in pts:
        if pwm and p == pwm[-1]:
            notes.append(f"PWM {p} measured twice: kept the first")
            continue
        if thrust and f < thrust[-1]:
            notes.append(f"PWM {p}: {f:g} N below the previous {thrust[-1]:g} N, raised to it")
            f = thrust[-1]
        pwm.append(p)
        thrust.append(f)
    lines = [f"# Measured with `falco bench sweep` on valve {valve_name}, "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
             "# Paste under rcs: in the vehicle configuration.",
             "valve_curve:",
             f"  pwm_counts: [{', '.join(str(p) for p in pwm)}]",
             f"  thrust_n: [{', '.join(f'{f:.4g}' for f in thrust)}]",
             f"  pwm_max_counts: {pwm_max}"]
    lines += [f"# note: {n}" for n in notes]
    return "\n".join(lines) + "\n", notes


def write_curve(path, points, pwm_max: int, valve_name: str, out) -> Path:
    text, notes = curve_text(points, pwm_max, valve_name)
    for n in notes:
        print(f"note: {n}", file=out)
    p = Path(path)
    p.write_text(text)
    return p
