"""Every analytic derivative against central finite differences at seeded random states."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from factories import serial_task

from ffplanner import transcribe
from ffplanner.transcription.guess import rigid_guess
from ffplanner.transcription.nlp import TranscriptionOptions

SEEDS = [0, 1, 2]


def _state(system, seed):
    rng = np.random.default_rng(seed)
    q = (
        pin.randomConfiguration(system.model, -np.ones(system.nq), np.ones(system.nq))
        if system.is_euclidean
        else pin.randomConfiguration(system.model)
    )
    q = rng.uniform(-1.5, 1.5, system.nq) if system.is_euclidean else q
    return q, rng.normal(size=system.nv), rng.normal(size=system.nv), rng.normal(size=system.nu), rng


def _fd(fun, x, eps=1e-6):
    f0 = fun(x)
    J = np.zeros((np.size(f0), len(x)))
    for j in range(len(x)):
        e = np.zeros(len(x))
        e[j] = eps
        J[:, j] = (np.ravel(fun(x + e)) - np.ravel(fun(x - e))) / (2 * eps)
    return J


@pytest.mark.parametrize("seed", SEEDS)
def test_dynamics_derivatives(serial_system, seed):
    s = serial_system
    q, v, qdd, u, _ = _state(s, seed)
    dq, dv, M = s.dynamics_derivatives(q, v, qdd)
    assert np.allclose(dq, _fd(lambda x: s.dynamics(x, v, qdd, u), q), atol=1e-6, rtol=1e-6)
    assert np.allclose(dv, _fd(lambda x: s.dynamics(q, x, qdd, u), v), atol=1e-6, rtol=1e-6)
    assert np.allclose(M, _fd(lambda x: s.dynamics(q, v, x, u), qdd), atol=1e-6, rtol=1e-6)
    assert np.allclose(-s.A, _fd(lambda x: s.dynamics(q, v, qdd, x), u), atol=1e-8)


@pytest.mark.parametrize("seed", SEEDS)
def test_output_jacobian_and_hessian(serial_system, seed):
    s = serial_system
    q, _, _, _, rng = _state(s, seed)
    J = s.output_jacobian(q)
    assert np.allclose(J, _fd(s.output, q), atol=1e-8)
    w = rng.normal(size=s.ny)
    H = s.output_hessian(q, w)
    H_fd = _fd(lambda x: s.output_jacobian(x).T @ w, q)
    assert np.allclose(H, H_fd, atol=1e-6)
    y2, J2 = s.output_and_jacobian(q)
    assert np.allclose(y2, s.output(q)) and np.allclose(J2, J)


@pytest.mark.parametrize("seed", SEEDS)
def test_dynamics_hessian(serial_system, seed):
    s = serial_system
    q, v, qdd, _, rng = _state(s, seed)
    mu = rng.normal(size=s.nv)
    H = s.dynamics_hessian(q, v, qdd, mu)
    nv = s.nv
    z0 = np.concatenate([q, v, qdd])
    H_fd = _fd(lambda z: s.dynamics_gradient(z[:nv], z[nv : 2 * nv], z[2 * nv :], mu), z0, eps=1e-5)
    assert np.allclose(H, H.T, atol=1e-9)
    assert np.allclose(H, H_fd, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("seed", SEEDS)
def test_frame_velocity_drift(serial_system, seed):
    """J̇ v from Pinocchio against the finite difference of J(q) v along v."""
    s = serial_system
    q, v, _, _, _ = _state(s, seed)
    eps = 1e-6
    Jdot_v = (s.output_jacobian(q + eps * v) - s.output_jacobian(q - eps * v)) @ v / (2 * eps)
    assert np.allclose(s.frame_velocity_drift(q, v), Jdot_v, atol=1e-6)


def _graded(problem, nodes):
    """A non-uniform grid of ``nodes`` times over the horizon (steps vary by about 3x)."""
    T = problem.reference.horizon.duration
    s = np.linspace(0.0, 1.0, nodes)
    return T * (s + 0.12 * np.sin(2 * np.pi * s))


def _small_nlp(hessian="gauss-newton", nodes=6, stabilized=False, graded=False, eps_a=1e-8):
    task = serial_task(nodes=nodes)
    opts = TranscriptionOptions(
        scheme=task.transcription.scheme,
        hessian=hessian,
        stabilized=stabilized,
        acceleration_regularization=eps_a,
    )
    problem = task.problem.with_grid(_graded(task.problem, nodes)) if graded else task.problem
    nlp = transcribe(problem, opts)
    if graded:
        assert np.ptp(nlp.hk) > 0.5 * nlp.hk.min()
    x0 = rigid_guess(nlp, task.problem.seed)
    rng = np.random.default_rng(7)
    return nlp, x0 + 0.05 * rng.normal(size=x0.size), rng


@pytest.mark.parametrize("graded", [False, True])
@pytest.mark.parametrize("stabilized", [False, True])
def test_nlp_constraint_jacobian(stabilized, graded):
    nlp, x, rng = _small_nlp(stabilized=stabilized, graded=graded)
    if stabilized:  # the GGL multipliers away from zero, so their terms are exercised
        z = nlp.split(x)
        z["ggl"][:] = 0.1 * rng.normal(size=z["ggl"].shape)
    _, J = nlp.constraints_and_jacobian(x)
    J_fd = _fd(nlp.constraints, x)
    assert np.allclose(J.toarray(), J_fd, atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("graded", [False, True])
def test_nlp_objective_gradient(graded):
    nlp, x, _ = _small_nlp(graded=graded)
    g = nlp.objective_gradient(x)
    g_fd = _fd(lambda z: np.array([nlp.objective(z)]), x)[0]
    assert np.allclose(g, g_fd, atol=1e-9)


@pytest.mark.parametrize("graded", [False, True])
def test_nlp_lagrangian_hessian_exact(graded):
    nlp, x, rng = _small_nlp("exact", graded=graded)
    y = rng.normal(size=nlp.n_eq)

    def grad_l(z):
        _, J = nlp.constraints_and_jacobian(z)
        return nlp.objective_gradient(z) + J.T @ y

    H = nlp.lagrangian_hessian(x, y).toarray()
    H_fd = _fd(grad_l, x, eps=1e-5)
    assert np.allclose(H, H_fd, atol=2e-5, rtol=1e-5)


@pytest.mark.parametrize("graded", [False, True])
def test_gauss_newton_hessian_is_objective_hessian(graded):
    nlp, x, rng = _small_nlp("gauss-newton", graded=graded)
    H = nlp.lagrangian_hessian(x, rng.normal(size=nlp.n_eq)).toarray()
    H_fd = _fd(nlp.objective_gradient, x)
    assert np.allclose(H, H_fd, atol=1e-9)
    # the exact model on demand has the same objective part plus constraint curvature
    y = rng.normal(size=nlp.n_eq)
    He = nlp.lagrangian_hessian(x, y, model="exact").toarray()
    assert np.allclose(He, He.T, atol=1e-9) and not np.allclose(He, H, atol=1e-6)


@pytest.mark.parametrize("hessian", ["gauss-newton", "exact"])
def test_acceleration_regularization_derivatives(hessian):
    """``ε_a Σ h ‖qdd‖²`` with a weight large enough to dominate the checks: its value
    against the sum, its gradient and its curvature against finite differences."""
    eps_a = 0.5
    nlp, x, rng = _small_nlp(hessian, eps_a=eps_a, graded=True)
    base, _, _ = _small_nlp(hessian, eps_a=0.0, graded=True)
    z = nlp.split(x)
    w = np.append(nlp.hk, nlp.hk[-1])
    assert nlp.objective(x) - base.objective(x) == pytest.approx(eps_a * w @ np.sum(z["qdd"] ** 2, axis=1))
    assert nlp.objective(x, regularized=False) == pytest.approx(base.objective(x, regularized=False))
    g_fd = _fd(lambda v: np.array([nlp.objective(v)]), x)[0]
    assert np.allclose(nlp.objective_gradient(x), g_fd, atol=1e-7)
    y = rng.normal(size=nlp.n_eq) if hessian == "exact" else np.zeros(nlp.n_eq)

    def grad_l(v):
        return nlp.objective_gradient(v) + nlp.constraints_and_jacobian(v)[1].T @ y

    H_fd = _fd(grad_l, x, eps=1e-5)
    assert np.allclose(nlp.lagrangian_hessian(x, y).toarray(), H_fd, atol=2e-5, rtol=1e-5)


@pytest.mark.parametrize("robot", ["serial_cart", "ur5_elastic", "fourbar"])
def test_batch_node_evaluation_matches_node_by_node(robot):
    """The batch path (vectorized frame positions and Jacobians from data.J and data.oMi
    for position outputs; Pinocchio's frame calls otherwise) against the single-node one."""
    from factories import ROOT

    from ffplanner.model.system import System

    s = System.from_file(ROOT / "robots" / robot / "system.yaml")
    n, nv = 6, s.nv
    states = [_state(s, seed) for seed in range(n)]
    Q, V, QDD, U = (np.array([st[i] for st in states]) for i in range(4))
    shapes = [(n, nv), (n, nv, nv), (n, nv, nv), (n, nv, nv), (n, s.ny), (n, s.ny, nv)]
    batch = [np.full(sh, np.nan) for sh in shapes]
    single = [np.full(sh, np.nan) for sh in shapes]
    s.evaluate_nodes(Q, V, QDD, U, *batch)
    for k in range(n):
        s.evaluate_node(Q[k], V[k], QDD[k], U[k], *[a[k] for a in single])
    for a, b in zip(batch, single, strict=True):
        assert np.allclose(a, b, atol=1e-12, rtol=1e-12)
    # and the output Jacobian is the derivative of the output
    assert np.allclose(batch[5][0], _fd(s.output, Q[0]), atol=1e-7)


@pytest.mark.parametrize("robot", ["serial_cart", "ur5_elastic"])
def test_output_second_derivatives(robot):
    """∂(J_y v)/∂q and Σ w_i ∇²y_i (position rows analytic, orientation rows by
    differences of the analytic Jacobian) against differences of J_y."""
    from factories import ROOT

    from ffplanner.model.system import System

    s = System.from_file(ROOT / "robots" / robot / "system.yaml")
    for seed in SEEDS:
        q, v, _, _, rng = _state(s, seed)
        w = rng.normal(size=s.ny)
        dJv, H = s.output_second_derivatives(q, v, w)
        step = 1e-6
        fd_v = np.zeros((s.ny, s.nv))
        fd_w = np.zeros((s.nv, s.nv))
        for j in range(s.nv):
            e = np.zeros(s.nv)
            e[j] = step
            dJ = (
                s.output_jacobian(pin.integrate(s.model, q, e))
                - s.output_jacobian(pin.integrate(s.model, q, -e))
            ) / (2 * step)
            fd_v[:, j] = dJ @ v
            fd_w[:, j] = dJ.T @ w
        assert np.allclose(dJv, fd_v, atol=1e-6)
        assert np.allclose(H, 0.5 * (fd_w + fd_w.T), atol=1e-6)
        assert np.allclose(H, s.output_hessian(q, w), atol=1e-8)


def test_stabilized_jacobian_absolute_formulation():
    """The AbsoluteSystem has no one-pass second derivatives: the generic path (its
    output Hessians row by row) against finite differences."""
    from ffplanner.model.absolute import AbsoluteSystem

    task = serial_task(nodes=5)
    problem = replace(task.problem, system=AbsoluteSystem(task.problem.system))
    opts = TranscriptionOptions(scheme=task.transcription.scheme, stabilized=True)
    nlp = transcribe(problem, opts)
    x = problem.system.initial_guess(nlp, problem.seed)
    rng = np.random.default_rng(5)
    x = x + 0.02 * rng.normal(size=x.size)
    _, J = nlp.constraints_and_jacobian(x)
    assert np.allclose(J.toarray(), _fd(nlp.constraints, x), atol=1e-6, rtol=1e-6)
