"""The reconstructed 3-RPR parallel manipulator (paper §3.2).

Paper: J = 1.2864e-3 after 20 iterations (its exact geometry is unknown); an
independent model of this reading: J ≈ 1.7e-3. We test the order of magnitude."""

import numpy as np
import pinocchio as pin
import pytest
from factories import ROOT, given_grid_task, robot_task_with_rest

import ffplanner
from ffplanner.analysis.servo_ivp import integrate_servo
from ffplanner.analysis.zero_dynamics import zero_dynamics
from ffplanner.model.absolute import AbsoluteSystem
from ffplanner.model.output_kinematics import support_velocities
from ffplanner.transcription.guess import rigid_guess

TASK = ROOT / "robots" / "parallel_3rpr" / "task.yaml"


@pytest.fixture(scope="module")
def parallel():
    return ffplanner.plan(given_grid_task(TASK))


def test_parallel_converges(parallel):
    r = parallel
    assert r.converged and r.iterations <= 20
    assert r.residuals["max_servo_error"] <= 1e-9
    assert r.residuals["max_constraint_violation"] <= 1e-10
    assert 5e-4 < r.objective < 5e-3  # same order as the paper's 1.2864e-3 and an independent model's 1.7e-3
    assert r.passive_names == ["spring2"]


def test_parallel_closures_hold_independently(parallel):
    s = ffplanner.System.from_file(TASK.parent / "system.yaml")
    assert max(np.abs(s.closure(q)[0]).max() for q in parallel.q) < 1e-10
    y = np.array([s.output(q) for q in parallel.q])
    assert np.abs(y - parallel.y_des).max() < 1e-9


def test_pre_and_post_actuation(parallel):
    """Non-causal: β leaves the origin before the motion starts (t < 0.75 s) and has not
    settled before it ends (t > 2.75 s)."""
    r = parallel
    beta, t = r.beta[:, 0], r.t
    assert np.abs(beta[t < 0.75]).max() > 1e-4
    assert np.abs(beta[t > 2.75]).max() > 1e-4
    assert np.ptp(r.y_des[t < 0.75], axis=0).max() == 0.0  # the plate is still meanwhile
    assert np.abs(r.u[t < 0.75]).max() > 0.1


def test_zero_dynamics_is_a_saddle():
    s = ffplanner.System.from_file(TASK.parent / "system.yaml")
    z = zero_dynamics(s, np.zeros(s.nq))
    assert z.is_saddle
    # the same in the absolute formulation of the serial machine: a cross-check of the
    # closure-aware projection against minimal coordinates
    serial = ffplanner.System.from_file(ROOT / "robots" / "serial_cart" / "system.yaml")
    task = given_grid_task(ROOT / "robots" / "serial_cart" / "task.yaml")
    nlp = ffplanner.build(task.problem, task.transcription)
    q0 = nlp.split(rigid_guess(nlp, task.problem.seed))["q"][0]
    a = AbsoluteSystem(serial)
    zm, za = zero_dynamics(serial, q0), zero_dynamics(a, a.from_minimal(q0))
    assert np.allclose(np.sort(zm.eigenvalues.real), np.sort(za.eigenvalues.real), rtol=1e-6)


def test_classical_method_diverges_on_parallel_machine(parallel):
    task = given_grid_task(TASK)
    nlp = ffplanner.build(task.problem, task.transcription)
    q0 = nlp.split(rigid_guess(nlp, task.problem.seed))["q"][0]
    r = integrate_servo(task.problem.system, task.problem.reference, q0, task.transcription.scheme)
    assert r.diverged and r.time < 2.75
    assert np.abs(r.u).max() > 10 * np.abs(parallel.u).max() or "Newton" in r.reason


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_parallel_absolute_formulation(parallel):
    """The paper solves this machine in absolute coordinates: same J to O(h²)."""
    r = ffplanner.plan(given_grid_task(TASK).override(formulation="absolute"))
    assert r.converged
    assert r.residuals["max_constraint_violation"] <= 1e-10
    assert r.objective == pytest.approx(parallel.objective, rel=0.02)
    rel = np.linalg.norm(r.u - parallel.u) / np.linalg.norm(parallel.u)
    assert rel < 0.05, rel


def test_absolute_orientation_output_derivatives():
    a = AbsoluteSystem(ffplanner.System.from_file(TASK.parent / "system.yaml"))
    rng = np.random.default_rng(5)
    q = rng.normal(size=a.nq) * 0.3
    _, J = a.output_and_jacobian(q)
    eps = 1e-6
    fd = np.array([(a.output(q + e) - a.output(q - e)) / (2 * eps) for e in eps * np.eye(a.nq)]).T
    assert np.allclose(J, fd, atol=1e-7)
    q0 = a.from_minimal(np.zeros(8))
    assert np.allclose(
        a.output(q0), ffplanner.System.from_file(TASK.parent / "system.yaml").output(np.zeros(8)), atol=1e-9
    )


