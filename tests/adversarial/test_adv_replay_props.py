"""Mutated imu_log.txt records through `falco replay`.

The first 60 records of the 2015 ground test (tests/data/flyarocket-2015) are given
any value in any cell (floats of any size up to and past each column's bound, NaN,
text, 5000 digits), cells and lines added or removed, lines out of time order,
non-ASCII bytes, an endless line. The property: a file the loader refuses is one
line naming the file and exit 2 through the CLI; a file it accepts is replayed by
the same functions `falco replay` runs to a report that JSON takes without NaN or
inf and a telemetry file (the plots, a second per run, are drawn for a sample only).
"""
from __future__ import annotations

import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from adv_util import FLYAROCKET, assert_clean, count, hang_guard, run_cli
from falco_fsw import config
from falco_fsw.commands import replay

LINES = FLYAROCKET.read_text(encoding="ascii").splitlines()[:60]
LIMITS = [limit for limit, _ in replay._COLUMN_LIMITS]
CFG = config.load()

odd_tokens = st.sampled_from(["abc", "", "1e309", "-0", "0x10", "1_000", "nan", "Infinity", "+", "9" * 5000,
                               "\u0669", "1e-320"])


def _token_for(col: int):
    """A cell for column col: mostly a number within its bound (the file is accepted and
    replayed), or at and past the bound, or anything at all."""
    limit = LIMITS[col]
    return st.one_of(
        st.floats(-limit, limit).map(repr), st.floats(-limit, limit).map(repr),
        st.sampled_from([0.999, 1.0, 1.001, -1.0, -1.001]).map(lambda f: repr(f * limit)),
        st.floats(allow_nan=True, allow_infinity=True).map(repr), odd_tokens)


cell_edit = st.integers(0, 19).flatmap(
    lambda j: st.tuples(st.just("cell"), st.integers(0, 59), st.just(j), _token_for(j)))
edits = st.one_of(
    cell_edit, cell_edit, cell_edit,
    st.tuples(st.just("drop_cell"), st.integers(0, 59), st.integers(0, 19), st.just("")),
    st.tuples(st.just("add_cell"), st.integers(0, 59), st.just(0), odd_tokens),
    st.tuples(st.just("line"), st.integers(0, 59), st.just(0),
              st.text(st.characters(max_codepoint=126), max_size=40) | st.text(max_size=10)),
    st.tuples(st.just("swap"), st.integers(0, 59), st.integers(0, 59), st.just("")),
    st.tuples(st.just("truncate"), st.integers(0, 3), st.just(0), st.just("")),
    st.tuples(st.just("long_line"), st.integers(0, 59), st.just(0), st.just("1 " * 200_000)))


def _apply(ops) -> list[str]:
    lines = list(LINES)
    for op, i, j, tok in ops:
        i %= max(len(lines), 1)
        if not lines:
            break
        cells = lines[i].split()
        if op == "cell" and cells:
            cells[j % len(cells)] = tok
            lines[i] = " ".join(cells)
        elif op == "drop_cell" and cells:
            del cells[j % len(cells)]
            lines[i] = " ".join(cells)
        elif op == "add_cell":
            lines[i] = lines[i] + " " + tok
        elif op == "line":
            lines.insert(i, tok)
        elif op == "swap":
            j %= len(lines)
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "truncate":
            del lines[i:]
        elif op == "long_line":
            lines.insert(i, tok)
    return lines


def _finite_json(value) -> bool:
    try:
        json.dumps(value, allow_nan=False)
    except ValueError:
        return False
    return True


def _check(tmp_path, text: str, what: str) -> None:
    p = tmp_path / "imu_log.txt"
    p.write_text(text, encoding="utf-8")
    try:
        with hang_guard():
            log = replay.load_flyarocket(p)
    except replay.ReplayFormatError:
        rc, out, err = run_cli(["replay", str(p), "--out", str(tmp_path / "out")], label=f"refused: {what}")
        assert_clean(rc, out, err, ok=(), what=what)
        assert "imu_log.txt" in err
        return
    import time
    t0 = time.perf_counter()
    with hang_guard():
        res = replay.run_replay(CFG, log)
        rep = replay.report(res)
        replay.write_telemetry(tmp_path / "telemetry.csv", res)
    count(f"accepted: {what}", time.perf_counter() - t0)
    assert _finite_json(rep), f"{what}: the report holds NaN or inf: {rep}"


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(ops=st.lists(edits, min_size=1, max_size=4))
def test_any_mutation_of_the_record(tmp_path, ops):
    _check(tmp_path, "\n".join(_apply(ops)) + "\n", repr(ops)[:120])


@pytest.mark.parametrize("raw", [b"\xff\xfe\x00\x01", b"caf\xc3\xa9 " * 20, b"\x00" * 1000,
                                 ("\n".join(LINES[:30]) + "\n\x1b[2J\n").encode()])
def test_bytes_that_are_no_ascii_record(tmp_path, raw):
    p = tmp_path / "imu_log.txt"
    p.write_bytes(raw)
    rc, out, err = run_cli(["replay", str(p), "--out", str(tmp_path / "out")], label=f"bytes {raw[:20]!r}")
    assert_clean(rc, out, err, ok=(), what=repr(raw[:20]))


@pytest.mark.parametrize("col", [2, 5, 17])
def test_values_at_the_column_bounds_run_to_the_end_through_the_cli(tmp_path, col):
    """The whole command, plots included, on a record holding a column's largest value."""
    lines = list(LINES)
    for i in range(5, 60, 7):
        cells = lines[i].split()
        cells[col] = repr(LIMITS[col] * (-1) ** i)
        lines[i] = " ".join(cells)
    p = tmp_path / "imu_log.txt"
    p.write_text("\n".join(lines) + "\n")
    rc, out, err = run_cli(["replay", str(p), "--out", str(tmp_path / "out")], label=f"bounds col {col}",
                           seconds=60)
    assert_clean(rc, out, err, ok=(0, 1), what=f"column {col} at its bound")
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["records"] == 60 and all(math.isfinite(v) for v in rep["record_dt_s"].values())


in_bound_edit = st.integers(1, 19).flatmap(      # column 0, the time stamp, keeps its order
    lambda j: st.tuples(st.just("cell"), st.integers(0, 59), st.just(j),
                        st.floats(-LIMITS[j], LIMITS[j]).map(repr)))


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(ops=st.lists(in_bound_edit, min_size=1, max_size=12))
def test_any_value_within_the_column_bounds_replays_to_a_finite_report(tmp_path, ops):
    """The bounds are the promise: what they accept, the replay turns into a report."""
    p = tmp_path / "imu_log.txt"
    p.write_text("\n".join(_apply(ops)) + "\n")
    log = replay.load_flyarocket(p)                  # accepted, or the bounds are wrong
    _check(tmp_path, p.read_text(), repr(ops)[:120])
    assert len(log.t_s) == 60
