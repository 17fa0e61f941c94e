"""The grid of the next refinement level: where the estimate says, and where the
controls oscillate (docs/accuracy.md, "Refinement")."""

from __future__ import annotations

import numpy as np

from ffplanner.analysis.accuracy import AccuracyOptions, Estimate
from ffplanner.analysis.refine import (
    grid_from_steps,
    halved,
    oscillating_intervals,
    oscillation_nodes,
    oscillation_reach,
    refined_grid,
    steps_at,
)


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


__all__ = ["next_grid"]