@pytest.mark.slow  # whole plans: the full suite only
@pytest.mark.parametrize("stabilized", [False, True])
@pytest.mark.parametrize("rest", ["all", "passive"])
@pytest.mark.parametrize("robot", ["fourbar", "parallel_3rpr"])
def test_closed_loops_start_at_rest_without_repeated_rows(tmp_path, robot, rest, stabilized):
    """`rest: {start: all}` on a closed-loop machine: every velocity vanishes at the first
    node, so the velocity-level closure B(q_1) v_1 = 0 of the consistent start holds
    already; its rows repeated m of the rest rows and the SQP stalled (four-bar:
    max_iterations; 3-RPR: unresolved at 167 nodes). With the passive joints at rest,
    the m closure rows on the nu <= m actuated velocities stop those too (four-bar: 4 rows
    on 3 velocities, max_iterations; 3-RPR 12 rows on 9, 21 iterations). With stabilized
    rows, J_y v = 0 pins the ny joints that move the outputs (on the tree cut open at the
    loops: not the other legs' actuators), so the rest rows leave those out (before:
    four-bar max_iterations, 3-RPR line_search_failed). Now all converge, at rest."""
    task_file = robot_task_with_rest(robot, tmp_path, f"{{start: {rest}}}")
    task = ffplanner.load_task(task_file).override(stabilized=stabilized)
    nlp = ffplanner.planner.build(task.problem, task.transcription)
    pinned = nlp.ny if stabilized else 0  # by J_y v = 0: on the output's own leg
    assert "start_clos" not in nlp.rows and len(nlp.rest_v[0]) == nlp.nv - pinned
    r = ffplanner.plan(task)
    assert r.status is ffplanner.Status.CONVERGED, r.accuracy.reason if r.accuracy else r.status
    assert r.iterations <= 10  # the last level's; the stalls above took 21 to 50
    assert np.abs(r.v[0]).max() <= 1e-12
    assert r.residuals["max_constraint_violation"] <= 1e-9


def test_outputs_move_only_with_their_own_leg():
    """On the 3-RPR cut open at its loops the plate hangs on leg 1: only base1, slide1 and
    vertex1 move its frame (the stabilized rows' branch, which the rest rows leave out);
    on the four-bar the coupler point moves with the crank and the coupler joint."""
    for robot, want in (
        ("parallel_3rpr", {"base1", "slide1", "vertex1"}),
        ("fourbar", {"crank", "coupler_joint"}),
    ):
        system = ffplanner.System.from_file(ROOT / "robots" / robot / "system.yaml")
        cols = support_velocities(system.model, system.outputs)
        names = {
            n for n in system.model.names[1:] if system.model.joints[system.model.getJointId(n)].idx_v in cols
        }
        assert names == want
        J = np.vstack([system.output_jacobian(pin.randomConfiguration(system.model)) for _ in range(3)])
        others = np.setdiff1d(np.arange(system.nv), cols)
        assert np.abs(J[:, others]).max() == 0.0 and np.abs(J[:, cols]).max() > 0.0


@pytest.mark.slow  # whole plans: the full suite only
@pytest.mark.parametrize("stabilized", [False, True])
@pytest.mark.parametrize("rest", ["{end: passive}", "{start: all, end: all}"])
@pytest.mark.parametrize("robot", ["fourbar", "parallel_3rpr"])
def test_closed_loops_end_at_rest_with_rows_for_the_internal_motion(tmp_path, robot, rest, stabilized):
    """At the last node the velocities follow from the nodes before, and with the outputs
    held and the loops closed only nv − m − ny are left to stop: the 3-RPR's elastic joint
    (one row, where `end: passive` gave five), the four-bar none (a fully actuated loop).
    Rows for more stalled the SQP with the constraints met (3-RPR `end: passive`:
    line_search_failed, stationarity 80; four-bar `end: all`: line_search_failed). Now
    all converge, and the held outputs and closures stop every velocity with them."""
    task_file = robot_task_with_rest(robot, tmp_path, rest)
    task = ffplanner.load_task(task_file).override(stabilized=stabilized)
    system = task.problem.system
    nlp = ffplanner.planner.build(task.problem, task.transcription)
    internal = [i for i in system.passive_v if system.K[i] > 0]  # 3-RPR: spring2; four-bar: none
    assert list(nlp.rest_v[1]) == internal and len(internal) == nlp.nv - nlp.m - nlp.ny
    r = ffplanner.plan(task)
    assert r.status is ffplanner.Status.CONVERGED, r.accuracy.reason if r.accuracy else r.status
    assert r.iterations <= 10
    # every velocity stops: exactly with the row (3-RPR), else to the scheme's O(h)
    # decay over the post-actuation (four-bar: 3e-5 of its largest speed, as without rows)
    assert np.abs(r.v[-1]).max() <= (1e-8 if internal else 1e-4) * np.abs(r.v).max()
