"""The one valve decision (flight/valves.py): the table of every input, and the port
that enforces it."""
from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest

from falco_fsw.flight.valves import ValveAuthority, ValveDecision, ValveInputs, decide, stalled

FIELDS = ("mode_live", "sw_armed", "hw_armed", "link_up", "imu_fresh", "stalled", "glue_fault", "inhibited",
          "ended")
GOOD = {"mode_live": True, "sw_armed": True, "hw_armed": True, "link_up": True, "imu_fresh": True,
        "stalled": False, "glue_fault": False, "inhibited": False, "ended": False}
WORDS = {"mode_live": "keeps the valves shut", "sw_armed": "not armed by the operator",
         "hw_armed": "MSP430 not armed", "link_up": "valve link down", "imu_fresh": "no fresh IMU sample",
         "stalled": "loop stalled", "glue_fault": "flight software fault", "inhibited": "inhibited",
         "ended": "mission has ended"}


@pytest.mark.parametrize("values", list(itertools.product((False, True), repeat=len(FIELDS))))
def test_the_table_mode_arming_health_overrun_fault(values):
    """All 512 rows: open only when every condition holds; shut names each one that fails."""
    x = ValveInputs(**dict(zip(FIELDS, values)), mode_name="COAST")
    d = decide(x)
    failing = [f for f in FIELDS if getattr(x, f) != GOOD[f]]
    assert d.open == (not failing)
    assert len(d.reasons) == len(failing)
    for f in failing:
        assert any(WORDS[f] in r for r in d.reasons), (f, d.reasons)
    if not failing:
        assert str(d) == "open"
    elif not x.mode_live:
        assert "mode COAST" in str(d)


def test_stalled_by_overrun_count_or_by_lateness():
    period = 0.02
    assert not stalled(0.0, 0, 3, period)
    assert not stalled(0.059, 2, 3, period)
    assert stalled(0.0, 3, 3, period)            # three periods lost since the last cycle
    assert stalled(0.06, 0, 3, period)           # this cycle itself as late as the failsafe
    assert not stalled(float("nan"), 0, 3, period)


class Link:
    def __init__(self):
        self.sent = []

    def command(self, d):
        self.sent.append(tuple(int(v) for v in d))

    def shut(self):
        self.sent.append("shut")


def test_the_authority_passes_duties_only_while_open_and_shuts_when_the_decision_turns():
    state = dict(GOOD)
    changes = []
    link = Link()
    a = ValveAuthority(link, lambda: ValveInputs(**state), on_change=lambda o, n: changes.append((o.open, n.open)))
    assert not a.open                                   # shut until decided
    a.command(np.array([1, 2, 3, 4]))                   # decides at the command: open
    assert link.sent == [(1, 2, 3, 4)] and a.open
    state["imu_fresh"] = False                          # the read of this cycle failed
    a.command(np.array([5, 6, 7, 8]))
    assert link.sent[-1] == "shut" and a.gated == 1 and not a.open
    state["imu_fresh"] = True
    a.review()
    assert a.open and link.sent[-1] == "shut"           # opening sends nothing by itself
    state["mode_live"] = False
    a.review()                                          # open -> shut: the shut goes at once
    assert link.sent[-1] == "shut" and len(link.sent) == 3
    a.review()                                          # still shut: nothing more to say ...
    assert len(link.sent) == 3
    a.review(send_shut=True)                            # ... unless asked (a mode change, a fault)
    assert len(link.sent) == 4
    assert changes == [(False, True), (True, False), (False, True), (True, False)]


def test_a_failing_report_of_the_change_does_not_cost_the_shut():
    state = dict(GOOD)
    link = Link()

    def broken(old, new):
        raise BrokenPipeError("stdout gone")
    a = ValveAuthority(link, lambda: ValveInputs(**state), on_change=broken)
    a.review()
    state["link_up"] = False
    a.review()
    assert link.sent == ["shut"] and a.errors == 2


def test_a_dead_link_while_shutting_is_counted_not_raised():
    class Dead(Link):
        def shut(self):
            raise OSError(5, "Input/output error")
    a = ValveAuthority(Dead(), lambda: ValveInputs(**GOOD))
    a.review()
    a.shut()
    assert a.errors == 1 and "Input/output error" in a.last_error


def test_no_other_shut_in_the_flight_code():
    """The grep of the issue, as a test: the one `link.shut()` is the authority's; the
    mission only asks the authority; the cycle shuts through its valve port."""
    flight = Path(__file__).resolve().parents[2] / "falco_fsw" / "flight"
    calls = []
    for p in sorted(flight.glob("*.py")):
        for line in p.read_text().splitlines():
            code = line.split("#", 1)[0]
            if re.search(r"\.shut\(\)", code) and "``" not in code:
                calls.append(f"{p.name}: {code.strip()}")
    assert calls == [
        "cycle.py: self.valves.shut()",            # ValvePort: the authority's shut
        "mission.py: self.valves.shut()",          # the authority, when even its inputs failed
        "valves.py: self.link.shut()",             # the one that reaches the MSP430
    ], calls
    assert isinstance(decide(ValveInputs()), ValveDecision)
