"""The firmware's C core through ctypes (no pty): the C decoder counts exactly as the
Python one on the shared vectors and on random streams; the failsafe tick by tick."""
from __future__ import annotations

import shutil

import pytest
from hypothesis import given, settings, strategies as st

from falco_fsw import config
from falco_fsw.drivers import protocol as P
from falco_fsw.sim.msp430 import STATS, load_core

from link_vectors import load

VEC = load()
COUNTERS = ("frames_ok", "crc_errors", "len_errors", "resyncs", "dropped_bytes")


@pytest.fixture(scope="module")
def core():
    lib, tmp = load_core()
    yield lib
    shutil.rmtree(tmp, ignore_errors=True)


def _c_counters(lib, data: bytes) -> dict:
    lib.falco_fw_init()
    for b in data:
        lib.falco_fw_rx_byte(b)
    return {n: int(lib.falco_fw_stat(STATS.index(n))) for n in COUNTERS}


@pytest.mark.parametrize("s", VEC["streams"], ids=lambda s: s["name"])
def test_c_core_counts_the_vector_streams_as_the_file_says(core, s):
    assert _c_counters(core, s["bytes"]) == s["counters"]


_frame = st.builds(lambda seq, t, pl: P.encode(seq, t, pl), st.integers(0, 255), st.integers(0, 255),
                   st.binary(max_size=P.MAX_PAYLOAD))
_piece = st.one_of(_frame, st.binary(max_size=40), st.sampled_from([b"\xa5", b"\xa5\x5a", b"\xa5\x5a\x20",
                                                                   b"\xa5\x5a\x03"]))


@settings(max_examples=300, deadline=None)
@given(pieces=st.lists(_piece, max_size=8), flips=st.lists(st.integers(0, 10_000), max_size=3))
def test_c_and_python_decoders_agree_on_any_stream(core, pieces, flips):
    data = bytearray(b"".join(pieces))
    for f in flips:
        if data:
            data[f % len(data)] ^= 1 << (f % 8)
    py = P.Decoder()
    py.feed(bytes(data))
    assert _c_counters(core, bytes(data)) == {k: v & 0xFFFF for k, v in py.counters().items()}


def _frame_in(lib, seq, msg_type, payload=b""):
    for b in P.encode(seq, msg_type, payload):
        lib.falco_fw_rx_byte(b)


def test_failsafe_tick_by_tick_on_the_host_core(core):
    cfg = config.load().link
    core.falco_fw_init()
    _frame_in(core, 0, P.T_ARM, P.key_payload(cfg.arm_key))
    for _ in range(round(cfg.arm_warning_s * 1e3)):
        core.falco_fw_tick_1ms()
    assert core.falco_fw_armed()
    _frame_in(core, 1, P.T_VALVE, P.valve_payload((500, 600, 700, 800), core.falco_fw_stat(STATS.index("session"))))
    failsafe_ticks = round(cfg.failsafe_s * 1e3)
    for tick in range(1, failsafe_ticks):
        core.falco_fw_tick_1ms()
        assert [core.falco_fw_duty(v) for v in range(4)] == [500, 600, 700, 800], tick
    core.falco_fw_tick_1ms()
    assert [core.falco_fw_duty(v) for v in range(4)] == [0, 0, 0, 0]
    assert [core.falco_fw_host_pwm(v) for v in range(4)] == [0, 0, 0, 0]
    assert core.falco_fw_flags() & P.F_FAILSAFE and core.falco_fw_armed()


def test_the_arm_key_lockout_is_what_the_software_says(core):
    """protocol.ARM_MAX_WRONG_KEYS / ARM_LOCKOUT_MS mirror the firmware's constants (the
    host's messages name them): driven through the real core tick by tick."""
    key = config.load().link.arm_key
    core.falco_fw_init()

    def result():
        return core.falco_fw_stat(STATS.index("last_result"))
    for k in range(1, P.ARM_MAX_WRONG_KEYS + 1):
        assert not core.falco_fw_flags() & P.F_LOCKED_OUT
        _frame_in(core, k, P.T_ARM, P.key_payload(key ^ k))
        assert result() == P.R_BAD_KEY
    assert core.falco_fw_flags() & P.F_LOCKED_OUT and core.falco_fw_host_buzzer()
    _frame_in(core, 10, P.T_ARM, P.key_payload(key))
    assert result() == P.R_LOCKED_OUT and not core.falco_fw_flags() & (P.F_ARMING | P.F_ARMED)
    for _ in range(P.ARM_LOCKOUT_MS - 1):
        core.falco_fw_tick_1ms()
    _frame_in(core, 11, P.T_ARM, P.key_payload(key))
    assert result() == P.R_LOCKED_OUT
    core.falco_fw_tick_1ms()
    assert not core.falco_fw_flags() & P.F_LOCKED_OUT and not core.falco_fw_host_buzzer()
    _frame_in(core, 12, P.T_ARM, P.key_payload(key))
    assert result() == P.R_OK and core.falco_fw_flags() & P.F_ARMING
