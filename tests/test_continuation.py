"""Path continuation (ffplanner.cold_start): the reference's extent, when the planner
continues, and a soft chain that fails from the rigid guess and converges continued."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from chain_factory import Chain, write_chain
from factories import assert_pd_bars, midpoint_zigzag, serial_task

import ffplanner
from ffplanner.cold_start import (
    CONTINUATION_MAX_NODES,
    CONTINUATION_MODE_STEP,
    ContinuationBudget,
)
from ffplanner.errors import ConfigError


def test_extent_scales_the_travel_from_the_start():
    """``y_start + e (y − y_start)``, its derivatives ``e ẏ``, ``e ÿ``; 1 is the task."""
    ref = serial_task().problem.reference
    t = np.linspace(0.0, ref.horizon.duration, 37)
    y, yd, ydd = ref(t)
    y0 = ref(np.zeros(1))[0]
    ys, yds, ydds = ref.with_extent(0.3)(t)
    np.testing.assert_allclose(ys, y0 + 0.3 * (y - y0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(yds, 0.3 * yd, rtol=1e-15)
    np.testing.assert_allclose(ydds, 0.3 * ydd, rtol=1e-15)
    assert all(np.array_equal(a, b) for a, b in zip(ref.with_extent(1.0)(t), (y, yd, ydd), strict=True))
    # the grid and the extent travel together
    assert ref.with_extent(0.3).with_horizon(ref.horizon.with_grid(t)).extent == 0.3
    problem = serial_task().problem.with_extent(0.5).with_grid(t)
    assert problem.reference.extent == 0.5 and problem.reference.horizon.nodes == 37
    for bad in (0.0, -0.1, 1.5):
        with pytest.raises(ConfigError, match="reference.extent"):
            ref.with_extent(bad)


def test_budget():
    """Continued: coarse enough grids that nearly resolve the fastest mode, until one
    attempt fails."""
    budget = ContinuationBudget()
    assert budget.allows(CONTINUATION_MAX_NODES, CONTINUATION_MODE_STEP)
    assert not budget.allows(CONTINUATION_MAX_NODES + 1, 0.1)
    assert not budget.allows(100, 1.01 * CONTINUATION_MODE_STEP)
    budget.failed += 1
    assert not budget.allows(100, 0.1)


@pytest.mark.slow
def test_soft_chain_converges_continued(tmp_path):
    """A 9-link chain, c = 5 N m/rad, d = 0.011 N m s/rad, tip 0.19 m in 1.3 s, on 397
    nodes (h ω = 1.3): from the rigid guess the SQP fails; continued it converges, on
    the task's own paths, smooth, and within the PD bars of docs/accuracy.md."""
    path = write_chain(tmp_path / "chain", Chain(9, 5.0, 0.011, line=0.19, motion=1.3))
    task = ffplanner.load_task(path).override(tol=0, nodes=397)
    plain = ffplanner.plan(replace(task, solver=replace(task.solver, path_continuation=False)))
    assert not plain.converged
    continued = ffplanner.plan(task)
    assert continued.converged
    steps = continued.info.path_continuation
    assert steps[0]["extent"] == 0.25 and steps[-1] == {**steps[-1], "extent": 1.0, "status": "converged"}
    assert [s["extent"] for s in steps if s["status"] == "converged"] == sorted(
        {s["extent"] for s in steps if s["status"] == "converged"}
    )
    y_task = task.problem.with_grid(continued.t).reference(continued.t)[0]
    np.testing.assert_allclose(continued.y_des, y_task, rtol=0, atol=1e-15)
    np.testing.assert_allclose(continued.y, y_task, rtol=0, atol=1e-9)  # the task's servo rows
    assert midpoint_zigzag(continued.u).max() <= 0.15
    assert_pd_bars(continued, task, ["tip"])
