"""The SQP's safeguards: the Hessian strategies (switch to the exact Hessian, inertia
correction, probation), the acceptable termination at the noise floor, the second-order
correction, and what the result records about them."""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
from factories import ROOT, serial_task

import ffplanner
from ffplanner.errors import ConfigError
from ffplanner.problem.limits import Rest
from ffplanner.solvers import sqp
from ffplanner.solvers.qp_basis import BasisQP
from ffplanner.solvers.sqp_measures import Scales, with_diagonal
from ffplanner.solvers.sqp_steps import QPBackends, curvature_loop
from ffplanner.transcription.guess import rigid_guess


class Toy:
    """``min f(x) s.t. c(x) = 0`` from dense callables, with the NLP interface the SQP
    uses (Euclidean, no inequality rows, all variables and rows on one node). The
    Gauss–Newton model is ``∇²f + gn_reg I``, the exact one adds ``Σ y_i ∇²c_i``."""

    def __init__(self, f, g, hf, c, jac, hc, n, m, gn_reg=0.0, hessian="gauss-newton"):
        self.f_, self.g_, self.hf_, self.c_, self.jac_, self.hc_ = f, g, hf, c, jac, hc
        self.n = self.n_store = n
        self.n_eq = m
        self.C = self.C_store = sp.csr_matrix((0, n))
        self.lower = self.upper = np.zeros(0)
        self.var_node = np.zeros(n, dtype=int)
        self.row_node = np.zeros(m, dtype=int)
        self.options = SimpleNamespace(hessian=hessian)
        self.exact_hessian_available = True
        self.model_digest = b"toy"
        self.gn_reg = gn_reg
        self.exact_calls = 0

    def objective(self, x, regularized=True):
        return float(self.f_(x))

    def objective_gradient(self, x):
        return np.asarray(self.g_(x), dtype=float)

    def constraints(self, x):
        return np.asarray(self.c_(x), dtype=float)

    def constraints_and_jacobian(self, x):
        return self.constraints(x), sp.csc_matrix(self.jac_(x))

    def lagrangian_hessian(self, x, y, model=None):
        model = model or self.options.hessian
        H = np.asarray(self.hf_(x), dtype=float) + self.gn_reg * np.eye(self.n)
        if model == "exact":
            self.exact_calls += 1
            H = H + sum(yi * Hi for yi, Hi in zip(y, self.hc_(x), strict=True))
        return sp.csc_matrix(H)

    def retract(self, x, d, alpha=1.0):
        return x + alpha * d


def circle(gn_reg: float, hessian: str = "gauss-newton") -> Toy:
    """A linear objective on the unit circle: ``min −x₁ − x₂/2  s.t.  x₁² + x₂² = 1``
    (solution (2, 1)/√5). Its Gauss–Newton model has no curvature but ``gn_reg``: the
    curvature that holds the step on the circle is all in the constraint."""
    return Toy(
        lambda x: -x[0] - 0.5 * x[1],
        lambda x: np.array([-1.0, -0.5]),
        lambda x: np.zeros((2, 2)),
        lambda x: np.array([x @ x - 1.0]),
        lambda x: np.array([[2 * x[0], 2 * x[1]]]),
        lambda x: [2 * np.eye(2)],
        2,
        1,
        gn_reg=gn_reg,
        hessian=hessian,
    )


SOLUTION = np.array([2.0, 1.0]) / np.sqrt(5.0)


def test_a_stall_is_a_run_of_short_steps_that_does_not_halve_the_kkt_error():
    from ffplanner.solvers.sqp_measures import stuck

    crawl = [(10.0, 1.0)] + [(9.0 - 0.1 * k, 1e-3) for k in range(8)]
    assert stuck(crawl, 8, 1 / 64)
    assert not stuck(crawl[:-1], 8, 1 / 64)  # not yet 8 steps
    assert not stuck(crawl[:-1] + [(4.9, 1e-3)], 8, 1 / 64)  # halved over the window
    assert not stuck(crawl[:-1] + [(8.0, 0.5)], 8, 1 / 64)  # one step not cut back


def test_the_time_limit_stops_a_crawling_solve_and_says_so():
    """Gauss-Newton crawls on the circle (no switch): under the iteration cap of 40 a time
    limit shorter than one iteration ends the solve after its first iteration, as the cap
    would, with the termination naming the limit."""
    x0 = np.array([0.0, -1.0])
    opts = sqp.SQPOptions(hessian_switch=False, damping=False, max_iterations=40)
    capped = sqp.solve(circle(1e-3), x0, replace(opts, max_time_s=1e-9))
    assert capped.status is sqp.Status.MAX_ITERATIONS and capped.termination == "max_time"
    assert capped.iterations == 1
    free = sqp.solve(circle(1e-3), x0, opts)
    assert free.termination == "max_iterations" and free.iterations == 40


