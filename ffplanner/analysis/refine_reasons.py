"""Why a refinement stopped, in words a user can act on: the caps, the fast zero-dynamics
mode's step, the output and node where the estimate is above the tolerance, the
oscillating controls, and the refined level whose solve failed (docs/accuracy.md)."""

from __future__ import annotations

import math

import numpy as np

from ffplanner.analysis.accuracy import AccuracyOptions
from ffplanner.analysis.defects import MAX_SUBSTEPS
from ffplanner.analysis.zero_dynamics import HorizonAdvice

#: steps resolve a zero-dynamics mode of rate ω when h ω <= this
RESOLVED = 0.5
#: an oscillation that keeps more than this fraction of its zig-zag when every step is
#: halved, on grids that resolve the zero dynamics, is the scheme's own, not a fast
#: mode the grid misses: further halvings keep it (the Kinova with ρ∞ = 1: zig-zag 1.75
#: from 317 to 2529 nodes, 16 s to the node cap; with ρ∞ = 1 the UR5 0.71 → 1.03, the
#: xArm7 1.87 → 1.87). Not 0.5: the default UR5 plan's idle wrist 3 zig-zags at 0.40 on
#: 269 nodes and 0.23 on 538 (max |u| 0.01 N m, the SQP's noise) and under 0.15 on 1076
PERSISTENT = 0.8


def persistent_oscillation(
    history: list[tuple[int, float, float]], rho_inf: float, max_nodes: int | None = None
) -> str | None:
    """Why refinement stops when the last two levels of ``history`` — consecutive
    oscillating levels as ``(nodes, largest zig-zag ratio, h_max ω_max)`` — did not shrink
    the oscillation below PERSISTENT of the coarser level's, and either both resolve the
    zero dynamics (``0 < h ω <= RESOLVED``: with no advice there is no such claim) or, with
    ``rho_inf >= 1``, no grid within ``max_nodes`` would (:func:`resolving_nodes`); else None."""
    if len(history) < 2:
        return None
    (n0, z0, hw0), (n1, z1, hw1) = history[-2:]
    if z1 < PERSISTENT * z0 or not (hw0 > 0 and hw1 > 0):
        return None
    kept = (
        "a grid whose oscillation did not shrink with the step "
        f"(zig-zag {z0:.3g} at {n0} nodes, {z1:.3g} at {n1})"
    )
    lower = "use rho_inf < 1 (0.5 is the default)"
    if not (hw0 <= RESOLVED and hw1 <= RESOLVED):
        need = resolving_nodes(n1, hw1)
        if rho_inf < 1.0 or max_nodes is None or need <= max_nodes:
            return None
        # ρ∞ = 1 leaves the scheme's Nyquist mode undamped: it dies out only on a grid
        # that resolves the zero dynamics (the serial reference: zig-zag 0.39 at 100
        # nodes, h ω 0.57, gone at 397); the 7-link chain needs more than the cap
        return (
            f"{kept}: rho_inf = 1 leaves the time scheme's highest frequency undamped, "
            f"and only a grid that resolves the zero dynamics (h ω <= {RESOLVED:g}, now {hw1:.3g}) "
            f"would end it, about {need} nodes by halving (accuracy.max_nodes = {max_nodes}); {lower}"
        )
    hint = (
        f"rho_inf = 1 leaves the scheme's highest frequency undamped: {lower}"
        if rho_inf >= 1.0
        else "a smaller rho_inf or scheme.stabilized damps it more"
    )
    return (
        f"{kept}, though both grids resolve the zero dynamics (h ω <= {max(hw0, hw1):.2g}): "
        f"it is the time scheme's own oscillation, not a mode the grid misses; {hint}"
    )


def resolving_nodes(nodes: int, hw: float) -> int:
    """Nodes of the first grid whose steps resolve the zero dynamics (``h ω <= RESOLVED``)
    when every step of a grid of ``nodes`` nodes and ``h_max ω_max = hw`` is halved in turn."""
    halvings = max(0, math.ceil(math.log2(hw / RESOLVED))) if hw > 0 else 0
    return (nodes - 1) * 2**halvings + 1


def time_law_note(oscillating, reference, t: np.ndarray) -> str:
    """``"; …"`` when a control in ``oscillating`` (:class:`Oscillation` records) is worst
    where the motion starts or ends and the time law is the quintic, whose jerk jumps
    there; else ``""``. A soft, lightly damped chain answers that jump with a burst
    of its fast zero-dynamics modes that no grid within the caps resolves (the 8-link
    chain with c = 5 N m/rad, d = 0.005 N m s/rad: every level from 397 nodes stopped;
    with the septic law it converges on 793)."""
    law, hz = reference.law, reference.horizon
    if law.name != "quintic" or not oscillating:
        return ""
    near = max(3.0 * float(np.diff(t).max()), 0.02 * hz.motion)
    kinks = (hz.pre, hz.motion_end)
    hits = [o for o in oscillating if min(abs(o.t - k) for k in kinks) <= near]
    if not hits:
        return ""
    o = hits[0]
    return (
        f"; control '{o.actuator}' is worst at t = {o.t:.4f} s, where the motion starts or ends "
        "and the quintic time law's jerk jumps: a law with zero jerk there (time_law: septic) "
        "excites the fast modes less"
    )


