"""The rigid guess solved for all nodes together is the node-by-node guess: the same
inverse-kinematics branch, the same statics, velocities, accelerations and controls."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from factories import given_grid_task

from ffplanner.transcription.guess import rigid_guess
from ffplanner.transcription.guess_nodes import solve_all_nodes
from ffplanner.transcription.nlp import transcribe

ROBOTS = Path(__file__).resolve().parents[1] / "robots"


def _nlp(robot: str, **overrides):
    task = given_grid_task(ROBOTS / robot / "task.yaml").override(**overrides)
    return transcribe(task.problem, task.transcription), task.problem.seed


@pytest.mark.parametrize(
    "robot, overrides",
    [
        ("serial_cart", {}),  # no gravity: the spring stays at rest
        ("serial_cart", {"nodes": 1600}),
        ("ur5_static", {}),  # gravity: the statics of the elastic elbow
        ("chain7_elastic", {}),  # six elastic joints, one output component
    ],
)
def test_the_all_nodes_solve_gives_the_node_by_node_guess(robot, overrides):
    nlp, seed = _nlp(robot, **overrides)
    ref = rigid_guess(nlp, seed, node_by_node=True)
    zr = nlp.split(ref)
    solved = solve_all_nodes(nlp, zr["q"][0])
    assert solved is not None  # the plain case: the all-nodes solve applies
    Q = solved[0]
    assert np.abs(Q - zr["q"]).max() < 1e-11
    z = nlp.split(rigid_guess(nlp, seed))
    for block in ("q", "v", "qdd", "a", "u"):
        scale = max(1.0, float(np.abs(zr[block]).max()))
        assert np.abs(z[block] - zr[block]).max() < 1e-9 * scale, block


def test_a_guess_far_from_the_branch_is_left_to_the_node_by_node_solve():
    """Started on the other elbow branch, the all-nodes solve would follow that branch:
    the start of the first node decides it, as for the node-by-node solve."""
    nlp, seed = _nlp("serial_cart")
    zr = nlp.split(rigid_guess(nlp, seed, node_by_node=True))
    other = nlp.split(rigid_guess(nlp, {"joint1": 0.7, "joint2": -1.4}, node_by_node=True))
    assert np.abs(other["q"] - zr["q"]).max() > 0.5  # the seed picks the branch
    solved = solve_all_nodes(nlp, other["q"][0])
    assert solved is not None
    assert np.abs(solved[0] - other["q"]).max() < 1e-11


def test_a_model_it_does_not_cover_falls_back_to_the_node_by_node_solve():
    # a revolute joint stored as (cos, sin): the all-nodes solve is for vector spaces
    nlp, seed = _nlp("serial_cart_continuous")
    assert solve_all_nodes(nlp, nlp.system.q_rest.copy()) is None
    x = rigid_guess(nlp, seed)
    assert np.abs(x - rigid_guess(nlp, seed, node_by_node=True)).max() == 0.0


@pytest.mark.parametrize("robot, nodes", [("serial_cart", 12), ("serial_cart", 60), ("z1_elastic", 30)])
def test_the_guess_on_a_graded_or_coarse_grid_is_the_node_by_node_guess(robot, nodes):
    """Whichever way the guess is solved (all nodes together, or node by node where the
    sweep's steps are too long to trust), it is the node-by-node guess."""
    task = given_grid_task(ROBOTS / robot / "task.yaml").override(nodes=nodes)
    t = task.problem.reference.horizon.times
    graded = t[0] + (t[-1] - t[0]) * np.linspace(0.0, 1.0, nodes) ** 1.5  # steps grow 3x and more
    problem = task.problem.with_grid(graded)
    nlp = transcribe(problem, task.transcription)
    ref = rigid_guess(nlp, problem.seed, node_by_node=True)
    x = rigid_guess(nlp, problem.seed)
    assert np.abs(x - ref).max() < 1e-9 * max(1.0, float(np.abs(ref).max()))
