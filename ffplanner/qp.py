"""QP subproblem solvers for the SQP, behind one small interface.

``min ½ dᵀ H d + gᵀ d  s.t.  A d = b,  l ≤ C d ≤ u``; multipliers in ProxSuite's
convention (``H d + g + Aᵀ y + Cᵀ z = 0``).

- :class:`ProxSuiteQP`: ProxSuite's sparse backend, one object initialized once and
  updated in place (same sparsity); handles inequality rows.
- :class:`KKTQP`: equality-only QPs by a sparse LU of the KKT matrix, ordered node by
  node so the factorization is banded and its cost linear in the horizon.

Why two: on this problem class the reduced Hessian has curvatures as small as the
control regularization (``2 h ε ≈ 1e-10``), and ProxSuite's proximal iterations then
either crawl (``ρ = 1e-6``) or break down numerically (``ρ ≤ 1e-8`` at N ≥ 400). The
KKT solve is exact to rounding at every N. ``backend="auto"`` takes the KKT solve when
the problem has no inequality rows and ProxSuite otherwise.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import proxsuite
import scipy.sparse as sp
import scipy.sparse.linalg as spl

BACKENDS = ("auto", "proxsuite", "kkt")


@dataclass
class QPSolution:
    d: np.ndarray
    y: np.ndarray
    z: np.ndarray
    status: str          # "solved", "max_iter", "infeasible", "failed"
    iterations: int
    time_s: float


class ProxSuiteQP:
    """ProxSuite sparse QP reused across SQP iterations (settings fixed before ``init``)."""

    def __init__(self, n: int, n_eq: int, n_in: int, eps_abs: float = 1e-9,
                 mu_eq: float = 1e-9, max_iter: int = 1000) -> None:
        self.qp = proxsuite.proxqp.sparse.QP(n, n_eq, n_in)
        s = self.qp.settings
        s.eps_abs = eps_abs
        s.eps_rel = 0.0
        s.default_mu_eq = mu_eq
        s.max_iter = max_iter
        s.verbose = False
        s.eps_primal_inf = 1e-12
        s.initial_guess = proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS
        self.n_in = n_in
        self._initialized = False

    def solve(self, H, g, A, b, C=None, lo=None, up=None, eps_abs=None) -> QPSolution:
        t0 = time.perf_counter()
        if self.n_in == 0:
            C = lo = up = None
        if not self._initialized:
            self.qp.init(H, g, A, b, C, lo, up, compute_preconditioner=False)
            self._initialized = True
        else:
            self.qp.update(H=H, g=g, A=A, b=b, C=C, l=lo, u=up, update_preconditioner=False)
        if eps_abs is not None:
            self.qp.settings.eps_abs = eps_abs
        self.qp.solve()
        r = self.qp.results
        out = proxsuite.proxqp.QPSolverOutput
        st = r.info.status
        status = {out.PROXQP_SOLVED: "solved", out.PROXQP_MAX_ITER_REACHED: "max_iter",
                  out.PROXQP_PRIMAL_INFEASIBLE: "infeasible"}.get(st, "failed")
        d = np.asarray(r.x).copy()
        if not np.all(np.isfinite(d)):
            status = "failed"
        return QPSolution(d, np.asarray(r.y).copy(),
                          np.asarray(r.z).copy() if self.n_in else np.zeros(0), status,
                          int(r.info.iter), time.perf_counter() - t0)


class KKTQP:
    """Equality-constrained QP by one sparse LU of ``[[H, Aᵀ], [A, 0]]``.

    Args:
        var_node: node index of each variable (n,); row_node: node of each equality row.
            Sorting the KKT unknowns by node makes the matrix banded.
    """

    def __init__(self, var_node: np.ndarray, row_node: np.ndarray) -> None:
        n, m = len(var_node), len(row_node)
        key = np.concatenate([var_node * 2, row_node * 2 + 1]).astype(np.int64)
        self.perm = np.argsort(key, kind="stable")
        self.n, self.m = n, m

    def solve(self, H, g, A, b, C=None, lo=None, up=None, eps_abs=None) -> QPSolution:
        t0 = time.perf_counter()
        K = sp.bmat([[H, A.T], [A, None]], format="csc")
        p = self.perm
        Kp = K[p][:, p].tocsc()
        rhs = np.concatenate([-g, b])[p]
        # a singular KKT matrix (a direction of zero curvature in the null space of A)
        # is retried with a small primal regularization δ I, as interior-point codes do
        attempts = 0
        lu = None
        for delta in (0.0, 1e-10, 1e-8, 1e-6):
            attempts += 1
            Kd = Kp if delta == 0.0 else (Kp + sp.diags(
                np.where(p < self.n, delta, 0.0))).tocsc()
            try:
                lu = spl.splu(Kd, permc_spec="NATURAL", diag_pivot_thresh=0.1,
                              options={"SymmetricMode": False})
                break
            except RuntimeError:
                continue
        if lu is None:
            return QPSolution(np.zeros(self.n), np.zeros(self.m), np.zeros(0), "failed",
                              attempts, time.perf_counter() - t0)
        sol_p = lu.solve(rhs)
        sol = np.empty_like(sol_p)
        sol[p] = sol_p
        # one step of iterative refinement
        res = np.concatenate([-g, b]) - K @ sol
        sol += _perm_solve(lu, res, p)
        status = "solved" if np.all(np.isfinite(sol)) else "failed"
        return QPSolution(sol[:self.n], sol[self.n:], np.zeros(0), status, attempts,
                          time.perf_counter() - t0)


def _perm_solve(lu, r: np.ndarray, p: np.ndarray) -> np.ndarray:
    out = np.empty_like(r)
    out[p] = lu.solve(r[p])
    return out
