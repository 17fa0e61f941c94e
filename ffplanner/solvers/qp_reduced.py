"""The reduced system of the basis QP (:mod:`ffplanner.solvers.qp_basis`): picking the
free unknowns from a null-space basis, the inertia shift that makes the reduced Hessian
``Zᵀ H Z`` positive definite, and its solve."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla


def pivot_rows(U: np.ndarray) -> np.ndarray:
    """The ``r`` rows of ``U`` (n × r) a column-pivoted QR of ``Uᵀ`` would pick first:
    greedily the row of largest remaining norm, then orthogonalize the rest against it.
    (LAPACK's ``geqp3`` takes milliseconds on this wide shape; this takes O(n r²).)"""
    W = U.copy()
    picked = np.empty(U.shape[1], dtype=np.int64)
    for k in range(U.shape[1]):
        i = int(np.argmax(np.einsum("ij,ij->i", W, W)))
        picked[k] = i
        v = W[i] / np.linalg.norm(W[i])
        W -= np.outer(W @ v, v)
        W[i] = 0.0
    return picked


def inertia_shift(Hr: np.ndarray, Z: np.ndarray, tol: float = 0.0) -> float:
    """The ``δ`` that makes ``Hr + δ ZᵀZ`` positive definite: 0 if no generalized
    eigenvalue of ``(Hr, ZᵀZ)`` is below ``−tol`` times the largest magnitude, else twice
    the magnitude of the smallest (so the most negative curvature along ``Z`` becomes as
    positive as it was negative)."""
    if Hr.shape[0] == 0:
        return 0.0
    try:
        mu = sla.eigh(Hr, Z.T @ Z, eigvals_only=True, check_finite=False)
    except (ValueError, np.linalg.LinAlgError):
        return 0.0
    mu_min, mu_abs = float(mu[0]), float(np.abs(mu).max())
    if mu_min >= -tol * mu_abs:
        return 0.0
    return 2.0 * max(-mu_min, 1e-12 * max(1.0, mu_abs))


def solve_reduced(Hr: np.ndarray, rhs: np.ndarray, Z: np.ndarray) -> np.ndarray | None:
    """``Hr w = rhs`` for the reduced Hessian; a singular one is retried with ``δ ZᵀZ``
    added, the reduced image of the KKT LU's primal regularization ``δ I``."""
    if len(rhs) == 0:
        return np.zeros(0)
    for delta in (0.0, 1e-10, 1e-8, 1e-6):
        M = Hr if delta == 0.0 else Hr + delta * (Z.T @ Z)
        try:
            lu, piv = sla.lu_factor(M, check_finite=False)
        except (ValueError, np.linalg.LinAlgError):
            continue
        piv_abs = np.abs(np.diag(lu))
        if not piv_abs.min() > 1e-15 * piv_abs.max():
            continue
        w = sla.lu_solve((lu, piv), rhs, check_finite=False)
        if np.all(np.isfinite(w)):
            return w
    return None
