"""Planar chains with several lightly damped elastic joints and one actuator, generated
(not the shipped chain7): planned with default settings, they must end ``converged`` with
smooth controls, and the replay with PD must deviate at most 1 mm and a tenth of PD alone
(docs/accuracy.md)."""

from __future__ import annotations

import numpy as np
import pytest
from chain_factory import Chain, write_chain

import ffplanner
from ffplanner.analysis.replay import ReplayOptions, replay

CHAINS = [
    Chain(links=5, stiffness=80.0, damping=0.15, line=0.25, motion=1.2),
    Chain(links=5, stiffness=15.0, damping=0.03, line=0.15),
    Chain(links=6, stiffness=40.0, damping=0.08),
]


def midpoint_zigzag(u: np.ndarray) -> np.ndarray:
    """Per actuator: the 95th percentile over the inner nodes of
    ``|u_k − (u_{k−1} + u_{k+1}) / 2|``, relative to ``max |u|``."""
    dev = np.abs(u[1:-1] - 0.5 * (u[:-2] + u[2:]))
    return np.percentile(dev, 95, axis=0) / np.abs(u).max(axis=0)


@pytest.mark.slow
@pytest.mark.parametrize("chain", CHAINS, ids=lambda ch: ch.name)
def test_default_plan_of_an_elastic_chain(tmp_path, chain):
    task = ffplanner.load_task(write_chain(tmp_path, chain))
    result = ffplanner.plan(task)
    assert result.status is ffplanner.Status.CONVERGED, result.accuracy
    assert len(result.t) > chain.nodes  # the task's grid does not resolve the chain
    assert np.all(midpoint_zigzag(result.u) <= 0.15)
    system = task.problem.system
    ref = task.problem.reference
    both = replay(result, system, ReplayOptions(kp=100.0, kd=20.0, samples_per_interval=4), ref)
    pd = replay(
        result, system, ReplayOptions(kp=100.0, kd=20.0, feedforward=False, samples_per_interval=4), ref
    )
    dev = both.stats["outputs"]["tip"]["max"]
    alone = pd.stats["outputs"]["tip"]["max"]
    assert dev <= 1e-3
    assert dev <= alone / 10
