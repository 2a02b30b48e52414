"""Hostile flight logs through `falco log info` and `falco log export` (cli.main).

A checksum proves a record is whole, not that its writer was ours: a log can come
from a crashed card, a newer or older version, or someone's hand. The logs here start
from one written by the real FlightLogWriter and are then given, with valid checksums
in the writer's own framing: a header whose fields are any JSON; records of any type
carrying any bytes, any JSON event, rows of any floats or the wrong length; or plain
damage (bytes flipped, inserted, cut). The property: exit 0 with output whose lines
are bounded and free of control characters (a log's text reaches a terminal), or one
line on stderr and exit 2; never a traceback; every case within the hang guard.
"""
from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from adv_util import assert_clean, log_header, log_record, real_log, run_cli, run_falco
from falco_fsw.flight import flightlog

MAX_OUTPUT_LINE = 4000
_CONTROL = {chr(c) for c in range(32) if c != 10} | {"\x7f"}
PROPS = settings(max_examples=120, deadline=None, derandomize=True, database=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12)
hostile_text = st.text(max_size=30) | st.sampled_from(["\x1b[2J\x1b[H", "a\nb\rc", "\u202e", "x" * 70_000])


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """(bytes of a real closed log, its header as a dict, the offset of its first record)."""
    p = real_log(tmp_path_factory.mktemp("base") / "base.flog", rows=30,
                 events=[dict(t_s=0.5, kind="transition", from_mode="BOOST", to_mode="RCS", cause="window")])
    data = p.read_bytes()
    (n,) = flightlog._U32.unpack_from(data, len(flightlog.MAGIC))
    start = len(flightlog.MAGIC) + 4
    return data, json.loads(data[start:start + n]), start + n + 4


def _run(tmp_path, data: bytes, what: str) -> None:
    p = tmp_path / "hostile.flog"
    p.write_bytes(data)
    for argv in (["log", "info", str(p)], ["log", "export", str(p), "--csv", str(tmp_path / "out.csv")]):
        rc, out, err = run_cli(argv, label=f"{argv[1]}: {what}")
        assert_clean(rc, out, err, what=f"{argv[1]} {what}")
        for line in out.splitlines():
            assert len(line) <= MAX_OUTPUT_LINE, f"{argv[1]} {what}: a {len(line)}-character line"
            assert not (_CONTROL & set(line)), f"{argv[1]} {what}: control character in {line[:200]!r}"


@PROPS
@given(field=st.sampled_from(["format", "version", "streams", "config", "meta", "created_utc", "software",
                              "extra"]),
       value=json_values)
def test_any_header_field_holds_any_json(tmp_path, base, field, value):
    data, header, first = base
    h = dict(header, **{field: value})
    _run(tmp_path, log_header(h) + data[first:], f"header {field}={value!r}"[:120])


@PROPS
@given(columns=st.lists(st.text(max_size=12) | st.sampled_from(["t_s", "overruns", "compute_s",
                                                                  "accel_x_mps2", "world_t_s"]), max_size=40),
       stream=st.sampled_from(["cycle", "truth", "other"]), drop=st.booleans())
def test_any_stream_table(tmp_path, base, columns, stream, drop):
    """Streams renamed, shortened, emptied: the rows already written no longer fit."""
    data, header, first = base
    streams = dict(header["streams"])
    if drop:
        streams.pop(stream, None)
    else:
        streams[stream] = columns
    _run(tmp_path, log_header(dict(header, streams=streams)) + data[first:], f"streams {stream} {columns!r}"[:120])


@PROPS
@given(header=json_values | st.binary(max_size=40))
def test_the_whole_header_is_anything(tmp_path, base, header):
    data, _, first = base
    _run(tmp_path, log_header(header) + data[first:], f"header {header!r}"[:120])


event_bodies = st.fixed_dictionaries(
    {}, optional={"t_s": json_values | st.floats(), "kind": json_values | st.sampled_from(["transition", "fault"]),
                  "from_mode": json_values | st.sampled_from(["PAD", "BOOST", "RCS"]),
                  "to_mode": json_values | st.sampled_from(["BOOST", "RCS", "COAST"]),
                  "cause": json_values | hostile_text, "liftoff_s": json_values, "text": hostile_text,
                  "stats": json_values})
