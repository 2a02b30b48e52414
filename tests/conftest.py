"""Shared fixtures. The tests mirror the package (tests/gnc, drivers, flight, sim, app,
commands); helpers shared across them (link_vectors.py) live here, on sys.path."""
import sys
from pathlib import Path

import pytest

from falco_fsw import config

sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="session")
def cfg():
    return config.load()


@pytest.fixture(scope="session")
def paper_pair(cfg):
    """One paper-flight pair (seed 1) shared by the tests that read it."""
    from falco_fsw.app.scenarios import run_scenario
    return run_scenario(cfg, "paper-flight", seed=1)
