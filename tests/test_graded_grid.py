"""Grids graded coarse away from the motion (ffplanner.analysis.refine.graded_grid) and
when a refinement whose every level failed starts again on one (next_grid.graded_restart)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from chain_factory import Chain, write_chain
from factories import assert_pd_bars, midpoint_zigzag

import ffplanner
from ffplanner.analysis.accuracy import AccuracyOptions
from ffplanner.analysis.next_grid import DEAD_PHASE, graded_restart, regraded
from ffplanner.analysis.refine import MAX_STEP_RATIO, graded_grid, halved
from ffplanner.problem.paths import Horizon


@pytest.mark.parametrize(
    "pre, motion, post, step, far",
    [
        (0.5, 0.5, 0.5, 0.0015, 0.05),
        (0.3, 1.0, 0.3, 0.001, 0.03),
        (0.0, 1.0, 0.3, 0.01, 0.05),
        (0.5, 0.9, 0.2, 0.002, 0.05),
    ],
)
def test_a_graded_grid_is_fine_in_the_motion_and_grows_smoothly_outside(pre, motion, post, step, far):
    t = graded_grid(pre, motion, post, step, far)
    h = np.diff(t)
    T = pre + motion + post
    assert t[0] == 0.0 and t[-1] == pytest.approx(T, abs=1e-15) and np.all(h > 0)
    for edge in (pre, pre + motion):  # nodes where the motion starts and ends
        assert np.min(np.abs(t - edge)) <= 1e-12
    mid = 0.5 * (t[1:] + t[:-1])
    in_motion = (mid > pre) & (mid < pre + motion)
    assert h[in_motion].max() <= step * (1 + 1e-12)
    assert np.ptp(h[in_motion]) <= 1e-12  # uniform there
    # outside: adjacent steps within the refinement's ratio, none above far (scaled by
    # at most 1 + far / phase to fill the phase)
    for side in (mid < pre, mid > pre + motion):
        hs = h[side]
        if len(hs) > 1:
            r = hs[1:] / hs[:-1]
            assert np.all(np.maximum(r, 1 / r) <= MAX_STEP_RATIO * (1 + 1e-9))
            assert hs.max() <= far * (1 + far / max(pre, post)) * (1 + 1e-9)
    assert len(t) < 1 + T / step  # fewer nodes than the uniform grid of that step


def test_a_graded_grid_refuses_bad_steps():
    with pytest.raises(ValueError, match="step"):
        graded_grid(0.5, 0.5, 0.5, 0.05, 0.01)


def _horizon(pre=0.5, motion=0.5, post=0.5):
    return Horizon(pre=pre, motion=motion, post=post, nodes=100)


def test_a_refinement_that_failed_everywhere_restarts_graded_where_the_phases_are_long():
    acc = AccuracyOptions()
    omega = 800.0  # the 6-link chain's fastest zero-dynamics mode [1/s]: 400 time constants in 0.5 s
    grid = graded_restart(_horizon(), 100, omega, acc)
    assert grid is not None
    h, mid = np.diff(grid), 0.5 * (grid[1:] + grid[:-1])
    in_motion = (mid > 0.5) & (mid < 1.0)
    assert h[in_motion].max() <= 1.5 / 99 / 8 * (1 + 1e-12)  # an eighth of the task's step
    assert h.max() == pytest.approx(0.05, rel=0.15)  # a tenth of the longer phase outside
    assert len(grid) < 1 + 1.5 / h[in_motion].max() / 2  # far fewer than uniform
    # no restart: a slow zero dynamics (or no advice), a given grid, uniform refinement,
    # a grid over the node cap
    assert graded_restart(_horizon(), 100, 0.9 * DEAD_PHASE / 0.5, acc) is None
    assert graded_restart(_horizon(), 100, 0.0, acc) is None
    assert graded_restart(_horizon(), 100, omega, AccuracyOptions(tolerance=0.0)) is None
    assert graded_restart(_horizon(), 100, omega, AccuracyOptions(refinement="uniform")) is None
    assert graded_restart(_horizon(), 100, omega, AccuracyOptions(max_nodes=len(grid) - 1)) is None


def test_a_restarted_refinement_halves_the_motion_and_keeps_the_phases_graded():
    hz = _horizon()
    graded = graded_restart(hz, 100, 800.0, AccuracyOptions())
    assert graded is not None
    t_next = halved(graded)  # what a failed level's next grid would be
    got = regraded(t_next, hz)
    h, mid = np.diff(got), 0.5 * (got[1:] + got[:-1])
    in_motion = (mid > 0.5) & (mid < 1.0)
    assert h[in_motion].max() == pytest.approx(1.5 / 99 / 8 / 2, rel=0.01)  # grid_from_steps rounds
    assert len(got) < len(t_next)
    assert h.max() == pytest.approx(0.05, rel=0.15)
    coarse = np.array([0.0, 0.25, 1.5])  # no interval inside the motion: kept
    assert regraded(coarse, hz) is coarse


@pytest.mark.slow
def test_a_fast_chain_that_fails_on_every_uniform_grid_converges_graded(tmp_path):
    """A 6-link chain, c = 100 N m/rad, d = 0.01 N m s/rad, tip 0.3 m in 0.5 s with 0.5 s
    pre- and post-actuation (zero dynamics up to 798 1/s: 400 time constants in each
    phase), default settings with the node cap at 800: every uniform level fails (100 is
    an oscillating artefact, 199 … 793 stop), the graded restart converges within the
    tolerance, smooth and within the PD bars of docs/accuracy.md."""
    path = write_chain(tmp_path / "chain", Chain(6, 100.0, 0.01, line=0.3, motion=0.5))
    task = ffplanner.load_task(path)
    task = replace(task, accuracy=replace(task.accuracy, max_nodes=800))
    r = ffplanner.plan(task)
    levels = r.accuracy.levels
    uniform = [lv for lv in levels if lv.nodes in (199, 397, 793)]
    assert uniform and all(lv.status != "converged" for lv in uniform)
    assert r.status.value == "converged", r.accuracy.reason
    assert r.accuracy.grid == "non-uniform"
    assert max(r.accuracy.estimated_output_error.values()) <= r.accuracy.tolerance
    assert midpoint_zigzag(r.u).max() <= 0.15
    assert_pd_bars(r, task, ["tip"])
