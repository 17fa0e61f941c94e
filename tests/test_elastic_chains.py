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
