"""Inequality limits (effort/position/velocity rows of ``nlp.C``), rest conditions and
the effort objective on the serial reference machine (the paper's §3.1), at small N."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from factories import given_grid_task

from ffplanner.errors import ConfigError, UnknownNameError
from ffplanner.model.load import load_system
from ffplanner.planner import build, plan
from ffplanner.problem.limits import Bound, Limits, Rest, violation
from ffplanner.problem.objectives import ControlEffort, PassiveMotion
from ffplanner.solvers.sqp import Status
from ffplanner.transcription.guess import rigid_guess

ROOT = Path(__file__).resolve().parents[1]
TASK = ROOT / "robots" / "serial_cart" / "task.yaml"
N = 60


@pytest.fixture(scope="module")
def task():
    t = given_grid_task(TASK)
    return replace(t, problem=t.problem.with_nodes(N))


@pytest.fixture(scope="module")
def free(task):
    r = plan(task)
    assert r.converged
    return r


def _with(task, **kw):
    return replace(task, problem=replace(task.problem, **kw))


def _bound_violation(r, i, lo, hi, mask):
    u = r.u[mask, i]
    return float(max(np.max(lo - u, initial=0.0), np.max(u - hi, initial=0.0)))


def test_windowed_torque_bound_active_converges(task, free):
    """A T2 bound tighter than the unconstrained peak in the pre-actuation window
    [0, 0.05] s: converges, the bound holds to 1e-9, J goes up, servo stays exact."""
    mask = free.t <= 0.05
    peak = float(np.abs(free.u[mask, 2]).max())
    ub = 0.2 * peak
    r = plan(_with(task, limits=Limits((Bound("effort", "joint2", -ub, ub, during=(0.0, 0.05)),))))
    assert r.converged, r.status
    assert _bound_violation(r, 2, -ub, ub, mask) <= 1e-9
    assert np.abs(r.u[mask, 2]).max() > ub - 1e-6  # the bound is active
    assert r.objective > free.objective
    assert r.residuals["max_servo_error"] <= 1e-9


def test_limits_example_with_stabilized_servo_constraints():
    """robots/serial_cart/limits.yaml with the stabilized servo constraints: as many
    active bounds as free directions pin the step (r = 3), which the least-distance
    solve alone met only to 5e-10 (the SQP stalled there for 50 iterations); with the
    active-set polish it converges (measured: 8 iterations) with the bounds exact."""
    t = given_grid_task(ROOT / "robots" / "serial_cart" / "limits.yaml").override(stabilized=True)
    r = plan(t)
    assert r.converged, r.status
    assert r.iterations <= 15
    assert r.residuals["max_bound_violation"] <= 1e-10
    assert r.residuals["max_servo_error"] <= 1e-9


def test_peak_bound_whole_horizon_is_infeasible(task, free):
    """With as many outputs as actuators the bounded inverse is unique away from the
    horizon ends: a bound 10 % below the mid-motion peak cannot be met -> 'infeasible'."""
    peak = float(np.abs(free.u[:, 2]).max())
    r = plan(_with(task, limits=Limits((Bound("effort", "joint2", -0.9 * peak, 0.9 * peak),))))
    assert r.status is Status.INFEASIBLE
    assert r.status.value == "infeasible"


def test_impossible_force_bound_is_infeasible(task, caplog):
    import logging

    with caplog.at_level(logging.WARNING, logger="ffplanner.planner"):
        r = plan(_with(task, limits=Limits((Bound("effort", "cart_x", -1.0, 1.0),))))
    assert r.status is Status.INFEASIBLE
    msg = " ".join(rec.getMessage() for rec in caplog.records)
    assert "infeasible" in msg and "effort limit of 'cart_x'" in msg and "bounds [-1, 1]" in msg
    assert r.residuals["max_bound_violation"] > 1.0


def test_inactive_bounds_change_nothing(task, free):
    """URDF effort limits (1000 N, 1000 N m) are far from the solution: same J."""
    r = plan(_with(task, limits=Limits(from_urdf=("effort",))))
    assert r.converged
    assert abs(r.objective - free.objective) <= 1e-9 * free.objective


def test_rows_of_C(task):
    lim = Limits(
        (
            Bound("effort", "joint1", -5.0, 7.0),
            Bound("velocity", "joint3", -2.0, 3.0),
            Bound("position", "cart_x", -1.2, 1.2, during=(0.0, 0.5)),
        )
    )
    nlp = build(_with(task, limits=lim).problem, task.transcription)
    n_win = int(np.sum(nlp.t <= 0.5 + 1e-12))
    assert nlp.n_in == 2 * N + n_win
    x = rigid_guess(nlp, task.problem.seed)
    z = nlp.split(x)
    Cx = nlp.C @ x
    assert np.allclose(Cx[:N], z["u"][:, 1])
    assert np.allclose(Cx[N : 2 * N], z["v"][:, 3])
    assert np.allclose(Cx[2 * N :], z["q"][:n_win, 0])
    assert np.allclose(nlp.lower[:N], -5.0) and np.allclose(nlp.upper[:N], 7.0)
    expected = max(0.0, float(np.max(z["u"][:, 1] - 7.0)), float(np.max(-5.0 - z["u"][:, 1])))
    assert violation(nlp.inequalities, x) == pytest.approx(expected, abs=1e-12)


def test_urdf_limits_resolved(task):
    bounds = Limits(from_urdf=("effort", "velocity", "position")).resolve(task.problem.system)
    got = {(b.kind, b.name): (b.lower, b.upper) for b in bounds}
    assert got[("effort", "cart_x")] == (-1000.0, 1000.0)
    assert got[("velocity", "joint3")] == (-20.0, 20.0)
    assert got[("position", "cart_x")] == (-1.5, 1.5)
    assert ("effort", "joint3") not in got  # passive: no actuator


def _write_task(tmp_path, limits_yaml: str) -> Path:
    text = TASK.read_text().replace("system: system.yaml", f"system: {TASK.parent / 'system.yaml'}")
    p = tmp_path / "task.yaml"
    p.write_text(text + limits_yaml)
    return p


def test_task_limits_parsed(tmp_path):
    p = _write_task(
        tmp_path,
        "limits:\n  effort: {cart_x: 80.0, joint1: [-150.0, 120.0],"
        " joint2: {bound: 0.5, during: [0.0, 0.1]}}\n  from_urdf: [velocity]\n"
        "  position: {joint3: [null, 0.3]}\n"
        "rest: {start: true}\n",
    )
    t = given_grid_task(p)
    b = {x.name: x for x in t.problem.limits.bounds}
    assert (b["cart_x"].lower, b["cart_x"].upper) == (-80.0, 80.0)
    assert (b["joint1"].lower, b["joint1"].upper) == (-150.0, 120.0)
    assert b["joint2"].during == (0.0, 0.1)
    assert t.problem.limits.from_urdf == ("velocity",)
    assert (b["joint3"].lower, b["joint3"].upper) == (-np.inf, 0.3)
    nlp = build(t.problem, t.transcription)
    rows = [i for i, lab in enumerate(nlp.inequalities.labels) if lab[:2] == ("position", "joint3")]
    assert len(rows) == t.problem.reference.horizon.nodes
    assert np.all(nlp.lower[rows] == -1e20) and np.all(nlp.upper[rows] == 0.3)  # finite for QP
    assert t.problem.rest == Rest(True, False)


@pytest.mark.parametrize(
    "yaml_text, exc, words",
    [
        ("limits:\n  effort: {joint1: [10.0, -10.0]}\n", ConfigError, ["limits.effort.joint1", "lower"]),
        ("limits:\n  effort: {joint3: 5.0}\n", UnknownNameError, ["actuator", "joint3", "cart_x"]),
        ("limits:\n  position: {nope: [0, 1]}\n", UnknownNameError, ["joint", "nope", "joint1"]),
        ("limits:\n  torque: {joint1: 5.0}\n", ConfigError, ["torque", "effort"]),
        ("limits:\n  effort: {joint1: -5.0}\n", ConfigError, ["limits.effort.joint1", "> 0"]),
        ("limits:\n  effort: {joint1: [1, 2, 3]}\n", ConfigError, ["limits.effort.joint1", "null"]),
        ("limits:\n  from_urdf: [mass]\n", ConfigError, ["from_urdf", "effort"]),
    ],
)
def test_bad_limits(tmp_path, yaml_text, exc, words):
    p = _write_task(tmp_path, yaml_text)
    with pytest.raises(exc) as err:
        given_grid_task(p)
    msg = str(err.value)
    assert str(p) in msg
    for w in words:
        assert w in msg


def test_rest_start(task, free):
    r = plan(_with(task, rest=Rest(start=True)))
    assert r.converged
    assert np.abs(r.v[0]).max() <= 1e-10
    assert np.abs(free.v[0]).max() > 1e-6  # it was not at rest without the rows
    assert r.objective >= free.objective - 1e-12


def test_effort_objective_value_and_gradient(task):
    w = (1e-3, 2e-3, 5e-3)
    prob = replace(task.problem, objectives=[PassiveMotion(weight=2.0), ControlEffort(per_actuator=w)])
    nlp = build(prob, task.transcription)
    x = rigid_guess(nlp, prob.seed)
    z = nlp.split(x)
    hk = np.full(N, nlp.h)
    hk[-1] = 0.0
    expected = float(hk @ (2.0 * z["q"][:, 3] ** 2 + (z["u"] ** 2) @ np.array(w)))
    assert nlp.objective(x, regularized=False) == pytest.approx(expected, rel=1e-12)
    g = nlp.objective_gradient(x)
    rng = np.random.default_rng(3)
    for _ in range(3):
        d = rng.standard_normal(nlp.n)
        eps = 1e-6
        fd = (nlp.objective(x + eps * d) - nlp.objective(x - eps * d)) / (2 * eps)
        assert fd == pytest.approx(g @ d, rel=1e-6, abs=1e-12)


def test_effort_objective_solves_and_lowers_effort(task, free):
    prob = replace(task.problem, objectives=[PassiveMotion(), ControlEffort(weight=1e-4)])
    r = plan(replace(task, problem=prob))
    assert r.converged
    eff = lambda res: float(np.sum(res.u[:-1] ** 2))  # noqa: E731
    assert eff(r) <= eff(free)
    assert r.residuals["max_servo_error"] <= 1e-9


def test_rest_end_passive(task, free):
    r = plan(_with(task, rest=Rest(start=True, end=True, coordinates="passive")))
    assert r.converged
    pv = task.problem.system.passive_v
    assert np.abs(r.v[0, pv]).max() <= 1e-10 and np.abs(r.v[-1, pv]).max() <= 1e-10
    assert np.abs(free.v[-1, pv]).max() > 1e-6
    assert r.residuals["max_servo_error"] <= 1e-9


def test_bad_rest(tmp_path):
    p = _write_task(tmp_path, "rest: {start: yes-please}\n")
    with pytest.raises(ConfigError, match="rest.start"):
        given_grid_task(p)


@pytest.mark.parametrize("coords", ["all", "passive"])
def test_rest_rows_jacobian_fd(task, coords):
    prob = replace(task.problem, rest=Rest(True, True, coords))
    nlp = build(prob, task.transcription)
    x = rigid_guess(nlp, prob.seed)
    rng = np.random.default_rng(8)
    x = x + 0.05 * rng.standard_normal(x.size)
    c, J = nlp.constraints_and_jacobian(x)
    n_rest = 4 if coords == "all" else 1
    assert nlp.row["rest_start"].stop - nlp.row["rest_start"].start == n_rest
    z = nlp.split(x)
    assert np.allclose(c[nlp.row["rest_end"]], z["v"][-1, nlp.rest_v[1]])
    d = rng.standard_normal(nlp.n)
    eps = 1e-6
    fd = (nlp.constraints(x + eps * d) - nlp.constraints(x - eps * d)) / (2 * eps)
    assert np.allclose(J @ d, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_zero_urdf_limits_are_ignored():
    """example-robot-data's double_pendulum has limit lower=upper=effort=velocity=0
    (unset): taking them literally would freeze the machine; they are skipped."""

    s = load_system(
        "double_pendulum", {"joint2": {"stiffness": 1.0}}, {"p": {"frame": "link2", "components": ["y"]}}
    )
    assert Limits(from_urdf=("effort", "velocity", "position")).resolve(s) == []
