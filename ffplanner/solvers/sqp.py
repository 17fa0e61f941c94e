"""The *solver*: a line-search SQP on the ℓ1 merit function.

At each iterate the QP ``min ½ dᵀ H d + ∇fᵀ d  s.t.  ∇c d = −c,  l − Cx ≤ C d ≤ u − Cx``
gives the step and the multiplier estimate; an ℓ1 merit function
``φ(x) = f(x) + ρ ‖c(x)‖₁`` with Armijo backtracking (and a second-order correction of
a rejected full step) globalizes it. Safeguards make it converge on stiff,
ill-conditioned problems with default settings (docs/solver.md):

- **Hessian strategies**: the Gauss–Newton model (the objective's Hessian) is cheap and
  enough on the reference cases. When the current model stalls (short steps or no
  progress for ``switch_after`` iterations) or its line search fails, the steps of the
  other strategies are computed from the same iterate too — the exact Lagrangian
  Hessian, and the exact one with an **inertia correction** ``H + δ I`` that makes the
  reduced Hessian positive definite — and the SQP continues with the strategy whose
  step lowers the merit most.
- **Acceptable termination** (as IPOPT's ``acceptable_tol``): when the violation and the
  stationarity stall at the noise floor of the problem's conditioning, the iterate is
  accepted if it satisfies tolerances *scaled by the size of the terms* of each
  constraint row and of each gradient component (:mod:`ffplanner.solvers.sqp_measures`); the
  status is then ``converged`` with ``termination = "acceptable"``.
- Each Hessian pattern gets its own QP backend object (:class:`~ffplanner.solvers.sqp_steps.
  QPBackends`): a backend may cache structure built from the pattern.
"""

from __future__ import annotations

import enum
import logging
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ffplanner.errors import ConfigError
from ffplanner.solvers.qp import BACKENDS, QPSolution
from ffplanner.solvers.sqp_measures import Scales, with_diagonal
from ffplanner.solvers.sqp_steps import Accepted, LineSearch, QPBackends, curvature_loop, line_search

_log = logging.getLogger(__name__)


class Status(enum.StrEnum):
    """How a solve ended."""

    CONVERGED = "converged"
    MAX_ITERATIONS = "max_iterations"
    LINE_SEARCH_FAILED = "line_search_failed"
    QP_FAILED = "qp_failed"
    INFEASIBLE = "infeasible"
    # the SQP converged, but the plan is not trustworthy: its estimated output error is
    # above the tolerance (a node or time cap was hit) or its controls oscillate from node
    # to node (the grid does not resolve the fast zero dynamics); see docs/accuracy.md
    UNRESOLVED = "unresolved"


#: the Hessian strategies: (model of ``NLP.lagrangian_hessian``, inertia correction)
STRATEGIES = {
    "gauss-newton": ("gauss-newton", False),
    "exact": ("exact", False),
    "exact-corrected": ("exact", True),
}

#: which test ended a solve (:attr:`SQPResult.termination`)
TERMINATIONS = ("tolerance", "acceptable", "max_iterations", "line_search", "qp_failed", "infeasible")


