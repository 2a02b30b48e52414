"""The flight code on the SIL path, assembled for measurement.

    simulated world (1 ms physics) --truth+noise--> simulated BNO055 registers
      --FakeSMBus--> drivers/bno055 --> flight/imu_port.DriverImuPort
      --> flight/cycle.ControlCycle (EKF, controllers, allocator, valve curve)
      --> valve frames --> pseudo-terminal --> MSP430 (emulator of the C core when
          it is available, else a plain reader that drains the pty master)

Everything here is the project's own code except the last hop's stand-in: when
`falco_fsw.drivers.valve_link.ValveLink` and `falco_fsw.sim.msp430.Msp430Emulator`
exist they are used; otherwise `PtyFrameValves` encodes the same valve frame with
drivers/protocol.py and writes it to the slave side of a pty through pyserial, which
is what ValveLink.command does, and the report says which one ran.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass

from falco_fsw.config import load

__all__ = ["SilRig", "build_sil_rig", "PtyFrameValves", "open_valve_link", "build_cycle"]


class PtyFrameValves:
    """ValvePort: one valve frame per command, written to a pty slave with pyserial."""

    def __init__(self):
        import serial
        from falco_fsw.drivers import protocol
        self._p = protocol
        self.master, slave = os.openpty()
        os.set_blocking(self.master, False)
        self.port_name = os.ttyname(slave)
        self.ser = serial.serial_for_url(self.port_name, 115200, timeout=0, write_timeout=0.05)
        os.close(slave)
        self.seq = 0
        self.commands = 0
        self.kind = "protocol.encode + pyserial write to a pty (ValveLink not available)"

    def command(self, duty_counts) -> None:
        self.seq = (self.seq + 1) & 0xFF
        p = self._p
        self.ser.write(p.encode(self.seq, p.T_VALVE, p.valve_payload(duty_counts, 0)))
        self.commands += 1

    def shut(self) -> None:
        self.command((0, 0, 0, 0))

    def drain(self, t_s: float = 0.0) -> None:
        """The MSP430's side: take the bytes off the master so the pty never fills."""
        try:
            while os.read(self.master, 4096):
                pass
        except (BlockingIOError, OSError):
            pass

    advance_to = drain

    def close(self) -> None:
        try:
            self.ser.close()
        finally:
            os.close(self.master)


class _DrainedLink:
    """The real ValveLink on our own pty (wall-clock loop): the master is drained."""

    def __init__(self, link, pty: PtyFrameValves):
        self.link, self.pty = link, pty
        self.command, self.shut, self.poll = link.command, link.shut, link.poll

    def drain(self, t_s: float = 0.0) -> None:
        self.pty.drain()

    advance_to = drain

    def close(self) -> None:
        try:
            self.link.close()
        finally:
            self.pty.close()


def open_valve_link(cfg, clock=None, world=None):
    """(valve_port, participant_or_None, description).

    SIL (clock and world given): sim/msp430.LinkedValvePort — ValveLink over a pty to
    the emulator of the C core, which drives the world's physics millisecond by
    millisecond and applies its own duties to the world. Wall clock (no clock): the
    real ValveLink writing to a pty whose master we drain. Fallbacks when those are
    not there: protocol.encode + pyserial (PtyFrameValves)."""
    if clock is not None and world is not None:
        try:
            from falco_fsw.sim.msp430 import LinkedValvePort
        except Exception as exc:
            v = PtyFrameValves()
            return v, v, f"{v.kind}; reason: {type(exc).__name__}: {exc}"
        port = LinkedValvePort(world, clock, cfg.link, take_over=False)
        return port, None, "ValveLink -> pty -> sim.msp430.Msp430Emulator (C core drives the world)"
    pty = PtyFrameValves()
    try:
        from falco_fsw.drivers.valve_link import ValveLink, open_port
    except Exception as exc:
        return pty, pty, f"{pty.kind}; reason: {type(exc).__name__}: {exc}"
    pty.ser.close()
    link = ValveLink(open_port(pty.port_name, cfg.link.baud))
    v = _DrainedLink(link, pty)
    return v, v, "drivers.valve_link.ValveLink -> pty (master drained; no emulator in the wall-clock loop)"


