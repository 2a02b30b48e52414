"""A stand-in for smbus2.SMBus: the same methods with the same signatures, devices
attached by 7-bit address, and the faults a driver must survive.

Errors are the ones the Linux i2c-dev driver gives: a device that does not
acknowledge raises ``OSError(errno.EREMOTEIO)`` (121, "Remote I/O error") — the
symptom of a NACK, a missing chip or a clock-stretch timeout on the Raspberry Pi.
Block reads and writes keep smbus2's 32-byte limit and its ValueError.

A device is any object with ``read(register, length) -> bytes`` and
``write(register, data: bytes) -> None`` (the chip models in sim/bno055_chip.py and
sim/mpu6050_chip.py), addressed with the register pointer semantics of both chips:
a write of one byte sets the pointer, a read continues from it.
"""
from __future__ import annotations

import ctypes
import errno
import os
from typing import TYPE_CHECKING, Optional, Protocol, Sequence

from smbus2 import i2c_msg

if TYPE_CHECKING:
    import random

I2C_SMBUS_BLOCK_MAX = 32      # smbus2 / linux i2c.h
I2C_M_RD = 0x0001             # linux i2c.h: read message flag

__all__ = ["FakeSMBus", "I2cDevice", "I2C_SMBUS_BLOCK_MAX"]


class I2cDevice(Protocol):
    def read(self, register: int, length: int) -> bytes: ...
    def write(self, register: int, data: bytes) -> None: ...


def _nack() -> OSError:
    return OSError(errno.EREMOTEIO, os.strerror(errno.EREMOTEIO))