@dataclass(frozen=True)
class SQPOptions:
    """SQP settings.

    Attributes:
        max_iterations: QP solves at most.
        tol_constraint: bound on ``‖c‖∞`` (and on inequality violation) at convergence.
        tol_stationarity: bound on ``‖∇f + ∇cᵀ y + Cᵀ z‖∞ / max(1, ‖∇f‖∞)``.
        acceptable_constraint: bound on the *scaled* violation ``max |c_i| / s_i`` for an
            acceptable stop, ``s_i = max(1, Σ_j |∂c_i/∂x_j| |x_j|)`` the size of row i's terms.
        acceptable_stationarity: bound on the stationarity measure of
            ``tol_stationarity``, with the QP's multipliers, for an acceptable stop.
        acceptable_iterations: consecutive iterations without progress (the KKT error
            shrinking by less than 10 %) at an acceptable point before stopping there, and
            only once the exact Hessian has been tried from the stall (when available); a
            failed line search or the iteration cap at an acceptable point stops at once.
        hessian_switch: try the other Hessian strategies when the current one stalls
            (the exact Lagrangian Hessian, plain and inertia-corrected, when the NLP has
            it: not with the stabilized servo constraints); ``False``: the task's model
            throughout.
        switch_after: consecutive stalled iterations (a step shorter than 1/4, or the
            KKT error shrinking by less than 10 %) before the other strategies are tried
            (and before a strategy on probation is given up); they are also tried when
            the KKT error has not shrunk 10-fold in ``3 switch_after`` iterations (slow
            linear convergence, or a cycle of medium steps).
        inertia_correction: offer the exact Hessian with ``H + δ I`` (the reduced
            Hessian made positive definite) as a strategy; it is also the fallback when
            the plain exact step's line search fails.
        inertia_tolerance: curvatures above ``−inertia_tolerance`` times the reduced
            Hessian's largest count as flat, not negative, in the inertia correction.
        qp_eps_abs: ProxSuite absolute accuracy far from the solution; near it the QP
            is asked for ``clip(0.01 ‖c‖∞, qp_eps_min, qp_eps_abs)``.
        qp_eps_min: the tightest QP accuracy asked for.
        qp_mu_eq: ProxSuite equality proximal parameter (small: near-exact equalities).
        qp_max_iter: ProxSuite iteration cap per QP.
        line_search: Armijo backtracking on the ℓ1 merit (off: full steps).
        armijo: sufficient-decrease constant; backtrack: step reduction factor;
        min_step: smallest step length tried before failing.
        second_order_correction: when the full step is rejected, try it once more with a
            second-order correction before backtracking (cures the Maratos effect).
        qp_backend: ``"auto"`` (``"basis"`` without inequality rows, ``"nullspace"`` with
            them), ``"basis"`` (null-space solve on a basis of the equality Jacobian,
            :mod:`ffplanner.solvers.qp_basis`), ``"nullspace"`` (the basis solve + a dense reduced
            QP for the bounds, :mod:`ffplanner.solvers.qp_bounds`), ``"kkt"`` (banded KKT LU) or
            ``"proxsuite"`` (sparse ProxSuite; see :mod:`ffplanner.solvers.qp`).
    """

    max_iterations: int = 50
    tol_constraint: float = 1e-10
    tol_stationarity: float = 1e-7
    acceptable_constraint: float = 1e-8
    acceptable_stationarity: float = 1e-6
    acceptable_iterations: int = 3
    hessian_switch: bool = True
    switch_after: int = 3
    inertia_correction: bool = True
    inertia_tolerance: float = 1e-3
    qp_eps_abs: float = 1e-9
    qp_eps_min: float = 1e-13
    qp_mu_eq: float = 1e-9
    qp_max_iter: int = 1000
    line_search: bool = True
    armijo: float = 1e-4
    backtrack: float = 0.5
    min_step: float = 1e-8
    qp_backend: str = "auto"
    second_order_correction: bool = True

    def __post_init__(self) -> None:
        for name in ("max_iterations", "acceptable_iterations", "switch_after"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"got {v!r}", field=f"solver.{name}", expected="an integer >= 1")
        for name in (
            "tol_constraint",
            "tol_stationarity",
            "qp_eps_abs",
            "qp_mu_eq",
            "acceptable_constraint",
            "acceptable_stationarity",
        ):
            if not getattr(self, name) > 0:
                raise ConfigError(
                    f"got {getattr(self, name)!r}", field=f"solver.{name}", expected="a number > 0"
                )
        for name in ("hessian_switch", "inertia_correction", "line_search", "second_order_correction"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(
                    f"got {getattr(self, name)!r}", field=f"solver.{name}", expected="true or false"
                )
        if self.qp_backend not in BACKENDS:
            raise ConfigError(
                f"got {self.qp_backend!r}",
                field="solver.qp_backend",
                expected="one of " + ", ".join(BACKENDS),
            )
        if not 0 <= self.inertia_tolerance < 1:
            raise ConfigError(
                f"got {self.inertia_tolerance!r}",
                field="solver.inertia_tolerance",
                expected="a number in [0, 1)",
            )
        if not 0 < self.backtrack < 1 or not 0 < self.armijo < 0.5:
            raise ConfigError("backtrack must be in (0, 1) and armijo in (0, 0.5)", field="solver")


@dataclass
class Iteration:
    """One SQP iteration's log line."""

    iteration: int
    objective: float
    constraint_violation: float
    stationarity: float
    step_length: float
    qp_iterations: int
    qp_time_s: float
    merit: float


@dataclass
class SQPResult:
    """What the SQP returns: the last iterate, its multipliers, the history and which
    strategies ran.

    Attributes:
        termination: the test that ended the solve (one of :data:`TERMINATIONS`):
            ``"tolerance"`` (``tol_constraint`` and ``tol_stationarity`` met),
            ``"acceptable"`` (the scaled tolerances met where the iterates stalled), or
            what stopped it otherwise.
        hessian: the Hessian model of the last step (``"gauss-newton"`` or ``"exact"``).
        hessian_switch_iteration: the first iteration whose step was taken with the
            exact Hessian although the task asked for Gauss–Newton (``None``: none).
        strategy: the Hessian strategy of the last step, one of :data:`STRATEGIES`.
        switches: ``(iteration, strategy)`` each time the strategy changed.
        strategy_trials: steps computed with another strategy to compare (at stalls
            and failed line searches).
        soc_steps: accepted second-order-correction steps; soc_trials: attempted ones.
        regularized_qps: QPs solved with an inertia correction ``δ > 0``;
        max_regularization: the largest ``δ`` used.
        scaled_constraint_violation: the acceptable test's violation at the last iterate
            (each row divided by the size of its terms, :mod:`ffplanner.solvers.sqp_measures`).
        stationarity_qp: the stationarity measure of ``tol_stationarity`` at the last
            iterate with the multipliers of the QP solved there (the iterate's own
            multipliers lag behind them after short steps).
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    status: Status
    iterations: int
    history: list[Iteration] = field(default_factory=list)
    solve_time_s: float = 0.0
    qp_time_s: float = 0.0
    eval_time_s: float = 0.0
    constraint_violation: float = np.inf
    stationarity: float = np.inf
    termination: str = "max_iterations"
    hessian: str = "gauss-newton"
    hessian_switch_iteration: int | None = None
    strategy: str = "gauss-newton"
    switches: list[tuple[int, str]] = field(default_factory=list)
    strategy_trials: int = 0
    soc_steps: int = 0
    soc_trials: int = 0
    regularized_qps: int = 0
    max_regularization: float = 0.0
    scaled_constraint_violation: float = np.inf
    stationarity_qp: float = np.inf

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED


@dataclass
class _Step:
    """One strategy's QP step from the current iterate, and its line search."""

    strategy: str
    H: sp.csc_matrix  # the Hessian the QP was solved with (its pattern too)
    correct: bool  # the backend applies the inertia correction itself
    sol: QPSolution
    accepted: Accepted | None = None
    merit: float = np.inf


@dataclass
class _Probation:
    """A strategy taken at a stall, on probation: the iterate it started from (state),
    the strategy before it, the strategies tried then, that iteration and its KKT error."""

    state: tuple
    previous: str
    tried: tuple[str, ...]
    iteration: int
    kkt: float


def solve(nlp, x0: np.ndarray, options: SQPOptions | None = None, callback=None) -> SQPResult:
    """Run the SQP from ``x0``.

    Args:
        nlp: the transcribed problem (:class:`ffplanner.transcription.nlp.NLP`).
        x0: initial iterate (length ``nlp.n_store``).
        options: solver settings.
        callback: called with each :class:`Iteration` as it completes (progress).

    Returns:
        SQPResult with the status; never raises on non-convergence.
    """
    opts = options or SQPOptions()
    t_start = time.perf_counter()
    x = np.asarray(x0, dtype=float).copy()
    C, lo, up = nlp.C, nlp.lower, nlp.upper
    Cs = getattr(nlp, "C_store", C)  # C x on the stored iterate (differs when nq != nv)
    n_in = C.shape[0]
    y = np.zeros(nlp.n_eq)
    z = np.zeros(n_in)
    rho = 0.0
    history: list[Iteration] = []
    qps = QPBackends(nlp, opts.qp_backend, opts.qp_eps_abs, opts.qp_mu_eq, opts.qp_max_iter)
    ls_opts = LineSearch(
        opts.line_search,
        opts.armijo,
        opts.backtrack,
        opts.min_step,
        opts.tol_constraint,
        opts.second_order_correction,
        opts.qp_eps_abs,
        opts.inertia_tolerance,
    )
    counts = {"soc_trials": 0}
    scales = Scales(nlp)
    out = SQPResult(x=x, y=y, z=z, status=Status.MAX_ITERATIONS, iterations=0, history=history)
    strategy = nlp.options.hessian
    available = [strategy]
    if opts.hessian_switch and nlp.exact_hessian_available:
        available = [s for s in STRATEGIES if s != "exact-corrected" or opts.inertia_correction]
    out.strategy, out.hessian = strategy, STRATEGIES[strategy][0]
    eval_time = 0.0
    it = 0
    stalled = 0  # consecutive iterations without progress (for the strategy trials)
    kkts: list[float] = []  # the KKT error per iteration since the last trial
    idle = 0  # ... at an acceptable point (for the acceptable stop)
    floor_trial = False  # the other strategies were tried since the iterates reached it
    kkt_prev = np.inf
    delta_prev = 0.0  # last inertia correction (the next one starts from a third of it)

    def in_viol(xv):
        if n_in == 0:
            return 0.0
        Cx = Cs @ xv
        return float(max(np.max(lo - Cx, initial=0.0), np.max(Cx - up, initial=0.0)))

    def bounds_at(xv, dv=None):
        if not n_in:
            return None, None
        Cx = Cs @ xv + (C @ dv if dv is not None else 0.0)
        return lo - Cx, up - Cx

    te = time.perf_counter()
    f = nlp.objective(x)
    g = nlp.objective_gradient(x)
    c, Jc = nlp.constraints_and_jacobian(x)
    eval_time += time.perf_counter() - te
    viol = max(float(np.max(np.abs(c), initial=0.0)), in_viol(x))
    step = 0.0
    qp_iters = 0
    last_qp = 0.0

    def acceptable(y_est, z_est) -> bool:
        sv = scales.violation(x, c, Jc, in_viol(x))
        grad = g + Jc.T @ y_est + (C.T @ z_est if n_in else 0.0)
        sq = float(np.max(np.abs(grad), initial=0.0)) / max(1.0, float(np.max(np.abs(g), initial=0.0)))
        out.scaled_constraint_violation, out.stationarity_qp = sv, sq
        _log.debug("acceptable test: scaled violation %.2e, stationarity %.2e", sv, sq)
        return sv <= opts.acceptable_constraint and sq <= opts.acceptable_stationarity

    def qp_step(name: str) -> _Step:
        nonlocal eval_time, delta_prev
        model, correct = STRATEGIES[name]
        te = time.perf_counter()
        H = nlp.lagrangian_hessian(x, y, model=model)
        eval_time += time.perf_counter() - te
        lo_x, up_x = bounds_at(x)
        eps = min(opts.qp_eps_abs, max(opts.qp_eps_min, 0.01 * viol))
        if correct:
            H = with_diagonal(H, 0.0)  # one pattern for every δ (its backend keeps it)
        sol = qps.solve(
            H,
            g,
            Jc,
            -c,
            C,
            lo_x,
            up_x,
            eps_abs=eps,
            inertia_correction=correct,
            inertia_tol=opts.inertia_tolerance,
        )
        if correct and sol.status == "solved" and not sol.curvature_checked:
            # the backend cannot tell the inertia: require positive curvature along the
            # step instead, raising δ until it holds
            sol, H, delta = curvature_loop(
                qps, H, sol, delta_prev, g, Jc, c, C, lo_x, up_x, eps, opts.inertia_tolerance
            )
            correct = False  # H carries the correction now
        if sol.regularization > 0:
            out.regularized_qps += 1
            out.max_regularization = max(out.max_regularization, sol.regularization)
            delta_prev = sol.regularization
        return _Step(name, H, correct, sol)

    def search(st: _Step) -> None:
        nonlocal eval_time
        te = time.perf_counter()
        st.accepted = line_search(
            nlp,
            ls_opts,
            qps,
            x,
            st.sol.d,
            f,
            g,
            c,
            st.H,
            st.correct,
            rho,
            Jc,
            C,
            bounds_at(x, st.sol.d),
            counts,
        )
        eval_time += time.perf_counter() - te
        if st.accepted is not None:
            st.merit = st.accepted.f + rho * float(np.sum(np.abs(st.accepted.c)))

    probe: _Probation | None = None

    def restore() -> None:
        """End a failed probation: back to the iterate where the trial began, with the
        strategy before it; the tried strategies are not offered again."""
        nonlocal x, y, z, f, g, c, Jc, viol, rho, kkt_prev, strategy, probe, stalled
        assert probe is not None  # called only during a probation
        x, y, z, f, g, c, Jc, viol, rho, kkt_prev = probe.state
        for name in probe.tried:
            if name in available and name != probe.previous:
                available.remove(name)
        strategy, stalled = probe.previous, 0
        kkts.clear()
        out.switches.append((it, f"{strategy} (back to iteration {probe.iteration})"))
        out.strategy, out.hessian = strategy, STRATEGIES[strategy][0]
        _log.info(
            "iteration %d: the trial strategy stalled; back to iteration %d with %s",
            it,
            probe.iteration,
            strategy,
        )
        probe = None

    while True:
        grad_l = g + Jc.T @ y + (C.T @ z if n_in else 0.0)
        stat = float(np.max(np.abs(grad_l))) / max(1.0, float(np.max(np.abs(g))))
        merit = f + rho * float(np.sum(np.abs(c)))
        rec = Iteration(it, nlp.objective(x, regularized=False), viol, stat, step, qp_iters, last_qp, merit)
        history.append(rec)
        out.x, out.y, out.z, out.iterations = x, y, z, it
        out.constraint_violation, out.stationarity = viol, stat
        if callback is not None:
            callback(rec)
        _log.info(
            "it %3d  J %.8e  viol %.2e  stat %.2e  step %.3f  (%s)",
            it,
            rec.objective,
            viol,
            stat,
            step,
            strategy,
        )
        if viol <= opts.tol_constraint and stat <= opts.tol_stationarity and it > 0:
            acceptable(y, z)
            status, term = Status.CONVERGED, "tolerance"
            break
        # progress: the KKT error of the convergence test, in units of its tolerances
        kkt = max(viol / opts.tol_constraint, stat / opts.tol_stationarity)
        progress = kkt <= 0.9 * kkt_prev
        stalled = 0 if (progress and step >= 0.25) or it == 0 else stalled + 1
        kkt_prev = kkt
        kkts.append(kkt)
        w = 3 * opts.switch_after
        slow = len(kkts) > w and kkt > 0.1 * kkts[-w - 1]
        if it >= opts.max_iterations:
            status, term = (
                (Status.CONVERGED, "acceptable")
                if acceptable(y, z)
                else (Status.MAX_ITERATIONS, "max_iterations")
            )
            break
        if probe is not None:
            if kkt <= 0.01 * probe.kkt:
                probe = None  # the new strategy pays off: keep it
            elif stalled >= opts.switch_after:
                restore()  # it stalls in turn
        main = qp_step(strategy)
        sol = main.sol
        if sol.status == "infeasible":
            status, term = Status.INFEASIBLE, "infeasible"
            break
        if sol.status not in ("solved", "max_iter"):
            status, term = Status.QP_FAILED, "qp_failed"
            break
        # an iterate that satisfies the scaled tolerances with the QP's multipliers and
        # no longer makes progress is at the noise floor of the problem's conditioning
        at_floor = acceptable(sol.y, sol.z if n_in else z)
        idle = idle + 1 if at_floor and not progress else 0
        floor_trial = floor_trial and at_floor
        untried = probe is not None or (
            strategy == "gauss-newton" and "exact" in available and not floor_trial
        )
        if at_floor and idle >= opts.acceptable_iterations and not untried:
            y, z = sol.y, (sol.z if n_in else z)
            out.y, out.z = y, z
            status, term = Status.CONVERGED, "acceptable"
            break
        rho = max(rho, 1.1 * float(np.max(np.abs(sol.y), initial=0.0)) + 1e-8)
        search(main)
        steps = [main]
        if (
            probe is None
            and strategy != "exact-corrected"
            and len(available) > 1
            and (stalled >= opts.switch_after or slow or main.accepted is None)
        ):
            # the current strategy stalls (or its step is useless): compute the exact
            # Hessian's step from here too and continue with the one that lowers the merit
            # most, on probation (a watchdog): if it stalls before the KKT error drops
            # 100-fold, the SQP returns here and continues without it. The switch goes one
            # way (from the exact Hessian, Gauss-Newton's linear rate would only slow the
            # Newton steps down), and the inertia-corrected exact Hessian is only tried
            # where the plain one's step fails: where the reduced Hessian is only slightly
            # indefinite, the plain Newton steps converge and the corrected ones crawl
            # (docs/solver.md)
            stalled = 0
            kkts.clear()
            floor_trial = at_floor
            tried = ["exact"] if strategy == "gauss-newton" and "exact" in available else []
            saved = (x, y, z, f, g, c, Jc, viol, rho, kkt_prev)
            for name in tried:
                st = qp_step(name)
                out.strategy_trials += 1
                if st.sol.status == "solved":
                    search(st)
                    steps.append(st)
            if (
                "exact-corrected" in available
                and strategy != "exact-corrected"
                and any(st.strategy == "exact" and st.accepted is None for st in steps)
            ):
                tried.append("exact-corrected")
                st = qp_step("exact-corrected")
                out.strategy_trials += 1
                if st.sol.status == "solved":
                    search(st)
                    steps.append(st)
            best = min(steps, key=lambda st: st.merit)
            if best is not main and best.accepted is not None and strategy == "gauss-newton":
                probe = _Probation(saved, strategy, tuple(tried), it, kkt)
        best = min(steps, key=lambda st: st.merit)
        if best.accepted is None:
            if at_floor:
                y, z = sol.y, (sol.z if n_in else z)
                out.y, out.z = y, z
                status, term = Status.CONVERGED, "acceptable"
                break
            if probe is not None:
                restore()
                it += 1
                step = 0.0
                continue
            it += 1
            out.iterations = it
            status, term = Status.LINE_SEARCH_FAILED, "line_search"
            break
        if best.strategy != strategy:
            strategy = best.strategy
            out.switches.append((it, strategy))
            if (
                STRATEGIES[strategy][0] == "exact"
                and out.hessian_switch_iteration is None
                and nlp.options.hessian == "gauss-newton"
            ):
                out.hessian_switch_iteration = it
            _log.info("iteration %d: the %s step lowers the merit most; continuing with it", it, strategy)
        out.strategy, out.hessian = strategy, STRATEGIES[strategy][0]
        sol, acc = best.sol, best.accepted
        out.soc_steps += acc.soc
        last_qp = sum(st.sol.time_s for st in steps)
        qp_iters = sol.iterations
        it += 1
        step = acc.alpha
        x = acc.x
        y = y + step * (sol.y - y)
        z = z + step * ((sol.z if n_in else z) - z)
        te = time.perf_counter()
        f = acc.f
        g = nlp.objective_gradient(x)
        if acc.J is not None:
            c, Jc = acc.c, acc.J
        else:
            c, Jc = nlp.constraints_and_jacobian(x)
        eval_time += time.perf_counter() - te
        viol = max(float(np.max(np.abs(c), initial=0.0)), in_viol(x))
    out.status, out.termination = status, term
    out.soc_trials = counts["soc_trials"]
    out.solve_time_s = time.perf_counter() - t_start
    out.qp_time_s, out.eval_time_s = qps.time_s, eval_time
    return out
