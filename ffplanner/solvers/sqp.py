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

import logging
import time

import numpy as np

from ffplanner.solvers.sqp_measures import Once, Scales, stuck, with_diagonal
from ffplanner.solvers.sqp_options import (
    STRATEGIES,
    TERMINATIONS,
    Iteration,
    SQPOptions,
    SQPResult,
    Status,
)
from ffplanner.solvers.sqp_steps import LineSearch, Probation, QPBackends, Step, curvature_loop, line_search
from ffplanner.solvers.threads import single_threaded

_log = logging.getLogger(__name__)

# the last resort where the other strategies stall (docs/solver.md)
DAMPED = "gauss-newton-damped"
# stalled steps cut back to this length or less (six halvings) are a crawl: a trial step
# cut back further still, lowering the merit less, is no way out of it (docs/solver.md)
_CRAWL = 1.0 / 64.0

# the contracts live in sqp_options; importing them from here keeps working
__all__ = ["STRATEGIES", "TERMINATIONS", "Iteration", "SQPOptions", "SQPResult", "Status", "solve"]


@single_threaded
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
    Cs = nlp.C_store  # C x on the stored iterate (differs when nq != nv)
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
        available = ["gauss-newton", "exact"] + (["exact-corrected"] if opts.inertia_correction else [])
    if opts.hessian_switch and opts.damping and strategy == "gauss-newton":
        available.append(DAMPED)
    out.strategy, out.hessian = strategy, STRATEGIES[strategy].model
    eval_time = 0.0
    it = 0
    stalled = 0  # consecutive iterations without progress (for the strategy trials)
    kkts: list[float] = []  # the KKT error per iteration since the last trial
    idle = 0  # ... at an acceptable point (for the acceptable stop)
    floor_trial = False  # the other strategies were tried since the iterates reached it
    kkt_prev = np.inf
    # per iteration, for the stall stop: (KKT error, step), and the strategy trials so far
    recent: list[tuple[float, float]] = []
    trials_at: list[int] = []
    delta_prev = 0.0  # last inertia correction (the next one starts from a third of it)
    damping = opts.damping_initial  # the damped strategy's δ / max |H_ii|
    damped_step = False  # the last step was a damped one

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
        grad = g + scales.transposed_product(Jc, y_est) + (C.T @ z_est if n_in else 0.0)
        sq = float(np.max(np.abs(grad), initial=0.0)) / max(1.0, float(np.max(np.abs(g), initial=0.0)))
        out.scaled_constraint_violation, out.stationarity_qp = sv, sq
        _log.debug("acceptable test: scaled violation %.2e, stationarity %.2e", sv, sq)
        return sv <= opts.acceptable_constraint and sq <= opts.acceptable_stationarity

    def qp_step(name: str) -> Step:
        nonlocal eval_time, delta_prev
        spec = STRATEGIES[name]
        correct = spec.inertia_correction
        te = time.perf_counter()
        H = nlp.lagrangian_hessian(x, y, model=spec.model)
        eval_time += time.perf_counter() - te
        if spec.damped:
            # Levenberg–Marquardt: δ I bounds the steps along the flat directions of the
            # reduced Hessian, where the undamped model's steps leave its validity
            delta = damping * max(1e-300, float(np.abs(H.diagonal()).max(initial=0.0)))
            H = with_diagonal(H, delta)
            out.max_damping = max(out.max_damping, delta)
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
        return Step(name, H, correct, sol)

    def search(st: Step) -> None:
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
            scales,
        )
        eval_time += time.perf_counter() - te
        if st.accepted is not None:
            st.merit = st.accepted.f + rho * float(np.sum(np.abs(st.accepted.c)))

    def damped(st: Step | None = None) -> Step:
        """The damped step (``st``: its QP solved already), δ raised 10-fold until its
        line search takes the full step (a Levenberg–Marquardt inner loop) or δ is at
        its largest."""
        nonlocal damping
        while True:
            st = st or qp_step(DAMPED)
            if st.sol.status == "solved":
                search(st)
            full = st.accepted is not None and st.accepted.alpha == 1.0
            if full or damping >= opts.damping_max or st.sol.status != "solved":
                return st
            damping = min(opts.damping_max, 10.0 * damping)
            st = None

    probe: Probation | None = None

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
        out.strategy, out.hessian = strategy, STRATEGIES[strategy].model
        _log.info(
            "iteration %d: the trial strategy stalled; back to iteration %d with %s",
            it,
            probe.iteration,
            strategy,
        )
        probe = None

    while True:
        grad_l = g + scales.transposed_product(Jc, y) + (C.T @ z if n_in else 0.0)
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
        recent.append((kkt, step))
        trials_at.append(out.strategy_trials)
        if damped_step:
            # δ follows the steps (a short one was raised already): a full step without
            # progress is a drift along the flat directions (the violation it makes
            # undoes the progress), a full step with progress earns a longer reach
            factor = 1.0 if step < 1.0 else (0.1 if progress else 3.0)
            if step < 0.25 and damping >= opts.damping_max and probe is not None:
                restore()  # on probation: back to where the trial began
                damped_step = False
            elif step < 0.25 and damping >= opts.damping_max:
                # the largest δ still gives short steps: nothing is left to try here
                # (on a grid where the discrete problem is this ill-conditioned, the
                # refinement's next grid is the remedy)
                status, term = (
                    (Status.CONVERGED, "acceptable")
                    if acceptable(y, z)
                    else (Status.LINE_SEARCH_FAILED, "line_search")
                )
                break
            damping = min(opts.damping_max, max(opts.damping_min, damping * factor))
        w = 3 * opts.switch_after
        slow = len(kkts) > w and kkt > 0.1 * kkts[-w - 1]
        # at least one step: a time limit shorter than the set-up still gets an answer
        over_time = it > 0 and time.perf_counter() - t_start > opts.max_time_s
        if it >= opts.max_iterations or over_time:
            status, term = (
                (Status.CONVERGED, "acceptable")
                if acceptable(y, z)
                else (Status.MAX_ITERATIONS, "max_time" if over_time else "max_iterations")
            )
            break
        if probe is None and out.strategy_trials and stuck(recent, opts.stall_iterations, _CRAWL):
            # a crawl that the strategy trials did not end: trials made during it, or
            # none left to make
            alternatives = (strategy == "gauss-newton" and "exact" in available) or (
                DAMPED in available and strategy != DAMPED
            )
            if not alternatives or out.strategy_trials > trials_at[-opts.stall_iterations - 1]:
                status, term = (
                    (Status.CONVERGED, "acceptable")
                    if acceptable(y, z)
                    else (Status.LINE_SEARCH_FAILED, "stall")
                )
                break
        if probe is not None:
            if kkt <= 0.01 * probe.kkt:
                probe = None  # the new strategy pays off: keep it
            elif stalled >= opts.switch_after:
                restore()  # it stalls in turn
        main = qp_step(strategy)
        sol = main.sol
        if sol.status not in ("solved", "max_iter"):
            acceptable(y, z)  # the scaled measures of the last iterate, for the record
            status, term = (
                (Status.INFEASIBLE, "infeasible")
                if sol.status == "infeasible"
                else (Status.QP_FAILED, "qp_failed")
            )
            break
        # an iterate that satisfies the scaled tolerances with the QP's multipliers and
        # no longer makes progress is at the noise floor of the problem's conditioning;
        # tested only where a decision reads it (a pass over J and one Jᵀy: 5–10 % of an
        # iteration on the serial task), not on an iteration that makes progress
        at_floor = Once(acceptable, sol.y, sol.z if n_in else z)
        damped_done = strategy == DAMPED and viol <= opts.tol_constraint
        if damped_done:
            at_floor()  # records the stationarity of the QP's multipliers
        if damped_done and out.stationarity_qp <= opts.tol_stationarity:
            # the damped steps are short along the flat directions, so the iterate's own
            # multipliers lag behind; the QP's multipliers at this iterate satisfy the
            # first-order conditions to the tolerances (g + Jᵀy = −(H + δ I) d, whose
            # null-space part is the projected gradient whatever δ is)
            y, z = sol.y, (sol.z if n_in else z)
            # the result's stationarity is the one of the multipliers it returns
            out.y, out.z, out.stationarity = y, z, out.stationarity_qp
            status, term = Status.CONVERGED, "tolerance"
            break
        idle = idle + 1 if not progress and at_floor() else 0
        floor_trial = floor_trial and at_floor()
        untried = probe is not None or (
            strategy == "gauss-newton" and "exact" in available and not floor_trial
        )
        if idle >= opts.acceptable_iterations and not untried and at_floor():
            y, z = sol.y, (sol.z if n_in else z)
            out.y, out.z, out.stationarity = y, z, out.stationarity_qp
            status, term = Status.CONVERGED, "acceptable"
            break
        rho = max(rho, 1.1 * float(np.max(np.abs(sol.y), initial=0.0)) + 1e-8)
        if strategy == DAMPED:
            main = damped(main)
            sol = main.sol
        else:
            search(main)
        steps = [main]
        damp_ok = DAMPED in available and strategy != DAMPED
        if (
            probe is None
            and ((strategy != "exact-corrected" and len(available) > 1) or damp_ok)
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
            floor_trial = at_floor()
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
            # a way out of the stall: any accepted step, as long as the stalled steps are not
            # a crawl (cut back to _CRAWL or less); out of a crawl, only a trial step that
            # lowers the merit more or is cut back less (an exact step cut to 1e-5 next to
            # a Gauss-Newton step cut to 2e-3 is none; docs/solver.md)
            alpha = main.accepted.alpha if main.accepted is not None else 1.0
            crawl = main.accepted is not None and alpha <= _CRAWL
            way_out = any(st.accepted is not None for st in steps) and (
                not crawl
                or any(
                    st is not main
                    and st.accepted is not None
                    and (st.merit < main.merit or st.accepted.alpha >= alpha)
                    for st in steps
                )
            )
            exhausted = strategy != "gauss-newton" or "exact" not in available or not way_out
            if damp_ok and exhausted:
                # the default strategies stall (the exact Hessian was kept and stalls in
                # turn, or failed its probation), none of their steps is accepted, or none
                # is a way out of a crawl: the damped Gauss-Newton step, the last resort
                # (on probation when taken from Gauss-Newton, as the exact Hessian)
                tried.append(DAMPED)
                st = damped()
                out.strategy_trials += 1
                if st.sol.status == "solved":
                    steps.append(st)
            trials = [(st.strategy, st.accepted and st.accepted.alpha, st.merit) for st in steps]
            _log.debug("trials at iteration %d (strategy, step, merit): %s", it, trials)
            best = min(steps, key=lambda st: st.merit)
            if best is not main and best.accepted is not None and strategy == "gauss-newton":
                probe = Probation(saved, strategy, tuple(tried), it, kkt)
        best = min(steps, key=lambda st: st.merit)
        if best.accepted is None:
            if at_floor():
                y, z = sol.y, (sol.z if n_in else z)
                out.y, out.z, out.stationarity = y, z, out.stationarity_qp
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
                STRATEGIES[strategy].model == "exact"
                and out.hessian_switch_iteration is None
                and nlp.options.hessian == "gauss-newton"
            ):
                out.hessian_switch_iteration = it
            _log.info("iteration %d: the %s step lowers the merit most; continuing with it", it, strategy)
        out.strategy, out.hessian = strategy, STRATEGIES[strategy].model
        sol, acc = best.sol, best.accepted
        out.soc_steps += acc.soc
        damped_step = best.strategy == DAMPED
        out.damped_steps += damped_step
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