def deflection_note(advice: HorizonAdvice | None) -> str:
    """``"; …"`` when the rigid motion bends an elastic joint by more than
    :data:`~ffplanner.analysis.deflection.LARGE_DEFLECTION` (``advice.deflection``), else
    ``""``: the likeliest reason no level converged (docs/accuracy.md, "Large deflections")."""
    d = None if advice is None else advice.deflection
    return f"; {d.note()}" if d is not None and d.large else ""


def cap_reason(acc: AccuracyOptions, levels: int, nodes: int, elapsed: float) -> str | None:
    if levels >= acc.max_levels:
        return f"{levels} refinement levels (accuracy.max_levels)"
    if nodes > acc.max_nodes:
        return f"the next grid would have {nodes} nodes (accuracy.max_nodes = {acc.max_nodes})"
    if elapsed > acc.max_time_s:
        return f"{elapsed:.0f} s spent (accuracy.max_time_s = {acc.max_time_s:g} s)"
    return None


def fastest_mode(advice) -> float:
    """The largest |eigenvalue| of the zero dynamics at the start and the end [1/s] (0 when
    the horizon advice is not defined for the system)."""
    if not advice:
        return 0.0
    rates = [
        abs(complex(*ev)) for key in ("eigenvalues_start", "eigenvalues_end") for ev in advice.get(key, [])
    ]
    return max(rates, default=0.0)


def mode_step(advice, t) -> float:
    """``h_max ω_max``: the grid ``t``'s longest step [s] times the fastest zero-dynamics
    mode [1/s] (0 without the advice); the grid resolves the mode when it is <= RESOLVED."""
    return fastest_mode(advice) * float(np.diff(t).max())


def fast_mode_step(advice) -> str:
    """What step the fastest zero-dynamics mode needs (h ω ≤ 0.5), from the horizon advice."""
    w = fastest_mode(advice)
    if not w:
        return ""
    return f"; the fastest zero-dynamics mode ({w:.3g} 1/s) needs steps h <= {RESOLVED / w:.3g} s"


def unresolved_reason(est, err, acc, why, system, advice, rest=None) -> str:
    parts = [f"refinement stopped: {why}"]
    if err > acc.tolerance:
        out = max(est.estimated_output_error, key=est.estimated_output_error.get)
        k, tk = est.worst[out]
        parts.append(
            f"the estimated output error of '{out}' is {err:.3g} > tolerance "
            f"{acc.tolerance:g} (worst at node {k}, t = {tk:.4f} s)"
        )
        if k <= 1 and rest is not None and rest.start:
            # measured on light arms (docs/any-urdf.md): v_1 = 0 leaves the first
            # accelerations to the generalized-alpha start mode, which no grid resolves
            parts.append(
                "the error sits at the first interval, where 'rest.start' leaves the first "
                "accelerations to the generalized-alpha start mode: drop 'rest.end' if set "
                "(nearly singular on a decaying zero dynamics), else 'rest.start'"
            )
    for o in est.oscillations:
        parts.append(f"control '{o.actuator}' oscillates from node to node ({o.describe(acc.zigzag_limit)})")
    if est.unbounded:
        parts.append(unbounded_note(est))
    return "; ".join(parts) + fast_mode_step(advice)


def given_grid_note(est, err: float, limit: float) -> str | None:
    """With the grid fixed by the user (tolerance 0) oscillation is reported, loudly,
    with its figures, but the status stays the SQP's."""
    parts = [
        f"control '{o.actuator}' oscillates from node to node on the given grid "
        f"({o.describe(limit)}); the estimated output error is {err:.3g}: refine the grid (--tol)"
        for o in est.oscillations
    ]
    if est.unbounded:
        parts.append(unbounded_note(est))
    return "; ".join(parts) or None


def unbounded_note(est) -> str:
    """The intervals on which the defect check diverged, in words."""
    k = est.unbounded[0]
    return (
        f"the accuracy check diverged on {len(est.unbounded)} intervals (the first from node {k}): "
        f"modes faster than its RK4 with {MAX_SUBSTEPS} sub-steps resolves, so the estimate is unbounded: "
        "refine the grid (--tol)"
    )


def failed_level_reason(nodes: int, status: str, iterations: int, kept: int, err: float, acc, advice) -> str:
    """Why the plan of a coarser level is returned: the refined level of ``nodes`` nodes
    stopped with ``status``; ``kept`` nodes and estimate ``err`` are the plan's."""
    return (
        f"the refined level of {nodes} nodes stopped ({status} after {iterations} SQP "
        f"iterations); the plan is the last converged level's ({kept} nodes), whose "
        f"estimated output error {err:.3g} is above the tolerance {acc.tolerance:g}" + fast_mode_step(advice)
    )
