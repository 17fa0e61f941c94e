"""The SQP's contracts: its settings (:class:`SQPOptions`, validated once), how a solve
ended (:class:`Status`, :data:`TERMINATIONS`), the Hessian strategies it can run
(:data:`STRATEGIES`), one iteration's log line and the result with the record of which
strategies ran (:mod:`ffplanner.solvers.sqp` runs the iteration; docs/solver.md)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from ffplanner.errors import ConfigError
from ffplanner.solvers.qp import BACKENDS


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


@dataclass(frozen=True)
class Strategy:
    """A Hessian strategy: the model of ``NLP.lagrangian_hessian``, whether the QP applies
    the inertia correction ``H + δ I``, and whether a Levenberg–Marquardt damping ``δ I``
    (adapted from step to step) is added."""

    model: str
    inertia_correction: bool = False
    damped: bool = False


#: the Hessian strategies (docs/solver.md)
STRATEGIES = {
    "gauss-newton": Strategy("gauss-newton"),
    "exact": Strategy("exact"),
    "exact-corrected": Strategy("exact", inertia_correction=True),
    "gauss-newton-damped": Strategy("gauss-newton", damped=True),
}

#: which test ended a solve (:attr:`SQPResult.termination`)
TERMINATIONS = (
    "tolerance",
    "acceptable",
    "max_iterations",
    "max_time",
    "stall",
    "line_search",
    "qp_failed",
    "infeasible",
)


@dataclass(frozen=True)
class SQPOptions:
    """SQP settings.

    Attributes:
        max_iterations: QP solves at most.
        max_time_s: wall time [s] after which the solve stops as at the iteration cap
            (termination ``max_time``; checked after each iteration, so at least one
            is taken).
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
        stall_iterations: this many consecutive steps cut back to 1/64 or less with
            the KKT error not halved, after strategy trials that did not end the crawl
            (made during it, or none left to make), end the solve (status
            ``line_search_failed``, termination ``stall``): the crawl would run to the
            iteration cap (on a grid too coarse for the fast modes, where the grid
            refinement's next grid is the remedy).
        inertia_correction: offer the exact Hessian with ``H + δ I`` (the reduced
            Hessian made positive definite) as a strategy; it is also the fallback when
            the plain exact step's line search fails.
        damping: offer the damped Gauss–Newton strategy ``H + δ I`` (``δ`` relative to
            ``max |H_ii|``, adapted from step to step) as the last resort where the
            other strategies stall (lightly damped elastic chains: flat directions of
            the reduced Hessian make the undamped steps useless, docs/solver.md).
        damping_initial, damping_min, damping_max: its first, smallest and largest
            ``δ / max |H_ii|``.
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
        path_continuation: when the SQP fails from the rigid guess, the planner solves
            the level again with part of the paths' travel first
            (:func:`ffplanner.cold_start.continued`; a setting of the planner's, not of
            :func:`ffplanner.solvers.sqp.solve`).
    """

    max_iterations: int = 50
    max_time_s: float = float("inf")
    tol_constraint: float = 1e-10
    tol_stationarity: float = 1e-7
    acceptable_constraint: float = 1e-8
    acceptable_stationarity: float = 1e-6
    acceptable_iterations: int = 3
    hessian_switch: bool = True
    switch_after: int = 3
    stall_iterations: int = 8
    inertia_correction: bool = True
    inertia_tolerance: float = 1e-3
    damping: bool = True
    damping_initial: float = 1e-6
    damping_min: float = 1e-12
    damping_max: float = 1e8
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
    path_continuation: bool = True

    def __post_init__(self) -> None:
        for name in ("max_iterations", "acceptable_iterations", "switch_after", "stall_iterations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"got {v!r}", field=f"solver.{name}", expected="an integer >= 1")
        if isinstance(self.max_time_s, bool) or not (
            isinstance(self.max_time_s, (int, float)) and self.max_time_s > 0
        ):
            raise ConfigError(f"got {self.max_time_s!r}", field="solver.max_time_s", expected="a time > 0 s")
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
        for name in (
            "hessian_switch",
            "inertia_correction",
            "damping",
            "line_search",
            "second_order_correction",
            "path_continuation",
        ):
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
        if not 0 < self.damping_min <= self.damping_initial <= self.damping_max:
            raise ConfigError(
                f"got {self.damping_min!r}, {self.damping_initial!r}, {self.damping_max!r}",
                field="solver.damping_initial",
                expected="0 < damping_min <= damping_initial <= damping_max",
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
        damped_steps: steps taken with the damped Gauss–Newton strategy;
        max_damping: the largest ``δ`` it used (absolute, in the Hessian's units).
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
    damped_steps: int = 0
    max_damping: float = 0.0
    regularized_qps: int = 0
    max_regularization: float = 0.0
    scaled_constraint_violation: float = np.inf
    stationarity_qp: float = np.inf

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED
