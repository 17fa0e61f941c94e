"""Grid refinement: where to put nodes so that the estimated output error meets the
tolerance, and how to start the finer solve from the coarser plan.

The defect of an interval of a second-order scheme scales like ``h_k³``; splitting
interval ``k`` into ``m_k`` equal parts leaves ``m_k`` defects of ``1/m_k³`` of it, so
its signed contribution to the output error at a target node
(:func:`ffplanner.analysis.accuracy.estimate`) scales by ``1/m_k²``. The contributions add up to
the propagated error, cancellations included, which gives a prediction of the error of
any split (:func:`predicted_error`); :func:`refined_grid` picks the split with the
fewest nodes whose prediction meets the tolerance. Where the contributions do not
interfere, ``m_k ∝ c_k^(1/3)`` is optimal (a Lagrange multiplier argument) and
refinement concentrates where the defects are large, which is where the fast zero
dynamics is excited (the start and the end of the motion). Adjacent steps change by at
most 20 %, so the generalized-α formulae with their own ``h_k`` stay second order
(docs/accuracy.md).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

# an optimizing pass may lengthen a step by at most this factor's inverse
MIN_SPLIT = 0.25
# each level splits an interval into at most this many parts: the indicator is an
# asymptotic model, so a level never trusts it by more than this factor
MAX_SPLIT = 4
# the largest ratio of adjacent steps the refined grid allows (an isolated coarse
# interval between fine ones has a defect several times that of a smooth grading)
MAX_STEP_RATIO = 1.2
# refine for this fraction of the tolerance, so the next level lands below it
SAFETY = 0.8
# the assumed order of the per-interval contributions (second-order scheme), and the
# largest observed one a fitted error model uses (docs/accuracy.md, "Fitted rates")
ORDER = 2.0
MAX_ORDER = 8.0
# the fitted rates are measured on bins of this many fine intervals, where the mean
# steps of the two levels differ by at least this factor
RATE_BIN = 8
RATE_MIN_STEP_RATIO = 1.3
# a rate is fitted only where it is clearly above the assumed order
RATE_CLEAR = 2 * ORDER
# the smallest scale of a burst, relative to the largest control's, and the nodes at
# either end that a burst is not looked for in (see burst)
BURST_FLOOR = 1e-2
BURST_EDGE = 16
# an oscillation is halved where |u_k − ū_k| exceeds this fraction of what the zig-zag
# test allows (or of the control's largest deviation, for a burst), on a margin of the
# span's own length (at least OSCILLATION_MARGIN intervals) either side; where that is
# over OSCILLATION_GLOBAL of the intervals, up to the end of the motion or of the
# oscillation (oscillating_intervals, oscillation_reach)
OSCILLATION_FRACTION = 0.5
OSCILLATION_MARGIN = 3
OSCILLATION_GLOBAL = 0.25


def predicted_error(
    contributions: np.ndarray, slices: list[slice], m: np.ndarray, rates: np.ndarray | None = None
) -> float:
    """The largest output error at the targets when interval ``k`` is split into ``m_k``
    parts: each signed contribution scales by ``1/m_k²`` (second order), and they add.
    With fitted ``rates`` (:func:`fitted_rates`), a step that grows (``m_k < 1``) scales
    its contribution by ``m_k^(−p_k)`` instead: the observed rate, never below second
    order."""
    m = np.asarray(m, dtype=float)
    p = np.full(len(m), ORDER) if rates is None else np.where(m < 1.0, rates, ORDER)
    E = np.tensordot(m ** (-p), contributions, axes=(0, 0))
    return max(float(np.linalg.norm(E[:, sl], axis=1).max()) for sl in slices)


def interval_sizes(contributions: np.ndarray, slices: list[slice]) -> np.ndarray:
    """Per interval, the largest magnitude of its contribution over the targets and
    outputs (N-1,) [output unit]."""
    if not contributions.size:
        return np.zeros(contributions.shape[0])
    return np.max([np.linalg.norm(contributions[:, :, sl], axis=2).max(axis=1) for sl in slices], axis=0)


def fitted_rates(
    t_coarse: np.ndarray,
    contrib_coarse: np.ndarray,
    t_fine: np.ndarray,
    contrib_fine: np.ndarray,
    slices: list[slice],
) -> np.ndarray:
    """The observed convergence rate of the contributions, per interval of the fine grid
    (N_fine-1,), from the contributions of two levels (as in :func:`refined_grid`): on
    bins of RATE_BIN fine intervals, ``p = ln(S_c / S_f) / ln(h̄_c / h̄_f)``
    with ``S`` the summed contribution sizes (:func:`interval_sizes`) per unit time and
    ``h̄`` the mean steps of the two levels there, at most MAX_ORDER. Where the steps
    barely differ, or the rate is below RATE_CLEAR, the assumed ORDER. Far from the
    asymptote (a fast zero-dynamics mode the coarse steps do not resolve, a coarse
    iterate that is an artefact) the rate is much higher than second order, and a
    coarser step there costs much more than ``1/m²`` predicts."""
    hf, hc = np.diff(t_fine), np.diff(t_coarse)
    c_coarse, c_fine = interval_sizes(contrib_coarse, slices), interval_sizes(contrib_fine, slices)
    n = len(hf)
    p = np.full(n, ORDER)
    for a in range(0, n, RATE_BIN):
        b = min(a + RATE_BIN, n)
        t0, t1 = t_fine[a], t_fine[b]
        # the coarse intervals overlapping the bin, weighted by their overlap
        ov = np.clip(np.minimum(t_coarse[1:], t1) - np.maximum(t_coarse[:-1], t0), 0.0, None)
        if ov.sum() <= 0:
            continue
        hc_bar = float((ov * hc).sum() / ov.sum())
        hf_bar = float(hf[a:b].mean())
        ratio = hc_bar / hf_bar
        sc = float((ov / hc * c_coarse).sum()) / (t1 - t0)
        sf = float(c_fine[a:b].sum()) / (t1 - t0)
        if ratio < RATE_MIN_STEP_RATIO or sf <= 0 or sc <= sf:
            continue
        rate = np.log(sc / sf) / np.log(ratio)
        # between ORDER and RATE_CLEAR the comparison of two levels whose nodes moved
        # is within its noise: the assumed order
        if rate >= RATE_CLEAR:
            p[a:b] = min(rate, MAX_ORDER)
    return p


def refined_grid(
    t: np.ndarray,
    contributions: np.ndarray,
    slices: list[slice],
    tolerance: float,
    uniform: bool = False,
    coarsen: float | None = None,
    rates: np.ndarray | None = None,
) -> np.ndarray:
    """Node times [s] of the refined grid.

    The split factors ``m_k`` come from a family between uniform (``m_k = λ``) and
    concentrated on the large contributions (``m_k = λ (c_k / c̄)^(1/3)``, the optimum
    when they do not interfere); for each member the smallest ``λ`` whose predicted
    error (:func:`predicted_error`, cancellations included) is under ``SAFETY ·
    tolerance``, and of those the one with the fewest nodes. Uniform refinement is in
    the family, so the choice is never predicted worse than it.

    Args:
        t: the current node times (N,) [s].
        contributions: signed per-interval contributions at the target nodes
            (N-1, n_targets, ny) [output unit] (:class:`ffplanner.analysis.accuracy.Estimate`).
        slices: the components of each named output.
        tolerance: the target [output unit].
        uniform: only the uniform member (every step divided alike; for comparison).
        coarsen: steps may also grow, by up to ``1/coarsen`` (e.g. ``MIN_SPLIT``): the
            grid that meets the tolerance with the fewest nodes, from a plan that
            already meets it.
        rates: the observed rate per interval (:func:`fitted_rates`) for the
            prediction of a growing step; the family then also has the optimum for
            those rates (``m_k = (μ p_k c_k)^(1/(p_k+1))``, a Lagrange multiplier μ).
    """
    h = np.diff(t)
    n_int = len(h)
    c = interval_sizes(contributions, slices)
    target = SAFETY * tolerance
    low = coarsen if coarsen is not None else 1.0
    # each member: a split m(s), increasing in s, and a bracket of s
    members: list[tuple[Callable[[float], np.ndarray], float, float]] = []
    shapes = [np.ones(n_int)]
    if not uniform and c.size and c.mean() > 0:
        cube = np.cbrt(c / c.mean())
        shapes += [0.75 + 0.25 * cube, 0.5 + 0.5 * cube, 0.25 + 0.75 * cube, cube]
    for w in shapes:

        def linear(lam: float, w: np.ndarray = w) -> np.ndarray:
            return np.clip(lam * w, low, MAX_SPLIT)

        members.append((linear, 0.0, MAX_SPLIT / max(float(w.min()), 1e-3)))
    if rates is not None and not uniform and c.size and c.mean() > 0:
        # the optimum for the observed rates: m_k = (μ p_k c_k)^(1/(p_k+1)), in log μ
        log_pc = np.log(rates * np.maximum(c / c.mean(), 1e-12))
        p1 = rates + 1.0

        def lagrange(s: float) -> np.ndarray:
            return np.clip(np.exp((s + log_pc) / p1), low, MAX_SPLIT)

        members.append((lagrange, -80.0, 80.0))
    best: tuple[tuple[bool, float], np.ndarray] | None = None
    for split, lo, hi in members:
        if predicted_error(contributions, slices, split(hi), rates) > target:
            lam = hi  # capped: the most this level can do
        else:
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if predicted_error(contributions, slices, split(mid), rates) > target:
                    lo = mid
                else:
                    hi = mid
            lam = hi
        m = split(lam)
        pred = predicted_error(contributions, slices, m, rates)
        grid = grid_from_steps(t, h / m)
        key = (pred > target, float(len(grid)) if pred <= target else pred)
        if best is None or key < best[0]:
            best = (key, grid)
    assert best is not None  # the family is never empty
    return best[1]


def grid_from_steps(t: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """Node times [s] whose steps are at most ``wanted`` (one per interval of ``t``) and
    change smoothly: adjacent steps differ by at most the factor MAX_STEP_RATIO, so the
    generalized-α formulae with their own ``h_k`` stay second order. The step function is
    limited on a fine auxiliary grid (``|dh/dt| < ln MAX_STEP_RATIO``) and the nodes are
    placed by its density ``1/h``."""
    T0, T1 = float(t[0]), float(t[-1])
    n_aux = int(min(400_000, max(2000, 8 * (T1 - T0) / float(wanted.min()))))
    tau = np.linspace(T0, T1, n_aux)
    k = np.clip(np.searchsorted(t, tau, side="right") - 1, 0, len(wanted) - 1)
    hs = wanted[k].astype(float)
    # slope s gives adjacent ratios up to exp(s) (the node placement): keep exp(s) <= ratio
    lip = np.log(MAX_STEP_RATIO) * 0.98 * (tau[1] - tau[0])
    # h(τ_i) <= min_j h(τ_j) + lip |i - j|: the step grows only so fast, either way
    ramp = lip * np.arange(n_aux)
    hs = np.minimum.accumulate(hs - ramp) + ramp
    hs = (np.minimum.accumulate((hs + ramp)[::-1]) - ramp[::-1])[::-1]
    dens = 1.0 / hs
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(tau))])
    n = max(int(np.ceil(cum[-1] - 1e-6)), 2)
    new = np.interp(np.linspace(0.0, cum[-1], n + 1), cum, tau)
    new[0], new[-1] = T0, T1
    return new


def graded_grid(pre: float, motion: float, post: float, step: float, far: float) -> np.ndarray:
    """Node times [s] on ``[0, pre + motion + post]`` with uniform steps of at most
    ``step`` [s] in the motion and, in the pre- and post-actuation, steps that grow by
    MAX_STEP_RATIO per step away from the motion up to about ``far`` [s] (each phase's
    steps scaled by one factor to fill it). Nodes at the motion's start and end.

    Why: a grid fine everywhere (uniform refinement) resolves the fast zero-dynamics
    modes over the whole pre- and post-actuation, hundreds of their time constants
    where the plan barely moves, and the SQP failed there on chains whose coarser
    graded grids it solved (docs/accuracy.md, "Graded grids")."""
    if not (step > 0 and far >= step and motion > 0 and pre >= 0 and post >= 0):
        raise ValueError(f"graded_grid: got step {step}, far {far}, phases {pre}, {motion}, {post}")

    def side(length: float) -> np.ndarray:
        # the steps growing from ``step`` by MAX_STEP_RATIO, then ``far`` ones, all scaled
        # by one factor (at most 1 + far / length) to fill the phase: ratios kept
        steps: list[float] = []
        h = step
        while sum(steps) + h <= length:
            steps.append(h)
            h = min(h * MAX_STEP_RATIO, far)
        if not steps:
            return np.array([length]) if length > 0 else np.zeros(0)
        return np.asarray(steps) * (length / sum(steps))

    n_motion = max(1, int(np.ceil(motion / step - 1e-9)))
    steps = np.concatenate([side(pre)[::-1], np.full(n_motion, motion / n_motion), side(post)])
    t = np.concatenate([[0.0], np.cumsum(steps)])
    t[-1] = pre + motion + post
    return t


def halved(t: np.ndarray) -> np.ndarray:
    """The grid ``t`` [s] with every step halved (2N − 1 nodes on a uniform one)."""
    return grid_from_steps(t, np.diff(t) / 2)


def steps_at(t: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The step [s] of ``grid`` at the midpoint of each interval of ``t`` (N-1,)."""
    mid = 0.5 * (t[1:] + t[:-1])
    return np.diff(grid)[np.clip(np.searchsorted(grid, mid) - 1, 0, len(grid) - 2)]


