"""The high-level entry point: build the NLP, guess, solve, package the result."""

from __future__ import annotations

import logging
import time
from dataclasses import replace

import numpy as np

from ffplanner.analysis.accuracy import AccuracyOptions, Estimate, Level, estimate, oscillations, report
from ffplanner.analysis.next_grid import GRADED_LEVELS, graded_restart, next_grid, regraded
from ffplanner.analysis.refine import MIN_SPLIT, fitted_rates, halved, refined_grid, steps_at
from ffplanner.analysis.refine_reasons import (
    RESOLVED,
    cap_reason,
    deflection_note,
    failed_level_reason,
    fastest_mode,
    given_grid_note,
    mode_step,
    persistent_oscillation,
    time_law_note,
    unresolved_reason,
)
from ffplanner.analysis.targets import TargetPursuit
from ffplanner.cold_start import ContinuationBudget, continued, sequenced_start
from ffplanner.errors import ConfigError
from ffplanner.model.absolute import AbsoluteSystem
from ffplanner.problem.task import Problem, Task
from ffplanner.run.packaging import make_result
from ffplanner.run.result import Result
from ffplanner.solvers import sqp
from ffplanner.solvers.sqp import SQPOptions, Status
from ffplanner.solvers.threads import single_threaded
from ffplanner.transcription.guess import rigid_guess
from ffplanner.transcription.nlp import NLP, TranscriptionOptions, transcribe
from ffplanner.transcription.warm import WarmStart

_log = logging.getLogger(__name__)

# SQP outcomes after which a finer grid is tried when the controls oscillate or the
# steps are too long for the fastest zero-dynamics mode (h ω > RESOLVED)
_RETRY = (Status.MAX_ITERATIONS, Status.LINE_SEARCH_FAILED)


def build(problem: Problem, options: TranscriptionOptions | None = None) -> NLP:
    """The inspectable sparse NLP of ``problem`` (see :class:`ffplanner.transcription.nlp.NLP`)."""
    return transcribe(problem, options)


def formulate(problem: Problem, formulation: str = "minimal") -> Problem:
    """``problem`` in the given formulation: ``"minimal"`` (as loaded) or ``"absolute"``
    (:class:`ffplanner.model.absolute.AbsoluteSystem` generated from the same URDF)."""
    if formulation == "minimal":
        return problem
    if formulation == "absolute":
        return replace(problem, system=AbsoluteSystem(problem.system))
    raise ConfigError(f"got {formulation!r}", field="formulation", expected="minimal or absolute")


@single_threaded
def plan(
    problem: Problem | Task,
    options: TranscriptionOptions | None = None,
    solver: SQPOptions | None = None,
    callback=None,
    accuracy: AccuracyOptions | None = None,
    level_callback=None,
    warm_start: Result | WarmStart | None = None,
) -> Result:
    """Plan the feed-forward for ``problem`` (or a loaded :class:`Task`).

    The task's grid is the starting grid: after each solve the plan's output error is
    estimated (:mod:`ffplanner.analysis.accuracy`) and the grid refined where the estimate says
    (:mod:`ffplanner.analysis.refine`), each level warm-started from the coarser plan, until the
    estimate is under ``accuracy.tolerance`` and no control oscillates from node to node
    (status ``converged``), or a cap is hit (status ``unresolved``). A short position path
    is refined on towards its relative target (:meth:`AccuracyOptions.resolved`) while
    that pays (:mod:`ffplanner.analysis.targets`); a plan within the tolerance that misses
    it stays ``converged``, with a note in ``accuracy.reason``. With
    ``accuracy.tolerance = 0`` the given grid is kept and the estimate only reported.

    Args:
        callback: called with each SQP :class:`~ffplanner.solvers.sqp.Iteration`.
        level_callback: called with ``(level, nodes, uniform)`` before each solve.
        warm_start: a previous plan (a :class:`Result`, or a :class:`WarmStart` for a
            time shift) to start from instead of the rigid guess: the same task with a
            moved path, changed parameters or a shifted horizon. It is interpolated onto
            the grid; when the grid is refined and the plan spans the same horizon, the
            first level is solved on the plan's own (refined) grid.

    Returns a :class:`Result` whatever the outcome; check ``result.converged``.

    Raises:
        UnreachablePathError: the initial guess finds the path out of reach.
    """
    minimal = problem.problem if isinstance(problem, Task) else problem
    if isinstance(problem, Task):
        options = options or problem.transcription
        solver = solver or problem.solver
        accuracy = accuracy or problem.accuracy
        problem = formulate(problem.problem, problem.formulation)
    # the estimate runs on the minimal tree (absolute runs keep its coordinates first)
    model_system = minimal.system.minimal if isinstance(minimal.system, AbsoluteSystem) else minimal.system
    accuracy = (accuracy or AccuracyOptions()).resolved(model_system, problem.reference)
    nodes_initial = problem.reference.horizon.nodes
    t_start = time.perf_counter()
    levels: list[Level] = []
    warm = None
    if warm_start is not None:
        warm = warm_start if isinstance(warm_start, WarmStart) else WarmStart.from_result(warm_start)
        if accuracy.refine and warm.same_span(problem.reference.horizon.times):
            problem = problem.with_grid(warm.t)
    advice = None
    horizon = None  # the zero-dynamics advice of the first level: the same on every grid
    # the last level whose plan was an artefact: its estimate gives refine.fitted_rates
    previous: tuple[np.ndarray, object] | None = None
    # the last converged, non-oscillating plan above its targets: what a refined level
    # that fails returns (unresolved, or converged when within the tolerance), rather than
    # the failed iterate
    coarser: tuple[Result, Estimate] | None = None
    halved_tried = False  # the coarser plan's grid with every step halved, after a failure
    graded_tried = False  # a grid graded away from the motion, after every level failed
    # the grid of the oscillating plan the level came from: halved everywhere when the
    # SQP fails on its partial halving (refine.oscillation_reach)
    oscillating_t: np.ndarray | None = None
    # consecutive levels whose controls oscillate: (nodes, largest zig-zag, h_max ω_max)
    oscillating: list[tuple[int, float, float]] = []
    failed: list[np.ndarray] = []  # the grids whose SQP failed
    pursuit = TargetPursuit()  # the levels within the tolerance, short of the targets
    budget = ContinuationBudget() if (solver or SQPOptions()).path_continuation else None
    while True:
        if level_callback is not None:
            hz = problem.reference.horizon
            level_callback(len(levels), hz.nodes, bool(np.ptp(hz.steps) <= 1e-9 * hz.step))
        # only the task's own grid is sequenced: after a failed level its coarser sub-grids
        # are the grids just seen to fail
        result, nlp, x = _solve_level(problem, options, solver, callback, warm, horizon, not levels, budget)
        advice, horizon = result.info.zero_dynamics, nlp.horizon_advice
        if not result.converged:
            failed.append(np.asarray(result.t))
            levels.append(
                Level(
                    nlp.N,
                    result.iterations,
                    result.status.value,
                    float("nan"),
                    result.timings["solve_time_s"],
                )
            )
            # on a grid too coarse for the fast modes the SQP can stall on an artefact
            # whose controls zig-zag: a finer grid is the cure, as for a converged one
            _, osc = oscillations(result.t, result.u, list(model_system.actuated), accuracy.zigzag_limit)
            # after an oscillating plan's partial halving: all its steps (hub: 746 failed, 793 did not)
            new_t = halved(result.t if oscillating_t is None else oscillating_t)
            if _same_grid(new_t, result.t):
                new_t = halved(result.t)
            new_t = regraded(new_t, problem.reference.horizon) if graded_tried else new_t
            oscillating_t = None
            fast = mode_step(advice, result.t) > RESOLVED
            if (
                accuracy.refine
                and (osc or fast)
                and result.status in _RETRY
                and pursuit.best is None  # a level for the targets that fails ends the pursuit
                and cap_reason(accuracy, len(levels), len(new_t), time.perf_counter() - t_start) is None
            ):
                cause = (
                    f"controls that oscillate from node to node ({', '.join(o.actuator for o in osc)})"
                    if osc
                    else f"steps longer than the fastest zero-dynamics mode "
                    f"({fastest_mode(advice):.3g} 1/s) resolves"
                )
                _log.warning(
                    "the SQP stopped (%s) at N = %d with %s: refining the grid to N = %d",
                    result.status.value,
                    nlp.N,
                    cause,
                    len(new_t),
                )
                # where the stalled iterate's contributions are far above the finer plan's,
                # a step grown back costs more than second order (refine.fitted_rates)
                previous = (result.t, _estimate(model_system, result, accuracy))
                problem = problem.with_grid(new_t)
                warm = None
                continue
            result.info.refinement_levels = [vars(lv) for lv in levels]
            restart = None
            if coarser is None and not graded_tried and result.status in _RETRY:
                w = fastest_mode(advice)
                restart = graded_restart(problem.reference.horizon, nodes_initial, w, accuracy)
            if restart is not None:
                _log.warning("no level converged: a grid graded away from the motion: N = %d", len(restart))
                graded_tried = True  # with levels of its own beyond the ones spent
                accuracy = replace(accuracy, max_levels=len(levels) + GRADED_LEVELS)
                problem, warm = problem.with_grid(restart), None
                continue
            if coarser is None:
                if len(levels) > 1:
                    tried = ", ".join(f"{lv.nodes} ({lv.status})" for lv in levels)
                    law = time_law_note(osc, problem.reference, result.t) + deflection_note(horizon)
                    _log.warning("no level of the refinement converged without oscillation: %s%s", tried, law)
                return result
            if pursuit.best is not None:
                # a finer level for the targets failed: the best plan within the tolerance
                kept, kept_est = pursuit.best
                stop = pursuit.note(accuracy, f"the level of {nlp.N} nodes ended {result.status.value}")
                _log.info("%s", stop)
                kept.info.refinement_levels = result.info.refinement_levels
                kept.accuracy = report(kept_est, kept.t, accuracy, nodes_initial, levels, stop)
                kept.timings["refinement_time_s"] = time.perf_counter() - t_start
                return kept
            kept, kept_est = coarser
            kept_halved = halved(kept.t)
            kept_halved = regraded(kept_halved, problem.reference.horizon) if graded_tried else kept_halved
            same = _same_grid(kept_halved, result.t)
            elapsed = time.perf_counter() - t_start
            if not (halved_tried or same or cap_reason(accuracy, len(levels), len(kept_halved), elapsed)):
                # a grid the SQP fails on: the uniform refinement of the plan that
                # converged, warm from it (a UR5 with rest at both ends: the non-uniform
                # 304 nodes fail, the uniform 461 converge warm in 3 iterations)
                _log.warning(
                    "the refined level of %d nodes stopped (%s); refining the last converged "
                    "plan (%d nodes) uniformly instead: N = %d",
                    nlp.N,
                    result.status.value,
                    len(kept.t),
                    len(kept_halved),
                )
                halved_tried = True
                problem = problem.with_grid(kept_halved)
                warm = replace(WarmStart.from_result(kept), advice=horizon)  # warned once
                continue
            why_kept = failed_level_reason(
                nlp.N,
                result.status.value,
                result.iterations,
                len(kept.t),
                max(kept_est.estimated_output_error.values()),
                accuracy,
                advice,
            ) + deflection_note(horizon)
            _log.warning("%s", why_kept)
            kept.status = Status.UNRESOLVED
            kept.info.refinement_levels = result.info.refinement_levels
            kept.accuracy = report(kept_est, kept.t, accuracy, nodes_initial, levels, why_kept)
            kept.timings["refinement_time_s"] = time.perf_counter() - t_start
            return kept
        est = _estimate(model_system, result, accuracy)
        err = max(est.estimated_output_error.values(), default=0.0)
        levels.append(
            Level(nlp.N, result.iterations, result.status.value, err, result.timings["solve_time_s"])
        )
        elapsed = time.perf_counter() - t_start
        reason: str | None = None
        note: str | None = None  # a converged plan short of its relative targets
        if not accuracy.refine:
            reason = given_grid_note(est, err, accuracy.zigzag_limit)
            if reason:
                reason += time_law_note(est.oscillations, problem.reference, result.t)
        elif accuracy.excess(est.estimated_output_error) > 1 or est.oscillations:
            zigzags = [o.ratio for o in est.oscillations if o.ratio > accuracy.zigzag_limit]
            if zigzags:  # (a burst alone is not a zig-zag that halving should shrink)
                oscillating.append((nlp.N, max(zigzags), mode_step(advice, result.t)))
            else:
                oscillating.clear()
            motion_end = problem.reference.horizon.motion_end
            new_t = next_grid(result.t, result.u, est, accuracy, nlp.options.scheme.rho_inf, motion_end)
            persistent = persistent_oscillation(oscillating, nlp.options.scheme.rho_inf, accuracy.max_nodes)
            why = persistent or cap_reason(accuracy, len(levels), len(new_t), elapsed)
            if not est.oscillations and accuracy.meets_tolerance(est.estimated_output_error):
                why = pursuit.record(accuracy, result, est, elapsed) or why
            if why is None:
                previous = (result.t, est) if est.oscillations else None
                oscillating_t = result.t if est.oscillations else None
                if not est.oscillations:
                    coarser, halved_tried = (result, est), False
                problem = problem.with_grid(new_t)
                # an oscillating plan is an artefact: no start for the finer grid
                warm = None if est.oscillations else WarmStart.from_iterate(nlp, x)
                continue
            if pursuit.best is not None:  # within the tolerance: converged, the target noted
                result, est = pursuit.best
                note = pursuit.note(accuracy, why)
            else:
                # a persistent oscillation is not the fast mode's step: no step advice
                step_advice = None if persistent else advice
                reason = unresolved_reason(est, err, accuracy, why, model_system, step_advice, problem.rest)
                reason += time_law_note(est.oscillations, problem.reference, result.t)
                result.status = Status.UNRESOLVED
        elif len(levels) > 1:
            result, est = _optimized(
                problem,
                options,
                solver,
                callback,
                level_callback,
                nlp,
                x,
                result,
                est,
                accuracy,
                model_system,
                levels,
                nodes_initial,
                previous,
                max(_OPTIMIZE_TIME * result.timings["solve_time_s"], _OPTIMIZE_TIME_MIN),
                failed,
            )
        result.accuracy = report(est, result.t, accuracy, nodes_initial, levels, reason or note)
        result.timings["refinement_time_s"] = time.perf_counter() - t_start
        if reason:
            _log.warning("%s", reason)
        elif note:
            _log.info("%s", note)
        return result


