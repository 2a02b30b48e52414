"""Group 6: the MSP430 image's flash and RAM, and the host core's time per received byte.

Sizes: `llvm-size -A` on build/msp430/falco_fw.elf, counted as firmware/msp430/Makefile
counts them (flash = .text + .rodata + .vectors + .data image; static RAM = .data +
.bss), against the issue's budget (4 KiB, 256 B).

Per byte, on the host build of the same C core:
- "ctypes": falco_fw_rx_byte called through ctypes for every byte of a stream of
  valid valve frames (armed, so each frame is decoded, checked and applied) — what
  the emulator pays;
- "C only": the same stream fed by a 10-line C loop (benchmarks/fw_feed.c, compiled
  with the Makefile's host flags together with the core) — the core's own work;
- the ctypes overhead of a call: falco_fw_armed() (no argument, trivial body).
The difference of the first two is the ctypes cost; on the MSP430 the C work is
what matters (16 MHz: ~1000 cycles a byte at 115200 baud, 86.8 µs per byte).
"""
from __future__ import annotations

import ctypes
import os
import re
import shutil
import subprocess
import tempfile

from benchmarks.stats import gc_off, na, now_ns, summary

__all__ = ["run", "sizes"]

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FW = os.path.join(ROOT, "firmware", "msp430")
ELF = os.path.join(FW, "build", "msp430", "falco_fw.elf")
LIB = os.path.join(FW, "build", "host", "libfalco_fw.so")


def _make_var(name: str, default: str) -> str:
    try:
        txt = open(os.path.join(FW, "Makefile")).read()
    except OSError:
        return default
    m = re.search(rf"^{name}\s*\?=\s*(\S+)", txt, re.M)
    return m.group(1) if m else default


def sizes() -> dict:
    if not os.path.exists(ELF):
        raise FileNotFoundError(f"{ELF} missing: run `make -C firmware/msp430`")
    tool = shutil.which("llvm-size") or shutil.which("llvm-size-14")
    if tool is None:
        raise FileNotFoundError("llvm-size not on PATH (Debian package llvm)")
    out = subprocess.run([tool, "-A", ELF], capture_output=True, text=True, check=True).stdout
    sec = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sec[parts[0]] = int(parts[1])
    flash = sum(sec.get(s, 0) for s in (".text", ".rodata", ".vectors", ".data"))
    ram = sec.get(".data", 0) + sec.get(".bss", 0)
    return {"flash": flash, "ram": ram, "sections": sec, "tool": tool}


def _arm_frame() -> bytes:
    from falco_fsw.drivers import protocol as P
    key = int(_make_var("ARM_KEY", "0x464C4B34"), 0)
    return P.encode(1, P.T_ARM, P.key_payload(key))