def zigzag(t: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Node-to-node oscillation of each control: ``|u_k − ū_k|`` (N-2, nu) with ``ū_k``
    the linear interpolant of ``u_{k−1}, u_{k+1}`` at ``t_k`` (non-uniform grids), and
    its 95th percentile over the inner nodes relative to ``max |u|`` (nu,)."""
    hl = (t[1:-1] - t[:-2])[:, None]
    hr = (t[2:] - t[1:-1])[:, None]
    ubar = (hr * u[:-2] + hl * u[2:]) / (hl + hr)
    dev = np.abs(u[1:-1] - ubar)
    scale = np.maximum(np.abs(u).max(axis=0), 1e-300)
    return dev, np.percentile(dev, 95, axis=0) / scale


def oscillation_nodes(t: np.ndarray, u: np.ndarray, controls: list[int], limit: float) -> np.ndarray:
    """The inner nodes (sorted) where a control of ``controls`` (column indices of ``u``)
    oscillates: ``|u_k − ū_k|`` above OSCILLATION_FRACTION of ``limit · max |u|`` (the
    zig-zag test's scale) or of the control's largest deviation (a burst)."""
    if len(t) < 3:
        return np.zeros(0, dtype=np.int64)
    dev, _ = zigzag(t, u)
    nodes = [np.zeros(0, dtype=np.int64)]
    for i in controls:
        d = dev[:, i]
        level = OSCILLATION_FRACTION * min(limit * float(np.abs(u[:, i]).max()), float(d.max(initial=0.0)))
        nodes.append(np.flatnonzero(d > level) + 1)  # inner node k: intervals k − 1, k
    return np.unique(np.concatenate(nodes))


def oscillating_intervals(t: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """The intervals (N-1,) bool where the controls oscillate, from their
    :func:`oscillation_nodes` ``nodes``: the span from the first to the last node, widened
    either side by its own length (at least OSCILLATION_MARGIN intervals: the transient
    fades below the level before it ends). Every interval when that is over
    OSCILLATION_GLOBAL of them: an oscillation along the horizon (the UR5's idle wrist,
    its noise at nodes 1 … 267 of 269), for :func:`oscillation_reach` to place; every
    interval too when no node oscillates."""
    n_int = len(t) - 1
    if not nodes.size:
        return np.ones(n_int, dtype=bool)
    mask = np.zeros(n_int, dtype=bool)
    margin = max(OSCILLATION_MARGIN, int(nodes[-1] - nodes[0]))
    mask[max(int(nodes[0]) - 1 - margin, 0) : min(int(nodes[-1]) + 1 + margin, n_int)] = True
    if mask.mean() > OSCILLATION_GLOBAL:
        return np.ones(n_int, dtype=bool)
    return mask


def oscillation_reach(t: np.ndarray, nodes: np.ndarray, motion_end: float) -> np.ndarray:
    """The intervals (N-1,) bool an oscillation over much of the horizon needs finer, from
    its :func:`oscillation_nodes` ``nodes``: all up to the end of the motion
    ``motion_end`` [s], or up to OSCILLATION_MARGIN intervals after the last node if that
    is later; every interval when no node oscillates.

    The pre-actuation and the motion are where the path drives the zero dynamics, whose
    unstable part the bounded inverse solves backwards in time; the post-actuation after
    the motion and the oscillation only carries the decaying response and keeps its
    steps. Halving only from the oscillation's start on was not enough: the flexible
    hub's 397-node plan zig-zags from t = 0.48 s to 1.73 s, and the SQP failed on that
    grid (655 nodes) and converged on this one (746; every step halved: 793;
    docs/accuracy.md, "Oscillating plans")."""
    n_int = len(t) - 1
    if not nodes.size:
        return np.ones(n_int, dtype=bool)
    hi = min(int(nodes[-1]) + 1 + OSCILLATION_MARGIN, n_int)
    mask = np.zeros(n_int, dtype=bool)
    mask[:hi] = True
    mask |= 0.5 * (t[1:] + t[:-1]) <= motion_end
    return mask


def burst(dev: np.ndarray, u: np.ndarray) -> np.ndarray:
    """A localized zig-zag of each control: the largest ``|u_k − ū_k|`` (from
    :func:`zigzag`) relative to the 95th percentile of ``|u|`` (nu,). A burst on a few
    nodes raises ``max |u|`` itself, so the ratio of :func:`zigzag` stays small there.
    The scale is at least BURST_FLOOR of the largest control's: a control that is idle
    (a wrist joint with no load) does not burst on a start transient of its own size;
    the BURST_EDGE nodes at either end are left out."""
    p95 = np.percentile(np.abs(u), 95, axis=0)
    scale = np.maximum(p95, max(BURST_FLOOR * float(p95.max(initial=0.0)), 1e-300))
    # the generalized-α start mode at either end of the horizon (docs/any-urdf.md) is
    # not a burst: it decays within a few steps, and the estimate measures it
    inner = dev[BURST_EDGE:-BURST_EDGE] if len(dev) > 2 * BURST_EDGE else dev[:0]
    return inner.max(axis=0, initial=0.0) / scale


def interpolate_plan(
    model: pin.Model, euclidean: bool, t_old: np.ndarray, arrays: dict[str, np.ndarray], t_new: np.ndarray
) -> dict[str, np.ndarray]:
    """The per-node arrays of a plan at new node times: ``q``, ``v`` by cubic Hermite
    (``v`` with ``qdd`` as slopes; ``q`` on Lie groups by Pinocchio's ``interpolate``), the
    rest (``qdd, a, lam, u, nu``) linearly. A warm start for the finer grid."""
    k = np.clip(np.searchsorted(t_old, t_new, side="right") - 1, 0, len(t_old) - 2)
    h = (t_old[k + 1] - t_old[k])[:, None]
    s = (t_new[:, None] - t_old[k][:, None]) / h
    out = {}
    for name in ("qdd", "a", "lam", "u", "ggl"):
        arr = arrays[name]
        out[name] = (1 - s) * arr[k] + s * arr[k + 1]
    q, v, qdd = arrays["q"], arrays["v"], arrays["qdd"]
    out["v"] = hermite(v[k], v[k + 1], qdd[k], qdd[k + 1], s, h)
    if euclidean:
        out["q"] = hermite(q[k], q[k + 1], v[k], v[k + 1], s, h)
    else:
        out["q"] = np.array(
            [pin.interpolate(model, q[i], q[i + 1], float(si)) for i, si in zip(k, s[:, 0], strict=True)]
        )
    return out


def hermite(p0, p1, m0, m1, s, h):
    """Cubic Hermite interpolation between ``p0`` and ``p1`` with slopes ``m0``, ``m1`` on an
    interval of length ``h``, at the fractions ``s`` in [0, 1]."""
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * m1
    )
