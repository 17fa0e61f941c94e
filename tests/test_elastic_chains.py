"""Planar chains with several lightly damped elastic joints and one actuator, generated
(not the shipped chain7): planned with default settings, they must end ``converged`` with
smooth controls, and the replay with PD must deviate at most 1 mm and a tenth of PD alone
(docs/accuracy.md)."""

from __future__ import annotations

import numpy as np
import pytest
from chain_factory import Chain, write_chain
from factories import ROOT, assert_pd_bars, midpoint_zigzag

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


# (task, the relative target): the 5-link chain (c = 40 N m/rad, d = 0.05 N m s/rad)
# with the tolerance alone, and the shipped 7-link chain with its 0.3 m line's target
NON_UNIFORM_PAYS = [
    pytest.param(Chain(5, 40.0, 0.05), 0.0, id="chain5-tolerance"),
    pytest.param(None, None, id="chain7"),
]


@pytest.mark.slow
@pytest.mark.parametrize("chain, rel_tol", NON_UNIFORM_PAYS)
def test_non_uniform_refinement_needs_fewer_nodes_than_uniform(tmp_path, chain, rel_tol):
    """The acceptance bar, for the same tolerance: both modes meet it smooth, the
    non-uniform grid with at least 10 % fewer nodes. The chains' first levels zig-zag
    from the pre-actuation into the motion; uniform refinement halves every step, the
    non-uniform one the steps up to the end of the motion and leaves the post-actuation's
    (the 7-link chain: 351 nodes against 399 when measured, 399 against 399 before; the
    5-link chain 224 against 296; docs/accuracy.md)."""
    from dataclasses import replace

    path = write_chain(tmp_path, chain) if chain else ROOT / "robots" / "chain7_elastic" / "task.yaml"
    task = ffplanner.load_task(path).override(rel_tol=rel_tol)
    plans = {}
    for mode in ("non-uniform", "uniform"):
        plans[mode] = ffplanner.plan(replace(task, accuracy=replace(task.accuracy, refinement=mode)))
    fine, even = plans["non-uniform"], plans["uniform"]
    for res in (fine, even):
        assert res.status is ffplanner.Status.CONVERGED, res.accuracy
        assert np.all(midpoint_zigzag(res.u) <= 0.15)
    assert fine.accuracy.grid == "non-uniform" and even.accuracy.grid == "uniform"
    assert len(fine.t) <= 0.9 * len(even.t), (len(fine.t), len(even.t))


@pytest.mark.slow
def test_a_fine_given_grid_reaches_the_optimum_of_a_coarser_one():
    """The shipped 7-link chain on a given grid of 1600 nodes (``--tol 0``), cold: the
    steps do not resolve its fastest zero-dynamics mode, so the planner starts it from
    the plan on every second node (itself started so). The optimum agrees with the
    800-node one, as two grids of a convergent scheme must, and starts near rest."""
    task = ffplanner.load_task(ROOT / "robots" / "chain7_elastic" / "task.yaml").override(tol=0)
    fine = ffplanner.plan(task.override(nodes=1600))
    ref = ffplanner.plan(task.override(nodes=800))
    assert fine.converged and ref.converged
    assert [c["nodes"] for c in fine.info.continuation] == [401, 801]
    assert all(c["used"] for c in fine.info.continuation)
    assert fine.objective == pytest.approx(ref.objective, rel=1e-3)
    assert np.abs(fine.v[0]).max() < 10 * np.abs(ref.v[0]).max() + 1e-3


@pytest.mark.slow
def test_a_hopeless_crawl_ends_early_as_a_stall(tmp_path):
    """A 10-link chain (c = 50, d = 0.02) on 199 nodes: the steps are far too long for its
    fastest zero-dynamics mode, the SQP tries the exact and the damped Hessians, gives
    both up and crawls at steps of 1/64 or less with the violation near 6. The stall
    stop ends it there (it ran to the cap of 50 before) with the status that sends the
    grid refinement on; with the stop off the same solve crawls to the cap."""
    from dataclasses import replace

    chain = Chain(10, 50.0, 0.02, line=0.3, length=0.15, mass=0.3, nodes=199)
    task = ffplanner.load_task(write_chain(tmp_path, chain)).override(tol=0)
    result = ffplanner.plan(task)
    assert result.status is ffplanner.Status.LINE_SEARCH_FAILED
    solver = result.info.solver
    assert solver is not None and solver.termination == "stall" and result.iterations < 40
    assert solver.strategy_trials >= 2
    off = ffplanner.plan(replace(task, solver=replace(task.solver, stall_iterations=10_000)))
    assert off.status is ffplanner.Status.MAX_ITERATIONS and off.iterations == task.solver.max_iterations
