"""A repeated plan of the same task is the same plan (iterate by iterate), and a changed
task (a moved path, another grid) is planned from its own data, whatever was planned
before it in the same process."""

from __future__ import annotations

import numpy as np
import yaml
from factories import SERIAL_DIR, given_grid_task

from ffplanner.planner import plan


def _trace(res):
    """What must repeat exactly: the SQP's iterates, the plan and its outputs."""
    hist = [(h.objective, h.constraint_violation, h.stationarity, h.step_length) for h in res.history]
    return hist, res.objective, res.q, res.u, res.y


def _moved_task(tmp_path, dy: float):
    """The serial task with the tip's half circle moved up by ``dy`` [m]."""
    task = yaml.safe_load((SERIAL_DIR / "task.yaml").read_text())
    task["system"] = str(SERIAL_DIR / "system.yaml")
    task["paths"]["tip"]["center"][1] += dy
    task["horizon"]["nodes"] = 60
    path = tmp_path / f"moved_{dy}.yaml"
    path.write_text(yaml.safe_dump(task))
    return given_grid_task(path)


def _same(a, b) -> bool:
    ta, tb = _trace(a), _trace(b)
    arrays = zip(ta[2:], tb[2:], strict=True)
    return ta[0] == tb[0] and ta[1] == tb[1] and all(np.array_equal(x, y) for x, y in arrays)


def test_a_repeated_plan_is_the_same_plan(tmp_path):
    task = _moved_task(tmp_path, 0.0)
    first, again = plan(task), plan(task)
    assert first.converged and again.converged
    assert _same(first, again)


def test_a_changed_task_is_planned_from_its_own_data(tmp_path):
    base, moved = _moved_task(tmp_path, 0.0), _moved_task(tmp_path, 0.05)
    moved_alone = plan(moved)
    plan(base)  # whatever the base task leaves behind must not reach the moved one
    moved_after = plan(moved)
    assert _same(moved_alone, moved_after)
    # the moved plan follows the moved path, not the base one
    assert moved_after.residuals["max_servo_error"] < 1e-8
    assert np.abs(moved_after.y_des[:, 2] - plan(base).y_des[:, 2]).max() > 0.04
    # another grid: a plan of its own size, on its own path
    finer = plan(given_grid_task(tmp_path / "moved_0.05.yaml").override(nodes=61))
    assert len(finer.t) == 61 and finer.converged
    assert np.abs(finer.y - finer.y_des).max() < 1e-8
