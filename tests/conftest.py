"""Session fixtures built from the shared factories in ``factories.py``."""

from __future__ import annotations

import pytest
from factories import SERIAL_SYSTEM, SERIAL_TASK, serial_task

import ffplanner


@pytest.fixture(scope="session")
def serial_result() -> ffplanner.Result:
    """The serial reference run at N = 100, ρ∞ = 0.5."""
    return ffplanner.plan(serial_task())


@pytest.fixture(scope="session")
def serial_system() -> ffplanner.System:
    return ffplanner.System.from_file(SERIAL_SYSTEM)


@pytest.fixture(scope="session")
def serial_run_dir(tmp_path_factory):
    """The serial reference run folder, written once per session by ``ffplanner plan``
    (through the CLI, so the plots and the playback page come from the plan hook)."""
    from ffplanner.cli import main

    out = tmp_path_factory.getbasetemp() / "viz-serial-run"
    assert main(["plan", "--tol", "0", str(SERIAL_TASK), "--out", str(out), "--quiet"]) == 0
    return out


@pytest.fixture(scope="session")
def serial_run(serial_run_dir) -> ffplanner.Result:
    """The serial reference run as read back from its folder (what ``view``/``plot`` see)."""
    from ffplanner.viz.run_model import load_run

    return load_run(serial_run_dir)
