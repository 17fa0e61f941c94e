"""Session fixtures built from the shared factories in ``factories.py``."""

from __future__ import annotations

import pytest
from factories import SERIAL_SYSTEM, serial_task

import ffplanner


@pytest.fixture(scope="session")
def serial_result() -> ffplanner.Result:
    """The serial reference run at N = 100, ρ∞ = 0.5."""
    return ffplanner.plan(serial_task())


@pytest.fixture(scope="session")
def serial_system() -> ffplanner.System:
    return ffplanner.System.from_file(SERIAL_SYSTEM)