def test_gauss_newton_stall_switches_to_the_exact_hessian():
    x0 = np.array([0.0, -1.0])
    off = sqp.solve(circle(1e-3), x0, sqp.SQPOptions(hessian_switch=False, max_iterations=40))
    assert off.status is sqp.Status.MAX_ITERATIONS and off.hessian_switch_iteration is None
    assert max(h.step_length for h in off.history[1:]) < 0.1  # Gauss-Newton crawls
    on = sqp.solve(circle(1e-3), x0, sqp.SQPOptions(max_iterations=40))
    assert on.converged and on.termination == "tolerance" and on.iterations <= 20
    assert np.allclose(on.x, SOLUTION, atol=1e-8)
    k = on.hessian_switch_iteration
    assert k is not None and on.hessian == "exact" and on.switches[0] == (k, on.strategy)
    assert on.strategy_trials >= 1
    # the switch came after `switch_after` short steps, and the exact steps reach full length
    assert all(h.step_length < 0.25 for h in on.history[1 : k + 1])
    assert on.history[-1].step_length == 1.0


def test_stall_after_a_cycle_of_medium_steps_switches_too():
    """Steps of 1/4 .. 1 that cycle (no 10-fold progress in 9 iterations) are a stall."""
    x0 = np.array([0.0, -1.0])
    off = sqp.solve(circle(0.3), x0, sqp.SQPOptions(hessian_switch=False, max_iterations=30))
    assert not off.converged and min(h.step_length for h in off.history[1:]) >= 0.25
    on = sqp.solve(circle(0.3), x0, sqp.SQPOptions(max_iterations=30))
    assert on.converged and on.hessian_switch_iteration is not None
    assert np.allclose(on.x, SOLUTION, atol=1e-8)


@pytest.mark.parametrize("gn_reg", [1e-3, 1e-6])
def test_damped_gauss_newton_is_the_last_resort_without_the_exact_hessian(gn_reg):
    """Without an exact Hessian (as with the stabilized servo constraints) Gauss-Newton
    crawls on the circle; the damped strategy takes over at the stall and reaches the
    solution, stopping on the first-order test with the QP's multipliers, which must hold
    at the returned point."""
    x0 = np.array([0.0, -1.0])
    t = circle(gn_reg)
    t.exact_hessian_available = False
    off = sqp.solve(t, x0, sqp.SQPOptions(max_iterations=50, damping=False))
    assert off.status is sqp.Status.MAX_ITERATIONS and off.damped_steps == 0
    on = sqp.solve(t, x0, sqp.SQPOptions(max_iterations=50))
    assert on.converged and on.termination == "tolerance"
    assert on.strategy == "gauss-newton-damped" and on.switches[0][1] == on.strategy
    assert on.damped_steps > 0 and on.max_damping > 0
    assert np.allclose(on.x, SOLUTION, atol=1e-6)
    grad_l = t.objective_gradient(on.x) + t.jac_(on.x).T @ on.y
    assert np.abs(grad_l).max() <= sqp.SQPOptions().tol_stationarity
    assert np.abs(t.constraints(on.x)).max() <= sqp.SQPOptions().tol_constraint


def test_damped_gauss_newton_waits_for_the_default_strategies():
    """Where the exact Hessian cures the stall, the damped strategy is never tried."""
    on = sqp.solve(circle(1e-3), np.array([0.0, -1.0]), sqp.SQPOptions(max_iterations=40))
    assert on.converged and on.damped_steps == 0
    assert all(sw[1] != "gauss-newton-damped" for sw in on.switches)


class FlatExact(Toy):
    """A Toy whose exact Hessian is flat (``1e-9 I``): its steps are huge, and the line
    search cuts them to a few thousandths, which it accepts."""

    def lagrangian_hessian(self, x, y, model=None):
        if model == "exact":
            self.exact_calls += 1
            return sp.csc_matrix(1e-9 * np.eye(self.n))
        return super().lagrangian_hessian(x, y, model)


