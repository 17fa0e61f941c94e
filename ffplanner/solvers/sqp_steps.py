"""The SQP's step machinery: QP backends per Hessian pattern, the inertia correction of
backends that cannot tell the inertia, and the ℓ1-merit line search with its
second-order correction (:mod:`ffplanner.solvers.sqp` drives them)."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ffplanner.solvers.backends import QPStructure, make_backend, resolve
from ffplanner.solvers.qp import QPBackend, QPSolution
from ffplanner.solvers.sqp_measures import Scales, with_diagonal

_log = logging.getLogger(__name__)


class QPBackends:
    """The QP backend objects of one solve, one per Hessian sparsity pattern: a backend
    may cache structure built from the pattern (ProxSuite's ``init``, the KKT band map),
    and the Gauss–Newton and the exact model have their own patterns; switching between
    them must neither reuse a stale structure nor rebuild it every time.

    Args:
        nlp: the NLP (``var_node``, ``row_node``, ``n``, ``n_eq``, ``C``, and
            ``model_digest``, which scopes the basis cache's refusals).
        backend: ``"auto"``, ``"basis"``, ``"nullspace"``, ``"kkt"`` or ``"proxsuite"``.
        eps_abs, mu_eq, max_iter: ProxSuite's settings.
    """

    def __init__(
        self, nlp, backend: str = "auto", eps_abs: float = 1e-9, mu_eq: float = 1e-9, max_iter: int = 1000
    ) -> None:
        self.nlp = nlp
        n_in = nlp.C.shape[0]
        self.backend = resolve(backend, n_in)
        self.settings = (eps_abs, mu_eq, max_iter)
        self._qps: dict[tuple, QPBackend] = {}
        self.time_s = 0.0
        self.scope = nlp.model_digest

    def _make(self) -> QPBackend:
        nlp = self.nlp
        eps_abs, mu_eq, max_iter = self.settings
        structure = QPStructure(
            nlp.var_node, nlp.row_node, nlp.C.shape[0], eps_abs, mu_eq, max_iter, self.scope
        )
        return make_backend(self.backend, structure)

    @property
    def patterns(self) -> int:
        """How many Hessian patterns (backend objects) this solve has used."""
        return len(self._qps)

    def solve(self, H: sp.spmatrix, *args, **kwargs) -> QPSolution:
        """The QP with Hessian ``H`` by the backend object of ``H``'s pattern (the other
        arguments as for the backends' ``solve``)."""
        H = H if sp.isspmatrix_csc(H) else sp.csc_matrix(H)  # (the check costs 10 µs)
        sig = (H.shape, H.indptr.tobytes(), H.indices.tobytes())
        if sig not in self._qps:
            _log.debug("Hessian pattern %d of this solve: a new QP backend object", len(self._qps) + 1)
            self._qps[sig] = self._make()
        sol = self._qps[sig].solve(H, *args, **kwargs)
        self.time_s += sol.time_s
        return sol


def curvature_loop(
    qps: QPBackends,
    H: sp.csc_matrix,
    sol: QPSolution,
    delta: float,
    g,
    J,
    c,
    C,
    lo,
    up,
    eps: float,
    tol: float,
) -> tuple[QPSolution, sp.csc_matrix, float]:
    """Inertia correction without the inertia (the KKT LU and ProxSuite do not expose
    it): ``H + δ I`` with ``δ`` raised until the step's curvature ``dᵀ (H + δ I) d`` is
    above ``−tol |d|ᵀ |H| |d|``, as IPOPT raises its δ_w: the first try a third of the
    last ``δ`` (or ``1e-8 max(1, max |H_ii|)``), then 100× (the first time) or 8× per
    try; at most 20 tries.

    Returns:
        the solution, the Hessian it was solved with, and ``δ`` (0: none needed).
    """
    scale = max(1.0, float(np.abs(H.diagonal()).max(initial=0.0)))
    absH = abs(H)

    def flat_or_positive(Hm, d) -> bool:
        return float(d @ (Hm @ d)) > -tol * float(np.abs(d) @ (absH @ np.abs(d)))

    if flat_or_positive(H, sol.d):
        return sol, H, 0.0
    trial = delta / 3.0 if delta > 0 else 1e-8 * scale
    grow = 8.0 if delta > 0 else 100.0
    s, Hd = sol, H
    for _ in range(20):
        Hd = with_diagonal(H, trial)
        s = qps.solve(Hd, g, J, -c, C, lo, up, eps_abs=eps)
        if s.status != "solved":
            break
        if flat_or_positive(Hd, s.d):
            s.regularization = trial
            break
        trial *= grow
        grow = 8.0
    return s, Hd, float(Hd.diagonal().min() - H.diagonal().min()) if s is not sol else 0.0


@dataclass(frozen=True)
class LineSearch:
    """The line search's settings (from :class:`ffplanner.solvers.sqp.SQPOptions`)."""

    enabled: bool = True
    armijo: float = 1e-4
    backtrack: float = 0.5
    min_step: float = 1e-8
    tol_constraint: float = 1e-10
    second_order_correction: bool = True
    soc_eps: float = 1e-9
    inertia_tol: float = 0.0


@dataclass
class Accepted:
    """A step the line search accepted: length ``alpha`` (1 also for a corrected full
    step), the new point and its values (``J`` is ``None`` when not evaluated)."""

    alpha: float
    x: np.ndarray
    f: float
    c: np.ndarray
    J: sp.csc_matrix | None
    soc: bool = False


def line_search(
    nlp,
    ls: LineSearch,
    qps: QPBackends,
    x,
    d,
    f,
    g,
    c,
    H,
    correct: bool,
    rho: float,
    J,
    C,
    bounds_d,
    counts: dict[str, int],
    scales: Scales | None = None,
) -> Accepted | None:
    """Armijo backtracking on ``φ = f + ρ ‖c‖₁`` along ``d``, with a second-order
    correction of a rejected full step (its QP with the step's Hessian ``H``; ``correct``:
    the backend applies the inertia correction). ``bounds_d``: the inequality bounds
    relative to ``x + d`` (``(None, None)`` without rows). ``counts["soc_trials"]`` is
    incremented per correction tried. With ``scales``, a full step the plain merit
    rejects is judged by the merit with rows weighted by the size of their terms too
    (:meth:`~ffplanner.solvers.sqp_measures.Scales.row_scales` at ``x``), before any
    correction.

    Returns:
        the accepted step, or ``None`` when the step length falls below ``min_step``.
    """
    n = len(g)
    c1 = float(np.sum(np.abs(c)))
    phi0 = f + rho * c1
    dphi = float(g @ d) - rho * c1
    alpha = 1.0
    while True:
        # a trial point far out can overflow the objective or the residuals: its merit is
        # then inf or nan, which rejects it, and NumPy's warnings about it say nothing
        with np.errstate(over="ignore", invalid="ignore"):
            x_new = nlp.retract(x, d, alpha)
            f_new = nlp.objective(x_new)
            if alpha == 1.0:
                # full steps are the rule: evaluate the Jacobian with the residual once
                c_new, J_new = nlp.constraints_and_jacobian(x_new)
            else:
                c_new, J_new = nlp.constraints(x_new), None
            phi = f_new + rho * float(np.sum(np.abs(c_new)))
        finite = bool(np.isfinite(phi))  # else nothing to weigh or correct: a shorter step
        if (
            not ls.enabled
            or phi <= phi0 + ls.armijo * alpha * min(dphi, 0.0)
            or abs(phi - phi0) <= 1e-14 * max(1.0, abs(phi0))
        ):
            return Accepted(alpha, x_new, f_new, c_new, J_new)
        # at the feasibility tolerance the ℓ1 term is rounding noise summed over all
        # rows: judge the step by the objective alone there
        if float(
            np.max(np.abs(c_new), initial=0.0)
        ) <= ls.tol_constraint and f_new <= f + ls.armijo * alpha * min(float(g @ d), 0.0) + 1e-14 * max(
            1.0, abs(f)
        ):
            return Accepted(alpha, x_new, f_new, c_new, J_new)
        if (
            alpha == 1.0
            and finite
            and scales is not None
            and _weighted_accepts(ls, f, f_new, g @ d, c, c_new, rho, scales.row_scales(x, J))
        ):
            return Accepted(alpha, x_new, f_new, c_new, J_new)
        if alpha == 1.0 and finite and ls.second_order_correction:
            # second-order correction (Nocedal & Wright §18.3): the full step is
            # rejected by the curvature of c (Maratos effect); project it back with the
            # H-least δ, ∇c δ = −c(x + d), and try x + d + δ
            counts["soc_trials"] += 1
            soc = qps.solve(
                H,
                np.zeros(n),
                J,
                -c_new,
                C,
                *bounds_d,
                eps_abs=ls.soc_eps,
                inertia_correction=correct,
                inertia_tol=ls.inertia_tol,
            )
            if soc.status == "solved":
                with np.errstate(over="ignore", invalid="ignore"):
                    x_soc = nlp.retract(x, d + soc.d, 1.0)
                    f_soc = nlp.objective(x_soc)
                    c_soc, J_soc = nlp.constraints_and_jacobian(x_soc)
                    phi_soc = f_soc + rho * float(np.sum(np.abs(c_soc)))
                if phi_soc <= phi0 + ls.armijo * min(dphi, 0.0):
                    return Accepted(1.0, x_soc, f_soc, c_soc, J_soc, soc=True)
        alpha *= ls.backtrack
        if alpha < ls.min_step:
            return None


def _weighted_accepts(ls: LineSearch, f, f_new, gd, c, c_new, rho: float, s: np.ndarray) -> bool:
    """Armijo on the row-weighted ℓ1 merit ``f + ρ_w Σ |c_i| / s_i``, ``ρ_w = ρ max s``.

    The plain ℓ1 norm adds rows of different units and sizes (the dynamics in N m with
    terms of the size of the torques, the servo constraints in m): a step that removes
    most of a path's violation and leaves a far smaller relative one in the dynamics
    rows (the first step of a warm re-solve for a moved path, docs/warm-start.md) can
    look like no progress and go through a correction. Weighted by the size of their
    terms the rows compare as relative errors. Every row's weight ``ρ_w / s_i`` is at
    least ``ρ``, which bounds the multipliers, so this merit is an exact penalty as the
    plain one (Nocedal & Wright §17.2)."""
    rho_w = rho * float(np.max(s, initial=1.0))
    w0 = float(np.sum(np.abs(c) / s))
    phi0 = f + rho_w * w0
    phi = f_new + rho_w * float(np.sum(np.abs(c_new) / s))
    return phi <= phi0 + ls.armijo * min(float(gd) - rho_w * w0, 0.0)


@dataclass
class Step:
    """One strategy's QP step from the current iterate, and its line search."""

    strategy: str
    H: sp.csc_matrix  # the Hessian the QP was solved with (its pattern too)
    correct: bool  # the backend applies the inertia correction itself
    sol: QPSolution
    accepted: Accepted | None = None
    merit: float = np.inf


@dataclass
class Probation:
    """A strategy taken at a stall, on probation: the iterate it started from (state),
    the strategy before it, the strategies tried then, that iteration and its KKT error."""

    state: tuple
    previous: str
    tried: tuple[str, ...]
    iteration: int
    kkt: float
