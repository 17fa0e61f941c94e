"""Problem factories shared across tests (import as ``from factories import ...``)."""

from __future__ import annotations

from pathlib import Path

import ffplanner

ROOT = Path(__file__).resolve().parents[1]
SERIAL_DIR = ROOT / "robots" / "serial_cart"
SERIAL_TASK = SERIAL_DIR / "task.yaml"
SERIAL_SYSTEM = SERIAL_DIR / "system.yaml"


def serial_task(**overrides) -> ffplanner.Task:
    """The serial reference task (SPEC §2.1), with command-line style overrides
    (``nodes``, ``rho_inf``, ``formulation``)."""
    return ffplanner.load_task(SERIAL_TASK).override(**overrides)
