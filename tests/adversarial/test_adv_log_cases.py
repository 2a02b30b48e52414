"""Issue 14, findings 5 and 6, flight logs: a quadratic torn-tail scan, and checksummed
records with odd contents, through the real reader and `falco log`."""
from __future__ import annotations

import json

import pytest

from adv_util import assert_clean, case, log_header, log_record, real_log, run_cli
from falco_fsw.flight import flightlog


def _torn_run_log(path) -> bytes:
    """A real log, then 64 KiB of record starts each announcing a 65535-byte payload
    (each runs past the end of the file), then one whole event: the torn-tail test
    used to rescan everything after each of those starts."""
    real_log(path, rows=5, close=False)
    head = path.read_bytes()
    junk = b"\xfa\x1c\xff\xff" * (64 * 1024 // 4)
    tail = log_record(flightlog.REC_EVENT, json.dumps({"t_s": 9.0, "kind": "note", "text": "after"}).encode())
    path.write_bytes(head + junk + tail)
    return junk


def test_log_info_on_a_long_run_of_false_record_starts_is_linear(tmp_path):
    p = tmp_path / "torn.flog"
    junk = _torn_run_log(p)
    with case("read: torn run", seconds=20):
        d = flightlog.read(p)
    assert d.events[-1]["text"] == "after"          # the whole record after the run is kept
    assert d.recovery.torn_tail_bytes == 0
    assert sum(n for _, n, why in d.recovery.dropped if why == "corrupt") == len(junk)
    rc, out, err = run_cli(["log", "info", str(p)], label="torn run")
    assert_clean(rc, out, err, what="torn run")


@pytest.mark.parametrize("header", [[1, 2, 3], b"{not json", b"\xff\xfe", "a string",
                                    {"format": "falco-flight-log", "version": "1", "streams": {}},
                                    {"format": "falco-flight-log", "version": 1, "streams": []},
                                    {"format": "falco-flight-log", "version": 1, "streams": {"cycle": "t_s"}}])
def test_log_info_on_a_checksummed_but_odd_header_is_one_line(tmp_path, header):
    p = tmp_path / "odd.flog"
    p.write_bytes(log_header(header))
    for argv in (["log", "info", str(p)], ["log", "export", str(p), "--csv", str(tmp_path / "x.csv")]):
        rc, out, err = run_cli(argv, label=f"odd header {argv[1]}")
        assert_clean(rc, out, err, ok=(), what=str(header)[:40])
        assert "odd.flog" in err


@pytest.mark.parametrize("payload", [b"[1, 2]", b"\"text\"", b"17", b"null",
                                     b'{"t_s": "soon", "kind": "fault"}', b'{"kind": "fault"}',
                                     b'{"t_s": 1.0, "kind": ["x"]}', b"[" * 5000 + b"]" * 5000,
                                     b'{"t_s": 1, "kind": "x", "n": ' + b"9" * 5000 + b"}", b"\xff{}"])
def test_log_info_on_an_odd_event_drops_it_and_says_so(tmp_path, payload):
    p = tmp_path / "ev.flog"
    real_log(p)
    p.write_bytes(p.read_bytes() + log_record(flightlog.REC_EVENT, payload))
    rc, out, err = run_cli(["log", "info", str(p)], label="odd event")
    assert_clean(rc, out, err, what=repr(payload[:40]))
    assert "malformed" in out