def build_cycle(cfg, imu, valves):
    """The flight's ControlCycle (flight/mission.build_cycle when it exists)."""
    try:
        from falco_fsw.flight.mission import build_cycle as bc
        return bc(cfg, imu, valves)
    except ImportError:
        pass
    from falco_fsw.flight.cycle import ControlCycle
    from falco_fsw.gnc.allocation import ThrustAllocator
    from falco_fsw.gnc.control import AttitudeController
    from falco_fsw.gnc.estimator import AttitudeEKF
    from falco_fsw.gnc.valve_curve import ValveCurve
    return ControlCycle(cfg, imu, valves, estimator=AttitudeEKF.from_config(cfg),
                        controller=AttitudeController.from_config(cfg),
                        allocator=ThrustAllocator.from_config(cfg, r_max=cfg.rcs.max_thrust_n),
                        valve_curve=ValveCurve.from_config(cfg.rcs.valve_curve))


class _Delayed:
    """The world seen by the loop: its own time starts at t_start on the SimClock (the
    driver's start-up passes first with the motor not yet lit)."""

    def __init__(self, world, t_start: float):
        self.world, self.t_start = world, t_start

    def advance_to(self, t_s: float) -> None:
        if t_s > self.t_start:
            self.world.advance_to(t_s - self.t_start)

    def __getattr__(self, name):
        return getattr(self.world, name)


@dataclass
class SilRig:
    cfg: object
    world: object
    clock: object
    cycle: object
    imu_rig: object
    valves: object
    msp430: object
    link_kind: str
    noise: object

    def close(self) -> None:
        for obj in (self.valves, self.msp430):
            c = getattr(obj, "close", None)
            if c is not None:
                try:
                    c()
                except Exception:
                    pass


def build_sil_rig(seed: int = 1, cfg=None, *, realtime: bool = False,
                  chip_clock=None) -> SilRig:
    """The SIL chain on a SimClock (realtime=False) or, for the wall-clock loop, with
    the chip timed by time.monotonic and the world frozen on the pad (its 1 ms physics
    would otherwise run inside the loop's period and be charged to the flight code)."""
    from falco_fsw.sim.clock import SimClock
    from falco_fsw.sim.imu_noise import ImuNoiseModel
    from falco_fsw.sim.imu_rig import build_sim_imu
    from falco_fsw.sim.world import World
    cfg = cfg or load()
    world = World(cfg, seed=seed)
    noise = ImuNoiseModel.from_config(cfg, seed + 1000)
    if realtime:
        # chip_clock (sim.imu_chip.StepClock): what times the chip (default: the host's
        # monotonic clock); a stepped clock gives a fresh sample every cycle when cycles
        # run back to back.
        now = chip_clock.now if chip_clock is not None else time.monotonic
        t0 = now()
        truth0 = world.imu_truth()

        def source():
            t = truth0
            return noise.corrupt(type(t)(now() - t0, t.euler_rad.copy(),
                                         t.omega_body_rps.copy(), t.specific_force_mps2.copy()))
        clock = None
        if chip_clock is None:
            rig = build_sim_imu(cfg.imu, source, now, time.sleep)
        else:
            rig = build_sim_imu(cfg.imu, source, now, chip_clock.sleep)
        valves, msp, kind = open_valve_link(cfg)
    else:
        clock = SimClock()

        def source():
            return noise.corrupt(world.imu_truth())
        # The driver's start-up (650 ms of POR) passes on the SimClock first; the motor
        # is lit afterwards, so the flight starts when the loop does.
        rig = build_sim_imu(cfg.imu, source, clock, clock.advance)
        delayed = _Delayed(world, clock.now())
        valves, msp, kind = open_valve_link(cfg, clock, delayed)
        if msp is not None:                     # fallback: no emulator drives the world
            clock.add(delayed)
            clock.add(msp)
    cycle = build_cycle(cfg, rig.port, valves)
    return SilRig(cfg, world, clock, cycle, rig, valves, msp, kind, noise)
