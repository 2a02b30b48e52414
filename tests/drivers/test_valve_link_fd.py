"""ValveLink on a plain POSIX pyserial port: the descriptor path (os.read/os.write on
the non-blocking fd) against the same frames through pyserial."""
from __future__ import annotations

import os

import pytest

from falco_fsw.drivers import protocol as P
from falco_fsw.drivers.valve_link import ValveLink, open_port


def _pty():
    master, slave = os.openpty()
    name = os.ttyname(slave)
    os.close(slave)
    os.set_blocking(master, False)
    return master, name


@pytest.fixture
def pty_link():
    """(link, master): a ValveLink on a pty's slave, the master for the MSP430's side."""
    master, name = _pty()
    link = ValveLink(open_port(name))
    yield link, master
    link.close()
    os.close(master)


def _drain(master) -> bytes:
    out = bytearray()
    try:
        while True:
            chunk = os.read(master, 4096)
            if not chunk:
                break
            out += chunk
    except BlockingIOError:
        pass
    return bytes(out)


def test_a_pty_port_takes_the_descriptor_path_and_loop_does_not():
    master, name = _pty()
    link = ValveLink(open_port(name))
    loop = ValveLink(open_port("loop://"))
    try:
        assert link._raw_fd and not loop._raw_fd
    finally:
        link.close()
        loop.close()
        os.close(master)


def test_frames_out_and_in_through_the_descriptor(pty_link):
    link, master = pty_link
    link.command([1, 2, 3, 1023])
    link.shut()
    got = P.Decoder().feed(_drain(master))
    assert [P.decode_message(f) for f in got] == [P.Valve((1, 2, 3, 1023), 0), P.Valve((0, 0, 0, 0), 0)]
    # the MSP430's answer, split across two polls, and a telemetry frame
    st = P.encode_status(9, P.Status(P.F_ARMED, P.R_OK, 1, (0, 0, 0, 0), 0x33))
    os.write(master, st[:4])
    assert link.poll() == []
    tm = P.encode_telemetry(10, P.Telemetry(P.F_ARMED, 1, (0, 0, 0, 0), 2, 0, 0, 0, (512, 513),
                                            0x0102, 1000, 0, 0))
    os.write(master, st[4:] + tm)
    msgs = link.poll()
    assert [type(m) for m in msgs] == [P.Status, P.Telemetry]
    assert link.armed and link.telemetry.pressure_adc == (512, 513)
    assert link.stats.read_errors == 0 and link.stats.write_errors == 0
    assert link.poll() == []                 # nothing waiting: no error either
    assert link.stats.read_errors == 0
    # the session the STATUS named goes into every command after it, shuts included
    assert link.session == 0x33 and link.stats.session_changes == 1
    link.command([5, 0, 0, 0])
    link.shut()
    assert [P.decode_message(f) for f in P.Decoder().feed(_drain(master))] == [
        P.Valve((5, 0, 0, 0), 0x33), P.Valve((0, 0, 0, 0), 0x33)]


def test_a_full_pty_never_blocks_and_keeps_only_the_newest_command(pty_link):
    link, master = pty_link
    # nobody reads the master: the kernel's buffer fills, then writes take nothing
    for k in range(20000):
        link.command([k % 1024] * 4)
        if link._inflight:                   # part of a frame held back: the pty is full
            break
    assert link._inflight, "the pty never filled"
    assert link.stats.write_errors == 0
    link.command([6, 6, 6, 6])               # waits behind the frame on the wire
    before = link.stats.commands_superseded
    link.command([7, 7, 7, 7])               # replaces the one waiting for room
    assert link.stats.commands_superseded == before + 1
    data = _drain(master)
    while True:                               # room again: the newest goes out whole
        link.poll()
        more = _drain(master)
        if not more:
            break
        data += more
    frames = P.Decoder().feed(data)
    assert P.decode_message(frames[-1]) == P.Valve((7, 7, 7, 7), 0)