def _frames(n_frames: int, session: int) -> bytes:
    """Valve frames in the armed core's session (another session's are refused)."""
    from falco_fsw.drivers import protocol as P
    buf = bytearray()
    for k in range(n_frames):
        # n_frames is a multiple of 256: replaying the stream continues the sequence
        # numbers seamlessly (the firmware refuses stale ones)
        d = (k * 37) % 1024
        buf += P.encode((k + 2) & 0xFF, P.T_VALVE, P.valve_payload((d, 1023 - d, d // 2, 0), session))
    return bytes(buf)


def _session(lib) -> int:
    from falco_fsw.sim.msp430 import STATS
    return int(lib.falco_fw_stat(STATS.index("session")))


def _core_lib(path: str):
    lib = ctypes.CDLL(path)
    lib.falco_fw_init.restype = None
    lib.falco_fw_rx_byte.argtypes = [ctypes.c_uint8]
    lib.falco_fw_rx_byte.restype = None
    lib.falco_fw_tick_1ms.restype = None
    lib.falco_fw_armed.restype = ctypes.c_uint8
    lib.falco_fw_take_tx.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
    lib.falco_fw_take_tx.restype = ctypes.c_size_t
    lib.falco_fw_stat.argtypes = [ctypes.c_uint8]
    lib.falco_fw_stat.restype = ctypes.c_uint32
    return lib


def _arm(lib, arm: bytes, warning_ms: int = 7000) -> bool:
    lib.falco_fw_init()
    tx = ctypes.create_string_buffer(256)
    for b in arm:
        lib.falco_fw_rx_byte(b)
    for _ in range(warning_ms + 50):
        lib.falco_fw_tick_1ms()
        lib.falco_fw_take_tx(tx, 256)
    return bool(lib.falco_fw_armed())


def _build_shim(tmp: str) -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("clang")
    if cc is None:
        raise FileNotFoundError("no C compiler (cc)")
    key = _make_var("ARM_KEY", "0x464C4B34")
    out = os.path.join(tmp, "libfw_feed.so")
    src = [os.path.join(FW, "src", "falco_fw.c"), os.path.join(FW, "src", "falco_proto.c"),
           os.path.join(FW, "host", "hal_host.c"), os.path.join(ROOT, "benchmarks", "fw_feed.c")]
    subprocess.run([cc, "-O2", "-std=c11", "-fPIC", "-shared", f"-I{os.path.join(FW, 'include')}",
                    f"-DFALCO_FW_ARM_KEY={key}ul", "-o", out] + src, check=True, capture_output=True)
    return out


def run(quick: bool = False) -> dict:
    out = {}
    try:
        s = sizes()
        out["flash"] = {"value": s["flash"], "n": 1, "unit": "B", "label": "MSP430 image flash (llvm-size -A)",
                        "target": {"value_le": 4096}}
        out["ram"] = {"value": s["ram"], "n": 1, "unit": "B", "label": "MSP430 static RAM (.data + .bss)",
                      "target": {"value_le": 256}}
        out["_meta"] = {"sections": s["sections"]}
    except Exception as exc:
        out["flash"] = na(f"{exc}", label="MSP430 image flash")
        out["ram"] = na(f"{exc}", label="MSP430 static RAM")
        out["_meta"] = {}
    if not os.path.exists(LIB):
        out["rx_ctypes"] = na(f"{LIB} missing: run `make -C firmware/msp430 host`", label="rx byte via ctypes")
        return out
    n_frames = 256 if quick else 80 * 256
    reps = 3 if quick else 15
    arm = _arm_frame()
    lib = _core_lib(LIB)
    if not _arm(lib, arm):
        out["rx_ctypes"] = na("the host core did not arm on the arm frame", label="rx byte via ctypes")
        return out
    stream = _frames(n_frames, _session(lib))
    rx, take = lib.falco_fw_rx_byte, lib.falco_fw_take_tx
    txbuf = ctypes.create_string_buffer(64)
    per_byte = []
    ok0 = lib.falco_fw_stat(0)
    with gc_off():
        for _ in range(reps):
            t0 = now_ns()
            for i, b in enumerate(stream):
                rx(b)
                if (i & 15) == 15:
                    take(txbuf, 64)
            per_byte.append((now_ns() - t0) / len(stream))
    frames_ok = lib.falco_fw_stat(0) - ok0
    rejects = lib.falco_fw_stat(5)
    out["rx_ctypes"] = summary(per_byte, "ns", 1.0, label="host core per byte, via ctypes (as the emulator)")
    armed = lib.falco_fw_armed
    calls = []
    with gc_off():
        for _ in range(reps):
            t0 = now_ns()
            for _i in range(len(stream)):
                armed()
            calls.append((now_ns() - t0) / len(stream))
    out["ctypes_call"] = summary(calls, "ns", 1.0, label="  ctypes call overhead (falco_fw_armed(), loop incl.)")
    with tempfile.TemporaryDirectory(prefix="falco-fw-bench-") as tmp:
        try:
            shim = _core_lib(_build_shim(tmp))
            shim.bench_feed.argtypes = [ctypes.c_char_p, ctypes.c_size_t]
            shim.bench_feed.restype = ctypes.c_size_t
            if not _arm(shim, arm):
                raise RuntimeError("shim core did not arm")
            shim_stream = _frames(n_frames, _session(shim))
            shim_rejects0 = shim.falco_fw_stat(5)
            c_only = []
            for _ in range(reps * 4):
                t0 = now_ns()
                shim.bench_feed(shim_stream, len(shim_stream))
                c_only.append((now_ns() - t0) / len(stream))
            out["rx_c_only"] = summary(c_only, "ns", 1.0, label="host core per byte, C loop (the core's own work)")
            shim_ok = shim.falco_fw_stat(0)
            shim_rejects = shim.falco_fw_stat(5) - shim_rejects0
        except Exception as exc:
            out["rx_c_only"] = na(f"shim build/run failed: {exc}", label="host core per byte, C loop")
            shim_ok = shim_rejects = None
    # FRAMES_OK is a 16-bit counter on the chip: compare modulo 2^16
    out["_meta"].update({"stream_bytes": len(stream), "frames": n_frames,
                         "all_frames_accepted_ctypes": (frames_ok - reps * n_frames) % 65536 == 0,
                         "frames_ok_ctypes": frames_ok,
                         "rejects_ctypes": rejects, "frames_ok_shim": shim_ok, "rejects_shim": shim_rejects,
                         "uart_byte_time_us_at_115200": round(1e6 * 10 / 115200, 1)})
    return out
