"""Problem factories shared across tests (import as ``from factories import ...``)."""

from __future__ import annotations

from pathlib import Path

import ffplanner

ROOT = Path(__file__).resolve().parents[1]
SERIAL_DIR = ROOT / "robots" / "serial_cart"
SERIAL_TASK = SERIAL_DIR / "task.yaml"
SERIAL_SYSTEM = SERIAL_DIR / "system.yaml"


def given_grid_task(path, **kwargs) -> ffplanner.Task:
    """A task file loaded on its own grid (``accuracy.tolerance = 0``: no refinement), as the
    tests of a given discretization and the paper's figures need it."""
    return ffplanner.load_task(path, **kwargs).override(tol=0)


def serial_task(**overrides) -> ffplanner.Task:
    """The serial reference task on the paper's uniform grid (no refinement), with
    command-line style overrides (``nodes``, ``rho_inf``, ``formulation``, ``tol``)."""
    return given_grid_task(SERIAL_TASK).override(**overrides)


def midpoint_zigzag(u):
    """The smoothness bar's measure, per actuator: the 95th percentile over the inner nodes
    of ``|u_k − (u_{k−1} + u_{k+1}) / 2|`` relative to ``max |u|`` (written out here,
    independently of the planner's own check, which interpolates on non-uniform grids)."""
    import numpy as np

    dev = np.abs(u[1:-1] - 0.5 * (u[:-2] + u[2:]))
    return np.percentile(dev, 95, axis=0) / np.maximum(np.abs(u).max(axis=0), 1e-300)


def assert_pd_bars(result, task, outputs, samples_per_interval: int = 4) -> None:
    """The feed-forward's bar: replayed with weak PD (kp 100, kd 20), every output of
    ``outputs`` stays within 1e-3 [m or rad] and within a tenth of what PD alone gives."""
    from ffplanner.analysis.replay import ReplayOptions, replay

    system = task.problem.system
    ref = task.problem.with_grid(result.t).reference if samples_per_interval > 1 else None
    opts = dict(kp=100.0, kd=20.0, samples_per_interval=samples_per_interval)
    both = replay(result, system, ReplayOptions(**opts), reference=ref)
    alone = replay(result, system, ReplayOptions(**opts, feedforward=False), reference=ref, check=False)
    for out in outputs:
        dev, pd = both.max_deviation(out), alone.max_deviation(out)
        assert dev <= 1e-3 and dev <= 0.1 * pd, (out, dev, pd)
