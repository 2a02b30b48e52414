"""Razor AHRS driver over a real pseudo-terminal, against a fake Razor on the master side."""
from __future__ import annotations

import math
import os
import struct
import threading
import time
import tty

import numpy as np
import pytest
import serial

from falco_fsw.drivers import razor
from falco_fsw.drivers.imu import Mounting, rot_xyz
from falco_fsw.flight.imu_port import DriverImuPort
from falco_fsw import config


class FakeRazor(threading.Thread):
    """Answers #s<tok> with #SYNCH<tok>\\r\\n, then streams frames every 20 ms.
    Junk is written before the reply (a stream already running at power-up)."""

    def __init__(self, fd, frames, junk=b"\x01\x02garbage#YPR=1,2,3\r\n", slip_after=None):
        super().__init__(daemon=True)
        self.fd, self.frames, self.junk, self.slip_after = fd, frames, junk, slip_after
        self.commands = b""
        self.stop = threading.Event()
        FAKES.append(self)

    def run(self):
        os.set_blocking(self.fd, False)
        streaming, i = False, 0
        while not self.stop.is_set():
            try:
                self.commands += os.read(self.fd, 256)
            except BlockingIOError:
                pass
            except OSError:
                return
            k = self.commands.rfind(b"#s")
            if k >= 0 and len(self.commands) >= k + 4 and not self.commands.endswith(b"done"):
                tok = self.commands[k + 2:k + 4]
                os.write(self.fd, self.junk + b"#SYNCH" + tok + b"\r\n")
                self.commands += b"done"
                streaming = True
            if streaming and i < len(self.frames):
                data = struct.pack("<6f", *self.frames[i])
                if self.slip_after is not None and i == self.slip_after:
                    data = data[:7]              # a lost chunk: the stream slips
                    streaming = False            # and waits for the next sync
                os.write(self.fd, data)
                i += 1
            time.sleep(0.02)


FAKES: list = []


@pytest.fixture
def pty_pair():
    master, slave = os.openpty()
    tty.setraw(slave)
    port = serial.Serial(os.ttyname(slave), razor.BAUDRATE, timeout=0.05)
    yield master, port
    for f in FAKES:
        f.stop.set()
        f.join(1.0)
    FAKES.clear()
    port.close()
    os.close(master)
    os.close(slave)


# The Razor lying level with its z (down) to the rocket's tail: body x = −razor z,
# body y = razor y, body z = razor x (a proper rotation).
LEVEL_MOUNT = [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]


def test_sync_then_frames_decode_in_body_axes(pty_pair):
    master, port = pty_pair
    yaw, pitch, roll = 40.0, 12.0, -7.0                    # degrees, distinct on purpose
    # at rest the Razor's accelerometer reads minus the specific force (the 2015 log:
    # −9.6 m/s² nose up): level, z down, that is +256 counts on z
    frames = [(yaw, pitch, roll, 3.0, -5.0, 256.0)] * 20
    fake = FakeRazor(master, frames)
    fake.start()
    drv = razor.RazorAHRS(port, Mounting(LEVEL_MOUNT), frame_timeout_s=1.0)
    drv.begin()
    assert b"#ob" in fake.commands and b"#o1" in fake.commands and b"#oe0" in fake.commands
    s = drv.read(time.monotonic())
    # independent of the frame conventions: the nose (−razor z) leaves the vertical by
    # the angle the razor's z leaves "down", cos = cos(pitch) cos(roll); yaw plays no part
    th, ps = s.euler_rad[1], s.euler_rad[2]
    want = math.cos(math.radians(pitch)) * math.cos(math.radians(roll))
    assert math.cos(th) * math.cos(ps) == pytest.approx(want, abs=1e-6)
    # accelerometer: counts to m/s², sign turned to specific force, axes mounted:
    # body x = −z: +1 g nose up; body y = y: +5 counts; body z = x: −3 counts
    k = 9.80665 / 256.0
    assert np.allclose(s.accel_mps2, [9.80665, 5.0 * k, -3.0 * k], atol=1e-6)


def test_slipped_stream_is_rejected_then_resynchronised(pty_pair):
    master, port = pty_pair
    frames = [(1.0, 2.0, 3.0 + 0.1 * i, 0.0, 0.0, 256.0 + (i % 3)) for i in range(60)]
    fake = FakeRazor(master, frames, slip_after=5)
    fake.start()
    drv = razor.RazorAHRS(port, Mounting(np.eye(3)), frame_timeout_s=0.5)
    drv.begin()
    cfg = config.load()
    p = DriverImuPort(drv, cfg.imu, cfg.flight.liftoff_accel_mps2)
    out = [p.read(time.monotonic()) for _ in range(14)]
    assert drv.resyncs >= 1 and p.counters.rejected + p.counters.stale >= 1
    assert any(s.usable for s in out[-4:])
    assert all(np.all(np.isfinite(s.gyro_rps)) for s in out if s.usable)
    fake.stop.set()


def test_no_reply_names_the_port(pty_pair):
    master, port = pty_pair
    drv = razor.RazorAHRS(port, sync_timeout_s=0.2)
    with pytest.raises(razor.ImuDriverError, match="SYNCH"):
        drv.begin()
