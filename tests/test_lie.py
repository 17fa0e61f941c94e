"""Joints with nq != nv (continuous joints: q = (cos, sin)): the Lie-group path of the
transcription (retract by ``integrate``, generalized-α q-rows by ``difference`` with
``dDifference`` Jacobians, elastic displacement by ``difference``), checked on the
manifold against finite differences, and the serial task solved on a model whose
joint1 and passive joint3 are continuous."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from factories import given_grid_task

from ffplanner.model.load import load_system
from ffplanner.planner import build, plan
from ffplanner.transcription.guess import rigid_guess

ROOT = Path(__file__).resolve().parents[1]
CONT = ROOT / "robots" / "serial_cart_continuous" / "task.yaml"
REV = ROOT / "robots" / "serial_cart" / "task.yaml"
N = 30


@pytest.fixture(scope="module")
def nlp_x():
    task = given_grid_task(CONT)
    prob = task.problem.with_nodes(N)
    nlp = build(prob, task.transcription)
    x = rigid_guess(nlp, prob.seed)
    return nlp, x


def test_model_is_lie_group(nlp_x):
    nlp, _ = nlp_x
    assert (nlp.nq, nlp.nv) == (6, 4) and not nlp.euclidean
    assert nlp.n_store == nlp.n + 2 * N


def _random_point(nlp, x, seed):
    rng = np.random.default_rng(seed)
    d = rng.standard_normal(nlp.n) * 0.3
    return nlp.retract(x, d), rng


def _check_jacobian_along_random_directions(nlp, x, rng, count: int = 3) -> None:
    """``J d`` against central differences along the manifold (``retract``)."""
    _, J = nlp.constraints_and_jacobian(x)
    for _ in range(count):
        d = rng.standard_normal(nlp.n)
        eps = 1e-6
        fd = (nlp.constraints(nlp.retract(x, d, eps)) - nlp.constraints(nlp.retract(x, d, -eps))) / (2 * eps)
        assert np.allclose(J @ d, fd, rtol=1e-5, atol=1e-5 * max(1.0, np.abs(fd).max()))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_constraint_jacobian_on_manifold(nlp_x, seed):
    nlp, x0 = nlp_x
    x, rng = _random_point(nlp, x0, seed)
    _check_jacobian_along_random_directions(nlp, x, rng)


@pytest.mark.parametrize("seed", [3, 4])
def test_objective_gradient_on_manifold(nlp_x, seed):
    nlp, x0 = nlp_x
    x, rng = _random_point(nlp, x0, seed)
    g = nlp.objective_gradient(x)
    d = rng.standard_normal(nlp.n)
    eps = 1e-6
    fd = (nlp.objective(nlp.retract(x, d, eps)) - nlp.objective(nlp.retract(x, d, -eps))) / (2 * eps)
    assert fd == pytest.approx(g @ d, rel=1e-6, abs=1e-10)


@pytest.mark.parametrize("seed", [5, 6])
def test_dynamics_derivatives_on_manifold(nlp_x, seed):
    nlp, _ = nlp_x
    sys_ = nlp.system
    rng = np.random.default_rng(seed)
    q = pin.integrate(sys_.model, pin.neutral(sys_.model), rng.uniform(-2.0, 2.0, sys_.nv))
    v, a = rng.standard_normal(sys_.nv), rng.standard_normal(sys_.nv)
    u = rng.standard_normal(sys_.nu)
    dq, dv, M = sys_.dynamics_derivatives(q, v, a)
    eps = 1e-6
    for j in range(sys_.nv):
        e = np.zeros(sys_.nv)
        e[j] = eps
        fq = (
            sys_.dynamics(pin.integrate(sys_.model, q, e), v, a, u)
            - sys_.dynamics(pin.integrate(sys_.model, q, -e), v, a, u)
        ) / (2 * eps)
        fv = (sys_.dynamics(q, v + e, a, u) - sys_.dynamics(q, v - e, a, u)) / (2 * eps)
        assert np.allclose(dq[:, j], fq, atol=1e-6)
        assert np.allclose(dv[:, j], fv, atol=1e-6)
    Mc = np.triu(pin.crba(sys_.model, sys_.model.createData(), q))
    assert np.allclose(M, Mc + np.triu(Mc, 1).T, atol=1e-12)


@pytest.mark.parametrize("seed", [7, 8])
def test_stabilized_constraint_jacobian_on_manifold(seed):
    """The GGL rows on the manifold: J_y(q_k) v_k and J_y(q_{k+1})ᵀ ν_{k+1} in the q-rows."""
    from dataclasses import replace

    task = given_grid_task(CONT)
    prob = task.problem.with_nodes(8)
    nlp = build(prob, replace(task.transcription, stabilized=True))
    x, rng = _random_point(nlp, rigid_guess(nlp, prob.seed), seed)
    nlp.split(x)["ggl"][:] = 0.1 * rng.standard_normal((nlp.N, nlp.ny))
    _check_jacobian_along_random_directions(nlp, x, rng)


def test_retract_stays_on_manifold(nlp_x):
    nlp, x0 = nlp_x
    x, _ = _random_point(nlp, x0, 7)
    q = nlp.split(x)["q"]
    for jn in ("joint1", "joint3"):
        jm = nlp.system.model.joints[nlp.system.model.getJointId(jn)]
        cs = q[:, jm.idx_q : jm.idx_q + 2]
        assert np.allclose(np.linalg.norm(cs, axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("stabilized", [False, True])
def test_continuous_model_solves_like_revolute(stabilized):
    cont = plan(given_grid_task(CONT).override(nodes=50, stabilized=stabilized))
    rev = plan(given_grid_task(REV).override(nodes=50, stabilized=stabilized))
    assert cont.converged and rev.converged
    assert cont.iterations == rev.iterations
    assert cont.objective == pytest.approx(rev.objective, rel=1e-9)
    assert cont.residuals["max_servo_error"] <= 1e-9
    # joint3's angle from (cos, sin) equals the revolute solution's beta
    model = given_grid_task(CONT).problem.system.model
    jm = model.joints[model.getJointId("joint3")]
    beta = np.arctan2(cont.q[:, jm.idx_q + 1], cont.q[:, jm.idx_q])
    assert np.allclose(beta, rev.q[:, 3], atol=1e-8)
    assert np.allclose(cont.u, rev.u, atol=1e-6 * np.abs(rev.u).max())


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_limits_on_continuous_model_match_revolute():
    """Effort, velocity and (revolute-joint) position limits on the nq != nv model: the
    rows act on the stored iterate through C_store, the QP on the tangent step through C;
    same result as on the revolute model."""
    from dataclasses import replace as _replace

    from ffplanner.problem.limits import Bound, Limits

    lim = Limits(
        (
            Bound("effort", "joint2", -0.02, 0.02, during=(0.0, 0.05)),
            Bound("velocity", "joint3", -50.0, 50.0),
            Bound("position", "cart_x", -1.2, 1.2),
        )
    )
    out = []
    for f in (CONT, REV):
        task = given_grid_task(f).override(nodes=50)
        out.append(plan(_replace(task, problem=_replace(task.problem, limits=lim))))
    cont, rev = out
    assert cont.converged and rev.converged
    assert cont.objective == pytest.approx(rev.objective, rel=1e-9)
    assert cont.residuals["max_bound_violation"] <= 1e-9
    mask = cont.t <= 0.05
    assert np.abs(cont.u[mask, 2]).max() == pytest.approx(0.02, abs=1e-9)  # active
    with pytest.raises(Exception, match="nq = 2"):
        Limits((Bound("position", "joint3", -1.0, 1.0),)).resolve(given_grid_task(CONT).problem.system)


@pytest.mark.parametrize("base, nq, nv", [("free-flyer", 13, 12), ("planar", 10, 9)])
def test_floating_base_derivatives_on_manifold(base, nq, nv):
    """UR5 on a passive floating base (a space robot, gravity off), tool pose as output:
    dynamics derivatives and the transcription's constraint Jacobian against central
    differences along pin.integrate / retract."""
    from ffplanner.problem.paths import Hold, Horizon, Quintic, Reference
    from ffplanner.problem.task import Problem

    s = load_system(
        "ur5",
        {"base": {}},
        {
            "p": {"frame": "tool0", "components": ["x", "y", "z"]},
            "r": {"frame": "tool0", "kind": "orientation", "components": ["x", "y", "z"]},
        },
        gravity=(0.0, 0.0, 0.0),
        base=base,
    )
    assert (s.nq, s.nv, s.nu) == (nq, nv, 6)
    rng = np.random.default_rng(5)
    q = pin.integrate(s.model, pin.neutral(s.model), rng.uniform(-1.0, 1.0, nv))
    v, a, u = rng.standard_normal(nv), rng.standard_normal(nv), rng.standard_normal(6)
    dq, dv, _ = s.dynamics_derivatives(q, v, a)
    eps = 1e-6
    for j in range(nv):
        e = np.zeros(nv)
        e[j] = eps
        fq = (
            s.dynamics(pin.integrate(s.model, q, e), v, a, u)
            - s.dynamics(pin.integrate(s.model, q, -e), v, a, u)
        ) / (2 * eps)
        assert np.allclose(dq[:, j], fq, atol=1e-6 * max(1.0, np.abs(fq).max()))
    y0 = s.output(q)
    prob = Problem(
        s, Reference([Hold(tuple(y0[:3])), Hold(tuple(y0[3:]))], Quintic(), Horizon(0.1, 0.2, 0.1, 5))
    )
    nlp = build(prob)
    X = nlp.split(np.zeros(nlp.n_store))
    X["q"][:] = q
    x = nlp.retract(
        nlp.join(X["q"], X["v"], X["qdd"], X["a"], X["lam"], X["u"]), rng.standard_normal(nlp.n) * 0.2
    )
    _, J = nlp.constraints_and_jacobian(x)
    d = rng.standard_normal(nlp.n)
    fd = (nlp.constraints(nlp.retract(x, d, eps)) - nlp.constraints(nlp.retract(x, d, -eps))) / (2 * eps)
    assert np.allclose(J @ d, fd, rtol=1e-5, atol=1e-5 * max(1.0, np.abs(fd).max()))


def test_elastic_double_pendulum_from_example_robot_data():
    """example-robot-data's double pendulum with continuous joints, the passive joint2
    elastic, the tip (a point offset 0.2 m along link2's z axis) moved sideways."""
    task = given_grid_task(ROOT / "robots" / "double_pendulum_elastic" / "task.yaml").override(nodes=40)
    s = task.problem.system
    assert (s.nq, s.nv, s.nu) == (4, 2, 1)
    q = pin.integrate(s.model, pin.neutral(s.model), np.array([2.5, -0.4]))
    pin.framesForwardKinematics(s.model, s.data, q)
    M2 = s.data.oMf[s.model.getFrameId("link2")]
    assert np.allclose(s.output(q), (M2.act(np.array([0.0, 0.0, 0.2])))[1])
    r = plan(task)
    assert r.converged, r.status
    assert r.residuals["max_servo_error"] <= 1e-9
    assert np.allclose(np.linalg.norm(r.q.reshape(len(r.t), 2, 2), axis=2), 1.0, atol=1e-12)
    assert (
        r.info.zero_dynamics["eigenvalues_start"][0][0] < 0 < r.info.zero_dynamics["eigenvalues_start"][1][0]
    )
