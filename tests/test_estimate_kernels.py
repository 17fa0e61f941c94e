"""The accuracy estimate's compiled kernels (ffplanner/native/estimate.cpp, the batched
ABA derivatives of nodes.cpp) against the Python they replace and against SciPy: the
linearization node by node, the matrix exponential, the running transition products and
the adjoint sweep of the contributions."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg as sla
from factories import ROOT, serial_task

import ffplanner
from ffplanner import native
from ffplanner.analysis import accuracy, linearization
from ffplanner.analysis.expm import expm, expm_numpy
from ffplanner.errors import ConfigError

ROBOTS = ["serial_cart", "chain7_elastic", "ur5_elastic", "panda_elastic", "kinova_elastic", "flexible_hub"]


def _system(robot: str):
    return ffplanner.load_task(ROOT / "robots" / robot / "task.yaml").problem.system


def _states(system, N: int, seed: int):
    rng = np.random.default_rng(seed)
    model, rest = system.model, system.q_rest
    Q = np.array([pin.integrate(model, rest, rng.uniform(-0.5, 0.5, system.nv)) for _ in range(N)])
    return Q, rng.standard_normal((N, system.nv)), rng.standard_normal((N, system.nu))


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_batched_linearization_is_the_per_node_one(robot, monkeypatch):
    """Against acceleration_derivatives node by node, and the Python loop (the Kinova's
    continuous joints are not Euclidean: its springs' displacements by ``difference``)."""
    system = _system(robot)
    Q, V, U = _states(system, 11, seed=4)
    t = np.linspace(0.0, 1.0, len(Q))
    lin = linearization.linearize(system, Q, V, 5.0 * U, t)
    monkeypatch.setattr(native, "EXTENSION", None)
    python = linearization.linearize(system, Q, V, 5.0 * U, t)
    assert np.array_equal(lin.A[:, : system.nv], python.A[:, : system.nv])
    data = system.model.createData()
    nv = system.nv
    for k in range(len(Q)):
        dq, dv, du = linearization.acceleration_derivatives(system, data, Q[k], V[k], 5.0 * U[k])
        for name, got, want in (
            ("dq", lin.A[k, nv:, :nv], dq),
            ("dv", lin.A[k, nv:, nv:], dv),
            ("du", lin.B[k, nv:], du),
        ):
            scale = max(1.0, float(np.abs(want).max()))
            assert np.allclose(got, want, rtol=0.0, atol=1e-12 * scale), (name, k)
        assert np.array_equal(lin.A[k, :nv, nv:], np.eye(nv))


def test_the_batched_linearization_matches_finite_differences():
    """∂v̇/∂q, ∂v̇/∂v, ∂v̇/∂u of the chain's forward dynamics (springs and dampers in τ)
    against central differences of Pinocchio's ABA at seeded random states."""
    system = _system("chain7_elastic")
    Q, V, U = _states(system, 3, seed=9)
    lin = linearization.linearize(system, Q, V, U, np.linspace(0.0, 1.0, 3))
    data = system.model.createData()
    nv, step = system.nv, 1e-6

    def f(q, v, u):
        tau = system.A @ u - system.K * (q - system.q_rest) - system.D * v
        return pin.aba(system.model, data, q, v, tau).copy()

    for k in range(3):
        cols = []
        for x, n in ((0, nv), (1, nv), (2, system.nu)):
            for i in range(n):
                args_p = [Q[k].copy(), V[k].copy(), U[k].copy()]
                args_m = [Q[k].copy(), V[k].copy(), U[k].copy()]
                args_p[x][i] += step
                args_m[x][i] -= step
                cols.append((f(*args_p) - f(*args_m)) / (2 * step))
        fd = np.array(cols).T
        analytic = np.hstack([lin.A[k, nv:], lin.B[k, nv:]])
        assert np.allclose(analytic, fd, rtol=0.0, atol=1e-5 * max(1.0, np.abs(fd).max()))


def _random_stack(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    norms = 10.0 ** rng.uniform(-6, 3, 120)
    A = rng.standard_normal((120, 9, 9))
    return A * (norms / np.abs(A).sum(axis=1).max(axis=1))[:, None, None]


@pytest.mark.parametrize("impl", [expm, expm_numpy], ids=["compiled", "numpy"])
def test_expm_is_scipys(impl):
    A = _random_stack(2)
    got = impl(A)
    for k, a in enumerate(A):
        want = sla.expm(a)
        # exp(A) is conditioned like ‖A‖: the two algorithms' roundings differ by about that
        tol = 1e-13 * max(1.0, np.abs(a).sum(axis=0).max()) * np.abs(want).max()
        assert np.abs(got[k] - want).max() <= tol, k


def test_expm_exact_cases_and_non_finite_matrices():
    d = np.diag([-30.0, 0.5, 4.0])
    nil = np.array([[0.0, 2.0, 0.0], [0.0, 0.0, 3.0], [0.0, 0.0, 0.0]])  # exp = I + N + N²/2
    bad = np.full((3, 3), np.inf)
    out = expm(np.stack([d, nil, bad]))
    assert np.allclose(out[0], np.diag(np.exp(np.diag(d))), rtol=1e-14, atol=0.0)
    assert np.allclose(out[1], np.eye(3) + nil + nil @ nil / 2, rtol=0.0, atol=1e-14)
    assert np.isnan(out[2]).all()
    assert np.isnan(expm_numpy(bad[None])).all()


def _plan_phi():
    r = ffplanner.plan(serial_task(nodes=120))
    system = serial_task().problem.system
    lin = linearization.linearize(system, r.q, r.v, r.u, r.t)
    return system, r, lin, linearization.discretize(lin)[0]


def test_compiled_transition_growth_is_the_python_loop(monkeypatch):
    _, r, _, phi = _plan_phi()
    # and a fast instability whose product overflows unless normalized (e^{5 t}, 1e200)
    unstable = np.broadcast_to(np.diag([np.exp(5.0), 0.5]), (92, 2, 2)).copy()
    t_u = np.linspace(0.0, 92.0, 93)
    compiled = [linearization.product_growth(phi, r.t), linearization.product_growth(unstable, t_u)]
    monkeypatch.setattr(native, "EXTENSION", None)
    python = [linearization.product_growth(phi, r.t), linearization.product_growth(unstable, t_u)]
    for (fc, tc), (fp, tp) in zip(compiled, python, strict=True):
        assert tc == tp
        assert abs(fc - fp) <= 1e-10 * fp
    assert python[1][0] == pytest.approx(np.exp(min(5.0 * 92, 700.0)), rel=1e-9)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_non_finite_transition_is_refused_with_its_time(compiled, monkeypatch):
    phi = np.broadcast_to(np.eye(3), (5, 3, 3)).copy()
    phi[2, 0, 0] = np.nan
    if not compiled:
        monkeypatch.setattr(native, "EXTENSION", None)
    with pytest.raises(ConfigError, match=r"t = 3\.0000 s"):
        linearization.product_growth(phi, np.arange(6.0))


@pytest.mark.parametrize("robot", ["serial_cart", "ur5_elastic"])
def test_estimates_agree_with_and_without_the_kernels(robot, monkeypatch):
    """A plan's whole estimate, compiled and in Python: the error, where, the growth and
    the adjoint sweep's contributions (the UR5's open loop is unstable: LQR propagation)."""
    task = ffplanner.load_task(ROOT / "robots" / robot / "task.yaml").override(tol=0, nodes=120)
    r = ffplanner.plan(task)
    system = task.problem.system
    compiled = accuracy.estimate(system, r.t, r.q, r.v, r.u)
    monkeypatch.setattr(native, "EXTENSION", None)
    python = accuracy.estimate(system, r.t, r.q, r.v, r.u)
    assert compiled.propagation == python.propagation
    for name, value in python.estimated_output_error.items():
        assert compiled.estimated_output_error[name] == pytest.approx(value, rel=1e-9)
    assert compiled.worst == python.worst
    assert compiled.amplification == pytest.approx(python.amplification, rel=1e-9)
    scale = np.abs(python.contributions).max()
    assert np.allclose(compiled.contributions, python.contributions, rtol=0.0, atol=1e-9 * scale)
