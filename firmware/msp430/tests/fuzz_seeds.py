#!/usr/bin/env python3
"""Seed corpus for fuzz_parser.c from tests/vectors/link_frames.txt.

Raw mode (first byte 00 disarmed / 01 armed): every vector frame and stream as bytes.
Structured mode (02 / 03): every vector frame as a record [01][n][seq][type][payload]
(03 adds a tick record), and one whole session: arm, command while arming, ticks,
command, disarm, command, with its VALVE records as op 05 (the harness writes the
core's session into them, which no recorded frame can know). Usage: fuzz_seeds.py
VECTORS DIR
"""
import sys
from pathlib import Path


def main(vectors: str, out: str) -> int:
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    rec = {}
    for line in Path(vectors).read_text().splitlines():
        f = line.split()
        if not f or f[0] not in ("F", "S"):
            continue
        name, data = f[1], bytes.fromhex(f[2])
        (d / f"seed-0-{name}").write_bytes(b"\x00" + data)
        (d / f"seed-1-{name}").write_bytes(b"\x01" + data)
        if f[0] == "F":
            payload = b"" if f[5] == "-" else bytes.fromhex(f[5])
            r = bytes((1, 2 + len(payload), int(f[3]), int(f[4], 16))) + payload
            rec[name] = r
            (d / f"seed-2-{name}").write_bytes(b"\x02" + r)
            (d / f"seed-3-{name}").write_bytes(b"\x03" + r + b"\x02\x05")
    def live(name):
        return b"\x05" + rec[name][1:]
    session = [rec["arm_key"], live("valve_mixed"), b"\x02\x01", live("valve_seq255"), rec["disarm"],
               live("valve_zero")]
    (d / "seed-session").write_bytes(b"\x02" + b"".join(session))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
