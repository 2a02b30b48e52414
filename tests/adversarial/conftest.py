"""Prints how many hostile cases each adversarial test ran, and its slowest case; with
FALCO_ADV_STATS=FILE also writes them as JSON (the figures of docs/threat-model.md)."""
import json
import os

from adv_util import CASES


def pytest_terminal_summary(terminalreporter):
    if not CASES:
        return
    tr = terminalreporter
    tr.section("adversarial cases")
    for name, e in sorted(CASES.items()):
        tr.write_line(f"{e['cases']:6d}  slowest {e['slowest_s']:6.2f} s  {name}")
    tr.write_line(f"{sum(e['cases'] for e in CASES.values()):6d}  in all")
    path = os.environ.get("FALCO_ADV_STATS")
    if path:
        with open(path, "w", encoding="utf-8") as f:
            json.dump(CASES, f, indent=1, sort_keys=True)
