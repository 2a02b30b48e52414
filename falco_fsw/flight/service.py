"""Service glue: systemd notification, real-time scheduling, garbage collection, signals.

No dependency beyond the standard library: sd_notify is one AF_UNIX datagram to
$NOTIFY_SOCKET (the protocol of sd_notify(3)), which is all python-systemd would do.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import resource
import signal
import socket
import time
from types import FrameType
from typing import Any, Callable, Mapping, Optional, Union

# What signal.signal returns and takes: a handler, SIG_DFL / SIG_IGN, or None (not set from Python).
_Handler = Union[Callable[[int, Optional[FrameType]], Any], int, signal.Handlers, None]

__all__ = ["Notifier", "set_realtime", "lock_memory", "GcGuard", "StopSignals"]


class Notifier:
    """sd_notify over $NOTIFY_SOCKET. Without the variable (not under systemd) every call
    is a no-op, so the same code runs from a shell, in tests and as the service."""

    def __init__(self, environ: Optional[Mapping[str, str]] = None) -> None:
        env = os.environ if environ is None else environ
        addr = env.get("NOTIFY_SOCKET", "")
        self.address: Optional[str] = None
        self.sock: Optional[socket.socket] = None
        self.sent = 0
        self.errors = 0
        if addr:
            if addr.startswith("@"):            # abstract namespace
                addr = "\0" + addr[1:]
            self.address = addr
            self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self.sock.setblocking(False)
        # WatchdogSec= gives WATCHDOG_USEC (and WATCHDOG_PID, which must be us).
        self.watchdog_interval_s: Optional[float] = None
        usec = env.get("WATCHDOG_USEC")
        pid = env.get("WATCHDOG_PID")
        if usec and (not pid or pid == str(os.getpid())):
            try:
                self.watchdog_interval_s = int(usec) / 1e6
            except ValueError:
                self.watchdog_interval_s = None
        self._last_watchdog = -1e9

    @property
    def enabled(self) -> bool:
        return self.sock is not None

    def notify(self, *lines: str) -> bool:
        if self.sock is None or self.address is None:
            return False
        try:
            self.sock.sendto("\n".join(lines).encode("utf-8", "replace"), self.address)
        except OSError:      # systemd gone or busy: never a reason to stop flying
            self.errors += 1
            return False
        self.sent += 1
        return True

    def ready(self, status: str = "") -> bool:
        return self.notify("READY=1", *([f"STATUS={status}"] if status else []))

    def status(self, text: str) -> bool:
        return self.notify(f"STATUS={text}")

    def stopping(self) -> bool:
        return self.notify("STOPPING=1")

    def watchdog(self, now_s: float) -> bool:
        """WATCHDOG=1 at most every half watchdog interval; called once per completed
        cycle, so a frozen loop stops the pings and systemd kills and restarts us."""
        if self.watchdog_interval_s is None or now_s - self._last_watchdog < self.watchdog_interval_s / 2:
            return False
        self._last_watchdog = now_s
        return self.notify("WATCHDOG=1")

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None


def set_realtime(priority: int) -> tuple[bool, str]:
    """SCHED_FIFO for the calling thread, when the kernel and our limits allow it.
    (Under the unit, systemd already set CPUSchedulingPolicy=fifo; this covers a start
    from a shell with RLIMIT_RTPRIO, and reports what we really have.)"""
    if priority <= 0:
        return False, "SCHED_FIFO not requested (flight.sched_priority = 0)"
    try:
        if os.sched_getscheduler(0) == os.SCHED_FIFO and os.sched_getparam(0).sched_priority >= priority:
            return True, f"SCHED_FIFO priority {os.sched_getparam(0).sched_priority} (set by systemd)"
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        why = getattr(exc, "strerror", None) or str(exc)
        return False, f"SCHED_FIFO priority {priority} not permitted ({why}): running at normal priority"
    return True, f"SCHED_FIFO priority {priority}"


def lock_memory() -> tuple[bool, str]:
    """mlockall(MCL_CURRENT | MCL_FUTURE): no page fault of the loop waits for the SD card.

    Without CAP_IPC_LOCK (the unit keeps no capability) the kernel allows it only within
    RLIMIT_MEMLOCK, and the flight process maps about 150 MiB (MCL_CURRENT locks all of
    it): the unit sets LimitMEMLOCK=infinity. A bounded limit would be worse than none:
    with MCL_FUTURE, an allocation past it fails."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name, use_errno=True)
        if libc.mlockall(1 | 2) != 0:
            err = ctypes.get_errno()
            soft = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0]
            limit = "unlimited" if soft == resource.RLIM_INFINITY else f"{soft >> 10} KiB"
            return False, (f"mlockall refused ({os.strerror(err)}; memlock limit {limit}, the unit sets "
                           f"LimitMEMLOCK=infinity): pages may be swapped or faulted in")
    except (OSError, AttributeError) as exc:
        return False, f"mlockall unavailable ({exc})"
    return True, "memory locked"


class GcGuard:
    """Keeps Python's cyclic garbage collector out of the control cycle.

    ``enter`` collects everything, freezes the survivors (the loaded config, modules,
    the filter's matrices: never scanned again) and disables automatic collection, so
    a collection can no longer start in the middle of a cycle. ``idle`` is called after
    the cycle's critical part (valves commanded, log record queued): when enough young
    objects have piled up it runs a generation-0 collection there, where its tens of
    µs cost slack, not latency. The loop allocates little, so that is rare."""

    def __init__(self, threshold: int = 700) -> None:
        self.threshold = threshold
        self.collections = 0
        self._was_enabled = gc.isenabled()

    def enter(self) -> None:
        self._was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()

    def idle(self) -> bool:
        if gc.get_count()[0] >= self.threshold:
            gc.collect(0)
            self.collections += 1
            return True
        return False

    def exit(self) -> None:
        gc.unfreeze()
        if self._was_enabled:
            gc.enable()


class StopSignals:
    """SIGTERM, SIGINT and SIGHUP (the terminal of a `falco fly` started over SSH going
    away) ask the loop to stop; the shutdown (valves shut, MSP430 disarmed, log flushed,
    exit 0) runs in the main thread after the current cycle, never inside the handler."""

    def __init__(self, on_stop: Optional[Callable[[int], None]] = None) -> None:
        self.on_stop = on_stop
        self.received: Optional[int] = None
        self.at_monotonic: Optional[float] = None
        self._old: dict[signal.Signals, _Handler] = {}

    def install(self) -> "StopSignals":
        for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: Optional[FrameType]) -> None:
        if self.received is None:
            self.received = signum
            self.at_monotonic = time.monotonic()
        if self.on_stop is not None:
            self.on_stop(signum)

    @property
    def stop_requested(self) -> bool:
        return self.received is not None

    def restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}
