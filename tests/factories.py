"""Problem factories shared across tests (import as ``from factories import ...``)."""

from __future__ import annotations

import shutil
import sys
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


def robot_task_with_rest(robot: str, folder: Path, rest: str | None) -> Path:
    """A copy of robots/<robot> in ``folder`` whose task has its ``rest`` replaced by
    ``rest`` (a YAML flow mapping, ``None``: no rest rows); the task file's path."""
    dst = folder / robot
    shutil.copytree(ROOT / "robots" / robot, dst)
    text = "\n".join(ln for ln in (dst / "task.yaml").read_text().splitlines() if not ln.startswith("rest:"))
    (dst / "task.yaml").write_text(text + (f"\nrest: {rest}\n" if rest else "\n"))
    return dst / "task.yaml"


def arm_task(
    name: str, folder: Path, pre: float = 0.3, post: float = 0.3, rest: str | None = None, **changes
) -> Path:
    """The task scripts/arms.py writes for the arm ``name`` of its catalog (``changes``:
    entries replaced, e.g. another ``elastic`` joint; ``pre``/``post`` [s] given: the
    horizon advice the script derives for them)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import arms
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    arm = dict(arms.ARMS[name], **changes)
    return arms.write(name, arm, arms.derive(arm), folder, pre, post, rest)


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
