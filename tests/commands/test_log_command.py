"""`falco log info` and `falco log export --csv` on a synthetic flight log, whole and damaged."""
from __future__ import annotations

import csv

import numpy as np

from falco_fsw import config
from falco_fsw.cli import main
from falco_fsw.commands import log as logcmd
from falco_fsw.flight import flightlog
from falco_fsw.flight.flightlog import FlightLogWriter

FIELDS = flightlog.cycle_fields(4)


def _flight(path, n=300, close=True):
    w = FlightLogWriter(path, {"cycle": FIELDS, "truth": ["t_s", "altitude_m", "deviation_deg"]},
                        config=config.load(), meta={"scenario": "unit"})
    row = np.zeros(len(FIELDS))
    for i in range(n):
        t = i * 0.02
        row[0], row[1] = t, i
        row[FIELDS.index("overruns")] = i // 100
        row[FIELDS.index("compute_s")] = 50e-6
        row[FIELDS.index("accel_x_mps2")] = 88.0 if 50 <= i < 90 else 9.81
        w.write(0, row)
        w.write(1, (t, 2.0 * i, 0.1 * i))
    for t, a, b, cause in [(0.0, "SAFE", "PAD", "armed"), (1.0, "PAD", "BOOST", "liftoff"),
                           (1.84, "BOOST", "COAST", "burnout"), (5.0, "COAST", "RCS", "window open")]:
        w.event(t, "transition", from_mode=a, to_mode=b, cause=cause, **({"liftoff_s": 1.0} if b == "BOOST" else {}))
    w.event(5.5, "fault", cause="valve link down")
    if close:
        w.close()
    return w


def test_info_prints_the_flight(tmp_path, capsys):
    w = _flight(tmp_path / "a.flog")
    assert main(["log", "info", str(w.path)]) == 0
    out = capsys.readouterr().out
    assert "FALCO-4" in out and "cycle 300" in out and "truth 300" in out
    assert "modes: SAFE -> PAD -> BOOST -> COAST -> RCS" in out
    assert "RCS window: 4.00 s to ? s after liftoff" in out
    assert "fault: valve link down" in out and "loop overruns: 2" in out
    assert "closed cleanly" in out
    s = logcmd.summary(flightlog.read(w.path))
    assert s["liftoff_t_s"] == 1.0 and s["max_specific_force_mps2"] == 88.0 and s["duration_s"] == 5.98


def test_info_on_a_torn_log_says_what_was_dropped(tmp_path, capsys):
    w = _flight(tmp_path / "a.flog")
    data = w.path.read_bytes()
    torn = tmp_path / "torn.flog"
    torn.write_bytes(data[:-7])
    assert main(["log", "info", str(torn)]) == 0
    out = capsys.readouterr().out
    assert "torn tail" in out and "not closed" in out


def test_info_on_garbage_fails_with_the_reason(tmp_path, capsys):
    p = tmp_path / "x.flog"
    p.write_bytes(b"not a log")
    assert main(["log", "info", str(p)]) == 2                    # bad input, as a bad config
    assert "not a falco flight log" in capsys.readouterr().err


def test_export_csv_joins_the_truth(tmp_path):
    w = _flight(tmp_path / "a.flog")
    out = tmp_path / "a.csv"
    assert main(["log", "export", str(w.path), "--csv", str(out)]) == 0
    with open(out) as f:
        rows = list(csv.reader(f))
    assert rows[0][:2] == ["t_s", "cycle"] and rows[0][-2:] == ["truth_altitude_m", "truth_deviation_deg"]
    assert len(rows) == 301
    assert float(rows[11][0]) == 0.2 and float(rows[11][-2]) == 20.0


def test_export_without_matching_truth_exports_the_cycles(tmp_path):
    w = FlightLogWriter(tmp_path / "b.flog", {"cycle": FIELDS, "truth": ["t_s", "altitude_m"]})
    w.write(0, np.zeros(len(FIELDS)))
    w.close()
    names, data = logcmd.joined_table(flightlog.read(w.path))
    assert names == FIELDS and data.shape == (1, len(FIELDS))


def test_export_to_an_unwritable_place_fails(tmp_path, capsys):
    w = _flight(tmp_path / "a.flog", n=3)
    assert main(["log", "export", str(w.path), "--csv", str(tmp_path / "no" / "dir" / "x.csv")]) == 1
    assert "cannot write" in capsys.readouterr().err


# A vehicle's own key, as an operator would set it in /etc/falco/falco.yaml.
SECRET_KEY = 0x5EC2E7A1


def _secret_config():
    text = config.default_path().read_text()
    line = f"arm_key: 0x{config.load().link.arm_key:08X}"
    assert line in text
    return config.load_text(text.replace(line, f"arm_key: 0x{SECRET_KEY:08X}"))


def _key_forms(key: int) -> list[bytes]:
    return [str(key).encode(), f"{key:x}".encode(), f"{key:X}".encode(), key.to_bytes(4, "little"),
            key.to_bytes(4, "big")]


def test_the_arm_key_is_not_in_a_written_log_nor_in_what_log_info_and_export_print(tmp_path, capsys):
    cfg = _secret_config()
    assert cfg.link.arm_key == SECRET_KEY
    w = FlightLogWriter(tmp_path / "k.flog", {"cycle": FIELDS}, config=cfg, meta={"scenario": "key"})
    row = np.zeros(len(FIELDS))
    for i in range(50):
        row[0], row[1] = i * 0.02, i
        w.write(0, row)
    w.event(0.5, "arming", accepted=True, phase="WAITING_MSP430", cause="software armed; arm key sent")
    w.close()
    data = w.path.read_bytes()
    for form in _key_forms(SECRET_KEY):
        assert form not in data, form
    d = flightlog.read(w.path)
    assert d.header["config"]["link"]["arm_key"] == "<redacted>"
    assert d.header["config"]["link"]["baud"] == cfg.link.baud          # the rest is all there
    csv_path = tmp_path / "k.csv"
    assert main(["log", "export", "--csv", str(csv_path), str(w.path)]) == 0
    assert main(["log", "info", str(w.path)]) == 0
    printed = capsys.readouterr()
    shown = (printed.out + printed.err).encode() + csv_path.read_bytes()
    for form in _key_forms(SECRET_KEY)[:3]:
        assert form not in shown, form
    # the configuration still loads from the header (plots, replay), with the default key
    back = logcmd.config_of(d)
    assert back is not None and back.link.arm_key != SECRET_KEY and back.rcs == cfg.rcs