def _estimate(system, result: Result, acc: AccuracyOptions):
    """The accuracy estimate of a plan (minimal coordinates). A burst alone does not reject
    a plan that meets the tolerance (the flexible hub's sharp responses, docs/accuracy.md)."""
    est = estimate(
        system, result.t, result.q[:, : system.nq], result.v[:, : system.nv], result.u, acc.zigzag_limit
    )
    if acc.refine and acc.meets_tolerance(est.estimated_output_error):
        est.oscillations = [o for o in est.oscillations if o.ratio > acc.zigzag_limit]
    return est


# a cold start on a grid of more than _SEQUENCE_NODES nodes whose longest step times the
# fastest zero-dynamics mode exceeds _SEQUENCE_STIFF is started from the plan of a
# coarser sub-grid (ffplanner.cold_start.sequenced_start)
_SEQUENCE_NODES = 600
_SEQUENCE_STIFF = 0.25


def _solve_level(
    problem: Problem,
    options,
    solver,
    callback,
    warm: WarmStart | None,
    horizon=None,
    sequence_cold=True,
    budget: ContinuationBudget | None = None,
):
    """Build, guess (the rigid guess, the coarser plan interpolated, or for a stiff fine
    grid the plan of a coarser sub-grid unless ``sequence_cold`` is false), solve; from
    the rigid guess, a failed solve is tried again by path continuation while ``budget``
    allows (:mod:`ffplanner.cold_start`). ``horizon``: the zero-dynamics advice of an
    earlier grid of the same task (computed, and warned about, once)."""
    t0 = time.perf_counter()
    nlp = build(problem, options)
    if warm is None:
        x0 = rigid_guess(nlp, problem.seed)
        nlp.horizon_advice = horizon
    else:
        x0 = warm.iterate(nlp)
        nlp.horizon_advice = warm.advice
    if nlp.horizon_advice is None and nlp.system.nlam == 0:
        # pre/post-actuation long enough? (warns); a warm start carries its own advice
        from ffplanner.analysis.zero_dynamics import check_horizon

        nlp.horizon_advice = check_horizon(nlp, x0, rigid=warm is None)

    def level(p: Problem, w: WarmStart | None, cont: ContinuationBudget | None = budget):
        return _solve_level(p, options, solver, callback, w, nlp.horizon_advice, True, cont)

    def stiff() -> float:
        """The grid's longest step times the fastest zero-dynamics mode (0 without advice)."""
        advice = nlp.horizon_advice
        return mode_step(None if advice is None else advice.as_dict(), np.asarray(nlp.t))

    sequence: list[dict] = []
    if sequence_cold and warm is None and nlp.N > _SEQUENCE_NODES and nlp.horizon_advice is not None:
        if stiff() > _SEQUENCE_STIFF:
            x0 = sequenced_start(problem, level, nlp, x0, sequence)
    setup = time.perf_counter() - t0
    _log.info(
        "NLP: %d variables, %d equality rows, %d inequality rows; setup %.3f s",
        nlp.n,
        nlp.n_eq,
        nlp.n_in,
        setup,
    )
    res = sqp.solve(nlp, x0, solver, callback=callback)
    result, x = make_result(nlp, res, setup), res.x
    if sequence:
        result.info.continuation = sequence
    # tested only after a failure from the rigid guess (as_dict formats every mode)
    if budget is not None and warm is None and result.status in _RETRY and budget.allows(nlp.N, stiff()):
        _log.info("the SQP stopped (%s) from the rigid guess: path continuation", result.status.value)
        steps: list[dict] = []
        failed_s = result.timings["solve_time_s"]
        got = continued(problem, lambda p, w: level(p, w, None), failed_s, budget, steps)
        if got is not None:
            result, nlp, x = got
        result.info.path_continuation = steps
    return result, nlp, x


