"""Robots as users bring them, planned with default settings: the plan is accurate, its
controls smooth, its estimate honest, and it works as a feed-forward under PD."""

from __future__ import annotations

import numpy as np
import pytest
from factories import ROOT

import ffplanner
from ffplanner.analysis.replay import ReplayOptions, replay

# a slow module: left out of the fast subset (pytest -m "not slow")
pytestmark = pytest.mark.slow

KINOVA = ROOT / "robots" / "kinova_elastic" / "task.yaml"


def _zigzag_p95(result) -> np.ndarray:
    """The bar of the accuracy work: the 95th percentile over the nodes of
    |u_k − (u_{k−1} + u_{k+1})/2| relative to max |u|, per actuator (written out here,
    independently of the planner's own check, which interpolates on non-uniform grids)."""
    u = result.u
    dev = np.abs(u[1:-1] - 0.5 * (u[:-2] + u[2:]))
    return np.percentile(dev, 95, axis=0) / np.maximum(np.abs(u).max(axis=0), 1e-300)


@pytest.fixture(scope="module")
def kinova():
    task = ffplanner.load_task(KINOVA)
    return task, ffplanner.plan(task)


def test_kinova_default_plan_is_accurate_and_smooth(kinova):
    task, r = kinova
    acc = r.accuracy
    assert r.status is ffplanner.Status.CONVERGED
    assert max(acc.estimated_output_error.values()) <= task.accuracy.tolerance
    assert acc.nodes > acc.nodes_initial  # the task's 80 nodes do not resolve it
    assert np.all(_zigzag_p95(r) <= 0.15), _zigzag_p95(r)


def test_kinova_feedforward_works_under_pd_and_the_estimate_is_honest(kinova):
    task, r = kinova
    system = task.problem.system
    pd = replay(r, system, ReplayOptions(kp=100.0, kd=20.0))
    pd_alone = replay(r, system, ReplayOptions(kp=100.0, kd=20.0, feedforward=False))
    assert pd.max_deviation("hand") <= 1e-3
    assert pd.max_deviation("hand") <= 0.1 * pd_alone.max_deviation("hand")
    # gravity makes the open loop unstable: the estimate propagates under the plan's
    # own LQR, so it is compared with the LQR replay (the bar is a factor 3)
    assert r.accuracy.propagation == "lqr"
    lqr = replay(r, system, ReplayOptions(lqr=True))
    for name, est in r.accuracy.estimated_output_error.items():
        measured = lqr.max_deviation(name)
        assert measured / 3 <= est <= 3 * measured, (name, est, measured)