def test_an_accepted_but_losing_exact_step_does_not_hold_back_the_damped_one():
    """Gauss-Newton crawls on the circle and the exact Hessian's step, though accepted,
    lowers the merit less than Gauss-Newton's: the exact Hessian offers no way out, so the
    damped strategy is tried at the same stall and converges (before, the accepted exact
    step counted as an alternative and the SQP crawled to the iteration cap)."""
    t = FlatExact(
        *[getattr(circle(1e-3), a) for a in ("f_", "g_", "hf_", "c_", "jac_", "hc_")], 2, 1, gn_reg=1e-3
    )
    r = sqp.solve(t, np.array([0.0, -1.0]), sqp.SQPOptions(max_iterations=50))
    assert r.converged and r.termination == "tolerance", (r.status, r.iterations)
    assert r.switches[0] == (sqp.SQPOptions().switch_after, "gauss-newton-damped")
    assert r.hessian_switch_iteration is None and r.damped_steps > 0
    assert np.allclose(r.x, SOLUTION, atol=1e-6)


class Fickle(Toy):
    """A Toy whose exact Hessian is right for its first two evaluations (the strategy
    trial) and useless afterwards (flat: every step is huge)."""

    def lagrangian_hessian(self, x, y, model=None):
        if model == "exact" and self.exact_calls >= 2:
            self.exact_calls += 1
            return sp.csc_matrix(1e-9 * np.eye(self.n))
        return super().lagrangian_hessian(x, y, model)


def test_a_strategy_that_stalls_on_probation_is_abandoned():
    """The trial strategy wins one comparison, then its line search fails: the SQP goes
    back to the iterate where the trial began and continues without it."""
    t = Fickle(
        *[getattr(circle(1e-2), a) for a in ("f_", "g_", "hf_", "c_", "jac_", "hc_")], 2, 1, gn_reg=1e-2
    )
    calls: dict[int, int] = {}
    r = sqp.solve(
        t,
        np.array([0.0, -1.0]),
        # the damped Gauss-Newton strategy (the last resort after a failed probation) off:
        # the probation alone is under test here
        sqp.SQPOptions(max_iterations=25, damping=False),
        callback=lambda rec: calls.__setitem__(rec.iteration, t.exact_calls),
    )
    k = r.hessian_switch_iteration
    assert k is not None
    assert r.switches[0] == (k, "exact")
    back = r.switches[1]
    assert back[1] == f"gauss-newton (back to iteration {k})" and back[0] > k
    assert r.strategy == "gauss-newton" and r.hessian == "gauss-newton"
    assert len(r.switches) == 2
    # neither exact strategy is evaluated again after the return
    assert calls[r.iterations] == calls[back[0] + 1] > 0


def maratos(hessian: str = "exact") -> Toy:
    """Nocedal & Wright's Maratos example: ``min 2(x₁² + x₂² − 1) − x₁`` on the unit
    circle (solution (1, 0)); the ℓ1 merit rejects the full steps near the solution."""
    return Toy(
        lambda x: 2 * (x @ x - 1) - x[0],
        lambda x: np.array([4 * x[0] - 1, 4 * x[1]]),
        lambda x: 4 * np.eye(2),
        lambda x: np.array([x @ x - 1.0]),
        lambda x: np.array([[2 * x[0], 2 * x[1]]]),
        lambda x: [2 * np.eye(2)],
        2,
        1,
        hessian=hessian,
    )


def test_second_order_correction_takes_the_full_steps_the_merit_rejects():
    x0 = np.array([np.cos(0.5), np.sin(0.5)])
    plain = sqp.solve(maratos(), x0, sqp.SQPOptions(second_order_correction=False))
    soc = sqp.solve(maratos(), x0, sqp.SQPOptions())
    assert plain.converged and soc.converged
    assert np.allclose(soc.x, [1.0, 0.0], atol=1e-8)
    assert plain.soc_steps == 0 and any(h.step_length < 1 for h in plain.history[1:])
    assert soc.soc_steps >= 1 and soc.soc_trials >= soc.soc_steps
    assert all(h.step_length == 1.0 for h in soc.history[1:])
    assert soc.iterations < plain.iterations


def noisy(amplitude: float) -> Toy:
    """A linear-constraint QP whose residual carries evaluation noise of ``amplitude``
    (deterministic per point), with terms of size ~100: the violation cannot get below
    the noise, whatever the solver does."""
    rng = np.random.default_rng(0)
    A = rng.standard_normal((3, 6))
    xr = 100 * rng.standard_normal(6)
    b = A @ (xr + rng.standard_normal(6))

    def noise(x):
        seed = int.from_bytes(hashlib.blake2b(x.tobytes(), digest_size=8).digest(), "little")
        return amplitude * np.random.default_rng(seed).uniform(-1.0, 1.0, 3)

    return Toy(
        lambda x: 0.5 * (x - xr) @ (x - xr),
        lambda x: x - xr,
        lambda x: np.eye(6),
        lambda x: A @ x - b + noise(x),
        lambda x: A,
        lambda x: [np.zeros((6, 6))] * 3,
        6,
        3,
    )


