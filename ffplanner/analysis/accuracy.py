"""How accurate a plan is: per-interval defects of the true dynamics, the output error
they add up to, and whether the controls oscillate from node to node.

A plan is a discrete solution: the generalized-α formulae (Eq. 13) hold between the
nodes, the equations of motion only at them. On each interval ``[t_k, t_{k+1}]`` this
module starts the model's *true* dynamics from the planned state ``(q_k, v_k)`` and
drives it with the planned controls, interpolated piecewise linearly as the replay does
(:mod:`ffplanner.analysis.replay`), and measures where it lands against the planned
``(q_{k+1}, v_{k+1})``: the *defect* ``δ_k`` (tangent coordinates). The intervals are
short, so an unstable open loop does not matter for one interval.

The plan's *estimated output error* propagates the defects along the plan's
linearization, ``e_{k+1} = Φ_k e_k + δ_k`` with ``Φ_k`` the state-transition matrix of
the interval; where the open loop is unstable, ``Φ_k`` is the closed loop under the
plan's own time-varying LQR feedback (the stabilized replay, ``replay --lqr``), so the
estimate measures the feed-forward and not the instability. The output error is
``J_y(q_k) e_q,k``, per named output the Euclidean norm of its components, in the
output's own unit (m for positions, rad for orientations). docs/accuracy.md has the
derivation and the measured honesty of the estimate.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from ffplanner import native
from ffplanner.analysis.accuracy_report import AccuracyReport, Level
from ffplanner.analysis.defects import MAX_SUBSTEPS, UNRESOLVED_STEP, defects
from ffplanner.analysis.linearization import (
    discretize,
    is_unstable,
    linearize,
    mode_rates,
    open_loop_growth,
    product_growth,
)
from ffplanner.analysis.lqr import default_weights, tvlqr
from ffplanner.analysis.refine import burst, zigzag
from ffplanner.errors import ConfigError
from ffplanner.model.system import System

# a control whose largest node-to-node zig-zag exceeds this multiple of the 95th
# percentile of its |u| oscillates too, however few nodes it spans: the spurious
# converged plans of the lightly damped chains (docs/accuracy.md, "Bursts") reach 17 to
# 300, the plans that meet the tolerance at most 8
BURST_LIMIT = 12.0
REFINEMENTS = ("non-uniform", "uniform")
# a position output's target is never below this fraction of the tolerance: a motion of
# 5 cm or less gets a twentieth of it (docs/accuracy.md, "Small motions")
RELATIVE_FLOOR = 0.05
# the reference is sampled at this many times to measure a position path's extent
EXTENT_SAMPLES = 401


@dataclass(frozen=True)
class AccuracyOptions:
    """What accuracy a plan must reach, and the caps of grid refinement.

    Attributes:
        tolerance: the estimated output error allowed [each output's unit: m or rad];
            ``0`` keeps the given grid (no refinement, no ``unresolved`` for error).
        relative: the refinement aims, for a position output, at most at this fraction
            of the extent of its path (the diagonal of the path's bounding box over the
            horizon [m]), never below ``RELATIVE_FLOOR · tolerance`` [-]; 0: off. The
            target is pursued while the estimate keeps falling and the time allows
            (:mod:`ffplanner.analysis.targets`); a plan within ``tolerance`` that misses
            it is still ``converged``, with a note.
        max_nodes: refinement stops (status ``unresolved``) before a grid would exceed it.
        max_levels: refinement levels at most (each one a warm-started solve).
        max_time_s: wall time [s] of all levels after which refinement stops.
        zigzag_limit: the largest allowed node-to-node oscillation of each control,
            the 95th percentile of ``|u_k − ū_k|`` (``ū_k`` the linear interpolant of
            its neighbours) relative to ``max |u|``.
        refinement: ``"non-uniform"`` (nodes where the error arises) or ``"uniform"``
            (every step divided alike; for comparison).
        output_target: per named output, the error the refinement aims for [m or rad],
            as :meth:`resolved` derives it for one problem; an output not listed has
            ``tolerance``.
    """

    tolerance: float = 1e-4
    relative: float = 1e-4
    max_nodes: int = 4000
    max_levels: int = 8
    max_time_s: float = 900.0
    zigzag_limit: float = 0.15
    refinement: str = "non-uniform"
    output_target: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        if self.refinement not in REFINEMENTS:
            raise ConfigError(
                f"got {self.refinement!r}",
                field="accuracy.refinement",
                expected="one of " + ", ".join(REFINEMENTS),
            )
        if isinstance(self.tolerance, bool) or not (np.isfinite(self.tolerance) and self.tolerance >= 0):
            raise ConfigError(
                f"got {self.tolerance!r}",
                field="accuracy.tolerance",
                expected="a number >= 0 (0: keep the given grid)",
            )
        if isinstance(self.relative, bool) or not (np.isfinite(self.relative) and 0 <= self.relative < 1):
            raise ConfigError(
                f"got {self.relative!r}",
                field="accuracy.relative",
                expected="a fraction in [0, 1) of a position path's extent (0: off)",
            )
        for name, low in (("max_nodes", 3), ("max_levels", 1)):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int) or val < low:
                raise ConfigError(f"got {val!r}", field=f"accuracy.{name}", expected=f"an integer >= {low}")
        if not (np.isfinite(self.max_time_s) and self.max_time_s > 0):
            raise ConfigError(
                f"got {self.max_time_s!r}", field="accuracy.max_time_s", expected="a duration > 0 s"
            )
        if not 0 < self.zigzag_limit < 1:
            raise ConfigError(
                f"got {self.zigzag_limit!r}", field="accuracy.zigzag_limit", expected="a number in (0, 1)"
            )

    @property
    def refine(self) -> bool:
        return self.tolerance > 0

    def target(self, output: str) -> float:
        """The refinement's target for one named output [m or rad]: ``tolerance``, or for
        a short position path the tighter relative target."""
        return dict(self.output_target).get(output, self.tolerance)

    def targets(self) -> dict[str, float]:
        """Every resolved output's target [m or rad] (empty before :meth:`resolved`)."""
        return dict(self.output_target)

    def excess(self, errors: Mapping[str, float]) -> float:
        """The largest estimated output error relative to its output's target (above 1:
        the plan misses it); 0 without outputs."""
        return max((e / self.target(k) for k, e in errors.items()), default=0.0)

    def meets_tolerance(self, errors: Mapping[str, float]) -> bool:
        """Whether every estimated output error is within ``tolerance`` itself."""
        return all(e <= self.tolerance for e in errors.values())

    def resolved(self, system: System, reference) -> AccuracyOptions:
        """These options with every output's target set for the problem of ``system``
        and ``reference`` (its :class:`~ffplanner.problem.paths.Reference`): ``tolerance``,
        and for a position output at most ``relative`` times its path's extent. A 5 cm
        motion of a light arm is then refined towards 5e-6 m, where 1e-4 m would be the size of
        what a stiff PD loop alone achieves (docs/accuracy.md, "Small motions")."""
        if not self.refine:
            return self
        hz = reference.horizon
        y = reference(np.linspace(0.0, hz.duration, EXTENT_SAMPLES))[0]
        tols = []
        for o in system.outputs:
            tol = self.tolerance
            if o.kind == "position" and self.relative > 0:
                extent = float(np.linalg.norm(np.ptp(y[:, system.output_slice(o.name)], axis=0)))
                if extent > 0:
                    tol = float(np.clip(self.relative * extent, RELATIVE_FLOOR * tol, tol))
            tols.append((o.name, tol))
        return replace(self, output_target=tuple(tols))

    def scaled(self, est: Estimate, targets: bool = True) -> np.ndarray:
        """The estimate's contributions in units of each output's target (``targets``)
        or of the tolerance: what the refinement meets with a tolerance of 1."""
        c = est.contributions.copy()
        for name, sl in zip(est.estimated_output_error, est.output_slices, strict=True):
            c[..., sl] /= self.target(name) if targets else self.tolerance
        return c


@dataclass
class Oscillation:
    """Node-to-node oscillation of one control (see :func:`zigzag`)."""

    actuator: str
    ratio: float  # 95th percentile of |u_k − ū_k| / max|u|
    node: int  # where |u_k − ū_k| is largest
    t: float  # [s]
    burst: float = 0.0  # max |u_k − ū_k| / 95th percentile of |u| (refine.burst)

    def describe(self, limit: float) -> str:
        """The figures: the zig-zag ratio against ``limit``, or the burst, and where."""
        what = (
            f"zig-zag {self.ratio:.2f} > {limit:.2f}"
            if self.ratio > limit
            else f"a burst of {self.burst:.3g} times the 95th percentile of |u| > {BURST_LIMIT:g}"
        )
        return f"{what}, worst at node {self.node}, t = {self.t:.4f} s"


@dataclass
class Estimate:
    """The accuracy of one plan on its grid.

    Attributes:
        estimated_output_error: per named output, the largest propagated output error
            over the nodes [m or rad].
        worst: per named output, ``(node, t)`` of that largest error.
        contributions: per interval, target node and output component, the signed error
            its defect adds there (N-1, n_targets, ny) [m or rad]: the propagated error at
            a target is their sum, which lets the refinement predict cancellations.
        propagation: ``"open-loop"``, ``"lqr"`` (the open loop is unstable) or
            ``"accumulated"`` (closed loops: the defects summed).
        open_loop_rate: the largest growth rate of the frozen-time linearizations [1/s].
        amplification: the largest spectral radius of the open loop's transition matrix
            over the horizon (:func:`ffplanner.analysis.linearization.transition_growth`; above
            100 the open loop counts as unstable: a double integrator grows like 1, the
            serial reference by 16 over 2 s, the UR5 elastic by 6e2).
        error: the propagated output error per node and named output (N, n_outputs).
        oscillations: the controls whose zig-zag ratio exceeds the limit.
        zigzag: every control's zig-zag ratio.
        unbounded: the intervals whose defect check diverged (:func:`ffplanner.analysis.
            defects.defects`); the estimate is then ``inf`` and the defects elsewhere
            predict nothing about a refined grid.
    """

    estimated_output_error: dict[str, float]
    worst: dict[str, tuple[int, float]]
    contributions: np.ndarray
    output_slices: list[slice]
    propagation: str
    open_loop_rate: float
    amplification: float
    error: np.ndarray
    zigzag: dict[str, float] = field(default_factory=dict)
    oscillations: list[Oscillation] = field(default_factory=list)
    unbounded: list[int] = field(default_factory=list)

    def as_dict(self) -> dict:
        return {
            "estimated_output_error": dict(self.estimated_output_error),
            "worst": {k: {"node": n, "t": t} for k, (n, t) in self.worst.items()},
            "propagation": self.propagation,
            "open_loop_rate_per_s": self.open_loop_rate,
            "open_loop_amplification": self.amplification,
            "zigzag": dict(self.zigzag),
            "oscillations": [vars(o) for o in self.oscillations],
            "unbounded_intervals": list(self.unbounded),
        }


# ------------------------------------------------------------------- zig-zag
def oscillations(
    t: np.ndarray, u: np.ndarray, names: list[str], limit: float
) -> tuple[dict[str, float], list[Oscillation]]:
    """Zig-zag ratio of every control, and those above ``limit`` or with a burst (the
    largest zig-zag above BURST_LIMIT times the 95th percentile of ``|u|``)."""
    if len(t) < 3 or u.shape[1] == 0:
        return {n: 0.0 for n in names}, []
    dev, ratio = zigzag(t, u)
    bursts = burst(dev, u)
    out = []
    for i, name in enumerate(names):
        if (ratio[i] > limit or bursts[i] > BURST_LIMIT) and np.abs(u[:, i]).max() > 0:
            k = int(np.argmax(dev[:, i])) + 1
            out.append(Oscillation(name, float(ratio[i]), k, float(t[k]), float(bursts[i])))
    return {n: float(r) for n, r in zip(names, ratio, strict=True)}, out


# ------------------------------------------------------------------ estimate
def estimate(
    system: System, t: np.ndarray, q: np.ndarray, v: np.ndarray, u: np.ndarray, zigzag_limit: float = 0.15
) -> Estimate:
    """The accuracy of the plan ``(t, q, v, u)`` of ``system`` (see the module docstring).

    ``t`` (N,) [s]; ``q`` (N, nq); ``v`` (N, nv); ``u`` (N, nu).
    """
    nv = system.nv
    N = len(t)
    lin = None if system.nlam else linearize(system, q, v, u, t)
    # intervals far too long for the fastest mode are unbounded without integrating them
    # (defects.UNRESOLVED_STEP): RK4 spends its 256 sub-steps there for an inf anyway
    rates = None if lin is None else mode_rates(lin, UNRESOLVED_STEP * MAX_SUBSTEPS / np.diff(t))
    delta = defects(system, t, q, v, u, rates)
    unbounded = np.flatnonzero(~np.isfinite(delta).all(axis=1))
    delta[unbounded] = 0.0  # propagated as if exact; the estimate is inf below
    Jy = system.kinematics.jacobians_at(q)  # (N, ny, nv), all nodes in one call
    if system.nlam:
        # closed loops: no linearization of the constrained dynamics here; the defects
        # are summed (Φ = I), which bounds a stable loop's propagation from above
        Phi = np.broadcast_to(np.eye(2 * nv), (N - 1, 2 * nv, 2 * nv))
        propagation, rate, amp = "accumulated", float("nan"), float("nan")
    else:
        assert lin is not None  # open chains are linearized above
        Phi, Gamma = discretize(lin)
        rate, _ = open_loop_growth(lin)
        amp, _ = product_growth(Phi, t)
        propagation = "open-loop"
        if is_unstable(amp):
            Q, R, Qf = default_weights(system, u)
            K = tvlqr(Phi, Gamma, Q, R, Qf)
            Phi = Phi - np.einsum("kij,kjl->kil", Gamma, K[:-1])
            propagation = "lqr"
    e = np.zeros((N, 2 * nv))
    for k in range(N - 1):
        e[k + 1] = Phi[k] @ e[k] + delta[k]
    names = system.output_names
    slices = [system.output_slice(n) for n in names]
    err_y = np.einsum("kij,kj->ki", Jy, e[:, :nv])  # (N, ny)
    error = np.stack([np.linalg.norm(err_y[:, sl], axis=1) for sl in slices], axis=1)
    worst_node = np.argmax(error, axis=0)
    est = {name: float(error[k, i]) for i, (name, k) in enumerate(zip(names, worst_node, strict=True))}
    worst = {name: (int(k), float(t[k])) for name, k in zip(names, worst_node, strict=True)}
    contrib = _contributions(Phi, delta, Jy, N, [int(k) for k in worst_node])
    zz, osc = oscillations(t, u, list(system.actuated), zigzag_limit)
    if len(unbounded):
        k = int(unbounded[0]) + 1
        est = dict.fromkeys(names, float("inf"))
        worst = dict.fromkeys(names, (k, float(t[k])))
        error[k:] = np.inf
    bad = [int(i) for i in unbounded]
    return Estimate(est, worst, contrib, slices, propagation, float(rate), amp, error, zz, osc, bad)


def _contributions(
    Phi: np.ndarray, delta: np.ndarray, Jy: np.ndarray, N: int, worst: list[int]
) -> np.ndarray:
    """The signed output error each interval's defect alone adds at a set of target nodes
    (the worst node of each output, and 32 nodes spread over the horizon), shape
    (N-1, n_targets, ny) [m or rad]. By the adjoint of the propagation, ``Λ_k = Λ_{k+1}
    Φ_k`` backward from each target, so a velocity defect is charged with the drift it
    causes until the target, however fine the grid."""
    nv = Jy.shape[2]
    targets = np.unique(np.concatenate([np.linspace(1, N - 1, 32).astype(int), worst]))
    targets = targets[targets >= 1]
    if native.available() and N > 1:
        return native.adjoint_contributions(Phi, delta, Jy, targets)
    ny = Jy.shape[1]
    lam = np.zeros((len(targets), ny, 2 * nv))
    out = np.zeros((N - 1, len(targets), ny))
    for k in range(N - 2, -1, -1):
        # the targets at node k+1 start their adjoint there: e_{k+1} gets δ_k directly
        hit = targets == k + 1
        if hit.any():
            lam[hit, :, :nv] = Jy[k + 1]
        out[k] = lam @ delta[k]
        lam = lam @ Phi[k]
    return out


def report(
    est: Estimate,
    t: np.ndarray,
    acc: AccuracyOptions,
    nodes_initial: int,
    levels: list[Level],
    reason: str | None,
) -> AccuracyReport:
    """The accuracy report of a plan on its grid ``t`` [s] from its estimate, against
    the (resolved) options ``acc``."""
    h = np.diff(t)
    uniform = bool(np.ptp(h) <= 1e-9 * h.mean())
    d = est.as_dict()
    return AccuracyReport(
        tolerance=float(acc.tolerance),
        output_target={k: acc.target(k) for k in est.estimated_output_error} if acc.refine else {},
        estimated_output_error=d["estimated_output_error"],
        worst=d["worst"],
        nodes_initial=int(nodes_initial),
        nodes=len(t),
        grid="uniform" if uniform else "non-uniform",
        levels=list(levels),
        propagation=est.propagation,
        open_loop_rate_per_s=est.open_loop_rate,
        open_loop_amplification=est.amplification,
        zigzag=d["zigzag"],
        oscillations=d["oscillations"],
        reason=reason,
        error=est.error,
        min_step_s=float(h.min()),
        max_step_s=float(h.max()),
        zigzag_limit=float(acc.zigzag_limit),
    )


__all__ = [
    "AccuracyOptions",
    "AccuracyReport",
    "Estimate",
    "Level",
    "Oscillation",
    "defects",
    "estimate",
    "oscillations",
    "report",
]
