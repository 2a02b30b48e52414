"""Register-level model of an InvenSense MPU-6050 (register map RM-MPU-6000A),
fed by the simulated vehicle's noisy truth.

Kept: WHO_AM_I (optionally wrong), power-up asleep (PWR_MGMT_1 = 0x40) with data
registers frozen at zero until woken, DEVICE_RESET (registers back to reset values,
chip busy 100 ms), full-scale ranges from GYRO_CONFIG / ACCEL_CONFIG, the sample
rate 1 kHz (8 kHz with the DLPF off) / (1 + SMPLRT_DIV), big-endian data with the
accelerometer, temperature and gyro contiguous from 0x3B, saturation at full scale,
a frozen sensor. The DLPF's group delay (4.8 ms at DLPF_CFG 3) is not modelled.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable

import numpy as np

from falco_fsw.sim.imu_chip import ChipClock, ChipModel, ImuTruth, put_int16

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from falco_fsw.drivers.imu import Mounting

_SMPLRT_DIV, _CONFIG, _GYRO_CONFIG, _ACCEL_CONFIG = 0x19, 0x1A, 0x1B, 0x1C
_INT_PIN_CFG, _INT_ENABLE, _INT_STATUS = 0x37, 0x38, 0x3A
_ACCEL_XOUT_H, _TEMP_OUT_H, _GYRO_XOUT_H = 0x3B, 0x41, 0x43
_SIGNAL_PATH_RESET, _USER_CTRL, _PWR_MGMT_1, _PWR_MGMT_2 = 0x68, 0x6A, 0x6B, 0x6C
_WHO_AM_I = 0x75
_WRITABLE = {_SMPLRT_DIV, _CONFIG, _GYRO_CONFIG, _ACCEL_CONFIG, _INT_PIN_CFG, _INT_ENABLE,
             _SIGNAL_PATH_RESET, _USER_CTRL, _PWR_MGMT_1, _PWR_MGMT_2}
_GYRO_LSB_PER_DPS = (131.0, 65.5, 32.8, 16.4)     # FS_SEL 0..3
_ACCEL_LSB_PER_G = (16384.0, 8192.0, 4096.0, 2048.0)  # AFS_SEL 0..3
_G = 9.80665
_RESET_S = 0.100


class MPU6050Chip(ChipModel):
    def __init__(self, source: Callable[[], ImuTruth], clock: ChipClock, mounting: Mounting | ArrayLike | None = None,
                 *, who_am_i: int = 0x68, temperature_degc: float = 25.0) -> None:
        self.who_am_i = who_am_i
        self.temperature_degc = temperature_degc
        super().__init__(source, clock, mounting)

    def reset_registers(self) -> None:
        self.regs[:] = bytes(256)
        self.regs[_PWR_MGMT_1] = 0x40    # asleep
        self.regs[_WHO_AM_I] = self.who_am_i

    @property
    def output_rate_hz(self) -> float:   # type: ignore[override]  # the base's constant, from the registers here
        dlpf = self.regs[_CONFIG] & 0x07
        base = 8000.0 if dlpf in (0, 7) else 1000.0
        return base / (1 + self.regs[_SMPLRT_DIV])

    def measuring(self) -> bool:
        return not (self.regs[_PWR_MGMT_1] & 0x40)

    def clear_data(self) -> None:
        pass                              # asleep: the registers keep what they held

    def on_write(self, register: int, value: int) -> bool:
        if register not in _WRITABLE:
            return False
        if register == _PWR_MGMT_1 and value & 0x80:
            self.reset_registers()
            self.busy_for(_RESET_S)
            return True
        self.regs[register] = value
        return True

    def encode(self, truth: ImuTruth) -> None:
        r = self.regs
        fs = (r[_GYRO_CONFIG] >> 3) & 3
        afs = (r[_ACCEL_CONFIG] >> 3) & 3
        acc_c = self.mounting.to_chip(np.asarray(truth.specific_force_mps2, dtype=float))
        gyr_c = self.mounting.to_chip(np.asarray(truth.omega_body_rps, dtype=float))
        acc_lsb = _ACCEL_LSB_PER_G[afs] / _G
        gyr_lsb = _GYRO_LSB_PER_DPS[fs] * 180.0 / math.pi
        for i in range(3):
            put_int16(r, _ACCEL_XOUT_H + 2 * i, acc_c[i] * acc_lsb, big_endian=True)
            put_int16(r, _GYRO_XOUT_H + 2 * i, gyr_c[i] * gyr_lsb, big_endian=True)
        put_int16(r, _TEMP_OUT_H, (self.temperature_degc - 36.53) * 340.0, big_endian=True)
        r[_INT_STATUS] |= 0x01           # DATA_RDY_INT
