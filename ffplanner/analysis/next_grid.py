"""The grid of the next refinement level: where the estimate says, where the controls
oscillate, and the graded restart of a refinement whose every level failed
(docs/accuracy.md, "Refinement")."""

from __future__ import annotations

import numpy as np

from ffplanner.analysis.accuracy import AccuracyOptions, Estimate
from ffplanner.analysis.refine import (
    graded_grid,
    grid_from_steps,
    halved,
    oscillating_intervals,
    oscillation_nodes,
    oscillation_reach,
    refined_grid,
    steps_at,
)
from ffplanner.problem.paths import Horizon


def next_grid(
    t: np.ndarray,
    u: np.ndarray,
    est: Estimate,
    acc: AccuracyOptions,
    rho_inf: float,
    motion_end: float,
) -> np.ndarray:
    """The next level's node times [s] from a plan on ``t`` [s] with controls ``u`` and
    its estimate ``est``: the split with the fewest nodes whose predicted error meets the
    tolerance (then the targets). ``motion_end`` [s] is when the path stops moving.

    Where the controls oscillate the plan is an artefact of unresolved fast modes. An
    oscillation confined to a short span (the start transient of the Kinova's idle wrist:
    its first 10 of 159 nodes) has the steps of that span halved, on top of the error's
    split elsewhere (:func:`~ffplanner.analysis.refine.oscillating_intervals`). One over
    more of the horizon has its steps halved up to the end of the motion (or of the
    oscillation), and no split of its defects, which predict nothing
    (:func:`~ffplanner.analysis.refine.oscillation_reach`; the 7-link chain's 200-node
    plan: the error's split asked for 797 nodes, halving every step gives 399, halving
    up to the end of the motion 351, and both meet the tolerance). Every step is halved
    where the defect check diverged, in uniform refinement, and with ``rho_inf >= 1``,
    whose undamped highest frequency is not local (on grids graded near the start the
    UR5's idle wrist zig-zagged along the whole horizon, growing towards the end)."""
    h = np.diff(t)
    uniform = acc.refinement == "uniform"
    if est.unbounded or (est.oscillations and (uniform or rho_inf >= 1.0)):
        return halved(t)
    local = None
    if est.oscillations:
        names = list(est.zigzag)
        nodes = oscillation_nodes(t, u, [names.index(o.actuator) for o in est.oscillations], acc.zigzag_limit)
        local = oscillating_intervals(t, nodes)
        if local.all():
            return grid_from_steps(t, np.where(oscillation_reach(t, nodes, motion_end), h / 2, h))
    # the tolerance first, then the targets: aimed at a target at once, the UR10's line
    # went 397 → 1585 nodes (31 iterations, 20 s) where the tolerance needs half of them
    c = acc.scaled(est, targets=acc.meets_tolerance(est.estimated_output_error))
    grid = refined_grid(t, c, est.output_slices, 1.0, uniform=uniform)
    if local is None:
        return grid
    # the error's split, read at each interval's midpoint, with the oscillating steps halved
    return grid_from_steps(t, np.minimum(steps_at(t, grid), np.where(local, h / 2, h)))


#: fast time constants in the longer of the pre- and post-actuation from which a
#: refinement whose every level failed starts again on a graded grid (:func:`graded_restart`)
DEAD_PHASE = 100.0
#: the levels the graded restart may take beyond those spent before it
GRADED_LEVELS = 6


def graded_restart(
    horizon: Horizon, nodes_initial: int, omega: float, acc: AccuracyOptions
) -> np.ndarray | None:
    """The grid a refinement whose every level failed starts again from, or ``None``: when
    the longer of the pre- and post-actuation of ``horizon`` [s] spans more than DEAD_PHASE
    time constants of the fastest zero-dynamics mode ``omega`` [1/s], a grid with an
    eighth of the task's step (``nodes_initial`` uniform nodes) in the motion whose steps
    outside grow away from it up to a tenth of the longer phase
    (:func:`~ffplanner.analysis.refine.graded_grid`), within the node cap.

    Why: halving every step resolves the fast modes over the whole pre- and
    post-actuation, hundreds of their time constants where the plan barely moves, and
    on a chain whose zero dynamics is that fast the SQP failed on every such grid up to
    3169 nodes and converged on graded ones (docs/accuracy.md, "Graded grids").
    A given grid (``--tol 0``) and uniform refinement have no restart."""
    pre, motion, post = horizon.pre, horizon.motion, horizon.post
    if not acc.refine or acc.refinement == "uniform" or not omega * max(pre, post) > DEAD_PHASE:
        return None
    grid = _graded(horizon, (pre + motion + post) / (nodes_initial - 1) / 8)
    return grid if len(grid) <= acc.max_nodes else None


def regraded(t_next: np.ndarray, horizon: Horizon) -> np.ndarray:
    """``t_next`` [s] (a grid with its steps halved after a failed level), on a refinement
    that restarted graded (:func:`graded_restart`): the graded grid with ``t_next``'s motion
    step, if that has fewer nodes, so that the halving does not resolve the fast modes
    over the whole pre- and post-actuation again."""
    pre, motion = horizon.pre, horizon.motion
    mid = 0.5 * (t_next[1:] + t_next[:-1])
    in_motion = (mid > pre) & (mid < pre + motion)
    if not in_motion.any():
        return t_next
    grid = _graded(horizon, float(np.diff(t_next)[in_motion].max()))
    return grid if len(grid) < len(t_next) else t_next


def _graded(horizon: Horizon, step: float) -> np.ndarray:
    """The graded grid with ``step`` [s] in the motion and at most about a tenth of the
    longer of the pre- and post-actuation outside (:func:`graded_grid`)."""
    pre, motion, post = horizon.pre, horizon.motion, horizon.post
    return graded_grid(pre, motion, post, step, max(step, max(pre, post) / 10))


__all__ = ["DEAD_PHASE", "GRADED_LEVELS", "graded_restart", "next_grid", "regraded"]
