"""Arms of example-robot-data on which the SQP used to stop short with default settings
(docs/any-urdf.md, docs/solver.md): set up by scripts/arms.py as a user would, planned
with defaults, the plan must end ``converged`` and meet the bars."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from factories import assert_pd_bars, midpoint_zigzag

import ffplanner

ROOT = Path(__file__).resolve().parents[1]


def _arm_task(name: str, folder: Path, pre: float, post: float, rest: str | None) -> Path:
    """The task scripts/arms.py writes for ``name`` (its pre/post-actuation given: the
    horizon advice it derives for them)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import arms
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    arm = arms.ARMS[name]
    return arms.write(name, arm, arms.derive(arm), folder, pre, post, rest)


@pytest.mark.slow
def test_talos_arm_converges_where_the_exact_step_lost_to_a_crawling_gauss_newton(tmp_path):
    """TALOS left arm, joint 2 elastic, a pose output, no rest rows: the third grid
    (285 nodes) stalled 45 iterations on steps of 1/512 – 1/1024 (the exact step, accepted
    but shorter, kept the damped strategy untried) and ended at the iteration cap."""
    task = ffplanner.load_task(_arm_task("talos_left_arm", tmp_path, 0.3, 0.5, None))
    r = ffplanner.plan(task)
    assert r.converged, (r.status, [(lv.nodes, lv.iterations, lv.status) for lv in r.accuracy.levels])
    assert np.all(midpoint_zigzag(r.u) <= 0.15), midpoint_zigzag(r.u)
    assert_pd_bars(r, task, ["tool", "tool_rot"])
