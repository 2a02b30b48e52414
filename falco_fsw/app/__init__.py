"""Composition, and nothing else: the one place that knows how to build the system
from a configuration.

- ``app.cycle``     the control cycle (the GNC chain of the paper) on given ports
- ``app.imu``       which IMU: a driver on a real bus, or on a chip model on a fake
                    SMBus; the pad alignment run for the SIL
- ``app.link``      which MSP430: the UART, or the emulated C core on a pty
- ``app.hardware``  the rocket: real devices, control socket, key switch, umbilical
- ``app.sil``       the simulated system: world, IMU rig, MSP430 (emulated or in
                    process), a scripted operator and fault injection, flying the
                    flight mission
- ``app.scenarios`` `falco sim`'s flights, recorded as FlightRuns
- ``app.runlog``    a flight log read back as a FlightRun

Imports run one way: gnc ← drivers ← sim, flight; app imports all four and is
imported only by commands/ and cli.py (tests/test_layers.py walks the imports).
"""