# an optimizing pass is solved only when it saves at least this fraction of the nodes,
# and given at most this many SQP iterations (12 lost candidates that converge in 12-17:
# an 8-link chain with d = 0.005 then ends at 793 nodes instead of 486)
_OPTIMIZE_GAIN = 0.2
_OPTIMIZE_ITERATIONS = 25
# ... and at most this multiple of the solve time of the level that met the tolerance
# (at least _OPTIMIZE_TIME_MIN s): on the elastic chains the attempts that fail spent
# up to 7x that level's time (13 s against 1.9 s) and gave nothing
_OPTIMIZE_TIME = 2.0
_OPTIMIZE_TIME_MIN = 1.0


def _optimized(
    problem,
    options,
    solver,
    callback,
    level_callback,
    nlp,
    x,
    result,
    est,
    acc: AccuracyOptions,
    system,
    levels: list[Level],
    nodes_initial: int,
    previous=None,
    budget: float = float("inf"),
    failed: list[np.ndarray] | None = None,
):
    """A refined plan that meets the tolerance with margin: the grid with the fewest nodes
    predicted to meet it (steps may grow by up to 4x, then 2x; never below the task's
    node count), solved warm within ``budget`` seconds [s] and kept only if it meets the
    tolerance without oscillation, then the pass again from it. After a level whose plan
    was an artefact (``previous``), a grown step costs the rate observed since
    (refine.fitted_rates). A grid nowhere finer than one of the ``failed`` grids (whose
    SQP failed, in this plan) is not tried."""
    failed = [] if failed is None else failed
    rates = None
    if previous is not None:
        coarse_t, coarse_est = previous
        rates = fitted_rates(coarse_t, acc.scaled(coarse_est), result.t, acc.scaled(est), est.output_slices)
    for low in (MIN_SPLIT, 2 * MIN_SPLIT):
        t = refined_grid(
            result.t,
            acc.scaled(est),
            est.output_slices,
            1.0,
            uniform=acc.refinement == "uniform",
            coarsen=low,
            rates=rates,
        )
        if (
            len(t) > (1 - _OPTIMIZE_GAIN) * len(result.t)
            or len(t) < nodes_initial
            or len(levels) >= acc.max_levels
        ):
            return result, est
        if any(_nowhere_finer(t, tf) for tf in failed):
            # the Panda with joint 6 elastic failed cold on the uniform 1009 nodes, and
            # warm on that very grid as a candidate (25 s)
            continue
        if level_callback is not None:
            h = np.diff(t)
            level_callback(len(levels), len(t), bool(np.ptp(h) <= 1e-9 * h.mean()))
        # warm from a plan that meets the tolerance: a few iterations, or not worth it
        base = solver or SQPOptions()
        quick = replace(
            base,
            max_iterations=min(base.max_iterations, _OPTIMIZE_ITERATIONS),
            max_time_s=min(base.max_time_s, budget),
        )
        cand, nlp2, x2 = _solve_level(
            problem.with_grid(t), options, quick, callback, WarmStart.from_iterate(nlp, x), None
        )
        err2, est2 = float("nan"), None
        if cand.converged:
            est2 = _estimate(system, cand, acc)
            err2 = max(est2.estimated_output_error.values(), default=0.0)
        levels.append(Level(nlp2.N, cand.iterations, cand.status.value, err2, cand.timings["solve_time_s"]))
        if not cand.converged:
            failed.append(np.asarray(t))
        if est2 is not None and acc.excess(est2.estimated_output_error) <= 1 and not est2.oscillations:
            args = (acc, system, levels, nodes_initial, previous, budget, failed)
            return _optimized(problem, options, solver, callback, level_callback, nlp2, x2, cand, est2, *args)
    return result, est


def _same_grid(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the node times ``a`` and ``b`` [s] are the same grid."""
    return len(a) == len(b) and bool(np.allclose(a, b))


def _nowhere_finer(t: np.ndarray, tf: np.ndarray) -> bool:
    """Whether every step of the grid ``t`` is at least the step of the grid ``tf`` at its
    midpoint (both over the same horizon [s])."""
    return bool(np.all(np.diff(t) >= steps_at(t, tf) * (1.0 - 1e-9)))
