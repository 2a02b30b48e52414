"""`falco fly [--config PATH] [--sim]`: the flight service; `falco arm` / `falco disarm`.

Exit codes (cli.py): 0 a clean stop (SIGTERM/SIGINT, or with --sim a flight that
landed and was recorded whole), 1 the devices could not be opened, or the simulated
flight did not land or lost its log, 2 bad configuration.
"""
from __future__ import annotations

import os
import signal
import sys

from falco_fsw import config

EXIT_OK, EXIT_FAILED = 0, 1


def _say(text: str) -> None:
    print(f"falco fly: {text}", flush=True)


def main(args) -> int:
    cfg = config.load(getattr(args, "config", None))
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
        mission.run(until_s=sil.horizon_s())
    finally:
        stop.restore()
    _report(mission)
    if stop.stop_requested:
        return EXIT_OK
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