class FakeSMBus:
    """``FakeSMBus(bus=1)``; ``attach(address, device)``; fault injection by address."""

    def __init__(self, bus: int | str | None = 1) -> None:
        self.bus = bus
        self.fd = None if bus is None else -1
        self._devices: dict[int, I2cDevice] = {}
        self._pointer: dict[int, int] = {}
        self._nack_burst: dict[int, int] = {}
        self._vanished: set[int] = set()
        self._nack_p: dict[int, tuple[float, random.Random]] = {}
        self.transactions = 0                  # every call that reached the bus
        self.nacks = 0                         # of which answered by a NACK
        self.closed = False

    # ---------------------------------------------------------------- set-up, faults
    def attach(self, address: int, device: I2cDevice) -> None:
        if not 0x03 <= address <= 0x77:
            raise ValueError(f"7-bit I2C address 0x03..0x77 expected, got {address:#x}")
        self._devices[address] = device
        self._pointer[address] = 0

    def detach(self, address: int) -> None:
        self._devices.pop(address, None)

    def nack_next(self, address: int, count: int) -> None:
        """The next ``count`` transactions to ``address`` are not acknowledged."""
        self._nack_burst[address] = self._nack_burst.get(address, 0) + int(count)

    def stop_nacks(self, address: int) -> None:
        """End a burst given by ``nack_next`` (and any random NACKs)."""
        self._nack_burst.pop(address, None)
        self._nack_p.pop(address, None)

    def nack_randomly(self, address: int, probability: float, seed: int = 0) -> None:
        """Each transaction to ``address`` fails with this probability (a marginal bus,
        the Pi's clock-stretching trouble); 0 turns it off."""
        if not 0.0 <= probability <= 1.0:
            raise ValueError(f"probability 0..1 expected, got {probability!r}")
        import random
        self._nack_p[address] = (probability, random.Random(seed))

    def vanish(self, address: int) -> None:
        """The device stops answering for good (a broken wire, a brown-out)."""
        self._vanished.add(address)

    def reappear(self, address: int) -> None:
        self._vanished.discard(address)

    def freeze(self, address: int, frozen: bool = True) -> None:
        """The device keeps answering, with data that no longer change (a hung sensor)."""
        dev = self._devices.get(address)
        if dev is None or not hasattr(dev, "frozen"):
            raise ValueError(f"no chip model that can freeze at address {address:#04x}")
        dev.frozen = frozen

    # ----------------------------------------------------------------- internals
    def _device(self, address: int, force: Optional[bool] = None) -> I2cDevice:
        if self.closed:
            raise OSError(errno.EBADF, os.strerror(errno.EBADF))
        self.transactions += 1
        if self._nack_burst.get(address, 0) > 0:
            self._nack_burst[address] -= 1
            self.nacks += 1
            raise _nack()
        rnd = self._nack_p.get(address)
        if rnd is not None and rnd[0] > 0.0 and rnd[1].random() < rnd[0]:
            self.nacks += 1
            raise _nack()
        dev = self._devices.get(address)
        if dev is None or address in self._vanished:
            self.nacks += 1
            raise _nack()
        return dev

    @staticmethod
    def _check_byte(name: str, value: int) -> int:
        if not isinstance(value, int) or not 0 <= value <= 0xFF:
            raise ValueError(f"{name} must be an integer 0..255, got {value!r}")
        return value

    # ------------------------------------------------------- smbus2.SMBus methods
    def open(self, bus: int | str) -> None:
        self.bus = bus
        self.closed = False

    def close(self) -> None:
        self.closed = True

    def __enter__(self) -> FakeSMBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def read_byte_data(self, i2c_addr: int, register: int, force: Optional[bool] = None) -> int:
        self._check_byte("register", register)
        return self._device(i2c_addr, force).read(register, 1)[0]

    def write_byte_data(self, i2c_addr: int, register: int, value: int, force: Optional[bool] = None) -> None:
        self._check_byte("register", register)
        self._check_byte("value", value)
        self._device(i2c_addr, force).write(register, bytes((value,)))

    def read_word_data(self, i2c_addr: int, register: int, force: Optional[bool] = None) -> int:
        self._check_byte("register", register)
        data = self._device(i2c_addr, force).read(register, 2)
        return data[0] | (data[1] << 8)       # SMBus words are little-endian

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int,
                            force: Optional[bool] = None) -> list[int]:
        if length > I2C_SMBUS_BLOCK_MAX:
            raise ValueError(f"Desired block length over {I2C_SMBUS_BLOCK_MAX} bytes")
        self._check_byte("register", register)
        return list(self._device(i2c_addr, force).read(register, length))

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: Sequence[int],
                             force: Optional[bool] = None) -> None:
        length = len(data)
        if length > I2C_SMBUS_BLOCK_MAX:
            raise ValueError(f"Data length cannot exceed {I2C_SMBUS_BLOCK_MAX} bytes")
        self._check_byte("register", register)
        for v in data:
            self._check_byte("data byte", v)
        self._device(i2c_addr, force).write(register, bytes(data))

    def i2c_rdwr(self, *i2c_msgs: i2c_msg) -> None:
        """Combined transactions: a write sets the register pointer (and writes any
        further bytes), a read continues from the pointer. The whole set is one
        transfer: a NACK anywhere fails it, as the kernel reports it."""
        for msg in i2c_msgs:
            if not isinstance(msg, i2c_msg):
                raise TypeError(f"i2c_rdwr takes smbus2.i2c_msg objects, got {type(msg).__name__}")
        for msg in i2c_msgs:
            addr = msg.addr
            dev = self._device(addr)
            if msg.flags & I2C_M_RD:
                data = dev.read(self._pointer.get(addr, 0), msg.len)
                ctypes.memmove(msg.buf, bytes(data), msg.len)
                self._pointer[addr] = (self._pointer.get(addr, 0) + msg.len) & 0xFF
            else:
                raw = bytes(msg)
                if not raw:
                    continue
                self._pointer[addr] = raw[0]
                if len(raw) > 1:
                    dev.write(raw[0], raw[1:])
                    self._pointer[addr] = (raw[0] + len(raw) - 1) & 0xFF