def test_acceptable_termination_at_the_noise_floor():
    t = noisy(1e-8)
    x0 = np.zeros(6)
    r = sqp.solve(t, x0, sqp.SQPOptions())
    assert r.converged and r.termination == "acceptable"
    # not reachable by the plain test, but a solution to the scaled tolerances
    assert r.constraint_violation > sqp.SQPOptions().tol_constraint
    assert r.scaled_constraint_violation <= 1e-8 and r.stationarity_qp <= 1e-6
    scales = Scales(t)
    c, J = t.constraints_and_jacobian(r.x)
    assert scales.violation(r.x, c, J) == pytest.approx(r.scaled_constraint_violation)
    # the same stall without an acceptable level fails
    strict = sqp.solve(noisy(1e-8), x0, sqp.SQPOptions(acceptable_constraint=1e-14, max_iterations=30))
    assert not strict.converged and strict.termination != "acceptable"


def test_no_acceptable_stop_away_from_a_solution():
    """Noise of 1e-3 (1e-6 of the terms) is no solution: a failure, not a success."""
    r = sqp.solve(noisy(1e-3), np.zeros(6), sqp.SQPOptions(max_iterations=30))
    assert not r.converged and r.termination in ("line_search", "max_iterations")
    assert r.scaled_constraint_violation > sqp.SQPOptions().acceptable_constraint


def test_scaled_violation_uses_the_size_of_the_terms():
    t = noisy(0.0)
    scales = Scales(t)
    x = np.full(6, 1e3)
    c = np.array([1e-3, 0.0, 0.0])
    _, J = t.constraints_and_jacobian(x)
    s0 = float(np.abs(J.toarray()[0]).sum() * 1e3)
    assert scales.violation(x, c, J) == pytest.approx(1e-3 / s0)
    # rows with small terms are measured against 1, and a bound violation as it is
    assert scales.violation(np.zeros(6), c, J) == pytest.approx(1e-3)
    assert scales.violation(x, c, J, bound_violation=0.5) == 0.5


def _indefinite_qp():
    """An equality QP whose reduced Hessian has one negative curvature (along x₃, which
    no row constrains), and whose gradient points along it."""
    H = sp.csc_matrix(np.diag([2.0, 1.0, -1.0, 3.0]))
    A = sp.csc_matrix(np.array([[1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, -1.0]]))
    return H, np.array([0.1, -0.1, 1.0, 0.2]), A, np.array([0.03, -0.01])


def test_basis_qp_inertia_correction_makes_the_reduced_hessian_positive_definite():
    H, g, A, b = _indefinite_qp()
    Zd = sla.null_space(A.toarray())
    assert np.linalg.eigvalsh(Zd.T @ H.toarray() @ Zd).min() < 0
    var_node, row_node = np.array([0, 0, 1, 1]), np.array([0, 1])
    plain = BasisQP(var_node, row_node).solve(H, g, A, b)
    fixed = BasisQP(var_node, row_node).solve(H, g, A, b, inertia_correction=True)
    assert plain.regularization == 0.0 and not plain.curvature_checked
    assert fixed.curvature_checked and fixed.regularization > 0
    Hd = H.toarray() + fixed.regularization * np.eye(4)
    assert np.linalg.eigvalsh(Zd.T @ Hd @ Zd).min() > 0
    for s, Hm in ((plain, H.toarray()), (fixed, Hd)):  # each solves its own QP exactly
        assert np.allclose(Hm @ s.d + g + A.T @ s.y, 0.0, atol=1e-12)
        assert np.allclose(A @ s.d, b, atol=1e-12)
    # flat enough negative curvature is left alone under a tolerance
    lenient = BasisQP(var_node, row_node).solve(H, g, A, b, inertia_correction=True, inertia_tol=0.99)
    assert lenient.regularization == 0.0


def _two_node_structure():
    """What QPBackends reads of an NLP, for the 4-unknown, 2-row QP of _indefinite_qp."""
    return SimpleNamespace(
        C=sp.csr_matrix((0, 4)),
        var_node=np.array([0, 0, 1, 1]),
        row_node=np.array([0, 1]),
        n=4,
        n_eq=2,
        model_digest=b"toy",
    )


