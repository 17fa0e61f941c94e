"""The compiled node loop (ffplanner/native): built by the install, and the same to the
last bit as the Python loop over Pinocchio's calls, at seeded random states of the
shipped robots (a 4-DOF cart, the 6-DOF Kinova, the 7-link chain)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from factories import ROOT, serial_task

import ffplanner
from ffplanner import native

ROBOTS = ["serial_cart", "kinova_elastic", "chain7_elastic"]


def test_the_install_built_the_extension():
    # the README's install compiles it (a C++ compiler is on every machine it supports)
    assert native.available(), native.UNAVAILABLE


def _states(model, N, seed):
    rng = np.random.default_rng(seed)
    Q = np.array([pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq)) for _ in range(N)])
    return Q, rng.standard_normal((N, model.nv)), rng.standard_normal((N, model.nv))


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_compiled_loop_is_the_python_loop(robot):
    system = ffplanner.load_task(ROOT / "robots" / robot / "task.yaml").problem.system
    model, data = system.model, system.data
    N, nv = 23, model.nv
    Q, V, A = _states(model, N, seed=7)
    joints = np.array([1, model.njoints - 1], dtype=np.int64)
    out = [np.full((N, nv, nv), np.nan) for _ in range(3)]
    tau, J, T = np.full((N, nv), np.nan), np.full((N, 6, nv), np.nan), np.full((N, 2, 4, 4), np.nan)
    native.rnea_derivatives(model, data, Q, V, A, *out, tau, J, joints, T)
    for k in range(N):
        dq, dv, M = pin.computeRNEADerivatives(model, data, Q[k], V[k], A[k])
        M = np.triu(M) + np.triu(M, 1).T  # Pinocchio fills the upper triangle
        for got, want in zip(out, (dq, dv, M), strict=True):
            assert np.array_equal(got[k], want)
        assert np.array_equal(tau[k], data.tau) and np.array_equal(J[k], data.J)
        for i, j in enumerate(joints):
            assert np.array_equal(T[k, i], data.oMi[int(j)].homogeneous)


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_compiled_forward_dynamics_is_pinocchios(robot):
    system = ffplanner.load_task(ROOT / "robots" / robot / "task.yaml").problem.system
    model, data = system.model, system.data
    Q, V, TAU = _states(model, 17, seed=3)
    acc = native.aba(model, data, Q, V, 10.0 * TAU)
    for k in range(len(Q)):
        assert np.array_equal(acc[k], pin.aba(model, data, Q[k], V[k], 10.0 * TAU[k]))


def test_a_wrong_shape_is_refused_by_name():
    system = serial_task().problem.system
    model, data = system.model, system.data
    N, nv = 4, model.nv
    Q, V, A = _states(model, N, seed=1)
    bad = np.zeros((N, nv + 1, nv))
    with pytest.raises(ValueError, match="DQ"):
        native.rnea_derivatives(
            model,
            data,
            Q,
            V,
            A,
            bad,
            np.zeros((N, nv, nv)),
            np.zeros((N, nv, nv)),
            np.zeros((N, nv)),
            np.zeros((N, 6, nv)),
            np.zeros(0, dtype=np.int64),
            np.zeros((N, 0, 4, 4)),
        )


def test_plans_agree_with_and_without_the_extension(monkeypatch):
    """The serial plan on its given grid: the same iterations and the same plan whether
    the node evaluation runs compiled or in Python."""
    task = serial_task()
    compiled = ffplanner.plan(task)
    monkeypatch.setattr(native, "EXTENSION", None)
    assert not native.available()
    python = ffplanner.plan(task)
    assert compiled.iterations == python.iterations
    assert np.array_equal(compiled.u, python.u) and compiled.objective == python.objective
