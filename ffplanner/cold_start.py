"""Starts for a level solved from the rigid guess, where that guess is not enough.

- **Mesh sequencing**: a stiff fine grid is first solved on every other node and started
  from that plan (:func:`sequenced_start`): from the rigid guess the SQP on such a grid
  wandered off to a stationary point 20 % above the optimum (docs/solver.md).
- **Path continuation**: when the SQP fails from the rigid guess, the paths are followed
  part of the way first, ``y_start + e (y(t) − y_start)`` with ``e`` = 1/4, 1/2, 3/4, 1,
  each solve warm from the last one that converged, the step halved after a failure and
  doubled again (up to 1/4) after a success (:func:`continued`). On a soft, fast chain
  the rigid motion is far from the plan (it would bend the springs by 0.29 rad,
  :mod:`ffplanner.analysis.deflection`) and every level failed from the rigid guess;
  continued, its 397-node level converges on the whole path (docs/solver.md, "Path
  continuation").

Both take the planner's level solve as a callable, ``solve(problem, warm) -> (result,
nlp, x)``, so that this module does not import the planner.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ffplanner.analysis.accuracy import AccuracyOptions, oscillations
from ffplanner.problem.task import Problem
from ffplanner.run.result import Result
from ffplanner.transcription.nlp import NLP
from ffplanner.transcription.warm import WarmStart

_log = logging.getLogger(__name__)

#: ``solve(problem, warm)``: one level's build, start and SQP (the planner's)
LevelSolve = Callable[[Problem, WarmStart | None], tuple[Result, NLP, np.ndarray]]

#: mesh sequencing: the grid's every ``SEQUENCE_STRIDE``-th node (every fourth was too
#: coarse: its plan an artefact that oscillates)
SEQUENCE_STRIDE = 2

#: path continuation: the first and largest step of the extent, the smallest before
#: giving up [-]; its time is at most ``CONTINUATION_TIME`` times the failed solve's (at
#: least ``CONTINUATION_MIN_S`` [s]). It is tried on grids of at most
#: ``CONTINUATION_MAX_NODES`` nodes (a finer grid is sequenced from a coarser sub-grid,
#: which is continued in turn) whose longest step times the fastest zero-dynamics mode is
#: at most ``CONTINUATION_MODE_STEP``: on coarser grids the plans along the way are
#: artefacts (a 9-link chain: stopped at 44 % and 72 % of the path on 100 and 199 nodes,
#: h ω = 5.2 and 2.6; converged on 397, h ω = 1.3). After ``CONTINUATION_FAILURES``
#: failed attempts none is tried again in the plan.
CONTINUATION_STEP = 0.25
CONTINUATION_MIN_STEP = 1.0 / 32.0
CONTINUATION_TIME = 4.0
CONTINUATION_MIN_S = 10.0
CONTINUATION_MAX_NODES = 600
CONTINUATION_MODE_STEP = 1.5
CONTINUATION_FAILURES = 1


def sequenced_start(
    problem: Problem, solve: LevelSolve, nlp: NLP, x0: np.ndarray, sequence: list[dict]
) -> np.ndarray:
    """The start for ``nlp`` from the plan on every ``SEQUENCE_STRIDE``-th node of its grid
    (itself sequenced when still fine and stiff), or ``x0`` when that plan did not converge
    or its controls oscillate; ``sequence`` gets one record per coarser solve."""
    t = np.asarray(nlp.t)
    coarse_t = t[::SEQUENCE_STRIDE]
    if (len(t) - 1) % SEQUENCE_STRIDE:
        coarse_t = np.append(coarse_t, t[-1])
    coarse, c_nlp, c_x = solve(problem.with_grid(coarse_t), None)
    sequence.extend(coarse.info.continuation or [])
    _, osc = oscillations(coarse.t, coarse.u, list(c_nlp.system.actuated), AccuracyOptions().zigzag_limit)
    usable = coarse.converged and not osc
    sequence.append(
        {
            "nodes": len(coarse_t),
            "iterations": coarse.iterations,
            "status": coarse.status.value,
            "oscillates": bool(osc),
            "used": usable,
            "solve_time_s": coarse.timings["solve_time_s"],
        }
    )
    _log.info(
        "sequenced start: %d nodes %s in %d iterations%s",
        len(coarse_t),
        coarse.status.value,
        coarse.iterations,
        "" if usable else " (not used: the rigid guess instead)",
    )
    if not usable:
        return x0
    return WarmStart.from_iterate(c_nlp, c_x).iterate(nlp)


@dataclass
class ContinuationBudget:
    """Path continuation over one plan: how many attempts failed so far."""

    failed: int = 0

    def allows(self, nodes: int, mode_step: float) -> bool:
        """Whether a level that failed from the rigid guess is continued: ``nodes`` nodes,
        ``mode_step`` its longest step times the fastest zero-dynamics mode [-] (0
        without the advice)."""
        return (
            self.failed < CONTINUATION_FAILURES
            and nodes <= CONTINUATION_MAX_NODES
            and mode_step <= CONTINUATION_MODE_STEP
        )


def continued(
    problem: Problem, solve: LevelSolve, failed_s: float, budget: ContinuationBudget, steps: list[dict]
) -> tuple[Result, NLP, np.ndarray] | None:
    """``problem`` solved by continuation in its paths' extent (the module's docstring),
    within ``max(CONTINUATION_TIME failed_s, CONTINUATION_MIN_S)`` seconds, ``failed_s``
    [s] the time of the solve from the rigid guess that failed. ``steps`` gets one record
    per solve: ``{extent, nodes, iterations, status, solve_time_s}``.

    Returns the converged solve of the whole paths, or ``None`` (``budget.failed`` counts
    it)."""
    limit = max(CONTINUATION_TIME * failed_s, CONTINUATION_MIN_S)
    t0 = time.perf_counter()
    done, step, warm = 0.0, CONTINUATION_STEP, None
    while step >= CONTINUATION_MIN_STEP and time.perf_counter() - t0 < limit:
        extent = min(1.0, done + step)
        result, nlp, x = solve(problem if extent == 1.0 else problem.with_extent(extent), warm)
        steps.append(
            {
                "extent": extent,
                "nodes": nlp.N,
                "iterations": result.iterations,
                "status": result.status.value,
                "solve_time_s": result.timings["solve_time_s"],
            }
        )
        status, its = result.status.value, result.iterations
        _log.info("path continuation: %.4g of the paths, %s in %d iterations", extent, status, its)
        if result.converged and extent == 1.0:
            return result, nlp, x
        if result.converged:
            done, warm = extent, WarmStart.from_iterate(nlp, x)
            step = min(2 * step, CONTINUATION_STEP)
        else:
            step /= 2
    budget.failed += 1
    _log.info("path continuation stopped at %.4g of the paths (%.1f s)", done, time.perf_counter() - t0)
    return None
