"""Linearization of the forward dynamics about a plan, its discretization and TV-LQR:
analytic derivatives against finite differences, transition matrices against fine
integrations, the Riccati recursion against SciPy's algebraic Riccati solution, and the
open-loop growth against the nonlinear replay."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

from ffplanner.analysis.linearization import (
    ClosedChainError,
    Linearization,
    closed_loop_growth,
    discretize,
    discretize_linear_hold,
    linearize,
    open_loop_growth,
    open_loop_report,
    state_deviation,
    transition_growth,
)
from ffplanner.analysis.lqr import LQRWeights, default_weights, tracking_gains, tvlqr
from ffplanner.analysis.replay import forward_dynamics, replay
from ffplanner.errors import ConfigError
from ffplanner.model.load import load_system
from ffplanner.planner import plan
from ffplanner.problem.task import load_task

ROBOTS = Path(__file__).resolve().parents[1] / "robots"


def _system(name: str):
    return load_task(ROBOTS / name / "task.yaml").problem.system


def _floating_ur5():
    """UR5 on an elastic free-flyer base (nq = 13, nv = 12), gravity on: the Lie-group
    term of the linearization and the springs on a non-Euclidean joint."""
    return load_system(
        "ur5",
        {"base": {"stiffness": 40.0, "damping": 0.5}},
        {"p": {"frame": "tool0", "components": ["x", "y", "z"]}},
        base="free-flyer",
    )


def _deviation_rhs(system, qp, vp, u):
    """``ẋ`` of the deviation state ``x = (q ⊖ q_p, v − v_p)`` about a planned point moving
    with velocity ``v_p``, by differences in time of ``difference(q_p(t), q(t))`` (no use
    of Pinocchio's dDifference) and the replay's forward dynamics."""
    model, nv = system.model, system.nv
    data = model.createData()
    tau = 1e-4

    def f(x, du):
        q = pin.integrate(model, qp, x[:nv])
        v = vp + x[nv:]
        dd = (
            pin.difference(model, pin.integrate(model, qp, tau * vp), pin.integrate(model, q, tau * v))
            - pin.difference(model, pin.integrate(model, qp, -tau * vp), pin.integrate(model, q, -tau * v))
        ) / (2 * tau)
        return np.concatenate([dd, forward_dynamics(system, data, q, v, u + du)])

    return f


@pytest.mark.parametrize("name", ["serial_cart", "ur5_elastic", "double_pendulum_elastic", "floating_ur5"])
def test_A_and_B_match_central_differences(name):
    """Seeded random states: Euclidean with springs and dampers (serial), gravity (UR5),
    continuous joints (double pendulum, nq = 4, nv = 2), free-flyer base with a spring."""
    s = _floating_ur5() if name == "floating_ur5" else _system(name)
    rng = np.random.default_rng(11)
    n = 3
    q = np.array(
        [pin.integrate(s.model, pin.neutral(s.model), rng.uniform(-1.0, 1.0, s.nv)) for _ in range(n)]
    )
    v = rng.uniform(-1.5, 1.5, (n, s.nv))
    u = rng.uniform(-5.0, 5.0, (n, s.nu))
    lin = linearize(s, q, v, u, np.array([0.0, 0.1, 0.25]))
    nx = 2 * s.nv
    assert lin.A.shape == (n, nx, nx) and lin.B.shape == (n, nx, s.nu)
    eps = 1e-5
    for k in range(n):
        f = _deviation_rhs(s, q[k], v[k], u[k])
        A_fd = np.empty((nx, nx))
        for j in range(nx):
            e = np.zeros(nx)
            e[j] = eps
            A_fd[:, j] = (f(e, 0.0) - f(-e, 0.0)) / (2 * eps)
        B_fd = np.empty((nx, s.nu))
        for j in range(s.nu):
            e = np.zeros(s.nu)
            e[j] = eps
            B_fd[:, j] = (f(np.zeros(nx), e) - f(np.zeros(nx), -e)) / (2 * eps)
        scale = max(1.0, np.abs(A_fd).max())
        assert np.abs(lin.A[k] - A_fd).max() < 1e-5 * scale, np.abs(lin.A[k] - A_fd).max()
        assert np.abs(lin.B[k] - B_fd).max() < 1e-6 * max(1.0, np.abs(B_fd).max())
    if name == "floating_ur5":  # the Lie-group term is there and matters
        assert np.abs(lin.A[0, :6, :6]).max() > 0.1
    else:
        assert np.abs(lin.A[:, : s.nv, : s.nv]).max() == 0.0


def test_state_deviation_is_the_tangent_difference():
    s = _floating_ur5()
    rng = np.random.default_rng(2)
    qp = pin.integrate(s.model, pin.neutral(s.model), rng.uniform(-1, 1, s.nv))
    dx = rng.uniform(-0.1, 0.1, 2 * s.nv)
    vp = rng.standard_normal(s.nv)
    x = state_deviation(s, pin.integrate(s.model, qp, dx[: s.nv]), vp + dx[s.nv :], qp, vp)
    assert np.allclose(x, dx, atol=1e-12)


def _random_lin(rng, t, nx=4, nu=2, vary=1.0):
    A0 = rng.standard_normal((nx, nx))
    A1 = rng.standard_normal((nx, nx))
    A = np.array([A0 + vary * (tk / t[-1]) * A1 for tk in t])
    B = np.array([rng.standard_normal((nx, nu))] * len(t))
    return Linearization(t=t, A=A, B=B)


def test_discretize_is_exact_for_constant_matrices_on_a_non_uniform_grid():
    rng = np.random.default_rng(4)
    t = np.array([0.0, 0.05, 0.07, 0.2, 0.21, 0.5])  # steps vary 30x
    lin = _random_lin(rng, t, vary=0.0)
    phi, gam = discretize(lin)
    phi1, g0, g1 = discretize_linear_hold(lin)
    A, B = lin.A[0], lin.B[0]
    u0, u1 = rng.standard_normal((2, 2))
    for k, h in enumerate(np.diff(t)):
        x0 = rng.standard_normal(4)
        for ua, ub, pred in (
            (u0, u0, phi[k] @ x0 + gam[k] @ u0),
            (u0, u1, phi1[k] @ x0 + g0[k] @ u0 + g1[k] @ u1),
        ):
            sol = solve_ivp(
                lambda s, x, ua=ua, ub=ub, h=h: A @ x + B @ (ua + s / h * (ub - ua)),
                (0.0, h),
                x0,
                method="DOP853",
                rtol=1e-12,
                atol=1e-12,
            )
            assert np.allclose(pred, sol.y[:, -1], rtol=1e-9, atol=1e-11)


def test_discretize_is_second_order_for_time_varying_matrices():
    """Φ_k of the interval's mean matrix against a fine integration of ẋ = A(t) x with
    A linear in t: the one-step error falls ~8x per halving (O(h³))."""
    rng = np.random.default_rng(6)
    A0, dA = rng.standard_normal((2, 4, 4))
    errs = []
    for h in (0.1, 0.05, 0.025):
        lin = Linearization(t=np.array([0.0, h]), A=np.array([A0, A0 + h * dA]), B=np.zeros((2, 4, 1)))
        phi, _ = discretize(lin)

        def rhs(s, x):
            return ((A0 + s * dA) @ x.reshape(4, 4)).ravel()

        sol = solve_ivp(rhs, (0.0, h), np.eye(4).ravel(), method="DOP853", rtol=1e-13, atol=1e-13)
        errs.append(np.abs(phi[0] - sol.y[:, -1].reshape(4, 4)).max())
    assert errs[0] > 1e-8  # a real error, not a tautology
    assert 6.0 < errs[0] / errs[1] < 10.0 and 6.0 < errs[1] / errs[2] < 10.0


@pytest.mark.slow
def test_tvlqr_converges_to_the_algebraic_riccati_gain():
    rng = np.random.default_rng(8)
    t = np.linspace(0.0, 20.0, 401)
    lin = _random_lin(rng, t, vary=0.0)
    phi, gam = discretize(lin)
    Q, R = np.diag([1.0, 2.0, 0.5, 1.0]), np.diag([0.3, 1.0])
    K = tvlqr(phi, gam, Q, R, np.zeros((4, 4)))
    assert K.shape == (401, 2, 4)
    P = sla.solve_discrete_are(phi[0], gam[0], Q, R)
    K_inf = np.linalg.solve(R + gam[0].T @ P @ gam[0], gam[0].T @ P @ phi[0])
    assert np.allclose(K[0], K_inf, rtol=1e-8, atol=1e-10)
    assert np.allclose(K[-1], K[-2])  # the last node holds the last interval's gain
    assert np.abs(np.linalg.eigvals(phi[0] - gam[0] @ K[0])).max() < 1.0


def test_tvlqr_rejects_bad_weights():
    phi, gam = np.array([np.eye(2)] * 3), np.ones((3, 2, 1))
    with pytest.raises(ConfigError, match="Q"):
        tvlqr(phi, gam, np.eye(3), np.eye(1), np.eye(2))
    with pytest.raises(ConfigError, match="positive definite"):
        tvlqr(phi, gam, np.eye(2), -np.eye(1), np.eye(2))
    with pytest.raises(ConfigError, match="position"):
        LQRWeights(position=0.0)


def test_default_weights_follow_the_plan_scale():
    s = _system("serial_cart")
    u = np.array([[100.0, -2.0, 0.0], [-50.0, 4.0, 0.0]])
    Q, R, Qf = default_weights(s, u, LQRWeights(position=0.5, velocity=2.0, terminal=3.0))
    assert np.allclose(np.diag(Q), [4.0] * 4 + [0.25] * 4)
    assert np.allclose(np.diag(R), [1e-4, 1 / 16, 1.0])  # idle actuator: 1 % of 100 N
    assert np.allclose(Qf, 3.0 * Q)


@pytest.fixture(scope="module")
def ur5_plan():
    task = load_task(ROBOTS / "ur5_elastic" / "task.yaml").override(nodes=60, tol=0)
    res = plan(task)
    assert res.converged
    return task.problem.system, res


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_lqr_stabilizes_the_gravity_loaded_ur5(ur5_plan):
    s, r = ur5_plan
    lin = linearize(s, r.q, r.v, r.u, r.t)
    factor, _ = transition_growth(lin)
    assert factor > 300  # measured 648: gravity, ~4 1/s
    assert open_loop_growth(lin)[0] > 3.0
    K, closed = tracking_gains(lin, s, r.u)
    assert K.shape == (len(r.t), s.nu, 2 * s.nv)
    assert closed_loop_growth(closed, r.t)[0] < 1.5
    assert open_loop_report(lin).unstable


def test_growth_factor_is_what_the_nonlinear_replay_shows():
    """On the serial machine (no gravity) the linearized open loop amplifies a deviation
    along Φ(T, 0)'s dominant eigenvector 16x; two replays from perturbed starts see the
    same factor."""
    task = load_task(ROBOTS / "serial_cart" / "task.yaml").override(nodes=50, tol=0)
    s, r = task.problem.system, plan(task)
    lin = linearize(s, r.q, r.v, r.u, r.t)
    phi, _ = discretize(lin)
    P = np.linalg.multi_dot(phi[::-1])
    w, V = np.linalg.eig(P)
    i = int(np.argmax(np.abs(w)))
    vec = V[:, i].real / np.linalg.norm(V[:, i].real)
    factor, t_f = transition_growth(lin)
    assert factor == pytest.approx(abs(w[i]), rel=1e-9) and t_f == pytest.approx(r.t[-1])
    assert 5 < factor < 100 and not open_loop_report(lin).unstable
    eps = 1e-6
    ends = []
    for sgn in (1.0, -1.0):
        v = r.v.copy()
        v[0] += sgn * eps * vec[s.nv :]
        q = r.q.copy()
        q[0] += sgn * eps * vec[: s.nv]
        ends.append(replay(replace(r, q=q, v=v), s, check=False))
    d = np.concatenate([ends[0].q[-1] - ends[1].q[-1], ends[0].v[-1] - ends[1].v[-1]]) / (2 * eps)
    assert np.linalg.norm(d) == pytest.approx(factor, rel=2e-2)


def test_closed_chains_are_refused():
    s = _system("fourbar")
    n = 3
    with pytest.raises(ClosedChainError, match="open-chain"):
        linearize(s, np.zeros((n, s.nq)), np.zeros((n, s.nv)), np.zeros((n, s.nu)), np.arange(n, dtype=float))


def test_bad_plan_arrays():
    s = _system("serial_cart")
    q, v, u = np.zeros((3, s.nq)), np.zeros((3, s.nv)), np.zeros((3, s.nu))
    with pytest.raises(ConfigError, match="'t'"):
        linearize(s, q, v, u, np.array([0.0, 0.2, 0.1]))
    with pytest.raises(ConfigError, match="'u'"):
        linearize(s, q, v, np.zeros((3, 2)), np.arange(3.0))
    with pytest.raises(ConfigError, match="'q'"):
        linearize(s, q * np.nan, v, u, np.arange(3.0))


def test_product_growth_across_the_batched_chunks():
    """A growing and a decaying mode over 600 intervals (more than one batch of spectral
    radii): the factor is the growing mode's e^{a T}, reached at the end; with decaying
    modes only there is no growth (factor 1 at the start)."""
    from ffplanner.analysis.linearization import product_growth

    t = np.linspace(0.0, 2.0, 601)
    h = np.diff(t)
    phi = np.zeros((600, 2, 2))
    phi[:, 0, 0], phi[:, 1, 1] = np.exp(1.5 * h), np.exp(-3.0 * h)
    factor, t_max = product_growth(phi, t)
    assert factor == pytest.approx(np.exp(1.5 * 2.0), rel=1e-9) and t_max == pytest.approx(2.0)
    phi[:, 0, 0] = np.exp(-0.5 * h)
    assert product_growth(phi, t) == (1.0, 0.0)