def test_curvature_loop_corrects_a_backend_that_cannot_tell_the_inertia():
    H, g, A, b = _indefinite_qp()
    nlp = _two_node_structure()
    qps = QPBackends(nlp, "kkt")
    Hd0 = with_diagonal(H, 0.0)
    first = qps.solve(Hd0, g, A, -b)
    assert float(first.d @ (H @ first.d)) < 0  # the KKT solve heads for the saddle
    sol, Hd, delta = curvature_loop(qps, Hd0, first, 0.0, g, A, b, None, None, None, 1e-9, 0.0)
    assert delta > 0 and sol.regularization == delta
    assert float(sol.d @ (Hd @ sol.d)) > 0
    assert np.allclose((Hd - H).diagonal(), delta)
    assert qps.patterns == 1  # H + δ I keeps the pattern: one backend object


def test_one_backend_object_per_hessian_pattern():
    H, g, A, b = _indefinite_qp()
    nlp = _two_node_structure()
    qps = QPBackends(nlp, "kkt")
    other = sp.csc_matrix(np.diag([2.0, 1.0, 1.0, 3.0]) + np.eye(4, k=1) + np.eye(4, k=-1))
    a = qps.solve(H, g, A, b)
    qps.solve(other, g, A, b)
    c = qps.solve(H, g, A, b)
    assert qps.patterns == 2
    assert np.array_equal(a.d, c.d)


def test_reference_case_keeps_the_plain_path():
    """Fast convergence never reaches the safeguards: the serial case at N = 40 ends by
    the plain tolerance test with Gauss-Newton steps only, all of full length."""
    task = serial_task(nodes=40)
    nlp = ffplanner.build(task.problem, task.transcription)
    r = sqp.solve(nlp, rigid_guess(nlp, task.problem.seed), task.solver)
    assert r.converged and r.termination == "tolerance"
    assert r.strategy == "gauss-newton" and r.switches == [] and r.strategy_trials == 0
    assert r.soc_trials == 0 and r.regularized_qps == 0
    assert all(h.step_length == 1.0 for h in r.history[1:])


def test_elastic_arm_needs_the_switch():
    """Kinova with an elastic elbow at N = 40: Gauss-Newton alone stalls (short steps),
    with the switch to the exact Hessian the plan converges (the free start: without the
    task's rest row, and without the acceleration regularization, whose curvature on the
    free start's fast modes lets Gauss-Newton converge here on its own)."""
    task = ffplanner.load_task(ROOT / "robots/kinova_elastic/task.yaml").override(nodes=40)
    task = replace(
        task,
        problem=replace(task.problem, rest=Rest()),
        transcription=replace(task.transcription, acceleration_regularization=0.0),
    )
    nlp = ffplanner.build(task.problem, task.transcription)
    x0 = rigid_guess(nlp, task.problem.seed)
    off = sqp.solve(nlp, x0, replace(task.solver, hessian_switch=False, max_iterations=15))
    on = sqp.solve(nlp, x0, task.solver)
    assert not off.converged and np.median([h.step_length for h in off.history[1:]]) < 0.25
    assert on.converged and on.iterations <= 15 and on.hessian_switch_iteration is not None
    assert on.constraint_violation <= 1e-10


@pytest.mark.parametrize(
    "field, value",
    [
        ("acceptable_iterations", 0),
        ("switch_after", 1.5),
        ("acceptable_constraint", 0.0),
        ("inertia_tolerance", 1.0),
        ("hessian_switch", "yes"),
        ("damping", "yes"),
        ("damping_initial", 0.0),
        ("max_time_s", 0.0),
        ("max_time_s", float("nan")),
        ("max_time_s", True),
    ],
)
def test_bad_options_name_the_field(field, value):
    with pytest.raises(ConfigError) as err:
        sqp.SQPOptions(**{field: value})
    assert f"solver.{field}" in str(err.value)


def test_a_trial_point_that_overflows_is_rejected_without_numpy_warnings():
    """A model with almost no curvature sends every trial step to 1e280 or beyond, where
    the objective overflows: the line search rejects them without letting NumPy's
    overflow warnings out (they were printed on failing plans) and ends the solve
    cleanly, at its start."""
    toy = Toy(
        lambda x: np.float64(x[0]) ** 2 + np.float64(x[1]) ** 2,
        lambda x: 2 * x,
        lambda x: np.zeros((2, 2)),
        lambda x: np.array([x[1] - 0.5]),
        lambda x: np.array([[0.0, 1.0]]),
        lambda x: [np.zeros((2, 2))],
        2,
        1,
        gn_reg=1e-290,
    )
    opts = sqp.SQPOptions(hessian_switch=False, damping=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        res = sqp.solve(toy, np.array([1.0, 0.0]), opts)
    assert res.status is sqp.Status.LINE_SEARCH_FAILED
    np.testing.assert_array_equal(res.x, [1.0, 0.0])