records = st.one_of(
    st.tuples(st.integers(0, 255), st.binary(max_size=200)),
    st.tuples(st.sampled_from([flightlog.REC_EVENT, flightlog.REC_END]),
              (event_bodies | json_values).map(lambda v: json.dumps(v).encode()[:0xFFFF])),
    st.tuples(st.sampled_from([flightlog.REC_STREAM0, flightlog.REC_STREAM0 + 1]),
              st.lists(st.floats(width=64), min_size=1, max_size=64).map(
                  lambda xs: b"".join(flightlog.struct.pack("<d", x) for x in xs))))


@PROPS
@given(recs=st.lists(records, min_size=1, max_size=8), closed=st.booleans())
def test_records_with_valid_checksums_and_any_contents(tmp_path, base, recs, closed):
    data, _, _ = base
    body = data if closed else data[:data.rfind(b"\xfa\x1c")]       # without its closing record
    _run(tmp_path, body + b"".join(log_record(t, p) for t, p in recs), f"records {recs!r}"[:120])


damage = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, 10**9), st.integers(1, 255)),
    st.tuples(st.just("cut"), st.integers(0, 10**9), st.just(0)),
    st.tuples(st.just("insert"), st.integers(0, 10**9), st.binary(min_size=1, max_size=64)),
    st.tuples(st.just("markers"), st.integers(0, 10**9), st.integers(1, 3000)),
    st.tuples(st.just("delete"), st.integers(0, 10**9), st.integers(1, 500)))


@PROPS
@given(ops=st.lists(damage, min_size=1, max_size=5))
def test_any_damage(tmp_path, base, ops):
    data = bytearray(base[0])
    for op, at, arg in ops:
        at %= len(data) + 1
        if op == "flip" and at < len(data):
            data[at] ^= arg
        elif op == "cut":
            del data[at:]
        elif op == "insert":
            data[at:at] = arg
        elif op == "markers":               # record starts announcing 65535 bytes: the resync's worst
            data[at:at] = b"\xfa\x1c\xff\xff" * arg
        elif op == "delete":
            del data[at:at + arg]
        if not data:
            break
    _run(tmp_path, bytes(data), f"damage {ops!r}"[:120])


def test_log_plot_refuses_a_log_without_the_columns_it_draws(tmp_path, base):
    """plot is the slow reader (matplotlib): a few hand-picked logs, not a property."""
    data, header, first = base
    cases = {"no cycle": dict(header["streams"]), "no thrust": dict(header["streams"])}
    cases["no cycle"].pop("cycle")
    cases["no thrust"]["cycle"] = ["t_s", "mode"]
    for what, streams in cases.items():
        p = tmp_path / "p.flog"
        p.write_bytes(log_header(dict(header, streams=streams)) + data[first:])
        rc, out, err = run_cli(["log", "plot", str(p), "--out", str(tmp_path / "plots")], label=f"plot {what}")
        assert_clean(rc, out, err, ok=(), what=what)
    p = tmp_path / "seed.flog"
    p.write_bytes(log_header(dict(header, meta={"seed": "not a number"})) + data[first:])
    rc, out, err = run_cli(["log", "plot", str(p), "--out", str(tmp_path / "plots")], label="plot bad seed")
    assert_clean(rc, out, err, ok=(), what="bad seed")


@pytest.mark.parametrize("value", [1e308, float("inf"), -1e300])
def test_log_plot_of_rows_matplotlib_cannot_scale_is_one_line(tmp_path, value):
    """Whole records of absurd numbers: matplotlib cannot place ticks on 1e308."""
    import numpy as np
    fields = flightlog.cycle_fields(4)
    p = tmp_path / "absurd.flog"
    w = flightlog.FlightLogWriter(p, {"cycle": fields})
    for i in range(30):
        row = np.full(len(fields), value)
        row[0] = 0.02 * i
        w.write(0, row)
    w.close()
    # a child process: numpy's overflow warnings would be lines of stderr there, not here
    res = run_falco(["log", "plot", str(p), "--out", str(tmp_path / "plots")], label=f"plot {value}")
    assert_clean(res.returncode, res.stdout, res.stderr, what=f"plot {value}")
