"""The MSP430 image: built by `make -C firmware/msp430` (the top-level `make test` does it
first), within the 4 KiB flash / 256 B RAM budget, and the budget check really fails."""
from __future__ import annotations

import re
import subprocess

from falco_fsw.sim.msp430 import FW_DIR

ELF = FW_DIR / "build" / "msp430" / "falco_fw.elf"


def _make(*args):
    return subprocess.run(["make", "-s", "-C", str(FW_DIR), *args], capture_output=True, text=True, timeout=120)


def test_image_fits_and_the_size_is_printed():
    out = _make("all")
    assert out.returncode == 0, out.stdout + out.stderr
    m = re.search(r"flash (\d+) / 4096 bytes, static RAM (\d+) / 256 bytes", out.stdout)
    assert m, out.stdout
    assert 0 < int(m.group(1)) <= 4096 and 0 < int(m.group(2)) <= 256


def test_over_budget_fails_the_build():
    out = _make("size", "FLASH_BUDGET=1024")
    assert out.returncode != 0 and "over budget" in out.stdout


def test_vector_table_and_reset_entry():
    out = subprocess.run(["llvm-objdump", "-s", "-j", ".vectors", str(ELF)], capture_output=True, text=True)
    rows = [line.split() for line in out.stdout.splitlines() if line.startswith(" ffe") or line.startswith(" fff")]
    raw = bytes.fromhex("".join("".join(r[1:5]) for r in rows))
    assert len(raw) == 32, out.stdout
    vec = [raw[i] | raw[i + 1] << 8 for i in range(0, 32, 2)]
    syms = subprocess.run(["llvm-nm", str(ELF)], capture_output=True, text=True).stdout
    addr = {s.split()[2]: int(s.split()[0], 16) for s in syms.splitlines() if len(s.split()) == 3}
    assert vec[15] == addr["_reset"]                                   # 0xFFFE
    assert vec[7] == addr["uart_rx"] and vec[8] == addr["ta0_compare"] and vec[9] == addr["ta0_period"]
    assert all(v == addr["__isr_trap"] for i, v in enumerate(vec) if i not in (7, 8, 9, 15))


def test_another_arm_key_rebuilds_the_image_and_the_host_library(tmp_path):
    """`make ARM_KEY=0x...` after a build with the default key must not flash the old key:
    the key is compiled in, the objects' sources did not change."""
    import ctypes
    key = 0x5EC2E7A1
    inc, fresh = tmp_path / "incremental", tmp_path / "fresh"
    for args in ((f"B={inc}", "all", "host"), (f"B={inc}", "all", "host", f"ARM_KEY={key:#x}"),
                 (f"B={fresh}", "all", f"ARM_KEY={key:#x}")):
        out = _make(*args)
        assert out.returncode == 0, out.stdout + out.stderr
    hex_inc = (inc / "msp430" / "falco_fw.hex").read_text()
    assert hex_inc == (fresh / "msp430" / "falco_fw.hex").read_text(), "the incremental build kept the old key"
    lib = ctypes.CDLL(str(inc / "host" / "libfalco_fw.so"))
    lib.falco_fw_host_arm_key.restype = ctypes.c_uint32
    assert lib.falco_fw_host_arm_key() == key
    before = (inc / "msp430" / "falco_fw.elf").stat().st_mtime_ns
    assert _make(f"B={inc}", "all", f"ARM_KEY={key:#x}").returncode == 0
    assert (inc / "msp430" / "falco_fw.elf").stat().st_mtime_ns == before, "the same key must not rebuild"
