"""`falco bench link`: ping round trips, error counters and firmware facts of the MSP430 link."""
from __future__ import annotations

import statistics
import time
from typing import TYPE_CHECKING, Any, Callable, Optional

if TYPE_CHECKING:
    from falco_fsw.config import Link
    from falco_fsw.drivers.valve_link import ValveLink

__all__ = ["measure", "config_mismatches", "format_report"]

# The report: JSON-like values (numbers, None, nested dicts of counters), printed and saved.
Report = dict[str, Any]


def measure(link: ValveLink, count: int = 50, timeout_s: float = 0.2, pump: Optional[Callable[[], None]] = None,
            telemetry_wait_s: float = 0.35) -> Report:
    rtts: list[float] = []
    lost = 0
    for _ in range(count):
        r = link.ping_wait(timeout_s, pump=pump)
        if r is None:
            lost += 1
        else:
            rtts.append(r)
    t_end = link.clock() + telemetry_wait_s
    while link.telemetry is None and link.clock() < t_end:
        if pump is not None:
            pump()
        else:
            time.sleep(0.001)
        link.poll()
    pong = link.last_pong
    tm = link.telemetry
    return {
        "pings": count, "answered": len(rtts), "lost": lost,
        "rtt_median_ms": 1e3 * statistics.median(rtts) if rtts else None,
        "rtt_max_ms": 1e3 * max(rtts) if rtts else None,
        "rtt_min_ms": 1e3 * min(rtts) if rtts else None,
        "fw_version": pong.fw_version_str if pong else None,
        "fw_version_raw": pong.fw_version if pong else None,
        "arm_warning_ms": pong.arm_warning_ms if pong else None,
        "failsafe_ms": pong.failsafe_ms if pong else None,
        "msp430": None if tm is None else {
            "armed": tm.armed, "arming": tm.arming, "failsafe": tm.failsafe,
            "watchdog_reset": bool(tm.flags & 0x08), "duties": list(tm.duties),
            "frames_ok": tm.frames_ok, "crc_errors": tm.crc_errors, "resyncs": tm.resyncs,
            "rejects": tm.rejects, "tx_dropped": tm.tx_dropped, "uptime_ms": tm.uptime_ms,
            "pressure_adc": list(tm.pressure_adc)},
        "host": link.stats_dict(),
    }


def config_mismatches(report: Report, cfg_link: Link) -> list[str]:
    from falco_fsw.drivers.protocol import FW_VERSION_MIN, version_str
    out: list[str] = []
    v = report.get("fw_version_raw")
    if v is not None and v < FW_VERSION_MIN:
        out.append(f"the MSP430's firmware {version_str(v)} is older than {version_str(FW_VERSION_MIN)}, which "
                   "this software speaks (valve frames carry a session byte): it refuses every valve command; "
                   "reflash it (make -C firmware/msp430 flash)")
    w = report.get("arm_warning_ms")
    if w is not None and abs(w - 1e3 * cfg_link.arm_warning_s) > 0.5:
        out.append(f"link.arm_warning_s is {cfg_link.arm_warning_s} s but the firmware warns {w} ms")
    f = report.get("failsafe_ms")
    if f is not None and abs(f - 1e3 * cfg_link.failsafe_s) > 0.5:
        out.append(f"link.failsafe_s is {cfg_link.failsafe_s} s but the firmware fails safe after {f} ms")
    return out


def format_report(r: Report, label: str) -> str:
    lines = [f"link: {label}"]
    if r["answered"]:
        lines.append(f"ping round trip: median {r['rtt_median_ms']:.2f} ms, max {r['rtt_max_ms']:.2f} ms, "
                     f"min {r['rtt_min_ms']:.2f} ms ({r['answered']}/{r['pings']} answered)")
    else:
        lines.append(f"ping: no answer to {r['pings']} pings")
    if r["fw_version"]:
        lines.append(f"firmware {r['fw_version']}: arm warning {r['arm_warning_ms']} ms, "
                     f"failsafe {r['failsafe_ms']} ms")
    m = r["msp430"]
    if m:
        state = "ARMED" if m["armed"] else "arming" if m["arming"] else "disarmed"
        lines.append(f"MSP430: {state}{', failsafe' if m['failsafe'] else ''}"
                     f"{', last reset by WATCHDOG' if m['watchdog_reset'] else ''}; duties {m['duties']}; "
                     f"uptime {m['uptime_ms'] / 1e3:.1f} s; pressure ADC {m['pressure_adc']}")
        lines.append(f"MSP430 counters: frames ok {m['frames_ok']}, CRC errors {m['crc_errors']}, resyncs "
                     f"{m['resyncs']}, rejects {m['rejects']}, tx dropped {m['tx_dropped']}")
    else:
        lines.append("MSP430: no telemetry")
    h = r["host"]
    d = h["decoder"]
    lines.append(f"host counters: frames sent {h['frames_sent']}, received ok {d['frames_ok']}, CRC errors "
                 f"{d['crc_errors']}, resyncs {d['resyncs']}, dropped bytes {d['dropped_bytes']}, "
                 f"write errors {h['write_errors']}, read errors {h['read_errors']}, seq gaps {h['rx_seq_gaps']}")
    return "\n".join(lines)
