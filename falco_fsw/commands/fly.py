"""`falco fly [--config PATH] [--sim]`: the flight service; `falco arm` / `falco disarm`.

Exit codes (cli.py): 0 a clean stop (SIGTERM/SIGINT of the service, or with --sim a
flight that landed and was recorded whole), 1 the devices could not be opened, or the
simulated flight did not land or lost its log, 2 bad configuration or a log directory
that cannot be written (the message names --log-dir), with --sim 130 after Ctrl-C
and 128 + N after signal N.
"""
from __future__ import annotations

import os
import signal
import sys

from falco_fsw import config

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def _say(text: str) -> None:
    print(f"falco fly: {text}", flush=True)


def _log_dir_problem(path: str) -> str | None:
    """Why flight logs cannot be written to path, or None. Checked before the service
    starts: the mission would otherwise refuse every arming with the reason buried in
    its output, and the usual cause (not root, the default /var/lib/falco/flights) has
    a one-word fix."""
    from pathlib import Path
    d = Path(path).absolute()
    # nothing is created here (a start that fails on its devices leaves no directory):
    # the nearest existing ancestor must be a directory we may write, as mkdir will need
    probe = d
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        return f"cannot create the flight log directory {d} ({probe} is not a directory)"
    if not os.access(probe, os.W_OK | os.X_OK):
        what = "is not writable" if probe == d else f"cannot be created in {probe}"
        return f"the flight log directory {d} {what} by uid {os.getuid()}"
    return None


def startup_s() -> float | None:
    """Wall seconds since this process was started (the kernel's start time of the
    process, /proc/self/stat field 22, against /proc/uptime); None off Linux. Logged
    at READY: the figure TimeoutStartSec and the start-up budget are set from
    (docs/service.md)."""
    try:
        with open("/proc/self/stat") as fh:
            fields = fh.read().rpartition(")")[2].split()
        with open("/proc/uptime") as fh:
            up = float(fh.read().split()[0])
        return up - int(fields[19]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def _say_startup() -> None:
    s = startup_s()
    if s is not None:
        # /proc/uptime has 10 ms steps, the start time one clock tick (10 ms)
        _say(f"start-up {s:.2f} s (process start to READY, ±0.02 s)")


def main(args) -> int:
    cfg = config.load(getattr(args, "config", None))
    log_dir = getattr(args, "log_dir", None) or cfg.flight.log.directory
    problem = _log_dir_problem(log_dir)
    if problem:
        print(f"falco fly: {problem}: give --log-dir DIR (or set flight.log.directory), "
              "or run as the service's user", file=sys.stderr)
        return EXIT_USAGE
    if getattr(args, "sim", False):
        return _fly_sim(cfg, args)
    return _fly_hardware(cfg, args)


def _install_stop(mission):
    from falco_fsw.flight.service import StopSignals
    return StopSignals(on_stop=lambda sig: mission.stop(f"signal {signal.Signals(sig).name}")).install()


def _report(mission) -> None:
    modes = [e["to_mode"] for e in mission.events if e["kind"] == "transition"]
    first = next((e["from_mode"] for e in mission.events if e["kind"] == "transition"), "SAFE")
    _say("modes: " + " -> ".join([first] + modes))
    for p in mission.logs:
        _say(f"log: {p}")
    _say(f"cycles {mission.executive.cycles}, overruns {mission.executive.overruns}, "
         f"glue faults {mission.glue_faults}")
    for text in mission.log_failures:
        print(f"falco fly: {text}", file=sys.stderr)


def _fly_sim(cfg, args) -> int:
    from falco_fsw.app.sil import build_sil
    from falco_fsw.flight.service import Notifier
    log_dir = getattr(args, "log_dir", None) or cfg.flight.log.directory
    observers = []
    refs = []
    if os.environ.get("FALCO_EXIT_AFTER_FIRST_CYCLE"):       # start-up benchmark (benchmarks/bench_startup.py)
        def first_cycle(rec) -> None:
            _say("first cycle done")
            refs[0].stop("FALCO_EXIT_AFTER_FIRST_CYCLE")
        observers.append(first_cycle)
    sil = build_sil(cfg, seed=getattr(args, "seed", 1), log_dir=log_dir, say=_say, notifier=Notifier(),
                    pace=getattr(args, "pace", None) or "none", valve_port=getattr(args, "valve_port", None),
                    gc_guard=True, observers=observers)
    mission = sil.mission
    refs.append(mission)
    stop = _install_stop(mission)
    try:
        _say_startup()
        mission.run(until_s=sil.horizon_s())
    finally:
        stop.restore()
    _report(mission)
    if stop.stop_requested:
        # a simulated flight stopped by hand did not fly: 130 for Ctrl-C, 128 + N for
        # signal N, as every command (the hardware service's SIGTERM stays a clean 0
        # for systemd)
        return 128 + int(stop.received or signal.SIGINT)
    landed = mission.machine.state.mode.name == "LANDED"
    return EXIT_OK if landed and mission.glue_faults == 0 and not mission.log_failures else EXIT_FAILED


def _fly_hardware(cfg, args) -> int:
    from falco_fsw.app.hardware import HardwareError, build_mission, open_rocket
    from falco_fsw.flight.service import Notifier, lock_memory, set_realtime

    notifier = Notifier()
    try:
        parts = open_rocket(cfg)
    except HardwareError as exc:
        print(f"falco fly: {exc}", file=sys.stderr)
        return EXIT_FAILED
    for note in parts.notes:
        _say(note)
    # Real time only once the devices are open (their start-up sleeps need none of it).
    ok, msg = set_realtime(cfg.flight.sched_priority)
    _say(msg)
    if cfg.flight.sched_priority > 0:           # real-time habits asked for: no page faults either
        ok, msg = lock_memory()
        _say(msg)
    mission = build_mission(cfg, parts, notifier=notifier, log_dir=getattr(args, "log_dir", None), say=_say)
    stop = _install_stop(mission)
    try:
        _say_startup()
        mission.run()
    finally:
        stop.restore()
    _report(mission)
    return EXIT_OK


def _control(args, word: str) -> int:
    from falco_fsw.flight.arming import send_control
    cfg = config.load(getattr(args, "config", None))
    path = getattr(args, "socket", None) or cfg.flight.control_socket
    try:
        send_control(path, word)
    except OSError as exc:
        print(f"falco {word}: no flight service listening on {path} ({exc.strerror or 'its queue stayed full'})",
              file=sys.stderr)
        return EXIT_FAILED
    print(f"falco {word}: request sent to {path}; `journalctl -u falco-fsw` shows the decision")
    return EXIT_OK


def arm(args) -> int:
    return _control(args, "arm")


def disarm(args) -> int:
    return _control(args, "disarm")
