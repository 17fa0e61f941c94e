"""Planar chains with several lightly damped elastic joints and one actuator, generated
(not the shipped chain7): planned with default settings, they must end ``converged`` with
smooth controls, and the replay with PD must deviate at most 1 mm and a tenth of PD alone
(docs/accuracy.md)."""

from __future__ import annotations

import numpy as np
import pytest
from chain_factory import Chain, write_chain
from factories import assert_pd_bars, midpoint_zigzag

import ffplanner

CHAINS = [
    Chain(links=5, stiffness=80.0, damping=0.15, line=0.25, motion=1.2),
    Chain(links=5, stiffness=15.0, damping=0.03, line=0.15),
    Chain(links=6, stiffness=40.0, damping=0.08),
]


@pytest.mark.slow
@pytest.mark.parametrize("chain", CHAINS, ids=lambda ch: ch.name)
def test_default_plan_of_an_elastic_chain(tmp_path, chain):
    task = ffplanner.load_task(write_chain(tmp_path, chain))
    result = ffplanner.plan(task)
    assert result.status is ffplanner.Status.CONVERGED, result.accuracy
    assert len(result.t) > chain.nodes  # the task's grid does not resolve the chain
    assert np.all(midpoint_zigzag(result.u) <= 0.15)
    assert_pd_bars(result, task, ["tip"])


@pytest.mark.slow
def test_non_uniform_refinement_needs_fewer_nodes_than_uniform():
    """The acceptance bar, for the same tolerance, on the arm where it pays: the Kinova
    with its elastic elbow (docs/accuracy.md: 195 nodes non-uniform, 3304 uniform).
    Both capped at 800 nodes: the non-uniform plan meets the tolerance smooth within
    them, the uniform one does not (it ends ``unresolved`` at the cap, or needs more
    nodes). On the elastic chains the acceleration regularization made the uniform
    grids meet the tolerance as soon as the non-uniform ones (chain7: 399 = 399)."""
    from dataclasses import replace

    from factories import ROOT

    task = ffplanner.load_task(ROOT / "robots" / "kinova_elastic" / "task.yaml")
    plans = {}
    for mode in ("non-uniform", "uniform"):
        capped = replace(task, accuracy=replace(task.accuracy, max_nodes=800, refinement=mode))
        plans[mode] = ffplanner.plan(capped)
    fine, even = plans["non-uniform"], plans["uniform"]
    assert fine.status is ffplanner.Status.CONVERGED, fine.accuracy
    assert fine.accuracy.grid == "non-uniform" and np.all(midpoint_zigzag(fine.u) <= 0.15)
    if even.status is ffplanner.Status.CONVERGED:
        assert len(even.t) > len(fine.t), (len(even.t), len(fine.t))
    else:  # the cap stopped it above the tolerance
        assert even.status is ffplanner.Status.UNRESOLVED, even.status
        assert max(even.accuracy.estimated_output_error.values()) > even.accuracy.tolerance
