"""Robots as users bring them, planned with default settings: the plan is accurate, its
controls smooth, its estimate honest, and it works as a feed-forward under PD."""

from __future__ import annotations

import numpy as np
import pytest
from factories import ROOT, assert_pd_bars, midpoint_zigzag, robot_task_with_rest

import ffplanner
from ffplanner.analysis.replay import ReplayOptions, replay

# a slow module: left out of the fast subset (pytest -m "not slow")
pytestmark = pytest.mark.slow

KINOVA = ROOT / "robots" / "kinova_elastic" / "task.yaml"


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
    assert np.all(midpoint_zigzag(r.u) <= 0.15), midpoint_zigzag(r.u)


def test_kinova_feedforward_works_under_pd_and_the_estimate_is_honest(kinova):
    task, r = kinova
    system = task.problem.system
    assert_pd_bars(r, task, ["hand"], samples_per_interval=1)
    # gravity makes the open loop unstable: the estimate propagates under the plan's
    # own LQR, so it is compared with the LQR replay (the bar is a factor 3)
    assert r.accuracy.propagation == "lqr"
    lqr = replay(r, system, ReplayOptions(lqr=True))
    for name, est in r.accuracy.estimated_output_error.items():
        measured = lqr.max_deviation(name)
        assert measured / 3 <= est <= 3 * measured, (name, est, measured)


def test_kinova_non_uniform_refinement_needs_fewer_nodes_than_uniform(kinova):
    """The acceptance bar on the issue's Kinova: the idle wrist zig-zags on the first 10
    of the 80 nodes (the start transient), so the steps from there to the end of the
    motion are halved and the post-actuation keeps its own; uniform refinement halves
    every step (317 nodes). Both meet the tolerance smooth, the non-uniform grid with at
    least 10 % fewer nodes (246 when measured; docs/accuracy.md)."""
    from dataclasses import replace

    task, fine = kinova
    even = ffplanner.plan(replace(task, accuracy=replace(task.accuracy, refinement="uniform")))
    for res in (fine, even):
        assert res.status is ffplanner.Status.CONVERGED, res.accuracy
        assert np.all(midpoint_zigzag(res.u) <= 0.15)
    assert fine.accuracy.grid == "non-uniform" and even.accuracy.grid == "uniform"
    assert len(fine.t) <= 0.9 * len(even.t), (len(fine.t), len(even.t))


# every task the project ships, planned as `ffplanner plan robots/<name>/task.yaml` would
# (the Kinova is above): the UR5 default plan ended `unresolved` at 538 nodes for a day
# without a test noticing, its idle wrist 3 (max |u| 0.01 N m) zig-zagging at 0.40 on
# 269 nodes and 0.23 on 538, which the persistence threshold of one half took for the
# scheme's own oscillation; it converges at 1076
SHIPPED = sorted(
    p.parent.name for p in (ROOT / "robots").glob("*/task.yaml") if p.parent.name != "kinova_elastic"
)


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_task_converges_with_default_settings(name):
    task = ffplanner.load_task(ROOT / "robots" / name / "task.yaml")
    r = ffplanner.plan(task)
    assert r.status is ffplanner.Status.CONVERGED, r.accuracy.reason if r.accuracy else r.status
    assert r.accuracy is not None and not r.accuracy.oscillations
    assert max(r.accuracy.estimated_output_error.values()) <= task.accuracy.tolerance
    assert np.all(midpoint_zigzag(r.u) <= 0.15), midpoint_zigzag(r.u)


def test_stabilized_rows_with_rest_at_the_start_are_not_repeated():
    """`--stabilized` on the Kinova task (rest: {start: all}): the stabilized rows
    J_y v = ẏ_d = 0 at the first node and the passive velocities at rest already give
    v = 0 there; rows for every velocity repeated five of them, and the rank-deficient
    Jacobian stalled the SQP (unresolved at 2529 nodes, 126 s). Now: converged, at rest."""
    task = ffplanner.load_task(KINOVA).override(stabilized=True)
    nlp = ffplanner.planner.build(task.problem, task.transcription)
    passive = task.problem.system.passive_v
    assert list(nlp.rest_v[0]) == list(passive)  # the rest rows: the passive velocities
    r = ffplanner.plan(task)
    assert r.status is ffplanner.Status.CONVERGED, r.accuracy.reason if r.accuracy else r.status
    assert np.abs(r.v[0]).max() <= 1e-12  # every velocity at rest all the same
    assert max(r.accuracy.estimated_output_error.values()) <= task.accuracy.tolerance


@pytest.mark.slow  # a whole plan: the full suite only
def test_stabilized_rows_on_a_redundant_arm_at_rest_are_not_repeated():
    """robots/panda_redundant with `--stabilized` (six actuators for the hand's three
    position components, rest at both ends): J_y v = 0 there pins three of the actuated
    velocities, chosen where they raise the rank of J_y at the seed pose, and the rest
    rows cover the other four. With rows for all seven the QP failed at the first
    iteration (qp_failed); now the plan converges, at rest at both ends."""
    task = ffplanner.load_task(ROOT / "robots" / "panda_redundant" / "task.yaml").override(stabilized=True)
    nlp = ffplanner.planner.build(task.problem, task.transcription)
    assert all(len(r) == nlp.nv - nlp.ny for r in nlp.rest_v)
    r = ffplanner.plan(task)
    assert r.status is ffplanner.Status.CONVERGED, r.accuracy.reason if r.accuracy else r.status
    assert np.abs(r.v[0]).max() <= 1e-12 and np.abs(r.v[-1]).max() <= 1e-12
    assert max(r.accuracy.estimated_output_error.values()) <= task.accuracy.tolerance


@pytest.mark.parametrize("robot", ["serial_cart", "kinova_elastic"])
def test_end_at_rest_on_an_arm_without_self_motion_keeps_the_passive_rows(tmp_path, robot):
    """`rest: {end: all}` where every actuator is servo-constrained (nu = ny, no closures):
    with the outputs held over the post-actuation the actuated velocities at the last node
    follow from the passive ones, and rows on them made the Jacobian nearly singular
    (serial at N = 100: line_search_failed after 4 iterations, stationarity 1e6;
    Kinova: after 10). The rows are the passive velocities', and the plan on the given
    grid converges as with `end: passive`."""
    task_file = robot_task_with_rest(robot, tmp_path, "{start: all, end: all}")
    task = ffplanner.load_task(task_file).override(tol=0)
    nlp = ffplanner.planner.build(task.problem, task.transcription)
    passive = list(task.problem.system.passive_v)
    assert list(nlp.rest_v[0]) == list(range(nlp.nv)) and list(nlp.rest_v[1]) == passive
    r = ffplanner.plan(task)
    assert r.status is ffplanner.Status.CONVERGED and r.iterations <= 6
    assert np.abs(r.v[-1, passive]).max() <= 1e-12 and np.abs(r.v[0]).max() <= 1e-12


def test_end_at_rest_on_a_redundant_arm_keeps_every_row():
    """robots/panda_redundant (six actuators for three output components): the actuators'
    self-motion is free of the held outputs, so every velocity keeps its row at the last
    node (dropping three of them there let the arm end moving at 0.018 rad/s, 317 nodes
    instead of 159)."""
    task = ffplanner.load_task(ROOT / "robots" / "panda_redundant" / "task.yaml")
    nlp = ffplanner.planner.build(task.problem, task.transcription)
    assert [len(r) for r in nlp.rest_v] == [nlp.nv, nlp.nv]
