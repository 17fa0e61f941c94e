"""Arms of example-robot-data on which the SQP used to stop short with default settings
(docs/any-urdf.md, docs/solver.md): set up by scripts/arms.py as a user would, planned
with defaults, the plan must end ``converged`` and meet the bars."""

from __future__ import annotations

import numpy as np
import pytest
from factories import arm_task, assert_pd_bars, midpoint_zigzag

import ffplanner


@pytest.mark.slow
def test_talos_arm_converges_where_the_exact_step_lost_to_a_crawling_gauss_newton(tmp_path):
    """TALOS left arm, joint 2 elastic, a pose output, no rest rows: the third grid
    (285 nodes) stalled 45 iterations on steps of 1/512 – 1/1024 (the exact step, accepted
    but shorter, kept the damped strategy untried) and ended at the iteration cap."""
    task = ffplanner.load_task(arm_task("talos_left_arm", tmp_path, 0.3, 0.5))
    r = ffplanner.plan(task)
    assert r.converged, (r.status, [(lv.nodes, lv.iterations, lv.status) for lv in r.accuracy.levels])
    assert np.all(midpoint_zigzag(r.u) <= 0.15), midpoint_zigzag(r.u)
    assert_pd_bars(r, task, ["tool", "tool_rot"])
