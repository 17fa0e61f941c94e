"""Linearized zero dynamics and the pre/post-actuation advice (serial case, the paper's §3.1)."""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg as sla
from factories import given_grid_task

from ffplanner.analysis.zero_dynamics import check_horizon, suggest_horizon, zero_dynamics
from ffplanner.planner import build, plan
from ffplanner.problem.paths import Horizon
from ffplanner.transcription.guess import rigid_guess

TASK = Path(__file__).resolve().parents[1] / "robots" / "serial_cart" / "task.yaml"


@pytest.fixture(scope="module")
def setup():
    task = given_grid_task(TASK)
    task = replace(task, problem=task.problem.with_nodes(40))
    nlp = build(task.problem, task.transcription)
    x0 = rigid_guess(nlp, task.problem.seed)
    return task, nlp, x0


def _fd_zero_dynamics(system, q, eps=1e-6):
    """Independent linearization: central differences of the nonlinear residual."""
    nv = system.nv
    zero = np.zeros(nv)
    u0 = np.zeros(system.nu)

    def r(dq, v, a):
        return system.dynamics(pin.integrate(system.model, q, dq), v, a, u0)

    K = np.empty((nv, nv))
    D = np.empty((nv, nv))
    M = np.empty((nv, nv))
    for j in range(nv):
        e = np.zeros(nv)
        e[j] = eps
        K[:, j] = (r(e, zero, zero) - r(-e, zero, zero)) / (2 * eps)
        D[:, j] = (r(zero, e, zero) - r(zero, -e, zero)) / (2 * eps)
        M[:, j] = (r(zero, zero, e) - r(zero, zero, -e)) / (2 * eps)
    J = np.empty((system.ny, nv))
    for j in range(nv):
        e = np.zeros(nv)
        e[j] = eps
        J[:, j] = (
            system.output(pin.integrate(system.model, q, e))
            - system.output(pin.integrate(system.model, q, -e))
        ) / (2 * eps)
    N = sla.null_space(J, rcond=1e-8)
    B = sla.null_space(system.A.T).T
    Mz, Dz, Kz = B @ M @ N, B @ D @ N, B @ K @ N
    n = Mz.shape[0]
    comp = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(Mz, Kz), -np.linalg.solve(Mz, Dz)]])
    return np.sort(np.linalg.eigvals(comp).real)


def test_serial_saddle_start_and_end(setup):
    task, nlp, x0 = setup
    q = nlp.split(x0)["q"]
    for qk in (q[0], q[-1]):
        zd = zero_dynamics(task.problem.system, qk)
        assert zd.is_saddle
        assert len(zd.unstable) == 1 and len(zd.stable) == 1
        assert np.all(np.abs(zd.eigenvalues.imag) < 1e-9)
        assert not zd.minimum_phase
        # independent finite-difference linearization agrees
        fd = _fd_zero_dynamics(task.problem.system, qk)
        assert np.allclose(np.sort(zd.eigenvalues.real), fd, rtol=1e-5, atol=1e-5)


def test_serial_suggestion_same_order_as_paper(setup):
    task, nlp, x0 = setup
    q = nlp.split(x0)["q"]
    adv = suggest_horizon(task.problem.system, q[0], q[-1])
    # paper: 0.2 s pre, 0.3 s post; "same order" = within a factor 3
    assert 0.2 / 3 <= adv.pre <= 0.2 * 3
    assert 0.3 / 3 <= adv.post <= 0.3 * 3
    lam_u = float(adv.start.unstable.real.min())
    assert adv.pre == pytest.approx(5.0 / lam_u)


def test_no_warning_for_reference_horizon(setup, caplog):
    task, nlp, x0 = setup
    with caplog.at_level(logging.WARNING, logger="ffplanner.analysis.zero_dynamics"):
        check_horizon(nlp, x0)
    assert not [r for r in caplog.records if "actuation" in r.getMessage()]


def test_plan_warns_when_pre_too_short(setup, caplog):
    task, _, _ = setup
    ref = task.problem.reference
    hz = ref.horizon
    short = Horizon(0.02, hz.motion, hz.post, hz.nodes)
    prob = replace(task.problem, reference=type(ref)(ref.paths, ref.law, short))
    with caplog.at_level(logging.WARNING, logger="ffplanner.analysis.zero_dynamics"):
        r = plan(replace(task, problem=prob))
    msgs = [rec.getMessage() for rec in caplog.records]
    assert any(m.startswith("pre-actuation of 0.02 s is short") for m in msgs), msgs
    assert not any(m.startswith("post-actuation") for m in msgs)
    assert r.info.zero_dynamics["suggested_pre"] > 0.02
