"""Stable inversion (an independent code path) against the planner on the serial machine."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from factories import given_grid_task

from ffplanner.analysis import stable_inversion as si
from ffplanner.errors import FFPlannerError
from ffplanner.planner import plan
from ffplanner.problem.task import Problem

TASK = Path(__file__).resolve().parents[1] / "robots" / "serial_cart" / "task.yaml"


@pytest.fixture(scope="module")
def task():
    return given_grid_task(TASK)


@pytest.fixture(scope="module")
def inversion(task):
    return si.solve(task.problem, tol=1e-4)


def test_internal_dynamics_is_a_saddle(inversion):
    """Non-minimum phase: one stable and one unstable real eigenvalue at both ends."""
    for lam in (inversion.eigenvalues_start, inversion.eigenvalues_end):
        lam = np.sort(lam.real)
        assert lam[0] < -5.0 and lam[1] > 5.0
    assert np.allclose(inversion.beta_start, 0.0, atol=1e-9)
    assert np.allclose(inversion.beta_end, 0.0, atol=1e-9)


def test_boundary_conditions_are_the_manifolds(inversion):
    """At t = 0 the state is on the unstable eigenvector, at T on the stable one."""
    lam_u = inversion.eigenvalues_start.real.max()
    lam_s = inversion.eigenvalues_end.real.min()
    b0, db0 = inversion.beta[0, 0], inversion.beta_dot[0, 0]
    b1, db1 = inversion.beta[-1, 0], inversion.beta_dot[-1, 0]
    assert abs(b0) > 1e-6 and abs(b1) > 1e-6  # pre-/post-actuation: not at rest
    assert db0 == pytest.approx(lam_u * b0, rel=1e-3)
    assert db1 == pytest.approx(lam_s * b1, rel=1e-3)


def test_solution_satisfies_the_equations_of_motion(task, inversion):
    sys = task.problem.system
    yd = task.problem.reference(inversion.t)[0]
    for k in range(0, len(inversion.t), 7):
        q, v, qdd, u = inversion.q[k], inversion.v[k], inversion.qdd[k], inversion.u[k]
        assert np.abs(sys.dynamics(q, v, qdd, u)).max() < 1e-8
        assert np.abs(sys.output(q) - yd[k]).max() < 1e-10


def test_implicit_function_derivatives_match_finite_differences(task):
    """v and qdd from the IFT against differences of the IK along (t, beta(t))."""
    dyn = si.InternalDynamics(task.problem)
    rng = np.random.default_rng(11)
    h = 1e-5
    for _ in range(4):
        t = rng.uniform(0.3, 1.6)
        beta, dbeta, ddbeta = rng.uniform(-0.2, 0.2), rng.uniform(-1, 1), rng.uniform(-5, 5)

        def path(s, t=t, beta=beta, dbeta=dbeta, ddbeta=ddbeta):
            return np.array([beta + dbeta * s + 0.5 * ddbeta * s * s])

        qm, q0, qp = (dyn.configuration(t + s, path(s)) for s in (-h, 0.0, h))
        q, v, w, P, _, _ = dyn._terms(t, path(0.0), np.array([dbeta]))
        assert np.allclose(q, q0, atol=1e-12)
        assert np.allclose(v, (qp - qm) / (2 * h), atol=1e-6)
        qdd = w + P @ np.array([ddbeta])
        assert np.allclose(qdd, (qp - 2 * q0 + qm) / h**2, atol=2e-3 * max(1, np.abs(qdd).max()))


def test_planner_agrees_with_stable_inversion(task, inversion):
    """Paper Fig. 8: beta(t) and J within 2 % at the task's grid (N = 100)."""
    res = plan(task)
    assert res.converged
    c = si.compare(res, inversion)
    assert c["beta"] < 0.02  # measured 0.38 %
    assert c["objective"] < 0.02  # measured 0.38 %
    # T1 carries the generalized-alpha node-to-node oscillation at the jerk
    # discontinuities of the quintic law (paper Fig. 11): 2.7 % at N = 100
    assert c["u"]["joint1"] < 0.04


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_stabilized_planner_agrees_with_stable_inversion(task, inversion):
    """The stabilized index-2 servo constraints (velocity-level rows + GGL correction)
    remove most of that oscillation: T1 within 2 % at N = 100 (measured 1.01 %)."""
    res = plan(task.override(stabilized=True))
    assert res.converged
    c = si.compare(res, inversion)
    assert c["u"]["joint1"] < 0.02
    assert c["beta"] < 0.02  # measured 0.30 %
    assert c["objective"] < 0.02  # measured 0.25 %
    # and it is T1's accuracy that changed: the index-3 run is measurably further off
    ref = si.compare(plan(task), inversion)
    assert c["u"]["joint1"] < 0.6 * ref["u"]["joint1"]


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_T1_agrees_within_two_percent_at_150_nodes(task, inversion):
    """The paper's reference grid for T1 (Fig. 11) is 150 steps: 1.2 % there."""
    t150 = task.override(nodes=150)
    res = plan(t150)
    assert res.converged
    c = si.compare(res, inversion.at(res.t))
    assert c["u"]["joint1"] < 0.02
    assert c["beta"] < 0.02


def test_unsupported_systems_are_refused(task):
    full = task.problem.system.with_actuated(["joint3"])
    prob = Problem(full, task.problem.reference, seed=task.problem.seed)
    with pytest.raises(FFPlannerError, match="as many outputs as actuators"):
        si.InternalDynamics(prob)


def test_compare_needs_the_same_grid(task, inversion):
    res = plan(task.override(nodes=40))
    with pytest.raises(FFPlannerError, match="same grid"):
        si.compare(res, inversion)


def test_stabilized_flag_from_the_command_line(tmp_path):
    """``plan --stabilized``: the run folder records the formulation and both servo levels."""
    import json

    from ffplanner.cli import main

    out = tmp_path / "run"
    assert (
        main(
            [
                "plan",
                "--tol",
                "0",
                str(TASK),
                "--stabilized",
                "--nodes",
                "40",
                "--out",
                str(out),
                "--no-plots",
                "--no-playback",
                "--quiet",
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stabilized"] is True and summary["converged"]
    assert summary["max_servo_error"] < 1e-9
    assert summary["max_servo_velocity_error"] < 1e-9
    assert summary["max_abs_ggl_multiplier"] > 0.0  # the correction is in use
