"""What the register-level IMU chip models share: a 256-byte register file, the
simulated clock, sampling of the truth source at the chip's output rate, a log of
every write (tests check the drivers' init sequences against it) and the faults.

A model is attached to a ``FakeSMBus`` (sim/fake_smbus.py) by address. It is fed by
``source() -> ImuTruth`` — the simulated vehicle's truth already corrupted by the
IMU noise model (sim/imu_noise.py) — and encodes it into its data registers as the
real chip would: in its own axes (through the mounting rotation of the config),
scaled to its LSBs, saturated at its full scale.
"""
from __future__ import annotations

import errno
import math
import os
from typing import TYPE_CHECKING, Callable, Optional, Protocol, Union

import numpy as np

from falco_fsw.drivers.imu import Mounting

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

from falco_fsw.sim.imu_noise import ImuTruth   # the SIM helper's record of the truth

__all__ = ["ImuTruth", "ChipModel", "nack", "ChipClock"]


class _HasNow(Protocol):
    def now(self) -> float: ...


# A chip's clock: an object with now() (a SimClock, the SIL's PadClock) or a callable
# giving seconds (time.monotonic, SimClock.now).
ChipClock = Union[_HasNow, Callable[[], float]]


def nack() -> OSError:
    return OSError(errno.EREMOTEIO, os.strerror(errno.EREMOTEIO))


def _now_fn(clock: ChipClock) -> Callable[[], float]:
    if hasattr(clock, "now"):
        return clock.now
    if callable(clock):
        return clock
    raise TypeError("clock: an object with now() or a callable returning seconds expected")


def put_int16(regs: bytearray, offset: int, value: float, big_endian: bool = False) -> None:
    """Round, saturate at the int16 range (what the chip's ADC path does) and store."""
    v = int(round(value))
    v = 32767 if v > 32767 else (-32768 if v < -32768 else v)
    v &= 0xFFFF
    hi, lo = v >> 8, v & 0xFF
    if big_endian:
        regs[offset], regs[offset + 1] = hi, lo
    else:
        regs[offset], regs[offset + 1] = lo, hi


class ChipModel:
    """Base of the chip models. Subclasses define ``reset_registers()``,
    ``on_write(register, value)``, ``encode(truth)`` and ``measuring()``."""

    output_rate_hz = 100.0
    READ_ONLY: frozenset[int] = frozenset()

    def __init__(self, source: Callable[[], ImuTruth], clock: ChipClock,
                 mounting: Mounting | ArrayLike | None = None) -> None:
        self.source = source
        self.now = _now_fn(clock)
        self.mounting = mounting if isinstance(mounting, Mounting) else Mounting(
            mounting if mounting is not None else np.eye(3))
        self.regs = bytearray(256)
        self.writes: list[tuple[float, int, int]] = []   # (t, register, value), in order
        self.ignored_writes: list[tuple[float, int, int]] = []
        self.frozen = False               # fault: data registers stop updating
        self.reads = 0
        self.samples = 0
        self._next_sample_t: Optional[float] = None
        self._busy_until = -math.inf      # NACK everything until then (boot, reset)
        self.reset_registers()

    # -------------------------------------------------------------- subclass API
    def reset_registers(self) -> None:
        raise NotImplementedError

    def on_write(self, register: int, value: int) -> bool:
        """Apply one register write; False if the chip ignores it in its state."""
        raise NotImplementedError

    def encode(self, truth: ImuTruth) -> None:
        raise NotImplementedError

    def measuring(self) -> bool:
        raise NotImplementedError

    def clear_data(self) -> None:
        raise NotImplementedError

    # ----------------------------------------------------------------- bus side
    def busy_for(self, seconds: float) -> None:
        self._busy_until = max(self._busy_until, self.now() + seconds)

    def _refresh(self) -> None:
        t = self.now()
        if not self.measuring():
            self.clear_data()
            self._next_sample_t = None
            return
        if self.frozen or (self._next_sample_t is not None and t < self._next_sample_t):
            return
        self.encode(self.source())
        self.samples += 1
        period = 1.0 / self.output_rate_hz
        if self._next_sample_t is None or t - self._next_sample_t > period:
            self._next_sample_t = t + period
        else:
            self._next_sample_t += period

    def read(self, register: int, length: int) -> bytes:
        if self.now() < self._busy_until:
            raise nack()
        self.reads += 1
        self._refresh()
        end = register + length
        if end <= 256:
            return bytes(self.regs[register:end])
        return bytes(self.regs[register:]) + bytes(end - 256)

    def write(self, register: int, data: bytes) -> None:
        if self.now() < self._busy_until:
            raise nack()
        for i, value in enumerate(data):
            reg = (register + i) & 0xFF
            t = self.now()
            if reg in self.READ_ONLY or not self.on_write(reg, value):
                self.ignored_writes.append((t, reg, value))
            else:
                self.writes.append((t, reg, value))

    def written(self) -> list[tuple[int, int]]:
        """(register, value) of every accepted write, in order."""
        return [(r, v) for _t, r, v in self.writes]


class StepClock:
    """A minimal simulated clock for the chips alone (bench --sim, tests): time moves
    only when someone sleeps. The full SIL uses sim/clock.py's SimClock instead."""

    def __init__(self, t0: float = 0.0):
        self.t = float(t0)

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            self.t += seconds

    def sleep_until(self, t_s: float) -> None:
        if t_s > self.t:
            self.t = t_s
