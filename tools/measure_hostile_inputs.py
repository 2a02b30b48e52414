#!/usr/bin/env python3
"""Time and peak memory of `falco` on the worst input each reader accepts to look at.

Each case is the largest or costliest input within a limit of the readers (the
config's 1 MiB and 20 000 values, the flight log's 256 MiB and resync budget, the
replay's 32 MiB), run once as a user would, under /usr/bin/time -v: wall-clock time,
peak resident memory, exit code and the first line of stderr. The figures go to
docs/threat-model.md; nothing here asserts them (the adversarial suite bounds time
and memory by the readers' limits, not by a clock).

    python3 tools/measure_hostile_inputs.py [WORKDIR]
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from falco_fsw import config  # noqa: E402
from falco_fsw.flight import flightlog  # noqa: E402


def _log_with(path: Path, junk: bytes, size: int) -> None:
    """A real one-row log, then junk repeated to size bytes."""
    w = flightlog.FlightLogWriter(path, {"cycle": flightlog.cycle_fields(4)}, config=config.load())
    w.write(0, [0.0] * len(flightlog.cycle_fields(4)))
    w.close()
    with open(path, "ab") as f:
        block = junk * ((1 << 20) // len(junk))
        while f.tell() < size:
            f.write(block[:size - f.tell()])


def cases(d: Path) -> list[tuple[str, list[str]]]:
    vehicle = (ROOT / "config" / "falco4.yaml").read_text()
    out = []
    p = d / "bomb.yaml"         # 9 levels of 9 aliases: 387 million values unexpanded
    p.write_text("vehicle:\n  name:\n" + "\n".join(
        [f"    - &a0 [{', '.join(['lol'] * 9)}]"] +
        [f"    - &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 9)]) + "\n")
    out.append(("config: anchor bomb, 9 levels of 9", ["check-config", str(p)]))
    p = d / "nodes.yaml"        # just under 1 MiB of one flat list: refused at 20 000 values
    p.write_text(vehicle.replace("  name: FALCO-4\n", "  name: [" + "0, " * 340_000 + "0]\n", 1))
    out.append((f"config: {p.stat().st_size >> 10} KiB flat list", ["check-config", str(p)]))
    p = d / "comments.yaml"     # just under 1 MiB of comments: read and scanned whole
    p.write_text(vehicle + ("# " + "x" * 98 + "\n") * (((1 << 20) - len(vehicle.encode()) - 1000) // 101))
    out.append((f"config: {p.stat().st_size >> 10} KiB, mostly comments", ["check-config", str(p)]))
    out.append(("config: /dev/zero", ["check-config", "/dev/zero"]))
    for name, junk in (("65535-byte record starts", b"\xfa\x1c\xff\xff"),
                       ("empty event starts", b"\xfa\x1c\x00\x00\x01"),
                       ("markers", b"\xfa\x1c")):
        p = d / f"log-{len(junk)}.flog"
        _log_with(p, junk, flightlog.MAX_LOG_BYTES - 4096)
        out.append((f"log info: 256 MiB of {name}", ["log", "info", str(p)]))
    p = d / "imu_log.txt"       # 32 MiB of records: the largest replay accepted
    rec = (ROOT / "tests" / "data" / "flyarocket-2015" / "imu_log.txt").read_text().splitlines()
    t0 = float(rec[0].split()[0])
    with open(p, "w") as f:
        k = 0
        while f.tell() < (32 << 20) - 400:
            cells = rec[k % len(rec)].split()
            cells[0] = f"{t0 + 20000 * k:.0f}"
            f.write(" ".join(cells) + "\n")
            k += 1
    out.append((f"replay: 32 MiB, {k} records", ["replay", str(p), "--out", str(d / "replay-out")]))
    return out


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tmp)
        env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
        print("| input | exit | wall s | peak RSS MiB | first line of stderr |\n|---|---|---|---|---|")
        for label, argv in cases(d):
            r = subprocess.run(["/usr/bin/time", "-v", sys.executable, "-m", "falco_fsw.cli", *argv],
                               capture_output=True, text=True, errors="replace", env=env)
            wall = re.search(r"Elapsed \(wall clock\) time.*: (?:(\d+):)?(\d+):([\d.]+)", r.stderr)
            secs = (int(wall.group(1) or 0) * 3600 + int(wall.group(2)) * 60 + float(wall.group(3))) if wall else -1
            rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", r.stderr).group(1)) / 1024
            code = re.search(r"Exit status: (\d+)", r.stderr)
            first = next((ln for ln in r.stderr.splitlines() if not ln.startswith("\t")
                          and "Command exited" not in ln), "")
            print(f"| {label} | {code.group(1) if code else '?'} | {secs:.2f} | {rss:.0f} | {first[:90]} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
