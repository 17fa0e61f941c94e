"""The compiled node loop (ffplanner/native): built by the install, and the same as the
Python loop over Pinocchio's calls (to rounding, 1e-13 of each array's largest entry) at
seeded random states of shipped robots: a 4-DOF cart with two position
outputs, the 6-DOF Kinova with a position and an orientation output, the UR5 with a full
pose, the Panda with finger positions relative to its hand, the 7-link chain."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from factories import ROOT, serial_task

import ffplanner
from ffplanner import native

ROBOTS = ["serial_cart", "kinova_elastic", "ur5_elastic", "panda_elastic", "chain7_elastic"]


def test_the_install_built_the_extension():
    # the README's install compiles it (a C++ compiler is on every machine it supports)
    assert native.available(), native.UNAVAILABLE


def _states(system, N, seed):
    """Seeded states within 0.5 rad (or m) of the rest configuration: orientation outputs
    stay away from rotations by π, where log3's rounding grows without bound."""
    model, rng = system.model, np.random.default_rng(seed)
    Q = np.array([pin.integrate(model, system.q_rest, rng.uniform(-0.5, 0.5, model.nv)) for _ in range(N)])
    return Q, rng.standard_normal((N, model.nv)), rng.standard_normal((N, model.nv))


def _evaluate(system, Q, V, A, U):
    N, nv, ny = len(Q), system.nv, system.ny
    out = [np.full(s, np.nan) for s in ((N, nv), (N, nv, nv), (N, nv, nv), (N, nv, nv), (N, ny), (N, ny, nv))]
    system.evaluate_nodes(Q, V, A, U, *out)
    return out


def _relative_ur5():
    """A UR5 with a position relative to the forearm and an orientation relative to the
    upper arm (the outputs of tests/test_any_urdf.py's finite-difference check)."""
    from ffplanner.model.load import load_system

    p = {"frame": "tool0", "components": ["x", "y", "z"], "relative_to": "forearm_link"}
    r = {
        "frame": "tool0",
        "kind": "orientation",
        "components": ["x", "y", "z"],
        "relative_to": "upper_arm_link",
        "reference_rpy": [0.2, 0.1, -0.3],
    }
    return load_system("ur5", {"elbow_joint": {"stiffness": 300.0}}, {"p": p, "r": r})


def _system(robot):
    if robot == "ur5 relative":
        return _relative_ur5()
    return ffplanner.load_task(ROOT / "robots" / robot / "task.yaml").problem.system


@pytest.mark.parametrize("robot", [*ROBOTS, "ur5 relative"])
def test_the_compiled_loop_is_the_python_loop(robot, monkeypatch):
    system = _system(robot)
    assert system.kinematics.native_spec is not None
    Q, V, A = _states(system, 23, seed=7)
    U = np.random.default_rng(8).standard_normal((23, system.nu))
    compiled = _evaluate(system, Q, V, A, U)
    monkeypatch.setattr(native, "EXTENSION", None)
    python = _evaluate(system, Q, V, A, U)
    names = ["residual", "dr/dq", "dr/dv", "M", "y", "dy/dq"]
    for name, c, p in zip(names, compiled, python, strict=True):
        # the same Pinocchio calls; the sums around them (frame products in Eigen against
        # numpy, the springs' terms per node against vectorized) differ by rounding
        assert np.all(np.isfinite(c)), name
        scale = max(1.0, float(np.abs(p).max()))
        assert np.allclose(c, p, rtol=0.0, atol=1e-13 * scale), (name, np.abs(c - p).max() / scale)


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_compiled_forward_dynamics_is_pinocchios(robot):
    system = ffplanner.load_task(ROOT / "robots" / robot / "task.yaml").problem.system
    model, data = system.model, system.data
    Q, V, TAU = _states(system, 17, seed=3)
    acc = native.aba(model, data, Q, V, 10.0 * TAU)
    for k in range(len(Q)):
        assert np.array_equal(acc[k], pin.aba(model, data, Q[k], V[k], 10.0 * TAU[k]))


def test_a_wrong_shape_is_refused_by_name():
    system = serial_task().problem.system
    N, nv, ny = 4, system.nv, system.ny
    Q, V, A = _states(system, N, seed=1)
    arrays = [np.zeros(s) for s in ((N, nv, nv + 1), (N, nv, nv), (N, nv, nv), (N, nv), (N, ny), (N, ny, nv))]
    spec = system.kinematics.native_spec
    with pytest.raises(ValueError, match="DQ"):
        native.evaluate_nodes(system.model, system.data, Q, V, A, *arrays, spec)


def test_plans_agree_with_and_without_the_extension(monkeypatch):
    """The serial plan on its given grid: the same iterations and the same plan whether
    the node evaluation runs compiled or in Python."""
    task = serial_task()
    compiled = ffplanner.plan(task)
    monkeypatch.setattr(native, "EXTENSION", None)
    assert not native.available()
    python = ffplanner.plan(task)
    assert compiled.iterations == python.iterations
    assert np.allclose(compiled.u, python.u, rtol=1e-9, atol=1e-9 * np.abs(python.u).max())
    assert abs(compiled.objective - python.objective) <= 1e-12 * abs(python.objective)


@pytest.mark.parametrize("robot", [*ROBOTS, "ur5 relative", "serial_cart_continuous"])
def test_batched_output_second_derivatives_are_the_per_node_ones(robot, monkeypatch):
    """The stabilized rows' ``∂(J v)/∂q`` and ``Σ w_i ∇²y_i``: all nodes at once (the
    orientation and relative rows' central differences in one compiled call) against
    node by node in Python."""
    system = _system(robot)
    Q, V, _ = _states(system, 9, seed=5)
    W = np.random.default_rng(6).standard_normal((9, system.ny))
    dJv, H = system.kinematics.second_derivatives_all(Q, V, W)
    monkeypatch.setattr(native, "EXTENSION", None)
    for k in range(len(Q)):
        dJv_k, H_k = system.output_second_derivatives(Q[k], V[k], W[k])
        # the same central differences of Jacobians equal to 1e-13: their rounding / 2e-6
        assert np.allclose(dJv[k], dJv_k, rtol=0.0, atol=1e-7 * max(1.0, np.abs(dJv_k).max()))
        assert np.allclose(H[k], H_k, rtol=0.0, atol=1e-7 * max(1.0, np.abs(H_k).max()))
